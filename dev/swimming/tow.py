"""Tow the straight rigid body (all nodes tethered to targets moving at -U in x) and measure drag.

usage: python tow.py NX U T [KT] [MU] [KAPPA]     (JSON=PATH also writes the record, hydro_json.py;
FILAMENT_SMOOTH=C: the swimmer's numerics.filament_smooth_h = C between the nodes and the delta function)
Compares the drag per unit depth with the laminar flat-plate (Blasius) friction of both sides,
D = 2 * 0.664 * rho U^2 L / sqrt(Re), Re = U L / nu.
"""
import os, sys, time
import numpy as np
from scipy.fft import next_fast_len
from lampreyib.fluid import Grid, FluidSolver
from lampreyib.ibsolver import IBIntegrator, stiffness_dt_limit
from lampreyib.structure import Structure
from lampreyib.body import build_body, filament_filter, LENGTH as L

nx = int(sys.argv[1]); U = float(sys.argv[2]); T = float(sys.argv[3]); Kt = float(sys.argv[4]) if len(sys.argv) > 4 else 1e5
mu = float(sys.argv[5]) if len(sys.argv) > 5 else 0.01
kappa = float(sys.argv[6]) if len(sys.argv) > 6 else 1.0 / 3.0   # the advection scheme's κ
h = 7.5 * L / nx
ny = next_fast_len(int(round(3 * L / h)), real=True)
g = Grid(nx, ny, h)
b = build_body()
X0 = b.X0.copy()
X0[:, 0] += 6 * L - X0[:, 0].min(); X0[:, 1] += 0.5 * g.Ly
st = Structure(X0.copy()); st.add_targets(np.arange(st.n_nodes), Kt, X0.copy())
FSMOOTH = float(os.environ.get("FILAMENT_SMOOTH", "0"))
nfilter = filament_filter(b, FSMOOTH * h) if FSMOOTH > 0 else None
dtc, _ = stiffness_dt_limit(g, st, X0, node_filter=nfilter); dt = min(0.5 * dtc, 0.25 * h / U)
ibi = IBIntegrator(FluidSolver(g, mu=mu, kappa=kappa), st, X=X0, node_filter=nfilter)
print(f"nx {nx} ny {ny} h {h:.4f} dt {dt:.3g} (limit {dtc:.3g}) U {U} mu {mu} kappa {kappa:.4g}", flush=True)
fx = []; ts = []; t0 = time.time()
ramp = 0.2
while ibi.t < T:
    th = ibi.t + 0.5 * dt
    # displacement of a ramped start: x(t) = -U (t - ramp/2) after the ramp, smooth before
    d = -U * (th * th / (2 * ramp) if th < ramp else th - 0.5 * ramp)
    P = X0.copy(); P[:, 0] += d
    st.set_target_positions(P); ibi.step(dt)
    fx.append(ibi.F[:, 0].sum()); ts.append(ibi.t)
fx = np.array(fx); ts = np.array(ts)
Re = U * L / (mu)
D_bl = 2 * 0.664 * U * U * L / np.sqrt(Re)
bins = np.arange(0, T, 0.5)
drag = []
for a in bins:
    sel = (ts >= a) & (ts < a + 0.5)
    drag.append(-float(fx[sel].mean()))  # the force the targets apply against the motion
    print(f"t {a:.1f}-{a+0.5:.1f}: drag {fx[sel].mean():8.3f} dyn/cm   (Blasius both sides {D_bl:.3f}; Re {Re:.0f})", flush=True)
wall = time.time() - t0
print(f"wall {wall:.0f} s")
import hydro_json

hydro_json.write({"kind": "tow", "nx": nx, "ny": ny, "h_cm": h, "Lx_cm": g.Lx, "Ly_cm": g.Ly, "U_cms": U, "T_s": T,
                  "Kt": Kt, "mu": mu, "rho": 1.0, "kappa": kappa, "dt": dt, "dt_limit": dtc, "ramp_s": ramp,
                  "body": "build_body() defaults, straight, every node on a target",
                  "L_cm": L, "Re": Re, "blasius_drag": D_bl,
                  **({"filament_smooth_h": FSMOOTH} if FSMOOTH > 0 else {})},
                 {"t0": bins.tolist(), "width_s": 0.5, "drag": drag}, wall)
