"""Where the explicit pass's arrays start within a 4096-byte page, and what it costs.

On the paper's grid (512 × 208) a row is 512 doubles, exactly one page, so all rows of an array
share their low 12 address bits. A load whose low 12 address bits equal those of a store still
in flight is held back as if it read that store ("4K aliasing", on Intel and AMD cores alike).
Large arrays come from the allocator at one and the same offset in their page, so every store
of the pass (ru, rv, the AB2 history, the flux rows) sits right beside the loads of the other
arrays.

This script
1. searches offsets (multiples of 64 bytes) for the six arrays u, v, nu_old, nv_old, ru, rv and
   the pass's four flux rows (two for the y-fluxes of u, two for v, whose load and store roles
   swap every row) that keep every load stream as far as possible *ahead* (mod 4096) of every
   store stream: a load at offset l is held back by stores at s with 0 < (l − s) mod 4096 < W,
   the window of stores in flight. It prints the best layout found (lampreyib.fluid.PAGE_OFFSETS
   and ROW_OFFSET_* in ext/fluid_c.c hold the one chosen);
2. times the compiled pass (lampreyib._fluid.explicit_rhs) on the paper's grid with the six
   arrays all at one offset, at lampreyib.fluid.PAGE_OFFSETS, and at a few other spreads.

Run: python dev/fluid/page_offsets.py (one core, ~30 s; pause other jobs for steady numbers).
"""
import random
import time

import numpy as np

from lampreyib import _fluid
from lampreyib.fluid import PAGE_OFFSETS, placed

STREAMS = ["u", "v", "nu_old", "nv_old", "ru", "rv", "FA", "FB", "GA", "GB"]


def _pairs(phase):
    f_lo, f_hi = ("FA", "FB") if phase == 0 else ("FB", "FA")
    g_lo, g_hi = ("GA", "GB") if phase == 0 else ("GB", "GA")
    loads = ["u", "v", "nu_old", "nv_old", f_lo, g_lo]
    stores = ["ru", "rv", "nu_old", "nv_old", f_hi, g_hi]
    return [(ld, st) for ld in loads for st in stores if ld != st]


PAIRS = _pairs(0) + _pairs(1)


def gap(off):
    """The smallest distance (bytes, mod 4096) by which a load stream runs ahead of a store stream."""
    return min((off[ld] - off[st]) % 4096 for ld, st in PAIRS)


def search(tries=200_000, seed=1):
    rng = random.Random(seed)
    best = (0, None)
    for _ in range(tries):
        off = {n: rng.randrange(64) * 64 for n in STREAMS}
        off["u"] = 0
        g = gap(off)
        if g > best[0]:
            best = (g, off)
    return best


def time_pass(offsets, nx=512, ny=208, rounds=15, per_round=30):
    rng = np.random.default_rng(0)
    u = placed((ny, nx), offsets[0], rng.standard_normal((ny, nx)))
    v = placed((ny, nx), offsets[1], rng.standard_normal((ny, nx)))
    nu, nv, ru, rv = (placed((ny, nx), o) for o in offsets[2:])
    buf = np.zeros(_fluid.rowbuf_size(nx))

    def f():
        _fluid.explicit_rhs(u, v, nu, nv, ru, rv, ru, rv, buf, 0.1, 1e-3, 0.01, 1.0, 1.5, -0.5, 1 / 6, False, False)

    f()
    ts = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(per_round):
            f()
        ts.append((time.perf_counter() - t0) / per_round)
    return float(np.median(ts)) * 1e3


def main():
    g, off = search()
    print(f"search: smallest load-ahead-of-store distance {g} bytes with {off}")
    chosen = dict(PAGE_OFFSETS, FA=3264, FB=1792, GA=3200, GB=1792)
    print(f"chosen (lampreyib.fluid.PAGE_OFFSETS, ext/fluid_c.c ROW_OFFSET_*): distance {gap(chosen)} bytes")
    order = ("u", "v", "nu_old", "nv_old", "ru", "rv")
    layouts = {
        "all six at offset 0": (0,) * 6,
        "spread by 64 bytes": tuple(64 * k for k in range(6)),
        "spread by 256 bytes": tuple(256 * k for k in range(6)),
        "spread by 512 bytes": tuple(512 * k for k in range(6)),
        "PAGE_OFFSETS": tuple(PAGE_OFFSETS[k] for k in order),
    }
    print(f"{'layout of u, v, nu_old, nv_old, ru, rv':42s} {'ms per pass (512 × 208)':>24s}")
    for name, offs in layouts.items():
        print(f"{name:42s} {time_pass(offs):24.3f}")


if __name__ == "__main__":
    main()
