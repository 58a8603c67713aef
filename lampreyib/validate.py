"""Validation cases of the fluid / IB solver, each against an external reference.

``lampreyib validate CASE [--size small|full] [--json] [--out FILE]``

taylor-green  translating Taylor–Green vortex, error against the exact decaying solution on
              a sequence of grids (dt ∝ h) and a temporal self-convergence study on one grid:
              observed orders ``order`` (space and time together), ``order_time``.
membrane      an elastic ellipse (zero-rest-length tension links) relaxing to a circle in still
              fluid: ``area_drift`` (fraction of the initial area, at the end), equilibrium
              radius against sqrt(A0/π).
cylinder      flow past a fixed circular cylinder at Re = 100 in a periodic channel with a
              fringe that restores the inflow: Strouhal number ``St`` and mean drag ``Cd``
              (published: St 0.155–0.175, Cd 1.30–1.45; Lai & Peskin 2000, Liu et al. 1998,
              Braza et al. 1986). Checkpointed to runs/validation/NAME.ckpt.npz when --out is given, resumable.
stability     the measured stiff-link stability limit on dt against the ARPACK estimate
              2 sqrt(ρ/λmax(J P S K)) of :func:`lampreyib.ibsolver.stiffness_dt_limit`.
body-stability  the same for the lamprey body (thin and wide) on the paper profile's grids.

Units: each case is nondimensional (ρ = 1, the velocity and length scales = 1) unless stated.
"""
import copy
import json
import os
import sys
import time

import numpy as np

from .errors import LampreyError
from .run_cli import dumps
from .fluid import FluidSolver, Grid, default_fft, fringe_force, taylor_green

CASES = ("taylor-green", "membrane", "cylinder", "stability", "body-stability")

PUBLISHED_CYLINDER = [
    {"source": "Lai & Peskin 2000 (IB)", "St": 0.165, "Cd": 1.4473},
    {"source": "Liu, Zheng & Sung 1998", "St": 0.164, "Cd": 1.350},
    {"source": "Braza, Chassaing & Ha Minh 1986", "St": 0.160, "Cd": 1.364},
]


# ----------------------------------------------------------------------------------------
# provenance
# ----------------------------------------------------------------------------------------


SOLVER_FILES = ("lampreyib/fluid.py", "lampreyib/ibsolver.py", "lampreyib/validate.py", "lampreyib/ib.py",
                "lampreyib/structure.py", "lampreyib/bench_fluid.py", "ext/fluid.pyx", "ext/fluid_c.c",
                "ext/fluid_c.h", "ext/ib.pyx", "ext/links.pyx")
"""The files whose uncommitted changes mark a result as 'git_dirty'."""


def solver_fingerprint():
    """A hash of the solver's source files (SOLVER_FILES) and the FFT library in use: a
    resumable validation checkpoint is only resumed by the same solver."""
    import hashlib

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    h = hashlib.sha256(default_fft().encode())
    for f in SOLVER_FILES:
        try:
            with open(os.path.join(root, f), "rb") as fh:
                h.update(fh.read())
        except OSError:
            h.update(f.encode())
    return h.hexdigest()[:16]


def provenance():
    import scipy

    from .store import git_commit, machine

    commit, dirty = git_commit(paths=SOLVER_FILES)
    m = machine()
    return {
        "git_commit": commit or "unknown",
        "git_dirty": dirty,
        "machine": m["node"],
        "cpu": m.get("cpu", m["processor"]),
        "python": m["python"],
        "numpy": m["numpy"],
        "scipy": scipy.__version__,
        "fft": default_fft(),
        **({"pyfftw": m["pyfftw"]} if "pyfftw" in m else {}),
        "date_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _order(hs, errs):
    """Least-squares slope of log err against log h, and the pairwise orders."""
    lh, le = np.log(hs), np.log(errs)
    slope = float(np.polyfit(lh, le, 1)[0])
    pair = [float((le[k] - le[k + 1]) / (lh[k] - lh[k + 1])) for k in range(len(hs) - 1)]
    return slope, pair


# ----------------------------------------------------------------------------------------
# Taylor–Green
# ----------------------------------------------------------------------------------------


def _tg_run(n, T, dt, nu, U0, V0, kappa=1.0 / 3.0):
    g = Grid(n, n, 1.0 / n)
    s = FluidSolver(g, rho=1.0, mu=nu, kappa=kappa)
    s.set_velocity(*taylor_green(g, 0.0, nu, U0=U0, V0=V0))
    N = int(round(T / dt))
    dt = T / N
    divmax = 0.0
    for _ in range(N):
        s.step(dt)
        divmax = max(divmax, float(np.abs(s.divergence()).max()))
    ue, ve = taylor_green(g, T, nu, U0=U0, V0=V0)
    err = float(np.sqrt(np.mean((s.u - ue) ** 2 + (s.v - ve) ** 2)))
    return s, err, divmax, N


def taylor_green_case(size="full"):
    """Space-time convergence (dt ∝ h) against the exact solution and temporal
    self-convergence at a fixed grid."""
    nu, U0, V0, T, cfl = 0.05, 0.5, 0.25, 0.5, 0.25
    ns = [32, 64, 128] if size == "small" else [32, 64, 128, 256, 512]
    rows = []
    for n in ns:
        h = 1.0 / n
        dt = T / int(np.ceil(T / (cfl * h / (1.0 + U0 + V0))))
        t0 = time.perf_counter()
        _, err, divmax, N = _tg_run(n, T, dt, nu, U0, V0)
        rows.append({"n": n, "h": h, "dt": dt, "steps": N, "error_rms": err, "max_divergence": divmax,
                     "wall_s": time.perf_counter() - t0})
    order, pair = _order([r["h"] for r in rows], [r["error_rms"] for r in rows])
    # temporal: fixed grid, dt halved, error against a fine-dt reference on the same grid
    nt = 32 if size == "small" else 64
    Ns = [10, 20, 40] if size == "small" else [10, 20, 40, 80]
    ref, _, _, _ = _tg_run(nt, T, T / (16 * Ns[-1]), nu, U0, V0)
    trows = []
    for N in Ns:
        s, _, _, _ = _tg_run(nt, T, T / N, nu, U0, V0)
        e = float(np.sqrt(np.mean((s.u - ref.u) ** 2 + (s.v - ref.v) ** 2)))
        trows.append({"steps": N, "dt": T / N, "cfl": T / N * (1 + U0 + V0) * nt, "error_rms": e})
    order_t, pair_t = _order([r["dt"] for r in trows], [r["error_rms"] for r in trows])
    # high-Reynolds variant (nu = 0.002, Re = 500): convergence is faster than second order on
    # coarse grids (the third-order upwind error dominates) -- shown, not asserted
    hi = []
    for n in ns:
        h = 1.0 / n
        dt = T / int(np.ceil(T / (cfl * h / (1.0 + U0 + V0))))
        _, err, _, _ = _tg_run(n, T, dt, 0.002, U0, V0)
        hi.append({"n": n, "error_rms": err})
    return {
        "case": "taylor-green",
        "size": size,
        "order": order,
        "order_pairs": pair,
        "order_time": order_t,
        "order_time_pairs": pair_t,
        "max_divergence": max(r["max_divergence"] for r in rows),
        "grids": rows,
        "time_study": {"n": nt, "rows": trows, "reference_steps": 16 * Ns[-1]},
        "high_re": {"nu": 0.002, "rows": hi, "order": _order([1.0 / r["n"] for r in hi],
                                                               [r["error_rms"] for r in hi])[0]},
        "config": {"domain": "[0,1)^2 periodic", "nu": nu, "rho": 1.0, "U": 1.0, "U0": U0, "V0": V0,
                   "T": T, "cfl": cfl, "kappa": 1.0 / 3.0,
                   "exact": "u = U0 - cos k(x-U0 t) sin k(y-V0 t) e^{-2 nu k^2 t}, "
                            "v = V0 + sin k(x-U0 t) cos k(y-V0 t) e^{-2 nu k^2 t}, k = 2 pi"},
    }


# ----------------------------------------------------------------------------------------
# relaxing membrane
# ----------------------------------------------------------------------------------------


def polygon_area(X):
    x, y = X[:, 0], X[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def membrane_structure(n, a=0.35, b=0.25, L=1.0, sigma=1.0, spacing=0.5):
    """An ellipse (semi-axes a, b, centred in the [0, L)² box of n cells) of zero-rest-length
    links with tension coefficient sigma (tension = sigma · stretch)."""
    from .structure import Structure

    h = L / n
    perim = np.pi * (3 * (a + b) - np.sqrt((3 * a + b) * (a + 3 * b)))
    Np = int(np.ceil(perim / (spacing * h)))
    th = 2 * np.pi * np.arange(Np) / Np
    X = np.c_[0.5 * L + a * np.cos(th), 0.5 * L + b * np.sin(th)]
    s = Structure(X)
    idx = np.arange(Np)
    dth = 2 * np.pi / Np
    # link force K * |dX| with K = sigma / dtheta: tension sigma |dX/dtheta|
    s.add_links(idx, (idx + 1) % Np, sigma / dth, R=0.0)
    return s


def membrane_case(size="full"):
    from .ibsolver import IBIntegrator, stiffness_dt_limit

    n = 32 if size == "small" else 128
    T = 6.0 if size == "small" else 12.0
    mu = 0.05 if size == "small" else 0.02
    g = Grid(n, n, 1.0 / n)
    s = membrane_structure(n)
    dtc, lam = stiffness_dt_limit(g, s)
    dt = 0.5 * dtc
    nsteps = int(np.ceil(T / dt))
    dt = T / nsteps
    fl = FluidSolver(g, rho=1.0, mu=mu)
    it = IBIntegrator(fl, s)
    A0 = polygon_area(it.X)
    r_eq = np.sqrt(A0 / np.pi)
    ts, areas, rmin, rmax = [0.0], [A0], [], []

    def radii(X):
        r = np.hypot(*(X - X.mean(axis=0)).T)
        return float(r.min()), float(r.max())

    r0 = radii(it.X)
    rmin.append(r0[0])
    rmax.append(r0[1])
    every = max(1, nsteps // 200)
    t0 = time.perf_counter()
    divmax = 0.0
    for k in range(nsteps):
        it.step(dt)
        if (k + 1) % every == 0 or k == nsteps - 1:
            ts.append(it.t)
            areas.append(polygon_area(it.X))
            r = radii(it.X)
            rmin.append(r[0])
            rmax.append(r[1])
            divmax = max(divmax, float(np.abs(fl.divergence()).max()))
    wall = time.perf_counter() - t0
    areas = np.array(areas)
    r_final = float(np.mean(np.hypot(*(it.X - it.X.mean(axis=0)).T)))
    return {
        "case": "membrane",
        "size": size,
        "area_drift": float(areas[-1] / A0 - 1.0),
        "area_drift_max": float(np.max(np.abs(areas / A0 - 1.0))),
        "r_equilibrium_predicted": float(r_eq),
        "r_final_mean": r_final,
        "r_final_min": rmin[-1],
        "r_final_max": rmax[-1],
        "radius_error": float(r_final / r_eq - 1.0),
        "max_divergence": divmax,
        "dt": dt,
        "dt_limit_estimate": float(dtc),
        "steps": nsteps,
        "wall_s": wall,
        "series": {"t": ts, "area": [float(a) for a in areas], "r_min": rmin, "r_max": rmax},
        "config": {"domain": "[0,1)^2 periodic", "n": n, "h": 1.0 / n, "rho": 1.0, "mu": mu,
                   "ellipse_semi_axes": [0.35, 0.25], "tension_sigma": 1.0, "points": s.n_nodes,
                   "point_spacing_over_h": 0.5, "T": T, "delta": "peskin4",
                   "links": "zero rest length, tension = sigma * |dX/dtheta|"},
    }


# ----------------------------------------------------------------------------------------
# cylinder at Re = 100
# ----------------------------------------------------------------------------------------


def cylinder_config(size="full"):
    if size == "small":
        return {"D": 1.0, "U": 1.0, "Re": 100.0, "cells_per_D": 12, "Lx": 16.0, "Ly": 8.0, "xc": 4.0,
                "yc": 4.0, "fringe": [13.0, 16.0], "sigma": 4.0, "T": 60.0, "T_avg": 25.0, "cfl": 0.3,
                "spacing": 1.0, "target_dt_fraction": 0.5}
    return {"D": 1.0, "U": 1.0, "Re": 100.0, "cells_per_D": 24, "Lx": 24.0, "Ly": 16.0, "xc": 6.0,
            "yc": 8.0, "fringe": [21.0, 24.0], "sigma": 4.0, "T": 150.0, "T_avg": 60.0, "cfl": 0.075,
            "spacing": 1.0, "target_dt_fraction": 0.5}


def strouhal(t, cl, D=1.0, U=1.0):
    """Shedding frequency from upward zero crossings of the lift (mean removed), as St = f D/U."""
    t = np.asarray(t)
    c = np.asarray(cl) - np.mean(cl)
    k = np.flatnonzero((c[:-1] < 0) & (c[1:] >= 0))
    if len(k) < 3:
        return float("nan"), 0
    tc = t[k] - c[k] * (t[k + 1] - t[k]) / (c[k + 1] - c[k])
    period = (tc[-1] - tc[0]) / (len(tc) - 1)
    return float(D / (U * period)), len(tc) - 1


def cylinder_case(size="full", out=None, log=None, cells_per_d=None, height=None, cfl=None):
    from .ibsolver import IBIntegrator, stiffness_dt_limit
    from .structure import Structure

    cfg = cylinder_config(size)
    if cells_per_d is not None:
        cfg["cells_per_D"] = int(cells_per_d)
    if cfl is not None:
        cfg["cfl"] = float(cfl)
    if height is not None:
        cfg["Ly"] = float(height)
        cfg["yc"] = 0.5 * float(height)
    D, U = cfg["D"], cfg["U"]
    h = D / cfg["cells_per_D"]
    nx, ny = int(round(cfg["Lx"] / h)), int(round(cfg["Ly"] / h))
    g = Grid(nx, ny, h)
    mu = U * D / cfg["Re"]
    Np = int(np.ceil(np.pi * D / (cfg["spacing"] * h)))
    th = 2 * np.pi * np.arange(Np) / Np
    X = np.c_[cfg["xc"] + 0.5 * D * np.cos(th), cfg["yc"] + 0.5 * D * np.sin(th)]
    dt = cfg["cfl"] * h / (1.6 * U)
    s = Structure(X)
    s.add_targets(np.arange(Np), 1.0)
    dtc1, _ = stiffness_dt_limit(g, s)  # limit for unit target stiffness; scales as K^(-1/2)
    Kt = (cfg["target_dt_fraction"] * dtc1 / dt) ** 2
    s.target_K[:] = Kt
    fl = FluidSolver(g, rho=1.0, mu=mu)
    fringe = fringe_force(g, 1.0, cfg["fringe"][0], cfg["fringe"][1], cfg["sigma"], U=U)
    it = IBIntegrator(fl, s, body_force=fringe, max_cfl=1.0)
    # uniform inflow plus a small antisymmetric perturbation behind the cylinder to start shedding
    xu, yu = g.coords("u")
    xv, yv = g.coords("v")
    u0 = np.full(g.shape, U)
    v0 = 0.2 * U * np.exp(-((xv - cfg["xc"] - 1.5 * D) ** 2 + (yv - cfg["yc"]) ** 2) / (0.5 * D) ** 2)
    fl.set_velocity(u0, v0)
    fl.project()
    nsteps = int(np.ceil(cfg["T"] / dt))
    dt = cfg["T"] / nsteps
    q = 0.5 * 1.0 * U * U * D
    ts, cds, cls = [], [], []
    ckpt = None
    prev_wall = 0.0  # wall time spent before a resume
    if out is not None:
        os.makedirs(os.path.join("runs", "validation"), exist_ok=True)
        ckpt = os.path.join("runs", "validation", os.path.splitext(os.path.basename(out))[0] + ".ckpt.npz")
        code = solver_fingerprint()
        if os.path.exists(ckpt):
            with np.load(ckpt, allow_pickle=False) as d:
                same_cfg = json.loads(str(d["config_json"])) == cfg
                same_code = "code" in d.files and str(d["code"]) == code
                if same_cfg and not same_code and log:
                    log(f"{ckpt} was written by other solver code ({str(d['code']) if 'code' in d.files else 'unknown'}, "
                        f"now {code}): starting afresh")
                if same_cfg and same_code:
                    it.load_state({k: d[k] for k in d.files if k not in ("ts", "cds", "cls", "config_json", "wall")})
                    ts, cds, cls = list(d["ts"]), list(d["cds"]), list(d["cls"])
                    prev_wall = float(d["wall"]) if "wall" in d.files else 0.0
                    if log:
                        log(f"resumed from {ckpt} at t = {it.t:.3f}")
    wall0 = time.perf_counter()
    every_ckpt = max(1, nsteps // 20)
    while it.nstep < nsteps:
        it.step(dt)
        F = it.F
        ts.append(it.t - 0.5 * dt)  # the force acts at t^{n+1/2}
        cds.append(-float(F[:, 0].sum()) / q)
        cls.append(-float(F[:, 1].sum()) / q)
        if ckpt and (it.nstep % every_ckpt == 0):
            d = it.state_dict()
            tmp = ckpt + ".tmp.npz"
            np.savez(tmp, ts=np.array(ts), cds=np.array(cds), cls=np.array(cls), config_json=json.dumps(cfg), code=code,
                     wall=prev_wall + time.perf_counter() - wall0, **d)
            os.replace(tmp, ckpt)
            if log:
                log(f"t = {it.t:.2f} / {cfg['T']}  Cd = {cds[-1]:.4f}  Cl = {cls[-1]:+.4f}  "
                    f"wall {prev_wall + time.perf_counter() - wall0:.0f} s")
    wall = prev_wall + time.perf_counter() - wall0
    ts, cds, cls = np.array(ts), np.array(cds), np.array(cls)
    m = ts >= cfg["T"] - cfg["T_avg"]
    St, ncyc = strouhal(ts[m], cls[m], D, U)
    disp = float(np.max(np.hypot(*(it.X - s.target_pos).T)))
    # leak: the largest speed well inside the cylinder (r < D/2 - 2h), relative to U
    xu, yu = g.coords("u")
    inside = np.hypot(xu - cfg["xc"], yu - cfg["yc"]) < 0.5 * D - 2 * h
    leak = float(np.abs(fl.u[inside]).max() / U) if inside.any() else float("nan")
    stride = max(1, len(ts) // 3000)
    res = {
        "case": "cylinder",
        "size": size,
        "St": St,
        "Cd": float(np.mean(cds[m])),
        "Cl_amplitude": float(0.5 * (cls[m].max() - cls[m].min())),
        "Cd_amplitude": float(0.5 * (cds[m].max() - cds[m].min())),
        "cycles_averaged": ncyc,
        "published": PUBLISHED_CYLINDER,
        "target_band": {"St": [0.155, 0.175], "Cd": [1.30, 1.45]},
        "max_target_displacement_over_h": disp / h,
        "max_inside_speed_over_U": leak,
        "grid": {"nx": nx, "ny": ny, "h": h},
        "dt": dt,
        "steps": nsteps,
        "points": Np,
        "target_stiffness": Kt,
        "wall_s": wall,
        "series": {"t": ts[::stride].tolist(), "Cd": cds[::stride].tolist(), "Cl": cls[::stride].tolist()},
        "config": dict(cfg, mu=mu, rho=1.0, delta="peskin4",
                       boundary="periodic in x and y; fringe x in [fringe) restores (U, 0)",
                       force="drag and lift = minus the sum of the target-point forces the body exerts on the fluid"),
    }
    if size == "full":
        w = fl.vorticity()
        sub = -(-g.nx // 288)
        res["_vorticity"] = w[::sub, ::sub].astype(np.float32)
        res["_vorticity_h"] = h * sub
    return res


# ----------------------------------------------------------------------------------------
# measured stiff-link stability limit
# ----------------------------------------------------------------------------------------


def _stable(make, dt, steps):
    it = make()
    try:
        for _ in range(steps):
            it.step(dt)
    except LampreyError:
        return False
    return True


def _bisect_dt(stable, dtc, bracket, fallback, grow, iterations):
    """(lo, hi): the largest stable dt bisected between lo = bracket[0]·dtc (or fallback·dtc
    where that is not stable) and hi = bracket[1]·dtc (multiplied by ``grow`` while stable),
    ``iterations`` times; ``stable(dt)`` says whether a trial at dt stayed stable."""
    lo, hi = bracket[0] * dtc, bracket[1] * dtc
    if not stable(lo):
        lo = fallback * dtc
    while stable(hi):
        hi *= grow
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def stability_case(size="full"):
    """Bisect the largest stable dt for the stiff membrane, compare with the ARPACK estimate."""
    from .ibsolver import IBIntegrator, safe_dt, stiffness_dt_limit

    rows = []
    ns = [32] if size == "small" else [32, 64, 128]
    for n in ns:
        g = Grid(n, n, 1.0 / n)
        s = membrane_structure(n, sigma=10.0)
        dtc, lam = stiffness_dt_limit(g, s)

        def make():
            fl = FluidSolver(g, rho=1.0, mu=0.01)
            return IBIntegrator(fl, s, max_cfl=1.0)

        steps = 400
        lo, hi = _bisect_dt(lambda dt: _stable(make, dt, steps), dtc, (0.5, 2.0), 0.1, 2.0, 7 if size == "small" else 9)
        rows.append({"n": n, "h": 1.0 / n, "points": s.n_nodes, "dt_limit_estimate": dtc, "lambda_max": lam,
                     "dt_measured_stable": lo, "dt_measured_unstable": hi,
                     "measured_over_estimate": 0.5 * (lo + hi) / dtc,
                     "safe_dt": safe_dt(g, s), "steps_per_trial": steps})
    return {"case": "stability", "size": size, "rows": rows,
            "ratio_measured_over_estimate": [r["measured_over_estimate"] for r in rows],
            "config": {"structure": "ellipse membrane, zero-rest-length links, sigma = 10", "rho": 1.0,
                       "mu": 0.01, "criterion": "no LampreyError within 400 steps", "safe_dt_safety": 0.8}}


def _swimmer_stable(cfg, dt, steps):
    from .swimmer import Swimmer

    c = copy.deepcopy(cfg)
    c.numerics.dt = float(dt)
    sw = Swimmer(c, check_dt=False)
    try:
        for _ in range(steps):
            sw.step()
    except LampreyError:
        return False
    return True


def body_stability_case(size="full"):
    """The stiff-link limit of the passive lamprey body in the fluid, measured against the ARPACK
    estimate the swimmer checks at start-up: each named body (thin, wide) on the paper profile's
    domain at h = L/68 and L/137 (small: the thin body on a 256-cell grid), with the profiles'
    spine bending, no muscle force (Fmax = 1e-9 dyn/cm) and no link damping, the nodes displaced by 1e-3 h at t = 0;
    dt bisected between stable and unstable (a run is unstable when it stops with a blow-up
    within 300 steps)."""
    from .config import profile
    from .swimmer import Swimmer

    cases = [("thin", 256)] if size == "small" else [(w, n) for w in ("thin", "wide") for n in (512, 1024)]
    rows = []
    for width, nx in cases:
        cfg = profile("paper", "0000")
        cfg.body = {"width_profile": width}
        cfg.fluid.nx = nx
        cfg.activation.Fmax = 1e-9   # dyn/cm: no muscle force to speak of (Fmax must be > 0)
        cfg.numerics.muscle_rate_filter_s = 0.0
        cfg.numerics.link_damping_s = 0.0
        cfg.numerics.perturb_nodes_h = 1e-3
        cfg.numerics.perturb_seed = 1
        cfg.numerics.dt = 1e-7
        dtc = Swimmer(cfg).dt_limit
        steps = 300
        lo, hi = _bisect_dt(lambda dt: _swimmer_stable(cfg, dt, steps), dtc, (0.8, 1.25), 0.3, 1.5,
                            5 if size == "small" else 6)
        rows.append({"width_profile": width, "nx": nx, "h_L": cfg.fluid.Lx_L / nx, "dt_limit_estimate": dtc,
                     "dt_measured_stable": lo, "dt_measured_unstable": hi,
                     "measured_over_estimate": 0.5 * (lo + hi) / dtc, "steps_per_trial": steps})
    return {"case": "body-stability", "size": size, "rows": rows,
            "ratio_measured_over_estimate": [r["measured_over_estimate"] for r in rows],
            "config": {"body": "the passive body (activation.Fmax = 1e-9 dyn/cm), spine_bending_c of the profiles, "
                               "no link damping, nodes displaced by 1e-3 h (seed 1)",
                       "criterion": "no LampreyError within 300 steps"}}



# ----------------------------------------------------------------------------------------
# CLI
# ----------------------------------------------------------------------------------------


def run_case(case, size="full", out=None, log=None, cells_per_d=None, height=None, cfl=None):
    if case == "taylor-green":
        return taylor_green_case(size)
    if case == "membrane":
        return membrane_case(size)
    if case == "cylinder":
        return cylinder_case(size, out=out, log=log, cells_per_d=cells_per_d, height=height, cfl=cfl)
    if case == "stability":
        return stability_case(size)
    if case == "body-stability":
        return body_stability_case(size)
    raise LampreyError(f"unknown validation case {case!r}; expected one of {', '.join(CASES)}")


SUMMARY_KEYS = {
    "taylor-green": ("order", "order_time", "max_divergence"),
    "membrane": ("area_drift", "area_drift_max", "r_equilibrium_predicted", "r_final_mean", "radius_error"),
    "cylinder": ("St", "Cd", "Cl_amplitude", "grid", "dt", "wall_s"),
    "stability": ("ratio_measured_over_estimate",),
    "body-stability": ("ratio_measured_over_estimate",),
}


def add_arguments(parser):
    parser.add_argument("case", choices=CASES, help="which validation to run")
    parser.add_argument("--size", choices=("small", "full"), default="full",
                        help="'full': the sizes of the book (default); 'small': the quick sizes of the tests")
    parser.add_argument("--json", action="store_true", help="print the results as one JSON object")
    parser.add_argument("--out", default=None,
                        help="also write the full results with provenance to this JSON file "
                             "(the cylinder keeps a resumable checkpoint in runs/validation/)")
    parser.add_argument("--cells-per-d", type=int, default=None,
                        help="cylinder only: grid cells per diameter (default 24 full, 12 small)")
    parser.add_argument("--height", type=float, default=None,
                        help="cylinder only: cross-stream period Ly in diameters (default 16 full, 8 small)")
    parser.add_argument("--cfl", type=float, default=None,
                        help="cylinder only: dt = cfl h / (1.6 U); the target stiffness scales as 1/dt² "
                             "(default 0.075 full, 0.3 small)")


def _jsonable(d):
    return {k: v for k, v in d.items() if not k.startswith("_")}


def main(args):
    t0 = time.perf_counter()
    log = (lambda m: print(m, file=sys.stderr, flush=True)) if args.out else None
    res = run_case(args.case, args.size, out=args.out, log=log, cells_per_d=getattr(args, "cells_per_d", None),
                   height=getattr(args, "height", None), cfl=getattr(args, "cfl", None))
    res["wall_total_s"] = time.perf_counter() - t0
    res["provenance"] = provenance()
    if args.out:
        d = os.path.dirname(os.path.abspath(args.out))
        os.makedirs(d, exist_ok=True)
        extra = {k: v for k, v in res.items() if k.startswith("_")}
        if extra:
            np.savez_compressed(os.path.splitext(args.out)[0] + ".npz",
                                **{k.lstrip("_"): np.asarray(v) for k, v in extra.items()})
        with open(args.out, "w") as f:
            f.write(dumps(_jsonable(res), indent=1))
    if args.json:
        summary = {k: res[k] for k in SUMMARY_KEYS[args.case] if k in res}
        summary.update({"case": args.case, "size": args.size})
        print(dumps(summary))
    else:
        for k in SUMMARY_KEYS[args.case]:
            if k in res:
                print(f"{k}: {res[k]}")
    return 0
