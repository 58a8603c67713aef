"""Compact the domain-size runs of dev/swimming/domain.py into figures/data/domain/CODE_LXxLY.

usage: python dev/swimming/compact_domain.py RUN [RUN ...]

The name comes from each run's configuration (code, fluid.Lx_L, fluid.Ly_L); the muscle state
is kept for the last 2 s (the book uses the centre of mass and the kinematics).
"""
import sys
from pathlib import Path

from lampreyib import store
from lampreyib.codes import parse_code
from lampreyib.run_cli import COMPACT_PAPER

OUT = Path(__file__).resolve().parents[2] / "figures" / "data" / "domain"

for path in sys.argv[1:]:
    r = store.Run(path)
    fl = r.config["fluid"]
    t_end = float(r.config["t_end"])
    name = f"{parse_code(r.config['code']).path_name}_{fl['Lx_L']:g}x{fl['Ly_L']:g}"
    kw = dict(COMPACT_PAPER, muscle_window=(t_end - 2.0, t_end))
    p = store.compact(path, OUT / name, **kw)
    print(f"{path} -> {p} ({p.stat().st_size / 1e6:.2f} MB)")
