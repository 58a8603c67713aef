"""The nodal forces of a muscle-driven run against those of a tethered body that follows its nodes.

usage: python forcefield.py RUN FRAMES.npz [OUT.json]   (FRAMES_RECORD=JSON: the frames run's freewave.py
record, copied into OUT's configuration; CROPS=NPZ CROP_T=t1,t2,...: the vorticity about each body at those
instants)
       python forcefield.py --enstrophy RUN [T0 T1] [--json OUT.json NAME]   (one run's enstrophy by
region over T0–T1, whole and at the grid scale; --json adds it to the record OUT.json under NAME)

RUN: a full muscle-driven run (its run.h5 stores every node at 50 frames a second and every muscle
at 100 Hz). FRAMES.npz: freewave.py with SHAPE_NODES (that run's nodes, dev/swimming/extract_nodes.py)
and FRAMES=FRAMES.npz, which stores the tethered body's nodes, velocities and tether forces at the
same instants (the first step at or after each) and its vorticity at 20 frames a second.

The swimmer's nodal force at a stored frame is computed again from the stored state with the
run's own configuration: the links' passive forces at the stored positions, the muscles' tension
Fmax·taper·Pc from the stored Pc, the links' damping β K dL/dt at the stored node velocities, the
lateral spacing regulariser and the spine's bending (lampreyib.swimmer.Swimmer._forces, without
the muscle ODE step). Each part is reported alone as well.

Per frame over the window, for the swimmer (each part and the sum) and the tethered body:
- the rms nodal force, and the net force and torque (both free bodies: zero);
- the power the nodes put into the fluid, sum F·U (erg/s per cm of depth);
- the force density spread to the grid (Peskin 4-point) and projected onto divergence-free
  fields (what the fluid feels; a gradient is taken up by the pressure): its L2 norm, and the
  norm of the swimmer's minus the tethered body's, relative to the tethered body's;
- the nodal force difference, swimmer minus tethered, split along and across the spine's local
  tangent, rms by tenth of the body;
and at the vorticity frames (20 a second): the enstrophy (∫ω² dA; μ∫ω² is the viscous
dissipation on the periodic domain) inside the body outline, within 3 h of a node outside it,
and elsewhere, for both runs.
"""
import json
import os
import sys
import time

import numpy as np
from matplotlib.path import Path as MPath

from lampreyib import ib
from lampreyib.config import SwimmerConfig
from lampreyib.fluid import spectral_solve_numpy
from lampreyib.store import Run, provenance, write_json
from lampreyib.swimmer import Swimmer


def project(fu, fv, grid):
    """The divergence-free part of a MAC force field (the solver's discrete projection,
    lampreyib.fluid.spectral_solve_numpy with no time step and no viscosity)."""
    uh, vh = spectral_solve_numpy(np.fft.rfft2(fu), np.fft.rfft2(fv), grid.ax, grid.ay, 1.0, 0.0)
    return np.fft.irfft2(uh, s=fu.shape), np.fft.irfft2(vh, s=fv.shape)


def spread(X, F, grid, kind):
    fu, fv = ib.spread_mac(X - np.asarray(grid.origin), F, grid.shape, grid.h, kind=kind)
    return project(fu, fv, grid)


def l2(fu, fv, h):
    return float(np.sqrt((np.sum(fu ** 2) + np.sum(fv ** 2)) * h * h))


def l2_grid_scale(fu, fv, h):
    """The L2 norm of a field's grid-scale part (the field less its binomial average)."""
    return l2(fu - smooth121(fu), fv - smooth121(fv), h)


def net(X, F):
    c = X.mean(0)
    r = X - c
    return F.sum(0), float((r[:, 0] * F[:, 1] - r[:, 1] * F[:, 0]).sum())


def force_stats(X, F, U, grid, kind):
    """One body's nodal forces F at X (node velocities U): the rms nodal force, the net force and
    torque, the power sum F.U, and the L2 norms of the spread, divergence-free force density,
    whole and at the grid scale; and that spread field."""
    f, tq = net(X, F)
    p = spread(X, F, grid, kind)
    return {"rms_node_force": float(np.sqrt((F ** 2).sum(1).mean())), "net_force": f.tolist(),
            "net_torque": tq, "power": float((F * U).sum()), "spread_l2": l2(*p, grid.h),
            "spread_grid_scale_l2": l2_grid_scale(*p, grid.h)}, p


def swimmer_parts(sw, X, U, Pc):
    """The swimmer's nodal force at (X, U, Pc), by part (as Swimmer._forces composes it)."""
    st = sw.ib.structure
    base = st.forces(X).copy()
    parts = {"passive links": base}
    Tm = sw.drive.link_tension(Pc).copy()
    parts["muscles"] = st.forces(X, link_tension=Tm) - base
    if sw.beta > 0:
        parts["link damping"] = st.forces(X, link_tension=sw._cK * st.link_rates(X, U)) - base
    if sw.spacing is not None:
        parts["spacing regulariser"] = st.forces(X, link_tension=sw.spacing.tension(X).copy()) - base
    if sw.bending is not None:
        Fb = np.zeros_like(X)
        sw.bending.add_forces(X, Fb)
        parts["spine bending"] = Fb
    parts["total"] = sum(parts.values())
    return parts


def main(run_dir, frames_path, out=None):
    t_wall = time.time()
    run = Run(run_dir)
    cfg = SwimmerConfig.from_dict(run.config)
    sw = Swimmer(cfg, check_dt=False)
    grid, kind = sw.grid, cfg.fluid.kernel
    h = grid.h
    st = run["static"]
    mid, left, right = (np.asarray(st[k]) for k in ("midline", "left", "right"))
    nt = np.asarray(run["nodes"]["t"])
    NX, NU = run["nodes"]["X"], run["nodes"]["U"]
    mt = np.asarray(run["muscle"]["t"])
    MPc = run["muscle"]["Pc"]
    fr = np.load(frames_path)
    ft = fr["t"]
    if int(fr["nx"]) != grid.nx or int(fr["ny"]) != grid.ny or abs(float(fr["h"]) - h) > 1e-12:
        sys.exit("the frames are not on the run's grid")
    if sw.ramp > 0:
        sys.exit("a run with an activation ramp: the muscles' tension would need the ramp factor")
    # the node arclength (for the by-tenth split): each node's nearest spine node in the straight body
    X0 = np.asarray(st["X0"])
    s_spine = X0[mid, 0] - X0[mid, 0].min()
    s_spine = s_spine / s_spine.max()
    near = np.abs(X0[:, None, 0] - X0[None, mid, 0]).argmin(1)
    s_node = s_spine[near]
    tenth = np.minimum((s_node * 10).astype(int), 9)
    rows = []
    acc_t = np.zeros(10); acc_n = np.zeros(10); acc_c = np.zeros(10)
    for k, tf in enumerate(ft):
        i = int(np.argmin(np.abs(nt - tf)))
        j = int(np.argmin(np.abs(mt - nt[i])))
        if abs(nt[i] - tf) > 1e-3 or abs(mt[j] - nt[i]) > 1e-9:
            sys.exit(f"no stored frame at t = {tf:.4f} s (nearest {nt[i]:.4f}, muscle {mt[j]:.4f})")
        Xs = np.ascontiguousarray(NX[i], dtype=float)
        Us = np.ascontiguousarray(NU[i], dtype=float)
        parts = swimmer_parts(sw, Xs, Us, np.asarray(MPc[j], dtype=float))
        Xt = fr["X_half"][k]
        row = {"t_swimmer": float(nt[i]), "t_tethered": float(tf)}
        # the tethers' force over the steps before the frame (its slow part), and at the frame's step
        avg = "F_avg" in fr.files
        for name, (Ft, Ut) in ((("tethered", (fr["F_avg"][k], fr["U_avg"][k])),) if avg else ()) + \
                (("tethered, one step", (fr["F"][k], fr["U"][k])),):
            row[name] = force_stats(Xt, Ft, Ut, grid, kind)[0]
        Ft = fr["F_avg"][k] if avg else fr["F"][k]
        for name, F in parts.items():
            row[name], ps = force_stats(Xs, F, Us, grid, kind)
            if name == "total":
                # the two spread fields: the tethered body's is moved onto the swimmer's nodes by
                # spreading the tethers' forces from the swimmer's positions (the bodies have swum
                # apart by a few body widths; the node paths are the same up to that rigid motion)
                Fr = rotate_onto(Xt, Ft, Xs)
                pr = spread(Xs, Fr, grid, kind)
                row["total"]["minus_tethered_l2"] = l2(ps[0] - pr[0], ps[1] - pr[1], h)
                row["total"]["cos_with_tethered"] = float(
                    (np.sum(ps[0] * pr[0]) + np.sum(ps[1] * pr[1])) * h * h / (row["total"]["spread_l2"] * l2(*pr, h)))
                # how the swimmer's net nodal force varies along each filament: its rms, and the rms
                # of its mean over 5 neighbouring nodes (a force that changes sign from node to node
                # falls in the mean)
                for fil, idx in (("spine", mid), ("left", left), ("right", right)):
                    G = F[idx]
                    m5 = np.cumsum(np.vstack([np.zeros(2), G]), axis=0)
                    m5 = (m5[5:] - m5[:-5]) / 5.0
                    row["total"][f"rms_{fil}"] = float(np.sqrt((G ** 2).sum(1).mean()))
                    row["total"][f"rms_{fil}_5node_mean"] = float(np.sqrt((m5 ** 2).sum(1).mean()))
                # the nodal difference, along and across the spine's local tangent
                tang = spine_tangent(Xs, mid, near)
                D = F - Fr
                dt_ = (D * tang).sum(1)
                dn_ = D[:, 1] * tang[:, 0] - D[:, 0] * tang[:, 1]
                for q in range(10):
                    sel = tenth == q
                    acc_t[q] += (dt_[sel] ** 2).mean()
                    acc_n[q] += (dn_[sel] ** 2).mean()
                    acc_c[q] += ((Fr[sel] ** 2).sum(1)).mean()
        rows.append(row)
    n = len(rows)
    vort = vorticity_compare(run, fr, grid, left, right)
    names = list(rows[0].keys())[2:]
    summary = {}
    for name in names:
        summary[name] = {key: float(np.mean([r[name][key] for r in rows]))
                         for key in rows[0][name] if not isinstance(rows[0][name][key], list)}
        summary[name]["max_abs_net_force"] = float(np.max([np.abs(r[name]["net_force"]).max() for r in rows]))
        summary[name]["max_abs_net_torque"] = float(np.max([abs(r[name]["net_torque"]) for r in rows]))
    res = {
        "run": str(run_dir), "frames": str(frames_path), "n_frames": n,
        "window_s": [float(ft[0]), float(ft[-1])],
        "mean_over_frames": summary,
        "difference_by_tenth": {
            "s_from": [q / 10 for q in range(10)],
            "rms_along_spine": np.sqrt(acc_t / n).tolist(),
            "rms_across_spine": np.sqrt(acc_n / n).tolist(),
            "rms_tethered_force": np.sqrt(acc_c / n).tolist(),
        },
        "enstrophy": vort,
        "power": power_balance(run, fr, sw, float(ft[0]), float(ft[-1])),
        "units": "forces dyn/cm per node; power erg/s per cm of depth; spread_l2 the L2 norm of the projected "
                 "force density over the domain (dyn/cm^3 * cm); enstrophy 1/s^2 * cm^2",
    }
    for name, s in summary.items():
        print(f"{name:22s} rms|F| {s['rms_node_force']:10.4g}  power {s['power']:10.4g}  spread {s['spread_l2']:10.4g} (grid scale {s['spread_grid_scale_l2']:9.4g})"
              + (f"  minus tethered {s['minus_tethered_l2']:10.4g}  cos {s['cos_with_tethered']:.3f}"
                 if "minus_tethered_l2" in s else ""))
    print("difference by tenth (along, across, tethered):")
    for q in range(10):
        print(f"  {q/10:.1f}: {res['difference_by_tenth']['rms_along_spine'][q]:9.4g} "
              f"{res['difference_by_tenth']['rms_across_spine'][q]:9.4g} {res['difference_by_tenth']['rms_tethered_force'][q]:9.4g}")
    print("enstrophy (inside, near, far):", json.dumps(vort["mean"]))
    if out:
        cfg = {"run": str(run_dir), "frames": str(frames_path), "run_config": run.config,
               "run_provenance": run.provenance}
        if os.environ.get("FRAMES_RECORD"):   # the freewave.py record of the run that wrote the frames
            with open(os.environ["FRAMES_RECORD"]) as f:
                fr_rec = json.load(f)
            cfg["frames_config"], cfg["frames_provenance"] = fr_rec["config"], fr_rec["provenance"]
        write_json(out, {"config": cfg, "result": res,
                         "provenance": provenance({"run": str(run_dir)}, time.time() - t_wall)})
        print("wrote", out)
    return res


def power_balance(run, fr, sw, t0, t1):
    """The mean power into the fluid over [t0, t1] (erg/s per cm of depth): the tethered body's from
    every step (freewave.py's FRAMES series), the swimmer's from its 100-Hz energy record (the
    muscles' power, less the rate of change of the elastic energy; the links' damping, sampled at
    the node frames, is the part that stays in the body)."""
    out = {}
    if "step" in fr.files and len(fr["step"]):
        S = fr["step"]
        sel = (S[:, 0] >= t0) & (S[:, 0] <= t1)
        out["tethered_every_step"] = float(S[sel, 1].mean())
        out["tethered_spine_every_step"] = float(S[sel, 2].mean())
        out["tethered_sides_every_step"] = float(S[sel, 1].mean() - S[sel, 2].mean())
        out["tethered_step_power_std"] = float(S[sel, 1].std())
        out["tethered_at_frames"] = float(np.mean([(fr["F"][k] * fr["U"][k]).sum() for k in range(len(fr["t"]))]))
    e = run["energy"]
    te = np.asarray(e["t"])
    sel = (te >= t0 - 1e-9) & (te <= t1 + 1e-9)
    out["swimmer_muscles"] = float(np.asarray(e["muscle_power"])[sel].mean())
    el = np.asarray(e["elastic"])[sel]
    out["swimmer_elastic_rate"] = float((el[-1] - el[0]) / (te[sel][-1] - te[sel][0]))
    ke = np.asarray(e["kinetic"])[sel]
    out["swimmer_fluid_kinetic_rate"] = float((ke[-1] - ke[0]) / (te[sel][-1] - te[sel][0]))
    return out


def rotate_onto(Xa, Fa, Xb):
    """Fa (forces at the nodes Xa) turned by the rigid rotation that best maps Xa onto Xb."""
    P = Xa - Xa.mean(0)
    Q = Xb - Xb.mean(0)
    ang = np.arctan2((P[:, 0] * Q[:, 1] - P[:, 1] * Q[:, 0]).sum(), (P * Q).sum())
    c, s = np.cos(ang), np.sin(ang)
    return np.ascontiguousarray(Fa @ np.array([[c, -s], [s, c]]).T)


def spine_tangent(X, mid, near):
    """The unit tangent of the spine at each node's nearest spine node (head to tail)."""
    S = X[mid]
    t = np.gradient(S, axis=0)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t[near]


def outline(X, left, right):
    return np.concatenate([X[left], X[right][::-1]])


def regions(X, left, right, grid, band=3.0):
    """Masks of the vorticity points (cell corners) inside the body outline, within band·h of a
    node outside it, and the rest."""
    h = grid.h
    xc = grid.origin[0] + np.arange(grid.nx) * h
    yc = grid.origin[1] + np.arange(grid.ny) * h
    lo = X.min(0) - (band + 1) * h
    hi = X.max(0) + (band + 1) * h
    ix = np.flatnonzero((xc >= lo[0]) & (xc <= hi[0]))
    iy = np.flatnonzero((yc >= lo[1]) & (yc <= hi[1]))
    PX, PY = np.meshgrid(xc[ix], yc[iy])
    pts = np.stack([PX.ravel(), PY.ravel()], 1)
    inside = MPath(outline(X, left, right)).contains_points(pts).reshape(PX.shape)
    from scipy.spatial import cKDTree

    d, _ = cKDTree(X).query(pts)
    nearb = (d.reshape(PX.shape) <= band * h) & ~inside
    mi = np.zeros(grid.shape, bool)
    mn = np.zeros(grid.shape, bool)
    mi[np.ix_(iy, ix)] = inside
    mn[np.ix_(iy, ix)] = nearb
    return mi, mn


def smooth121(w):
    """The periodic binomial average (1 2 1)/4 along each axis."""
    a = 0.25 * (np.roll(w, 1, 0) + 2 * w + np.roll(w, -1, 0))
    return 0.25 * (np.roll(a, 1, 1) + 2 * a + np.roll(a, -1, 1))


def crop(w, X, grid, half=(1.0, 0.4)):
    """The vorticity (cell corners) in a box of ±half (in L) about the body's centre: (array, origin)."""
    h = grid.h
    from lampreyib.body import LENGTH as L
    c = X.mean(0)
    ni, nj = int(round(half[0] * L / h)), int(round(half[1] * L / h))
    i0, j0 = int(round(c[0] / h)) - ni, int(round(c[1] / h)) - nj
    i1, j1 = i0 + 2 * ni, j0 + 2 * nj
    ii = np.arange(i0, i1) % grid.nx
    jj = np.arange(j0, j1) % grid.ny
    return w[np.ix_(jj, ii)], (i0 * h, j0 * h)


def vorticity_compare(run, fr, grid, left, right):
    h2 = grid.h ** 2
    vt = np.asarray(run["vorticity"]["t"])
    W = run["vorticity"]["w"]
    nt = np.asarray(run["nodes"]["t"])
    NX = run["nodes"]["X"]
    out = {"swimmer": [], "tethered": [], "swimmer_grid_scale": [], "tethered_grid_scale": []}
    crops = {}
    times = []
    crop_t = [float(c) for c in os.environ.get("CROP_T", "").split(",") if c] if os.environ.get("CROPS") else []
    for k, tf in enumerate(fr["vort_t"]):
        i = int(np.argmin(np.abs(vt - tf)))
        n = int(np.argmin(np.abs(nt - vt[i])))
        kn = int(np.argmin(np.abs(fr["t"] - tf)))
        # only the instants at which both runs stored their nodes too (every 0.1 s at 50 and 20 a second)
        if abs(vt[i] - tf) > 1e-3 or abs(nt[n] - vt[i]) > 1e-9 or abs(fr["t"][kn] - tf) > 1e-9:
            continue
        times.append(float(vt[i]))
        for who, w, X in (("swimmer", np.asarray(W[i], float), np.asarray(NX[n], float)),
                          ("tethered", np.asarray(fr["vort"][k], float), np.asarray(fr["X"][kn], float))):
            mi, mn = regions(X, left, right, grid)
            e = w ** 2 * h2
            out[who].append([float(e[mi].sum()), float(e[mn].sum()), float(e[~(mi | mn)].sum())])
            # its grid-scale part: the vorticity less its binomial (1 2 1)/4 x (1 2 1)/4 average
            eg = (w - smooth121(w)) ** 2 * h2
            out[who + "_grid_scale"].append([float(eg[mi].sum()), float(eg[mn].sum()), float(eg[~(mi | mn)].sum())])
            if any(abs(tf - c) < 1e-3 for c in crop_t):
                crops.setdefault(who, []).append(crop(w, X, grid))
                crops.setdefault(who + "_X", []).append(X)
        if any(abs(tf - c) < 1e-3 for c in crop_t):
            crops.setdefault("t", []).append(float(vt[i]))
    if crops:
        # the vorticity about each body (its own box: the two bodies have swum apart), float32
        np.savez_compressed(os.environ["CROPS"], t=np.asarray(crops["t"]),
                            swimmer=np.asarray([c[0] for c in crops["swimmer"]], np.float32),
                            swimmer_origin=np.asarray([c[1] for c in crops["swimmer"]]),
                            tethered=np.asarray([c[0] for c in crops["tethered"]], np.float32),
                            tethered_origin=np.asarray([c[1] for c in crops["tethered"]]),
                            swimmer_X=np.asarray(crops["swimmer_X"], np.float32),
                            tethered_X=np.asarray(crops["tethered_X"], np.float32),
                            left=left, right=right, h=grid.h)
        print("wrote", os.environ["CROPS"])
    mean = {who: np.mean(v, axis=0).tolist() for who, v in out.items() if v}
    return {"n_frames": len(out["swimmer"]), "mean": mean, "t": times, "per_frame": out,
            "regions": "inside the outline of the sides; within 3 h of a node outside it; the rest",
            "grid_scale": "the vorticity less its (1 2 1)/4 x (1 2 1)/4 binomial average"}


def run_enstrophy(run_dir, t0, t1):
    """One stored run's mean enstrophy over [t0, t1] by region (inside the outline, within 3 h, the
    rest), whole and at the grid scale, at the instants where it stored both nodes and vorticity."""
    run = Run(run_dir)
    cfg = SwimmerConfig.from_dict(run.config)
    from lampreyib.fluid import Grid

    L, fc = 4 * np.pi, cfg.fluid
    h = fc.Lx_L * L / fc.nx
    w0 = run["vorticity"]["w"]
    grid = Grid(w0.shape[2], w0.shape[1], h)
    st = run["static"]
    left, right = np.asarray(st["left"]), np.asarray(st["right"])
    vt, nt = np.asarray(run["vorticity"]["t"]), np.asarray(run["nodes"]["t"])
    out, outg = [], []
    for i, t in enumerate(vt):
        n = int(np.argmin(np.abs(nt - t)))
        if not (t0 - 1e-9 <= t <= t1 + 1e-9) or abs(nt[n] - t) > 1e-9:
            continue
        w = np.asarray(w0[i], float)
        mi, mn = regions(np.asarray(run["nodes"]["X"][n], float), left, right, grid)
        e = w ** 2 * h * h
        eg = (w - smooth121(w)) ** 2 * h * h
        out.append([e[mi].sum(), e[mn].sum(), e[~(mi | mn)].sum()])
        outg.append([eg[mi].sum(), eg[mn].sum(), eg[~(mi | mn)].sum()])
    return np.mean(out, axis=0), np.mean(outg, axis=0), len(out)


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--enstrophy":
        # python forcefield.py --enstrophy RUN [T0 T1] [--json OUT.json NAME]: one run's enstrophy by
        # region; --json adds it, under NAME, to the record OUT.json (with the run's configuration
        # and provenance), keeping the entries already there
        a = sys.argv[2:]
        rec = None
        if "--json" in a:
            k = a.index("--json")
            rec, name = a[k + 1], a[k + 2]
            a = a[:k] + a[k + 3:]
        t_wall = time.time()
        t0, t1 = float(a[1]) if len(a) > 1 else 6.0, float(a[2]) if len(a) > 2 else 10.0
        e, eg, n = run_enstrophy(a[0], t0, t1)
        print(f"{a[0]}: {n} frames; enstrophy inside / within 3 h / elsewhere {e.round(0)}; "
              f"grid scale {eg.round(0)}")
        if rec:
            old = {}
            if os.path.exists(rec):
                with open(rec) as f:
                    old = json.load(f)
            run = Run(a[0])
            old.setdefault("runs", {})[name] = {
                "run": a[0], "window_s": [t0, t1], "n_frames": n, "enstrophy": e.tolist(), "grid_scale": eg.tolist(),
                "run_config": run.config, "run_provenance": run.provenance,
                "provenance": provenance({"run": a[0], "window_s": [t0, t1]}, time.time() - t_wall)}
            old["regions"] = "inside the outline of the sides; within 3 h of a node outside it; the rest"
            old["grid_scale"] = "the vorticity less its (1 2 1)/4 x (1 2 1)/4 binomial average"
            old["units"] = "enstrophy: integral of omega^2 over the region, 1/s^2 * cm^2, mean over the frames"
            write_json(rec, old)
            print("wrote", rec)
        sys.exit(0)
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else None)
