"""`lampreyib bench swimmer`: cost of the coupled swimmer step on a profile, and where it goes.

Builds the swimmer of the profile (default paper, `VLWσ`), and the same swimmer with each
other FFT backend installed, runs ``warmup`` steps of each, then times ``steps`` steps twice:
once plainly, in rounds of 50 steps that alternate between the backends (wall time per step,
the median over rounds; per simulated second; the projected wall time of the profile's run),
and once, with the profile's backend, with timers around the parts of the step
(the advection pass with the explicit right-hand side, the FFTs, the streamfunction
solve's two grid passes and spectral factor, interpolation, spreading, link forces, the muscle kernel, the muscles' inputs, the
rest of the muscle coupling, and the remaining glue). The timers cost a few microseconds a
step; the parts are reported in ms per step and as fractions of the instrumented step.
"""
import time
import types


class _Timers:
    def __init__(self):
        self.t = {}

    def wrap(self, name, fn):
        t = self.t
        t.setdefault(name, 0.0)
        pc = time.perf_counter

        def w(*a, **k):
            t0 = pc()
            try:
                return fn(*a, **k)
            finally:
                t[name] += pc() - t0
        return w


def run(profile_name="paper", code="VLWσ", steps=400, warmup=50):
    from . import activation, fluid, ib, muscle, structure
    from .config import profile
    from .swimmer import Swimmer

    import numpy as np

    cfg = profile(profile_name, code)
    t0 = time.perf_counter()
    sw = Swimmer(cfg)
    setup_s = time.perf_counter() - t0
    # the same swimmer with every FFT backend installed; their rounds of steps alternate, so
    # that all see the same state of the machine
    names = [cfg.fluid.fft] + [b for b in (("fftw", "scipy") if fluid.fftw_available() else ("scipy",))
                               if b != cfg.fluid.fft]
    sws = [sw]
    for b in names[1:]:
        c = profile(profile_name, code)
        c.fluid.fft = b
        sws.append(Swimmer(c))
    for x in sws:
        for _ in range(warmup):
            x.step()
    per_round = 50
    rounds = max(1, steps // per_round)
    per = [[] for _ in sws]
    for _ in range(rounds):
        for k, x in enumerate(sws):
            t0 = time.perf_counter()
            for _ in range(per_round):
                x.step()
            per[k].append((time.perf_counter() - t0) / per_round)
    by_fft = {b: {"step_ms": 1e3 * float(np.median(p)), "step_min_ms": 1e3 * float(np.min(p))}
              for b, p in zip(names, per)}
    step_s = float(np.median(per[0]))
    del sws

    T = _Timers()
    saved = []

    def patch(obj, attr, name):
        orig = getattr(obj, attr)
        saved.append((obj, attr, orig))
        setattr(obj, attr, T.wrap(name, orig))

    fl = sw.ib.fluid
    fft_part = f"FFTs ({fl.fft.name})"
    patch(fl.fft, "forward1", fft_part)
    patch(fl.fft, "inverse1", fft_part)
    kern = types.SimpleNamespace(**{k: getattr(fluid._fluid, k) for k in dir(fluid._fluid) if not k.startswith("__")})
    kern.explicit_rhs = T.wrap("advection + explicit rhs", fluid._fluid.explicit_rhs)
    for k in ("curl_rhs", "spectral_scale", "velocity_from_psi"):
        setattr(kern, k, T.wrap("streamfunction solve (curl, spectral factor, velocity)", getattr(fluid._fluid, k)))
    saved.append((fluid, "_fluid", fluid._fluid))
    fluid._fluid = kern
    # the integrator calls the compiled kernels directly (lampreyib._ib)
    ibk = types.SimpleNamespace(**{k: getattr(ib._ib, k) for k in dir(ib._ib) if not k.startswith("__")})
    ibk.mac_stencil = T.wrap("delta-function stencils (2 per step)", ib._ib.mac_stencil)
    ibk.interp_mac_stencil = T.wrap("interpolation (2 per step)", ib._ib.interp_mac_stencil)
    ibk.interp_mac_avg_stencil = T.wrap("interpolation (2 per step)", ib._ib.interp_mac_avg_stencil)
    ibk.spread_mac_stencil = T.wrap("spreading", ib._ib.spread_mac_stencil)
    saved.append((ib, "_ib", ib._ib))
    ib._ib = ibk
    patch(structure.Structure, "forces", "link forces")
    from .body import SpineBending
    patch(SpineBending, "add_forces", "spine bending")
    patch(muscle.MuscleBank, "step", "muscle kernel")
    patch(activation.MuscleDrive, "inputs", "muscle inputs (link lengths and rates)")
    patch(sw.ib, "force_fn", "_muscle coupling total")
    try:
        t0 = time.perf_counter()
        for _ in range(steps):
            sw.step()
        inst_s = (time.perf_counter() - t0) / steps
    finally:
        for obj, attr, orig in reversed(saved):
            setattr(obj, attr, orig)
        if "force_fn" in sw.ib.__dict__ and sw.ib.force_fn is not sw._forces:
            sw.ib.force_fn = sw._forces
        for a in ("forward1", "inverse1"):
            fl.fft.__dict__.pop(a, None)
    t = {k: v / steps for k, v in T.t.items()}
    mc = t.pop("_muscle coupling total")
    t["muscle coupling: rate smoothing and filter, work accounting"] = mc - (
        t["link forces"] + t["muscle kernel"] + t["muscle inputs (link lengths and rates)"] + t.get("spine bending", 0.0))
    t["rest of the step (IB glue, checks)"] = inst_s - sum(t.values())
    steps_per_sim_s = 1.0 / sw.dt
    del fl
    return {
        "profile": profile_name, "code": code, "nx": sw.grid.nx, "ny": sw.grid.ny, "points": int(sw.ib.n_nodes),
        "muscles": int(sw.muscle_links.size), "dt": sw.dt, "dt_limit": sw.dt_limit,
        "dt_over_limit": sw.dt / sw.dt_limit if sw.dt_limit else None,
        "fft": cfg.fluid.fft, "step_ms": 1e3 * step_s, "by_fft": by_fft,
        "rounds": rounds, "steps_per_round": per_round, "steps_per_sim_s": steps_per_sim_s,
        "wall_per_sim_s": step_s * steps_per_sim_s,
        "projected_run_min": step_s * steps_per_sim_s * cfg.t_end / 60.0, "t_end": cfg.t_end,
        "setup_s": setup_s,
        "instrumented_step_ms": 1e3 * inst_s,
        "parts_ms": {k: 1e3 * v for k, v in t.items()},
        "parts_fraction": {k: v / inst_s for k, v in t.items()},
        "notes": "step_ms: median over rounds of 50 plain steps, alternating with rounds of the same "
                 "swimmer with the other FFT backend (by_fft); parts: timers around each part of the instrumented step "
                 "(setup_s includes the ARPACK stability estimate).",
    }


# ------------------------------------------------------------------------------------------
# the coupled schemes: `lampreyib bench swimmer --scheme S [--nx N] [--compare]`
# ------------------------------------------------------------------------------------------


def explicit_limit(cfg):
    """The explicit stiff-link limit (s) of the swimmer of `cfg` on its grid (the check the
    swimmer makes at start, with its link damping)."""
    from .swimmer import Swimmer

    probe = _copy(cfg)
    probe.numerics.scheme = "implicit"   # builds and measures without refusing an explicit dt above it
    return Swimmer(probe).dt_limit


def _copy(cfg):
    from .config import SwimmerConfig

    return SwimmerConfig.from_dict(cfg.to_dict())


def scheme_config(profile_name="paper", code="VLWσ", nx=None, scheme="explicit", dt_factor=None, rate_filter=None,
                  dt_limit=None):
    """The configuration a scheme is timed with, and the explicit limit: the profile (its grid
    set to `nx` cells across where given); explicit: the profile's dt, but at most 0.8 × the
    limit; implicit: dt = `dt_factor` (default 10) × the limit and no muscle rate filter (unless
    `rate_filter` is given); a given `dt_factor` sets the explicit dt too."""
    from .config import profile

    cfg = profile(profile_name, code)
    if nx is not None:
        cfg.fluid.nx = int(nx)
    lim = explicit_limit(cfg) if dt_limit is None else dt_limit
    cfg.numerics.scheme = scheme
    if scheme == "implicit":
        cfg.numerics.dt = (10.0 if dt_factor is None else float(dt_factor)) * lim
        cfg.numerics.muscle_rate_filter_s = 0.0 if rate_filter is None else float(rate_filter)
    else:
        cfg.numerics.dt = min(cfg.numerics.dt, 0.8 * lim) if dt_factor is None else float(dt_factor) * lim
        if rate_filter is not None:
            cfg.numerics.muscle_rate_filter_s = float(rate_filter)
    return cfg.validate(), lim


def _timed(sw, steps, state):
    """Advance `sw` by `steps` steps; returns the wall time, or None once it has failed (the
    failure is kept in `state`)."""
    from .errors import LampreyError

    if state.get("error"):
        return None
    t0 = time.perf_counter()
    try:
        for _ in range(steps):
            sw.step()
    except LampreyError as exc:
        state["error"] = str(exc)
        return None
    return time.perf_counter() - t0


def _result(sw, cfg, lim, per, steps_done, state, n_warm):
    import numpy as np

    imp = sw.ib.implicit
    step_s = float(np.median(per)) if per else float("nan")
    out = {"profile": cfg.profile, "code": cfg.code, "nx": sw.grid.nx, "ny": sw.grid.ny, "scheme": sw.scheme,
           "dt": sw.dt, "dt_explicit_limit": lim, "dt_over_limit": sw.dt / lim,
           "muscle_rate_filter_s": cfg.numerics.muscle_rate_filter_s, "step_ms": 1e3 * step_s,
           "s_per_sim_s": step_s / sw.dt, "projected_run_min": step_s / sw.dt * cfg.t_end / 60.0,
           "krylov_iterations": (state["iters"] / steps_done if imp is not None and steps_done else 0.0),
           "steps_timed": steps_done, "warmup_steps": n_warm, "t_reached": sw.t,
           "stable": not state.get("error"), "error": state.get("error")}
    if imp is not None:
        out["preconditioner_builds_per_step"] = (state["builds"] / steps_done if steps_done else 0.0)
        out["preconditioner_grid_values"] = int(getattr(imp._gm, "n_touched", 0))
        out["muscle_linearization_error"] = sw.muscle_linearization_error
    return out


def run_schemes(profile_name="paper", code="VLWσ", nx=None, schemes=("implicit",), steps=400, warmup=20,
                per_round=25, dt_factor=None, rate_filter=None):
    """Time the coupled step of each scheme in `schemes` on the same grid, in rounds of
    `per_round` steps that alternate between them (so that all see the same state of the
    machine), after `warmup` steps each; each from t = 0. A scheme that fails (a blow-up, or a
    solve that does not converge) is reported with its error and stops being timed. Returns
    {scheme: result}, and ``speedup`` (explicit s_per_sim_s / implicit s_per_sim_s) where both
    ran."""
    from .swimmer import Swimmer

    cfgs = {}
    lim = None
    for s in schemes:
        cfgs[s], lim = scheme_config(profile_name, code, nx, s, dt_factor if s == "implicit" else None,
                                     rate_filter if s == "implicit" else None, dt_limit=lim)
    sws = {s: Swimmer(c, check_dt=False) for s, c in cfgs.items()}
    states = {s: {"iters": 0, "builds": 0} for s in schemes}
    for s, sw in sws.items():
        _timed(sw, warmup, states[s])
    per = {s: [] for s in schemes}
    done = {s: 0 for s in schemes}
    rounds = max(1, steps // per_round)
    for _ in range(rounds):
        for s, sw in sws.items():
            imp = sw.ib.implicit
            i0, b0 = (imp.iterations, imp.pc_builds) if imp is not None else (0, 0)
            t = _timed(sw, per_round, states[s])
            if t is None:
                continue
            per[s].append(t / per_round)
            done[s] += per_round
            if imp is not None:
                states[s]["iters"] += imp.iterations - i0
                states[s]["builds"] += imp.pc_builds - b0
    res = {s: _result(sws[s], cfgs[s], lim, per[s], done[s], states[s], warmup) for s in schemes}
    out = dict(res)
    if "explicit" in res and "implicit" in res and res["explicit"]["stable"] and res["implicit"]["stable"]:
        out["speedup"] = res["explicit"]["s_per_sim_s"] / res["implicit"]["s_per_sim_s"]
    out["notes"] = ("step_ms: median over rounds of plain steps (rounds of the schemes alternate); s_per_sim_s: "
                    "wall seconds per simulated second; krylov_iterations: GMRES iterations per step, mean over the "
                    "timed steps; dt_explicit_limit: the stiff-link limit of the explicit step on this grid.")
    return out
