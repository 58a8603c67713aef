"""Grid convergence of the free swimmer over its first seconds, before small differences grow.

usage: python dev/swimming/resolution.py COARSE MEDIUM FINE [--dt-pair A B]

COARSE, MEDIUM, FINE: run directories of one code whose grids differ by factors of 2 in h (same
domain, body and time step). Prints, for each, the centre of mass's displacement and the speed
over successive half seconds, and the observed order of convergence
p = log2(|f_c − f_m| / |f_m − f_f|) of the displacement (x and y) at whole and half seconds.
--dt-pair A B: two runs on one grid with different time steps, printed the same way, with
their difference.
"""
import argparse
import json

import numpy as np

from lampreyib.reproduction import interval_speeds
from lampreyib.store import Run


def displacement(run, times):
    e = run["energy"]
    t, com = np.asarray(e["t"]), np.asarray(e["com"])
    d = com - com[0]
    return np.array([[np.interp(s, t, d[:, 0]), np.interp(s, t, d[:, 1])] for s in times])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs=3)
    p.add_argument("--dt-pair", nargs=2, default=None)
    a = p.parse_args()
    runs = [Run(x) for x in a.runs]
    L = runs[0].metadata["length"]
    t_end = min(float(r["energy"]["t"][-1]) for r in runs)
    times = np.arange(0.5, t_end + 1e-9, 0.5)
    out = {}
    for path, r in zip(a.runs, runs):
        g = r.metadata["grid"]
        out[path] = {"grid": [g["nx"], g["ny"]], "h": g["h"], "dt": r.metadata["dt"],
                     "displacement_L": (displacement(r, times) / L).round(6).tolist(),
                     "U_half_s_Ls": (interval_speeds(r, every=0.5, t_end=t_end)[1] / L).round(4).tolist()}
    D = [displacement(r, times) for r in runs]
    with np.errstate(divide="ignore", invalid="ignore"):
        order = np.log2(np.abs(D[0] - D[1]) / np.abs(D[1] - D[2]))
    out["order"] = {f"{s:g} s": [round(float(x), 2) for x in o] for s, o in zip(times, order)}
    out["change_L"] = {f"{s:g} s": {"coarse-medium": float(np.hypot(*(D[0][i] - D[1][i])) / L),
                                    "medium-fine": float(np.hypot(*(D[1][i] - D[2][i])) / L)}
                       for i, s in enumerate(times)}
    if a.dt_pair:
        ra, rb = Run(a.dt_pair[0]), Run(a.dt_pair[1])
        da, db = displacement(ra, times), displacement(rb, times)
        out["dt_pair"] = {"dt": [ra.metadata["dt"], rb.metadata["dt"]],
                          "apart_L": (np.hypot(*(da - db).T) / L).round(6).tolist(),
                          "U_half_s_Ls": [(interval_speeds(r, every=0.5, t_end=t_end)[1] / L).round(4).tolist()
                                          for r in (ra, rb)]}
    for k, v in out.items():
        print(k, json.dumps(v))


if __name__ == "__main__":
    main()
