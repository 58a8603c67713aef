"""Cost per grid point of the fluid's explicit pass (lampreyib._fluid.explicit_rhs) against the
grid size, from a grid whose eight arrays fit in L2 to one four times the paper's.

A constant cost per point means the pass is bound by its arithmetic and loads, not by memory
traffic: fusing it with the transforms (so that its output is still in cache when they read it)
would then not make it cheaper. Run: python dev/fluid/explicit_per_point.py (one core, ~10 s;
pause other jobs for steady numbers)."""
import time

import numpy as np

from lampreyib import _fluid
from lampreyib.fluid import FluidSolver, Grid


def main():
    print(f"{'ny':>5s} {'nx':>5s} {'MB (8 arrays)':>14s} {'ms':>8s} {'ns/point':>9s}")
    for ny, nx in ((26, 64), (52, 128), (104, 256), (208, 512), (416, 1024)):
        fl = FluidSolver(Grid(nx, ny, 0.1), fft="scipy")
        rng = np.random.default_rng(0)
        fl.u = rng.standard_normal((ny, nx))
        fl.v = rng.standard_normal((ny, nx))
        n = max(3, int(2e6 / (nx * ny)))

        def f():
            _fluid.explicit_rhs(fl.u, fl.v, fl.nu_old, fl.nv_old, fl._ru, fl._rv, fl._ru, fl._rv, fl._rowbuf, 0.1,
                                1e-3, 0.01, 1.0, 1.5, -0.5, fl.ck, False, False)

        f()
        rounds = []
        for _ in range(9):
            t0 = time.perf_counter()
            for _ in range(n):
                f()
            rounds.append((time.perf_counter() - t0) / n)
        t = float(np.median(rounds))
        print(f"{ny:5d} {nx:5d} {8 * 8 * nx * ny / 1e6:14.2f} {t * 1e3:8.3f} {t * 1e9 / (nx * ny):9.2f}")


if __name__ == "__main__":
    main()
