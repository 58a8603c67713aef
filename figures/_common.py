"""Shared helpers of the figure scripts: import path, colours, saving."""
import argparse
import json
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


def read_json(path):
    """The JSON document in a file (the file closed again at once)."""
    with open(path, encoding="utf-8") as f:
        return json.load(f)


# -- where the swimmer runs are ---------------------------------------------------------------


def data_root():
    """Folder of the swimmer runs the figures read: $LAMPREYIB_DATA if set (the quick build
    points it at runs computed on the spot), else the committed paper-profile results
    figures/data/paper. One sub-folder per code, σ written as s (VLWs, 000S, ...), each holding
    a run.h5 readable by lampreyib.store.Run (full or compact form)."""
    from lampreyib.store import data_root as root
    return root()


def run_dir(code, root=None):
    from lampreyib.store import code_dir
    return code_dir(code, root)


def load_run(code, root=None):
    """lampreyib.store.Run of one code under the data root (LampreyError if it is missing)."""
    from lampreyib.errors import LampreyError
    from lampreyib.store import Run
    d = run_dir(code, root)
    if not os.path.exists(os.path.join(d, "run.h5")):
        raise LampreyError(f"no finished run of {code} under {root or data_root()} (expected {d}/run.h5); "
                           f"run `lampreyib sweep` or build the book with --quick")
    return Run(d)
