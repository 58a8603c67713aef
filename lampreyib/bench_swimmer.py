"""`lampreyib bench swimmer`: cost of the coupled swimmer step on a profile, and where it goes.

Builds the swimmer of the profile (default paper, `VLWσ`), runs ``warmup`` steps, then times
``steps`` steps twice: once plainly (wall time per step, per simulated second, and the
projected wall time of the profile's run), and once with timers around the parts of the step
(the advection pass with the explicit right-hand side, the FFTs, the spectral solve and
projection, interpolation, spreading, link forces, the muscle kernel, the muscles' inputs, the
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

    cfg = profile(profile_name, code)
    t0 = time.perf_counter()
    sw = Swimmer(cfg)
    setup_s = time.perf_counter() - t0
    for _ in range(warmup):
        sw.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        sw.step()
    step_s = (time.perf_counter() - t0) / steps

    T = _Timers()
    saved = []

    def patch(obj, attr, name):
        orig = getattr(obj, attr)
        saved.append((obj, attr, orig))
        setattr(obj, attr, T.wrap(name, orig))

    fl = sw.ib.fluid
    sf = types.SimpleNamespace(**{k: getattr(fluid.sfft, k) for k in dir(fluid.sfft) if not k.startswith("__")})
    sf.rfft2 = T.wrap("FFTs (scipy.fft)", fluid.sfft.rfft2)
    saved.append((fluid, "sfft", fluid.sfft))
    fluid.sfft = sf
    patch(fluid, "_irfft2", "FFTs (scipy.fft)")
    kern = types.SimpleNamespace(**{k: getattr(fluid._fluid, k) for k in dir(fluid._fluid) if not k.startswith("__")})
    kern.explicit_rhs = T.wrap("advection + explicit rhs", fluid._fluid.explicit_rhs)
    kern.spectral_solve_cached = T.wrap("spectral solve + projection", fluid._fluid.spectral_solve_cached)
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
    t = {k: v / steps for k, v in T.t.items()}
    mc = t.pop("_muscle coupling total")
    t["muscle coupling: rate smoothing and filter, work accounting"] = mc - (
        t["link forces"] + t["muscle kernel"] + t["muscle inputs (link lengths and rates)"])
    t["rest of the step (IB glue, checks)"] = inst_s - sum(t.values())
    steps_per_sim_s = 1.0 / sw.dt
    del fl
    return {
        "profile": profile_name, "code": code, "nx": sw.grid.nx, "ny": sw.grid.ny, "points": int(sw.ib.n_nodes),
        "muscles": int(sw.muscle_links.size), "dt": sw.dt, "dt_limit": sw.dt_limit,
        "dt_over_limit": sw.dt / sw.dt_limit if sw.dt_limit else None,
        "step_ms": 1e3 * step_s, "steps_per_sim_s": steps_per_sim_s,
        "wall_per_sim_s": step_s * steps_per_sim_s,
        "projected_run_min": step_s * steps_per_sim_s * cfg.t_end / 60.0, "t_end": cfg.t_end,
        "setup_s": setup_s,
        "instrumented_step_ms": 1e3 * inst_s,
        "parts_ms": {k: 1e3 * v for k, v in t.items()},
        "parts_fraction": {k: v / inst_s for k, v in t.items()},
        "notes": "step_ms: plain timing; parts: timers around each part of the instrumented step "
                 "(setup_s includes the ARPACK stability estimate).",
    }
