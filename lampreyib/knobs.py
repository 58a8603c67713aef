"""Do the numerical regularisations earn their place? Short runs with each one off.

Each regularisation of :class:`lampreyib.config.NumericsConfig` that is on in a configuration is
switched off in one run of the same configuration, and the run is compared with the run that
has them all: does it stay stable, and how much do the speed, the tail excursion and the
muscles' work move? :data:`KNOBS` names each one and the value that turns it off;
:func:`variants` makes the configurations; :func:`summary` reads one stored run (finished,
blown up or still running) into the numbers the book's table shows; ``python -m
lampreyib.knobs OUT.json RUN_DIR …`` writes them, with each run's provenance, to one JSON file.

A run is counted unstable when it stopped with a blow-up, or when the muscles absorb power on
average over any half second (a free swimmer's muscles cannot: the energy would come from the
numerics; the test of the Body chapter, "The time step and the grid over the first seconds").
"""
from __future__ import annotations

import copy
import json
import sys

import numpy as np

from .errors import LampreyError

#: the regularisations, each with the configuration entry and the value that switches it off
KNOBS = {
    "muscle_rate_filter_s": 0.0,
    "muscle_rate_smooth_h": 0.0,
    "spine_bending_c": 0.0,
    "link_damping_s": 0.0,
    "lateral_spacing_c": 0.0,
}


def variants(config: dict) -> dict:
    """{name: configuration dict}: 'base' (``config`` as it is) and 'no <knob>' for each knob of
    :data:`KNOBS` that is on in it, that knob switched off and nothing else changed."""
    out = {"base": copy.deepcopy(config)}
    for k, off in KNOBS.items():
        if config.get("numerics", {}).get(k, off) != off:
            c = copy.deepcopy(config)
            c["numerics"][k] = off
            out[f"no {k}"] = c
    return out


def summary(run_dir, t0=1.0, width=0.5):
    """The numbers of one stored run: the simulated time reached, its failure (or None), the
    mean speed (L/s) and muscle power (erg/s per cm) over each ``width`` seconds from 0, whether
    it is stable (no failure and no window of negative mean muscle power), and, over [t0, the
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
           "t_reached": t_reached, "finished": bool(run.finished), "failure": fail,
           "window_s": width, "power_erg_s": power.tolist(), "speed_Ls": (speeds / L).tolist(),
           "stable": fail is None and bool(np.all(power >= 0.0)),
           "provenance": run.provenance if run.finished else None}
    t1 = float(np.floor(t_reached + 1e-9))
    if fail is None and run.finished and t1 - t0 >= 1.0 - 1e-9:
        a = analyze(run_dir, t0=t0, t1=t1)
        rec["analysis"] = {k: a[k] for k in ("U_Ls", "A_L", "St", "wavelength_L", "wave_speed_Ls", "phase_lag",
                                             "P_erg_s", "W_pos", "W_neg") if k in a}
        rec["analysis"]["t0"], rec["analysis"]["t1"] = t0, t1
    return rec


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        raise SystemExit("usage: python -m lampreyib.knobs OUT.json RUN_DIR [RUN_DIR …]")
    from .store import provenance

    out, dirs = argv[0], argv[1:]
    try:
        recs = [summary(d) for d in dirs]
    except LampreyError as exc:
        raise SystemExit(f"lampreyib.knobs: {exc}") from None
    doc = {"runs": recs, "provenance": provenance({"runs": dirs}, 0.0)}
    with open(out, "w") as f:
        json.dump(doc, f, indent=1, ensure_ascii=False, allow_nan=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
