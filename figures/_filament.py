"""The swimmers with the filament smoothing (``numerics.filament_smooth_h``), read for the book's
Results chapter.

The runs (each from a clean clone, its commit in its provenance):

* ``figures/data/filament/CODE``: the paper profile (512 × 216 cells, Δt = 1e-4 s, 10 s) with only
  ``numerics.filament_smooth_h`` = 0.5 added, for the paper's two named swimmers ``VLWσ`` and
  ``000S`` (configurations: ``lampreyib config --profile paper --code CODE`` with that entry;
  the exact ones are stored in each run).
* ``figures/data/filament_sigma/NAME``: ``VLWσ`` without the smoothing and with the filter's
  first version (62f0b69: one-sided weights at the filaments' ends, no torque term), 6-s runs
  (:data:`VARIANTS`); ``ends.json``, dev/swimming/filament_ends.py's comparison of the end
  treatments and the torque term; ``enstrophy.json``, dev/swimming/forcefield.py --enstrophy of
  the runs.

``python figures/_filament.py`` prints the tables.
"""
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
if os.path.dirname(HERE) not in sys.path:
    sys.path.insert(0, os.path.dirname(HERE))

DATA = os.path.join(HERE, "data")
ROOT = os.path.join(DATA, "filament")
SIGMA_ROOT = os.path.join(DATA, "filament_sigma")
#: (folder under filament_sigma, label): VLWσ without the smoothing and with the filter's first
#: version; the folder None stands for the 10-s run of figures/data/filament/VLWs
VARIANTS = (("VLWs_nx512_fs0", "no smoothing (the paper profile, 6 s)"),
            (None, "σ = 0.5 h (the filter on main, 10 s)"),
            ("VLWs_nx512_fs0.5_62f0b69", "σ = 0.5 h, first version (62f0b69, 6 s)"),
            ("VLWs_nx512_fs1_62f0b69", "σ = 1 h, first version (62f0b69, 6 s)"))
#: the prescribed clean wave (dev/swimming/freewave.py) with and without the smoothing:
#: (record under figures/data/hydro, grid, σ/h)
WAVES = (("wave_nx512", "L/68", 0.0), ("wave_nx512_fs0.5", "L/68", 0.5), ("wave_nx512_fs1", "L/68", 1.0),
         ("wave_nx1024", "L/137", 0.0), ("wave_nx1024_fs0.5", "L/137", 0.5))
#: the towed straight body (dev/swimming/tow.py) with and without it: (record, σ/h)
TOWS = (("tow_nx512", 0.0), ("tow_nx512_fs0.5", 0.5))
#: dev/swimming/filament_ends.py's record, and its variants' labels
ENDS = os.path.join(SIGMA_ROOT, "ends.json")
END_LABELS = {"exact": "tapered ends, torque kept (the filter on main)",
              "cut": "one-sided ends, torque kept",
              "leak": "tapered ends, torque not kept",
              "cut_leak": "one-sided ends, torque not kept (the first version)"}
#: forcefield.py --enstrophy's record of the runs of VARIANTS
ENSTROPHY = os.path.join(SIGMA_ROOT, "enstrophy.json")


def runs(root=ROOT):
    """{code: run folder} of the stored runs with the smoothing."""
    from lampreyib.reproduction import available, run_path

    return {c: run_path(c, root) for c in available(root)}


def analyze(root=ROOT):
    """{code: lampreyib.analysis.analyze() dict} of the stored runs with the smoothing."""
    from lampreyib.analysis import analyze as _an

    return {c: _an(d) for c, d in runs(root).items()}


def second_speeds(run):
    """(U over each whole second in L/s, largest turn in degrees) of a stored swimmer run (a
    lampreyib.store.Run): lampreyib.reproduction.interval_speeds and largest_turn."""
    from lampreyib.reproduction import interval_speeds, largest_turn

    _, v = interval_speeds(run, every=1.0)
    return v / run.metadata["length"], largest_turn(run)


def variants():
    """[(key, label, run folder, σ/h, grid nx, (U per second, largest turn))] of :data:`VARIANTS`
    that are stored (each run read once); key: the run's name in the enstrophy record
    (:func:`enstrophy`)."""
    from lampreyib.store import Run

    out = []
    for name, label in VARIANTS:
        d = os.path.join(ROOT, "VLWs") if name is None else os.path.join(SIGMA_ROOT, name)
        if not os.path.exists(os.path.join(d, "run.h5")):
            continue
        r = Run(d)
        out.append((name or "VLWs_nx512_fs0.5", label, d, float(r.config["numerics"].get("filament_smooth_h", 0.0)),
                    int(r.config["fluid"]["nx"]), second_speeds(r)))
    return out


def _record(name, sig):
    """The hydro record NAME (figures/data/hydro), checked to have filament_smooth_h = sig; None if absent."""
    import _hydro

    rec = _hydro.load().get(name)
    if rec is not None and float(rec["config"].get("filament_smooth_h", 0.0)) != sig:
        raise ValueError(f"hydro record {name}: filament_smooth_h is not {sig}")
    return rec


def waves():
    """[(name, grid, σ/h, U over 7–8 s along the heading, in L/s: figures/_hydro.speed_over)] of
    the stored prescribed-wave records of :data:`WAVES`."""
    import _hydro

    return [(name, grid, sig, _hydro.speed_over(rec, 7.0)) for name, grid, sig in WAVES
            if (rec := _record(name, sig)) is not None]


def tows():
    """[(name, σ/h, mean drag over 4–6 s in dyn/cm: figures/_hydro.drag)] of the stored towed-body
    records of :data:`TOWS`."""
    import _hydro

    return [(name, sig, _hydro.drag(rec)) for name, sig in TOWS if (rec := _record(name, sig)) is not None]


def ends():
    """[(variant, label, U per 0.5 s (L/s), rms of the torque the fluid gets beyond the nodes')] of
    dev/swimming/filament_ends.py's record (empty if it is not stored)."""
    if not os.path.exists(ENDS):
        return []
    with open(ENDS) as f:
        rec = json.load(f)["variants"]
    return [(v, END_LABELS[v], np.asarray(rec[v]["U_Ls"]), float(rec[v]["torque_gap_rms"]))
            for v in END_LABELS if v in rec]


def enstrophy():
    """{name: (window, enstrophy [inside, within 3 h, elsewhere], its grid-scale part)} of the
    record of forcefield.py --enstrophy (empty if it is not stored)."""
    if not os.path.exists(ENSTROPHY):
        return {}
    with open(ENSTROPHY) as f:
        rec = json.load(f)["runs"]
    return {k: (tuple(v["window_s"]), np.asarray(v["enstrophy"]), np.asarray(v["grid_scale"])) for k, v in rec.items()}


def main():
    from lampreyib.reproduction import PAPER

    res = analyze()
    keys = ("U_Ls", "A_L", "St", "wavelength_L", "wave_speed_Ls", "phase_lag", "CoT")
    print("code  " + "  ".join(keys))
    for c, a in res.items():
        print(c, "  ".join(f"{a[k]:.3g}" for k in keys))
    for key, label, d, sig, nx, (U, turn) in variants():
        print(f"{label:40s} σ/h {sig:g} nx {nx}: " + " ".join(f"{u:.3f}" for u in U) + f"; largest turn {turn:.0f}°")
    for name, grid, sig, u in waves():
        print(f"{name:24s} {grid} σ/h {sig:g}: U(7–8 s) {u:.3f} L/s")
    for name, sig, D in tows():
        print(f"{name:24s} σ/h {sig:g}: drag over 4–6 s {D:.2f} dyn/cm")
    for v, lab, U, tq in ends():
        print(f"{lab:55s}: " + " ".join(f"{u:.3f}" for u in U) + f"; torque gap rms {tq:.3g} dyn")
    for k, (w, e, g) in enstrophy().items():
        print(f"{k:28s} {w}: enstrophy {np.round(e)}, grid scale {np.round(g)}")
    print("paper:", {p["key"]: p["paper"] for p in PAPER if p["key"].startswith("U_")})


if __name__ == "__main__":
    main()
