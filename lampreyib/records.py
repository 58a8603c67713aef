"""Compact records of stored runs, for the book: what a page needs of a run, read once when the
data are made and committed as JSON with the run's provenance, so that the book reads a few kB
instead of analysing every run (``python -m lampreyib.records OUT.json [--t0 T] RUN_DIR …``).

:func:`summary` reads one stored run (finished, blown up or still running): the simulated time
reached, its failure, the speed and the muscles' power over each half second (and the lowest
of those: a numerical instability shows as muscles absorbing power on average, far more than
any code's eccentric work; the Body chapter, "The time step and the grid over the first
seconds"), and ``lampreyib analyze``'s numbers over [t0, the last whole second reached].
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from .errors import LampreyError
from .run_cli import dumps

#: analyze's numbers kept in a record
ANALYSIS_KEYS = ("U_Ls", "A_L", "St", "Re", "wavelength_L", "wave_speed_Ls", "phase_lag", "CoT", "CP", "P_erg_s",
                 "W_pos", "W_neg", "W_pos_win", "W_neg_win", "CoT_win")


def summary(run_dir, t0=1.0, width=0.5):
    """The numbers of one stored run: the simulated time reached, its failure (or None), the
    mean speed (L/s) and muscle power (erg/s per cm) over each ``width`` seconds from 0 and the
    lowest of those powers, whether it blew up, and, over [t0, the
    last whole second reached] when that spans a second, ``analyze``'s kinematics and the
    muscles' positive and negative work per second."""
    from .analysis import analyze
    from .body import BodyConfig
    from .reproduction import interval_speeds, window_means
    from .store import Run

    run = Run(run_dir)
    # a run still going has no metadata yet: its length is its configuration's
    L = float(run.metadata["length"]) if run.metadata else BodyConfig(**run.config.get("body", {})).length
    t_reached = float(np.asarray(run["energy"]["t"])[-1])
    starts, power = window_means(run, width)
    s_starts, speeds = interval_speeds(run, width)
    fail = run.failure
    rec = {"dir": str(run_dir), "code": run.config["code"], "numerics": run.config["numerics"],
           "Fmax": float(run.metadata["Fmax"]) if run.metadata and "Fmax" in run.metadata else None,
           "t_reached": t_reached, "finished": bool(run.finished), "failure": fail,
           "window_s": width, "power_erg_s": power.tolist(), "speed_Ls": (speeds / L).tolist(),
           "blew_up": fail is not None, "lowest_power_erg_s": float(power.min()) if power.size else None,
           "provenance": run.provenance if run.finished else None}
    t1 = float(np.floor(t_reached + 1e-9))
    if fail is None and run.finished and t1 - t0 >= 1.0 - 1e-9:
        try:
            a = analyze(run_dir, t0=t0, t1=t1)
        except LampreyError as exc:   # e.g. no travelling wave to measure: said, not fatal
            rec["analysis_error"] = str(exc)
        else:
            rec["analysis"] = {k: a[k] for k in ANALYSIS_KEYS if k in a}
            rec["analysis"]["t0"], rec["analysis"]["t1"] = t0, t1
    return rec


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m lampreyib.records", description=__doc__.split("\n\n")[0])
    p.add_argument("out", help="the JSON file to write")
    p.add_argument("runs", nargs="+", help="stored run directories, each as DIR or NAME=DIR (NAME: the record's "
                                             "'name', e.g. the variant it is)")
    p.add_argument("--t0", type=float, default=1.0, help="start of the analysis window, s (default 1)")
    a = p.parse_args(argv)
    from .store import provenance

    try:
        recs = []
        for arg in a.runs:
            name, sep, d = arg.partition("=")
            recs.append(summary(d, t0=a.t0) if sep else summary(arg, t0=a.t0))
            if sep:
                recs[-1]["name"] = name
    except LampreyError as exc:
        raise SystemExit(f"lampreyib.records: {exc}") from None
    doc = {"runs": recs, "provenance": provenance({"runs": a.runs, "t0": a.t0}, 0.0)}
    with open(a.out, "w") as f:
        f.write(dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
