"""The swimmers with the filament smoothing (``numerics.filament_smooth_h``), read for the book's
Results chapter.

The runs (each from a clean clone, its commit in its provenance):

* ``figures/data/filament/CODE``: the paper profile (512 × 216 cells, Δt = 1e-4 s, 10 s) with only
  ``numerics.filament_smooth_h`` = 0.5 added, for the paper's two named swimmers ``VLWσ`` and
  ``000S`` (configurations: ``lampreyib config --profile paper --code CODE`` with that entry;
  the exact ones are stored in each run).
* ``figures/data/filament_sigma/NAME``: ``VLWσ`` with other smoothings and on the finer grid
  (:data:`VARIANTS`), shorter runs.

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
#: (folder under filament_sigma or a path, label): VLWσ with other smoothings or grids; the
#: folder None stands for the 10-s run of figures/data/filament/VLWs
VARIANTS = (("VLWs_nx512_fs0", "L/68, no smoothing (the paper profile)"),
            ("VLWs_nx512_fs0.25", "L/68, σ = 0.25 h"),
            (None, "L/68, σ = 0.5 h"),
            ("VLWs_nx512_fs1", "L/68, σ = 1 h"),
            ("VLWs_nx1024_fs0.5", "L/137, σ = 0.5 h"))
#: the prescribed clean wave (dev/swimming/freewave.py) with and without the smoothing:
#: (record under figures/data/hydro, grid, σ/h)
WAVES = (("wave_nx512", "L/68", 0.0), ("wave_nx512_fs0.5", "L/68", 0.5), ("wave_nx512_fs1", "L/68", 1.0),
         ("wave_nx1024", "L/137", 0.0), ("wave_nx1024_fs0.5", "L/137", 0.5))


def runs(root=ROOT):
    """{code: run folder} of the stored runs with the smoothing."""
    from lampreyib.reproduction import available, run_path

    return {c: run_path(c, root) for c in available(root)}


def analyze(root=ROOT):
    """{code: lampreyib.analysis.analyze() dict} of the stored runs with the smoothing."""
    from lampreyib.analysis import analyze as _an

    return {c: _an(d) for c, d in runs(root).items()}


def smoothing_of(run_dir):
    """The run's numerics.filament_smooth_h (0 where its configuration has none)."""
    from lampreyib.store import Run

    return float(Run(run_dir).config["numerics"].get("filament_smooth_h", 0.0))


def second_speeds(run_dir):
    """(t0, U, largest turn): the centre of mass's mean speed over each whole second of the run,
    in L/s (lampreyib.reproduction.interval_speeds), and the largest change of its heading in
    degrees (reproduction.largest_turn)."""
    from lampreyib.reproduction import interval_speeds, largest_turn
    from lampreyib.store import Run

    r = Run(run_dir)
    t0, v = interval_speeds(r, every=1.0)
    return t0, v / r.metadata["length"], largest_turn(r)


def variants():
    """[(label, run folder, σ/h, grid nx, (t0, U, largest turn))] of :data:`VARIANTS` that are stored."""
    out = []
    for name, label in VARIANTS:
        d = os.path.join(ROOT, "VLWs") if name is None else os.path.join(SIGMA_ROOT, name)
        if not os.path.exists(os.path.join(d, "run.h5")):
            continue
        from lampreyib.store import Run

        nx = int(Run(d).config["fluid"]["nx"])
        out.append((label, d, smoothing_of(d), nx, second_speeds(d)))
    return out


def waves():
    """[(name, grid, σ/h, U over 7–8 s in L/s)] of the stored prescribed-wave records of :data:`WAVES`."""
    out = []
    for name, grid, sig in WAVES:
        p = os.path.join(DATA, "hydro", name + ".json")
        if not os.path.exists(p):
            continue
        with open(p) as f:
            d = json.load(f)
        have = float(d["config"].get("filament_smooth_h", 0.0))
        if have != sig:
            raise ValueError(f"{p}: filament_smooth_h {have}, expected {sig}")
        t0 = np.asarray(d["series"]["t0"])
        U = np.asarray(d["series"]["U_Ls"])
        sel = (t0 >= 7.0 - 1e-9) & (t0 < 8.0 - 1e-9)
        out.append((name, grid, sig, float(np.mean(U[sel]))))
    return out


def main():
    from lampreyib.reproduction import PAPER

    res = analyze()
    keys = ("U_Ls", "A_L", "St", "wavelength_L", "wave_speed_Ls", "phase_lag", "CoT")
    print("code  " + "  ".join(keys))
    for c, a in res.items():
        print(c, "  ".join(f"{a[k]:.3g}" for k in keys))
    for label, d, sig, nx, (t0, U, turn) in variants():
        print(f"{label:40s} σ/h {sig:g} nx {nx}: " + " ".join(f"{u:.3f}" for u in U) + f"; largest turn {turn:.0f}°")
    for name, grid, sig, u in waves():
        print(f"{name:24s} {grid} σ/h {sig:g}: U(7–8 s) {u:.3f} L/s")
    print("paper:", {p["key"]: p["paper"] for p in PAPER if p["key"].startswith("U_")})


if __name__ == "__main__":
    main()
