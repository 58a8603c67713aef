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
