"""The lateral spacing regulariser (numerics.lateral_spacing_c) on three grids.

usage: python dev/swimming/spacing.py RUN [RUN ...]

For each run (any code, grid or c): the alternation of neighbouring lateral links' lengths
(lampreyib.reproduction.link_alternation, in L0) at 0.5-s marks, the speed of the centre of
mass over each half second, the lowest half-second mean muscle power, the shortest lateral
link over each half second (in L0), and how far the run got. Runs of one code and c on different grids are compared by the distance between their
centre-of-mass displacements at 1 and 2 s (reproduction.separation(..., from_start=True)).
"""
import argparse
import json

import numpy as np

from lampreyib.reproduction import interval_speeds, link_alternation, separation, window_means
from lampreyib.store import Run


def summary(r, L):
    e, m = r["energy"], r["muscle"]
    t = np.asarray(e["t"])
    t_end = float(t[-1])
    st = r["static"]
    tm = np.asarray(m["t"])
    alt = link_alternation(np.asarray(m["L"]), np.asarray(st["side"]), np.asarray(st["s_muscle"]))
    marks = np.arange(0.5, t_end + 1e-9, 0.5)
    pm = window_means(r, 0.5, t_end)[1]
    return {"nx": r.config["fluid"]["nx"], "c": r.config["numerics"].get("lateral_spacing_c", 0.0),
            "t_end": t_end, "alternation_L0": {f"{s:g}": round(float(np.interp(s, tm, alt)), 4) for s in marks},
            "U_half_s_Ls": (interval_speeds(r, every=0.5, t_end=t_end)[1] / L).round(3).tolist(),
            "lowest_half_s_muscle_power": float(min(pm)),
            # the shortest muscle (lateral) link over each half second, in L0
            "shortest_link_L0": [round(float(np.min(np.asarray(m["L"])[(tm > a) & (tm <= a + 0.5)])), 3)
                                 for a in marks - 0.5],
            "spine_bending_c": r.config["numerics"].get("spine_bending_c", 0.0)}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+")
    a = p.parse_args()
    runs = {x: Run(x) for x in a.runs}
    L = 4.0 * np.pi
    out = {x: summary(r, L) for x, r in runs.items()}
    for x, s in out.items():
        print(x, json.dumps(s))
    # grid comparisons: same code and c, against nx = 512
    for x, r in runs.items():
        s = out[x]
        ref = [y for y, q in runs.items() if q.config["code"] == r.config["code"] and out[y]["c"] == s["c"]
               and out[y]["nx"] == 512 and y != x]
        if ref and s["nx"] != 512:
            t, d = separation(r, runs[ref[0]], from_start=True)
            print(f"{x} apart from {ref[0]}:", {f"{q:g} s": round(float(np.interp(q, t, d)) / L, 4)
                                                 for q in (1.0, 2.0) if q <= t[-1]})


if __name__ == "__main__":
    main()
