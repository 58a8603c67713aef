"""Is the periodic domain large enough? Compare runs of one code on domains of different size.

usage: python dev/swimming/domain.py REF RUN [RUN ...] [--pair A B] [--t1 4]

REF and each RUN are run directories (full or compact) of the same code and configuration
except the domain; --pair A B names two runs on the reference domain that differ only in
round-off (e.g. the two study sets), whose separation is the yardstick: a domain effect must
move the swimmer further, and earlier, than round-off does.

Prints, for each run: grid, domain, the speed over successive seconds, the kinematics over
[t1 − 2, t1] (``lampreyib.analysis.analyze``), the heading over each second, and the distance
between its centre of mass's displacement and REF's at whole seconds.
"""
import argparse
import json

import numpy as np

from lampreyib.analysis import analyze
from lampreyib.reproduction import headings, interval_speeds, separation
from lampreyib.store import Run


def at_seconds(t, d, L, t1):
    return [float(np.interp(s, t, d) / L) for s in np.arange(1.0, t1 + 1e-9, 1.0)]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("ref")
    p.add_argument("runs", nargs="+")
    p.add_argument("--pair", nargs=2, default=None)
    p.add_argument("--t1", type=float, default=4.0)
    a = p.parse_args()
    ref = Run(a.ref)
    L = ref.metadata["length"]
    rows = {}
    for path in [a.ref] + a.runs:
        r = Run(path)
        cfg = r.config["fluid"]
        k = analyze(path, t0=a.t1 - 2, t1=a.t1)
        t, d = separation(r, ref, from_start=True)
        _, hd = headings(r)
        rows[path] = {
            "grid": [r.metadata["grid"]["nx"], r.metadata["grid"]["ny"]],
            "domain_L": [cfg["Lx_L"], cfg["Ly_L"]],
            "U_per_s_Ls": [round(float(x) / L, 4) for x in interval_speeds(r, t_end=a.t1)[1]],
            "U_Ls": round(k["U_Ls"], 4), "A_L": round(k["A_L"], 4),
            "wavelength_L": round(k["wavelength_L"], 3) if k["wavelength_L"] else None,
            "CoT": round(k["CoT"], 4),
            "heading_deg": [round(float(x), 1) for x in hd[: int(a.t1)]],
            "from_ref_L": [round(x, 6) for x in at_seconds(t, d, L, a.t1)],
        }
    if a.pair:
        t, d = separation(Run(a.pair[0]), Run(a.pair[1]), from_start=True)
        rows["round-off pair"] = {"runs": a.pair, "apart_L": [round(x, 6) for x in at_seconds(t, d, L, a.t1)]}
    for k, v in rows.items():
        print(k, json.dumps(v))


if __name__ == "__main__":
    main()
