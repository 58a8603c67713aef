"""Shared helpers of the figure scripts: import path, colours, saving."""
import argparse
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

import matplotlib  # noqa: E402

if "ipykernel" not in sys.modules:   # scripts and tests render off-screen; notebooks keep inline
    matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402,F401

MODEL = "k"        # model curves (the paper's black)
DATA = "tab:blue"  # measured data (the paper's dotted blue)
OFF = "tab:red"    # the value with a nonlinearity switched off (the paper's red)
OFF2 = "tab:blue"  # the second constant of the series spring (soft)


def cli(make_figure, name, doc):
    """Command line of a figure script: ``python figures/NAME.py [--out FILE]``."""
    p = argparse.ArgumentParser(description=doc)
    p.add_argument("--out", default=os.path.join(HERE, "out", name + ".png"))
    a = p.parse_args()
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    fig = make_figure()
    fig.savefig(a.out, dpi=130, bbox_inches="tight")
    print(a.out)
