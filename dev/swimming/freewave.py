"""A prescribed travelling wave on the lamprey body, free to translate and rotate (self-propelled).

usage: python freewave.py NX T [KT] [AMP_L] [LAMBDA_L] [MU] [ROT] [H0] [KAPPA] [KERNEL]   (JSON=PATH also writes the
record, hydro_json.py; KERNEL: a regularized delta of lampreyib.ib.KINDS, default peskin4; DTFRAC=F sets
dt = F times the stiffness limit, default 0.5; ENVELOPE=RUN (a stored run's folder or its run.h5) replaces the linear
envelope by that run's measured one, half its peak-to-peak lateral excursion along the body over its analysis
window (lampreyib.analysis.envelope), times ENVSCALE (AMP_L and H0
are then unused); SHAPE=RUN prescribes that run's recorded midline shape instead, its tangent angle along the
body frame by frame (linear in time between the stored frames, from t = 0), and its length (the spine's compression), with its orientation left to the
tethers' rigid fit (AMP_L, LAMBDA_L and H0 unused); SHAPE_NODES=FILE (dev/swimming/extract_nodes.py) prescribes
every node's recorded motion, sides and spine, frame by frame; WIDTH=C puts the sides at C times their distance
from the spine (0: a line); FILAMENT_SMOOTH=C smooths along each filament
between the nodes and the delta function, as the swimmer's numerics.filament_smooth_h = C)
Midline tangent angle theta(s, t) = atan(dy/ds) of y = A(s) sin(2 pi (s/lam - t/T)),
A(s) = AMP (H0 + (1 − H0) s/L), by default H0 = 0.03125/1.03125 (a standard 2D anguilliform envelope), integrated along
arclength so the midline keeps its length; lateral nodes at +-w(s)/2 along the normal.
The shape is tethered by stiff targets whose mean position and orientation follow the
body's own (a least-squares rigid fit), so the tethers apply no net force or torque.
2D self-propelled swimmers with this kind of wave reach 0.5-0.8 of the wave speed.
"""
import os, sys, time
import numpy as np
from scipy.fft import next_fast_len
from lampreyib.fluid import Grid, FluidSolver
from lampreyib.ibsolver import IBIntegrator, stiffness_dt_limit
from lampreyib.structure import Structure
from lampreyib.body import BodyConfig, build_body, filament_filter, LENGTH as L

a = sys.argv
nx = int(a[1]); T = float(a[2]); Kt = float(a[3]) if len(a) > 3 else 1e5
amp = float(a[4]) if len(a) > 4 else 0.125; lam = float(a[5]) if len(a) > 5 else 1.0
mu = float(a[6]) if len(a) > 6 else 0.01
H0 = float(a[8]) if len(a) > 8 else 0.03125 / 1.03125   # head amplitude / tail amplitude
kappa = float(a[9]) if len(a) > 9 else 1.0 / 3.0   # the advection scheme's κ
kernel = a[10] if len(a) > 10 else "peskin4"        # the regularized delta
h = 7.5 * L / nx
ny = next_fast_len(int(round(3 * L / h)), real=True)
g = Grid(nx, ny, h)
# BODY=thin|wide: the body's width profile (lampreyib.body.BodyConfig.width_profile; default thin, the
# authors' body; the records made before it have no width_profile and are the wide body's)
BODY = os.environ.get("BODY", "thin")
b = build_body(BodyConfig(width_profile=BODY))
X0 = b.X0.copy()
nm = 641
# arclength and signed offset of each node in the straight body (head at x = min, faces -x)
xh = X0[:, 0].min(); ym = X0[:nm, 1].mean()
# WIDTH=C: the sides at C times their distance from the spine (0: every node on the midline, a line), as the
# fluid sees the swimmer with numerics.coupling_width = C (lampreyib.ibsolver.WidthCoupling); default 1
WIDTH = float(os.environ.get("WIDTH", "1"))
s_n = X0[:, 0] - xh; off = WIDTH * (X0[:, 1] - ym)
sg = np.linspace(0, L, 4001)

def run_dir(p):
    """A stored run's folder, from the folder or its run.h5."""
    return os.path.dirname(p) if p.endswith(".h5") else p


ENVELOPE = os.environ.get("ENVELOPE")   # a run's run.h5: its measured amplitude envelope instead of the linear one
ENVSCALE = float(os.environ.get("ENVSCALE", "1"))
env_s = env_half = None
if ENVELOPE:
    from lampreyib.analysis import envelope   # about the run's width-weighted centre of mass, over 6-10 s
    env_s, env_pp = envelope(run_dir(ENVELOPE))
    env_half = ENVSCALE * 0.5 * env_pp
    amp = float(env_half[-1])


SHAPE = os.environ.get("SHAPE")   # a stored run: its recorded midline shape, frame by frame
if SHAPE:
    from lampreyib.store import Run
    _rr = Run(run_dir(SHAPE))
    _Xs = np.asarray(_rr["nodes"]["X"], float)[:, np.asarray(_rr["static"]["midline"]), :]
    shape_t = np.asarray(_rr["nodes"]["t"], float)
    _seg = np.diff(_Xs, axis=1)
    shape_th = np.unwrap(np.arctan2(_seg[..., 1], _seg[..., 0]), axis=1)
    shape_th -= shape_th.mean(axis=1, keepdims=True)   # its orientation: the tethers' rigid fit sets the body's own
    _arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(_seg, axis=2).mean(axis=0))])
    shape_s = 0.5 * (_arc[1:] + _arc[:-1]) / _arc[-1]   # the segments' midpoints, as fractions of the length
    # each frame's midline length over the rest length (the muscles compress the spine by 1-2 %)
    shape_len = np.linalg.norm(_seg, axis=2).sum(axis=1) / L
    from lampreyib.analysis import envelope
    amp = 0.5 * float(envelope(_rr.dir)[1][-1])   # half its tail-beat amplitude A_L (the record's amp_L)


SHAPE_NODES = os.environ.get("SHAPE_NODES")   # extract_nodes.py's file: every node's recorded position
if SHAPE_NODES:
    with np.load(SHAPE_NODES) as _nd:
        nodes_t, nodes_X = np.asarray(_nd["t"], float), np.asarray(_nd["X"], float)
        if not np.allclose(_nd["X0"] - _nd["X0"].mean(0), X0 - X0.mean(0), rtol=0, atol=1e-9):
            sys.exit(f"{SHAPE_NODES}: its body is not this body's (other nodes, or another order)")
    from lampreyib.kinematics import amplitude_envelope
    # half the tail's peak-to-peak excursion over 6-10 s about the mean node (the record's amp_L)
    amp = 0.5 * float(amplitude_envelope(nodes_t, nodes_X[:, :nm], 6.0, 10.0, com=nodes_X.mean(1))[1][-1]) / L


def at(tt, t, *series):
    """Each of `series` (frames, ...) at time t, linear between the frames at times tt."""
    i = int(np.clip(np.searchsorted(tt, t) - 1, 0, tt.size - 2))
    w = float(np.clip((t - tt[i]) / (tt[i + 1] - tt[i]), 0.0, 1.0))
    return [(1 - w) * q[i] + w * q[i + 1] for q in series]


def shape(t):
    k = 2 * np.pi / (lam * L)
    if SHAPE_NODES:
        # every node where the run had it (the tethers' rigid fit then places and turns it onto the body)
        return at(nodes_t, t, nodes_X)[0]
    if SHAPE:
        # the recorded tangent angle along the body and the midline's length
        th_t, stretch = at(shape_t, t, shape_th, shape_len)
        th = np.interp(sg / L, shape_s, th_t)
        dyds = None
    elif env_half is not None:
        A = L * np.interp(sg / L, env_s, env_half)
        dyds = np.gradient(A * np.sin(k * sg - 2 * np.pi * t), sg)
    else:
        A = amp * L * (H0 + (1 - H0) * sg / L)
        dyds = A * k * np.cos(k * sg - 2 * np.pi * t) + amp * (1 - H0) * np.sin(k * sg - 2 * np.pi * t)
    if dyds is not None:
        th = np.arctan(dyds)
    ds = np.diff(sg) * (stretch if SHAPE else 1.0)
    xm = np.concatenate([[0], np.cumsum(0.5 * (np.cos(th[1:]) + np.cos(th[:-1])) * ds)])
    yc = np.concatenate([[0], np.cumsum(0.5 * (np.sin(th[1:]) + np.sin(th[:-1])) * ds)])
    xs = np.interp(s_n, sg, xm); ys = np.interp(s_n, sg, yc); ts = np.interp(s_n, sg, th)
    P = np.stack([xs - off * np.sin(ts), ys + off * np.cos(ts)], axis=1)
    return P

P0 = shape(0.0)
P0 += np.array([6 * L, 0.5 * g.Ly]) - P0.mean(0)
st = Structure(P0.copy()); st.add_targets(np.arange(st.n_nodes), Kt, P0.copy())
DTFRAC = float(os.environ.get("DTFRAC", "0.5"))   # dt as a fraction of the stiffness limit
# FILAMENT_SMOOTH=C: the swimmer's numerics.filament_smooth_h = C (a Gaussian of C h along each filament between
# the nodes and the delta function, lampreyib.ibsolver.NodeFilter); default 0, none
FSMOOTH = float(os.environ.get("FILAMENT_SMOOTH", "0"))
nfilter = filament_filter(b, FSMOOTH * h) if FSMOOTH > 0 else None
dtc, _ = stiffness_dt_limit(g, st, P0, node_filter=nfilter); dt = DTFRAC * dtc
ROT = int(a[7]) if len(a) > 7 else 1   # 1: orientation free (torque-free tethers); 0: fixed

def ff(t, Xh, V):
    P = shape(t)
    P = P - P.mean(0)
    c = Xh.mean(0); Q = Xh - c
    ang = ROT * np.arctan2((P[:, 0] * Q[:, 1] - P[:, 1] * Q[:, 0]).sum(), (P * Q).sum())
    last_ang[0] = ang
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    P = P @ R.T + c
    err.append(np.sqrt(((P - Xh) ** 2).sum(1).mean()))
    return Kt * (P - Xh)

last_ang = [0.0]   # the body's rotation from its start (rad), from the targets' rigid fit
ibi = IBIntegrator(FluidSolver(g, mu=mu, kappa=kappa), None, X=P0, force_fn=ff, kind=kernel, node_filter=nfilter)
print(f"envelope (half, L) at s = 0, 0.25, 0.5, 0.75, 1: {np.round(np.interp([0, .25, .5, .75, 1], env_s, env_half), 4) if ENVELOPE else ('recorded shape of ' + SHAPE if SHAPE else ('recorded nodes of ' + SHAPE_NODES if SHAPE_NODES else 'linear'))}", flush=True)
print(f"nx {nx} ny {ny} h {h:.4f} dt {dt:.3g} amp {amp} lam {lam} mu {mu} kappa {kappa:.4g} kernel {kernel}", flush=True)
# FRAMES=OUT.npz: every node's position, velocity and tether force, at the first step at or after each
# 1/FRAMES_FPS s over FRAMES_FROM-FRAMES_TO s, and the vorticity at 1/FRAMES_VORT_FPS s (a diagnostic for
# frame-by-frame comparison with a muscle-driven run's stored nodes and vorticity; dev/swimming/forcefield.py)
FRAMES = os.environ.get("FRAMES")
fr_fps = float(os.environ.get("FRAMES_FPS", "50")); fr_vfps = float(os.environ.get("FRAMES_VORT_FPS", "20"))
fr_t0 = float(os.environ.get("FRAMES_FROM", "6")); fr_t1 = float(os.environ.get("FRAMES_TO", "10"))
fr_next = [int(np.ceil(fr_t0 * fr_fps - 1e-9)), int(np.ceil(fr_t0 * fr_vfps - 1e-9))]
fr = {"t": [], "X": [], "X_half": [], "U": [], "F": [], "rot": [], "vort_t": [], "vort": [], "step": [],
      "F_avg": [], "U_avg": []}
fr_avg = int(os.environ.get("FRAMES_AVG", "25")); fr_win = []
t0 = time.time(); xs = []; ts = []; err = []; angs = []
while ibi.t < T:
    ibi.step(dt)
    if ibi.nstep % 20 == 0:
        xs.append(ibi.X.mean(0)); ts.append(ibi.t); angs.append(last_ang[0])
    if FRAMES and fr_t0 - 0.01 <= ibi.t <= fr_t1:
        # every step's power into the fluid (sum of F.U over the nodes, all and the spine's) and rms force
        _p = (ibi.F * ibi.U).sum(1)
        fr["step"].append((ibi.t, _p.sum(), _p[:nm].sum(), np.sqrt((ibi.F ** 2).sum(1).mean())))
        # the tethers' force and the node velocity averaged over the FRAMES_AVG steps up to each frame
        # (the tethers' force swings from step to step; its slow part is what moves the fluid)
        fr_win.append((ibi.F.copy(), ibi.U.copy()))
        del fr_win[:-fr_avg]
    if FRAMES and fr_next[0] <= fr_t1 * fr_fps + 1e-9 and ibi.t >= fr_next[0] / fr_fps - 1e-12:
        fr["t"].append(ibi.t); fr["X"].append(ibi.X.copy()); fr["X_half"].append(ibi.X_half.copy())
        fr["U"].append(ibi.U.copy()); fr["F"].append(np.array(ibi.F, copy=True)); fr["rot"].append(last_ang[0])
        fr["F_avg"].append(np.mean([q[0] for q in fr_win], axis=0)); fr["U_avg"].append(np.mean([q[1] for q in fr_win], axis=0))
        fr_next[0] += 1
    if FRAMES and fr_next[1] <= fr_t1 * fr_vfps + 1e-9 and ibi.t >= fr_next[1] / fr_vfps - 1e-12:
        fr["vort_t"].append(ibi.t); fr["vort"].append(ibi.fluid.vorticity().astype(np.float32))
        fr_next[1] += 1
if FRAMES:
    np.savez(FRAMES, **{k: np.asarray(v) for k, v in fr.items()}, dt=dt, h=h, Kt=Kt, nx=nx, ny=ny,
             origin=np.asarray(g.origin))
    print(f"frames: {len(fr['t'])} node frames, {len(fr['vort_t'])} vorticity frames -> {FRAMES}", flush=True)
xs = np.array(xs); ts = np.array(ts)
bins, speeds = [], []
for q in np.arange(0, T, 0.5):
    sel = (ts >= q) & (ts < q + 0.5)
    if sel.sum() > 2:
        U = -np.polyfit(ts[sel], xs[sel, 0], 1)[0]; V = np.polyfit(ts[sel], xs[sel, 1], 1)[0]
        bins.append(float(q)); speeds.append(float(np.hypot(U, V) / L))
        print(f"t {q:.1f}-{q+0.5:.1f}: Ux {U:7.3f} Uy {V:7.3f} cm/s  |U| {np.hypot(U,V)/L:6.3f} L/s  rotation {np.degrees(np.mean(np.array(angs)[sel])):7.1f} deg", flush=True)
print(f"rms tracking error {np.mean(err[len(err)//2:]):.3g} cm (h = {h:.3g})")
import os
if os.environ.get("SNAP"):
    import matplotlib; matplotlib.use("Agg"); import matplotlib.pyplot as plt
    w = ibi.fluid.vorticity()
    fig, ax = plt.subplots(figsize=(12, 5))
    ax.imshow(w, origin="lower", extent=[0, g.Lx, 0, g.Ly], cmap="RdBu_r", vmin=-5, vmax=5)
    ax.plot(ibi.X[:, 0], ibi.X[:, 1], "k.", ms=0.5)
    fig.savefig(os.environ["SNAP"], dpi=110); print("vorticity shape", w.shape)
wall = time.time() - t0
print(f"wall {wall:.0f} s")
import hydro_json

hydro_json.write({"kind": "prescribed wave", "nx": nx, "ny": ny, "h_cm": h, "Lx_cm": g.Lx, "Ly_cm": g.Ly, "T_s": T,
                  "Kt": Kt, "amp_L": amp, "lambda_L": lam, "head_amp_fraction": H0, "period_s": 1.0, "mu": mu,
                  "rho": 1.0, "kappa": kappa, "rotation_free": bool(ROT), "dt": dt, "L_cm": L,
                  # (written only when not the default, so that the earlier records read the same)
                  **({"kernel": kernel} if kernel != "peskin4" else {}),
                  **({"dt_fraction": DTFRAC} if DTFRAC != 0.5 else {}),
                  **({"filament_smooth_h": FSMOOTH} if FSMOOTH > 0 else {}),
                  **({"width_scale": WIDTH} if WIDTH != 1 else {}), "width_profile": BODY,
                  **({"envelope_from": ENVELOPE, "envelope_scale": ENVSCALE, "envelope_s": env_s.tolist(),
                      "envelope_half_L": env_half.tolist()} if ENVELOPE else {}),
                  **({"shape_from": SHAPE, "shape_frames": int(shape_t.size),
                      "shape_fps": float((shape_t.size - 1) / (shape_t[-1] - shape_t[0]))} if SHAPE else {}),
                  **({"shape_nodes_from": SHAPE_NODES, "shape_frames": int(nodes_t.size),
                      "shape_fps": float((nodes_t.size - 1) / (nodes_t[-1] - nodes_t[0]))} if SHAPE_NODES else {}),
                  "body": "build_body(BodyConfig(width_profile)); midline y = A(s) sin(2 pi (s/lambda - t)), A = amp L (H0 + (1 - H0) s/L)"},
                 {"t0": bins, "width_s": 0.5, "U_Ls": speeds,
                  "tracking_rms_cm": float(np.mean(err[len(err) // 2:])),
                  # the mean node position, every ~0.02 s (cm)
                  "com_t": ts[::max(1, int(round(0.02 / (20 * dt))))].tolist(),
                  "com_xy": xs[::max(1, int(round(0.02 / (20 * dt))))].tolist(),
                  # the body's rotation from its start (rad; it faced -x): it swims head first along
                  # (-cos, -sin) of this angle
                  "rotation_rad": angs[::max(1, int(round(0.02 / (20 * dt))))]}, wall)
