"""Cost of the Lagrangian parts of one coupled step on the benchmark's body and grid
(lampreyib.bench_fluid: 512 × 208, 1,283 nodes, 4,482 links), each kernel timed alone on the
integrator's own arrays: the stencils (twice a step), the predictor's interpolation, the
spreading, the corrector's interpolation of two velocities, the link forces.

Run: python dev/fluid/lagrangian_parts.py (one core, ~10 s; pause other jobs for steady
numbers). Best of 7 rounds of 2,000 calls each, in µs; 'per step' counts the stencil twice."""
import time

import numpy as np

from lampreyib import bench_fluid as bf
from lampreyib import ib


def best_us(f, n=2000, rounds=7):
    best = np.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            f()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def main():
    it = bf.setup()
    dt = bf.stable_dt(it)
    for _ in range(20):   # the flow deforms the body a little, as in the benchmark
        it.step(dt)
    fl, g = it.fluid, it.grid
    idx, w = it._st[1]
    k = it._kcode
    ib._ib.mac_stencil(it.X, g.h, k, g.ny, g.nx, idx, w)
    U = np.empty_like(it.X)
    F = it.structure.forces(it.X)
    ru, rv = fl._ru.copy(), fl._rv.copy()
    t = {
        "stencil": best_us(lambda: ib._ib.mac_stencil(it.X, g.h, k, g.ny, g.nx, idx, w)),
        "interpolation": best_us(lambda: ib._ib.interp_mac_stencil(idx, w, fl.u, fl.v, U, k)),
        "spreading": best_us(lambda: ib._ib.spread_mac_stencil(idx, w, F, ru, rv, g.h, k)),
        "corrector interpolation": best_us(lambda: ib._ib.interp_mac_avg_stencil(idx, w, fl.u, fl.v, fl.u, fl.v,
                                                                                   U, k)),
        "link forces": best_us(lambda: it._structure_forces(it.X)),   # as the step calls them
    }
    for name, v in t.items():
        print(f"{name:26s} {v:7.1f} µs")
    print(f"{'per step':26s} {sum(t.values()) + t['stencil']:7.1f} µs")


if __name__ == "__main__":
    main()
