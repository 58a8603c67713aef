"""Compact the runs of a side study (dev/swimming/domain.py, resolution.py) into figures/data.

usage: python dev/swimming/compact_study.py [--out DIR] [--name FORMAT] RUN [RUN ...]

Each compact run goes to DIR/NAME, NAME formatted from the run's configuration with the fields
code (σ written s), Lx, Ly, nx, dt, c (numerics.lateral_spacing_c, 0 where absent) and bend
(numerics.spine_bending_c, 0 where absent), fs (numerics.filament_smooth_h, 0 where absent),
seed (numerics.perturb_seed, 0 where absent; the ensemble: --out figures/data/ensemble
--name "{code}_p{seed}"), cw (numerics.coupling_width, 1 where absent; --out figures/data/width
--name "{code}_cw{cw:g}"), Ef (body.E over the paper's 0.76 MPa; --out figures/data/young
--name "{code}_E{Ef:g}"): the default, for the domain study, is
figures/data/domain/{code}_{Lx:g}x{Ly:g}; the grid study uses
--out figures/data/resolution --name "{code}_nx{nx}_dt{dt:g}", the spacing study
--out figures/data/spacing --name "{code}_nx{nx}_c{c:g}". The muscle state is kept for the
last 2 s (the book uses the centre of mass and the kinematics), every fourth segment at 50 Hz;
--every-segment keeps every segment (the alternation of neighbouring links needs them) for the
whole run, every --muscle-stride-th sample of the run's 100 Hz (default 10: 10 Hz).
"""
import argparse
from pathlib import Path

from lampreyib import store
from lampreyib.body import YOUNG
from lampreyib.codes import parse_code
from lampreyib.run_cli import COMPACT_PAPER

DATA = Path(__file__).resolve().parents[2] / "figures" / "data"

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("runs", nargs="+")
p.add_argument("--out", default=str(DATA / "domain"))
p.add_argument("--name", default="{code}_{Lx:g}x{Ly:g}")
p.add_argument("--every-segment", action="store_true")
p.add_argument("--muscle-stride", type=int, default=10)
a = p.parse_args()
for path in a.runs:
    r = store.Run(path)
    fl = r.config["fluid"]
    t_end = float(r.config["t_end"])
    name = a.name.format(code=parse_code(r.config["code"]).path_name, Lx=fl["Lx_L"], Ly=fl["Ly_L"], nx=fl["nx"],
                         dt=r.config["numerics"]["dt"], c=r.config["numerics"].get("lateral_spacing_c", 0.0),
                         bend=r.config["numerics"].get("spine_bending_c", 0.0),
                         fs=r.config["numerics"].get("filament_smooth_h", 0.0),
                         seed=r.config["numerics"].get("perturb_seed", 0),
                         cw=r.config["numerics"].get("coupling_width", 1.0),
                         Ef=float(r.config.get("body", {}).get("E", YOUNG)) / YOUNG)
    kw = dict(COMPACT_PAPER, muscle_window=(max(0.0, t_end - 2.0), t_end))
    if a.every_segment:
        kw.update(muscle_every=1, muscle_stride=a.muscle_stride, muscle_window=None)
    out = store.compact(path, Path(a.out) / name, **kw)
    print(f"{path} -> {out} ({out.stat().st_size / 1e6:.2f} MB)")
