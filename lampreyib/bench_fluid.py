"""Benchmark of one coupled fluid-structure step on the paper's grid (``lampreyib bench fluid``).

Grid: 7.5 L × 3 L at h = 7.5 L/512 with L = 4π cm (the body length), i.e. 512 × 205 cells,
rounded up to the FFT-friendly 512 × 208 (Ly = 3.05 L). Structure: the passive, straight
lamprey body of :mod:`lampreyib.body` (three filaments, 1,283 nodes, 4,482 links) in water
(ρ = 1 g/cm³, μ = 0.01 P), a slightly perturbed flow so that every kernel does real work.
Reported:

nx, ny, points, links    sizes
fft                      the FFT library of the step (the default: 'fftw' where pyFFTW is installed)
step_ms                  one full coupled step (IBIntegrator.step, compiled kernels)
fft_floor_ms             the FFTs that step performs (one forward and one inverse transform: the
                         solve is in streamfunction form, see lampreyib.fluid; with the step's own
                         FFT backend, one thread), timed alone in the same process on the step's
                         own scratch array
ratio                    step_ms / fft_floor_ms
step_min_ms, fft_floor_min_ms, ratio_min
                         the same from the fastest round of each
by_fft                   {backend: {step_ms, fft_floor_ms, ratio, ...}} for every FFT backend
                         installed (fftw, scipy), measured in the same interleaved rounds

Timing: rounds of 20 steps alternate with rounds of 20 FFT sets (the step's two transforms), and the
backends alternate too, so that all see the same state of the machine; step_ms and
fft_floor_ms are the medians over the rounds of the mean time per step (per FFT set) in a
round, the *_min_ms the fastest round.
numpy_step_ms            the same step with the NumPy reference kernels (fluid, spreading,
                         interpolation, link forces)
scaling                  step_ms at three grid sizes (the domain fixed, h halved / doubled), with the
                         default backend
"""
import os
import time

import numpy as np

from .fluid import FluidSolver, Grid, default_fft, fft_floor, fftw_available
from .ibsolver import IBIntegrator
from .run_cli import dumps

BODY_L = 4.0 * np.pi


def body_structure(x0, y0):
    """The passive lamprey body of :mod:`lampreyib.body` (1,283 nodes, 4,482 links), straight,
    with its head at (x0, y0)."""
    from .body import BodyConfig, build_body

    return build_body(BodyConfig(x_head=x0, y_mid=y0)).structure


def setup(nx=512, ny=208, backend="cython", L=BODY_L, seed=0, fft="auto"):
    """The benchmark integrator: grid nx × ny with h = 7.5 L / nx, the passive body, a
    smooth divergence-free flow of a few cm/s."""
    g = Grid(nx, ny, 7.5 * L / nx)
    fl = FluidSolver(g, rho=1.0, mu=0.01, backend=backend, fft=fft)
    rng = np.random.default_rng(seed)
    # a smooth, divergence-free perturbation (a few Fourier modes)
    xu, yu = g.coords("u")
    xv, yv = g.coords("v")
    u = np.zeros(g.shape)
    v = np.zeros(g.shape)
    for _ in range(4):
        kx = 2 * np.pi * rng.integers(1, 4) / g.Lx
        ky = 2 * np.pi * rng.integers(1, 4) / g.Ly
        ph = rng.uniform(0, 2 * np.pi)
        u += 2.0 * np.cos(kx * xu + ph) * np.sin(ky * yu)
        v += 2.0 * np.sin(kx * xv + ph) * np.cos(ky * yv)
    fl.set_velocity(u, v)
    fl.project()
    s = body_structure(x0=1.5 * L, y0=0.5 * g.Ly)
    X = s.X.copy()  # the flow deforms the body within the warm-up steps, so every kernel does real work
    it = IBIntegrator(fl, s, X=X, backend=backend)
    return it


def stable_dt(it):
    """Half the stiff-link stability limit of the body on this grid (as the swimmer runs)."""
    from .ibsolver import stiffness_dt_limit

    return 0.5 * stiffness_dt_limit(it.grid, it.structure, it.X)[0]


def time_steps(it, dt, n=60, warm=5):
    """(median, min) over single steps of the step time, ms."""
    for _ in range(warm):
        it.step(dt)
    ts = []
    for _ in range(n):
        t0 = time.perf_counter()
        it.step(dt)
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)) * 1e3, float(np.min(ts)) * 1e3


def time_step_and_floor(it, dt, rounds=15, per_round=20, warm=5):
    """Interleaved rounds of `per_round` steps and of `per_round` FFT sets (the step's two
    transforms, with its own backend, on its own scratch array). `it`: an integrator,
    or a list of them (their rounds alternate). Returns the per-round mean times (ms) as two
    arrays (steps, FFT sets), or a list of such pairs for a list."""
    its = it if isinstance(it, (list, tuple)) else [it]
    for x in its:
        for _ in range(warm):
            x.step(dt)
    steps = [[] for _ in its]
    ffts = [[] for _ in its]
    for _ in range(rounds):
        for k, x in enumerate(its):
            fl = x.fluid
            t0 = time.perf_counter()
            for _ in range(per_round):
                x.step(dt)
            steps[k].append((time.perf_counter() - t0) / per_round)
            ffts[k].append(fft_floor(x.grid, array=fl._w, rounds=1, per_round=per_round,
                                     fft=fl.fft) * 1e-3)
    out = [(np.array(a) * 1e3, np.array(b) * 1e3) for a, b in zip(steps, ffts)]
    return out if isinstance(it, (list, tuple)) else out[0]


def _summary(steps, ffts):
    return {
        "step_ms": float(np.median(steps)),
        "fft_floor_ms": float(np.median(ffts)),
        "ratio": float(np.median(steps) / np.median(ffts)),
        "step_min_ms": float(steps.min()),
        "fft_floor_min_ms": float(ffts.min()),
        "ratio_min": float(steps.min() / ffts.min()),
    }


def run(sizes=True, n=100):
    """Run the benchmark; returns the dict described in the module docstring."""
    main = default_fft()
    names = [main] + [b for b in (("fftw", "scipy") if fftw_available() else ("scipy",)) if b != main]
    its = [setup(fft=b) for b in names]
    it = its[0]
    dt = stable_dt(it)
    g = it.grid
    timed = time_step_and_floor(its, dt, rounds=max(5, n // 20 * 3))
    by = {b: _summary(*t) for b, t in zip(names, timed)}
    steps = timed[0][0]
    itn = setup(backend="numpy")
    np_ms, _ = time_steps(itn, dt, max(10, n // 5), warm=2)
    res = {
        "nx": g.nx,
        "ny": g.ny,
        "h_cm": g.h,
        "points": it.n_nodes,
        "links": it.structure.n_links,
        "fft": main,
        **by[main],
        "rounds": int(steps.size),
        "numpy_step_ms": np_ms,
        "by_fft": by,
    }
    step_ms, floor = by[main]["step_ms"], by[main]["fft_floor_ms"]
    if sizes:
        sc = []
        for nx, ny in ((256, 104), (512, 208), (1024, 416)):
            if (nx, ny) == (g.nx, g.ny):
                sc.append({"nx": nx, "ny": ny, "step_ms": step_ms, "fft_floor_ms": floor})
                continue
            itk = setup(nx, ny)
            st, ff = time_step_and_floor(itk, stable_dt(itk), rounds=5 if nx < 1000 else 3,
                                         per_round=20 if nx < 1000 else 10)
            sc.append({"nx": nx, "ny": ny, "step_ms": float(np.median(st)), "fft_floor_ms": float(np.median(ff))})
        res["scaling"] = sc
    import scipy

    from .store import machine

    extra = {}
    if fftw_available():
        import pyfftw

        extra["pyfftw"] = pyfftw.__version__
    res["machine"] = dict(machine(), scipy=scipy.__version__, **extra, load_avg_1min=os.getloadavg()[0],
                          threads="one (FFTW threads=1, scipy.fft workers=1)")
    return res


if __name__ == "__main__":  # pragma: no cover
    print(dumps(run(), indent=1))
