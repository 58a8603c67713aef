"""The `lampreyib` console command (also `python -m lampreyib`).

Each subcommand lives in the module that owns its physics; this file only wires them.
A module that provides a subcommand exposes ``add_arguments(parser)`` and ``main(args) -> int``.
Errors that come from bad input (:class:`lampreyib.errors.LampreyError`, ``FileNotFoundError``)
or from the machine (any other ``OSError``: a full disk, a read-only folder; ``MemoryError``)
are printed as one line on stderr with exit status 2. A run stopped by SIGTERM (it writes a
checkpoint first) exits with status 143.
"""
import argparse
import importlib
import sys

from .errors import LampreyError, Terminated

# (command, module, help); a module may define sub-subcommands itself. A module serving several
# commands names its functions add_arguments_<command> / main_<command>.
_COMMANDS = [
    ("run", "lampreyib.run_cli", "run a swimmer: lampreyib run CODE --profile quick|paper --out DIR"),
    ("config", "lampreyib.run_cli", "print the default configuration of a profile (JSON), to edit and pass to run"),
    ("analyze", "lampreyib.run_cli", "kinematics and energetics of a finished run"),
    ("compact", "lampreyib.run_cli", "write the compact form of finished runs (what the figures and analysis need)"),
    ("sweep", "lampreyib.sweep", "run many swimmer codes as independent jobs (local processes or Dask)"),
    ("muscle", "lampreyib.muscle_cli", "the single-segment muscle model: Fig. 4, the fit, energetics"),
    ("validate", "lampreyib.validate", "validation cases of the fluid/IB solver (Taylor-Green, membrane, cylinder)"),
    ("bench", "lampreyib.bench", "benchmarks: measured timings and ratios (muscle, fluid)"),
    ("book", "lampreyib.bookbuild", "build the Jupyter Book"),
]


def build_parser():
    parser = argparse.ArgumentParser(
        prog="lampreyib",
        description="lampreyib: coupled muscle-body-fluid lamprey swimmer (Hamlet, Fauci & Tytell 2015).",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"lampreyib {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname, help_ in _COMMANDS:
        p = sub.add_parser(name, help=help_, description=help_)
        try:
            mod = importlib.import_module(modname)
        except ImportError as exc:  # a kernel not built, or a module not present in this install
            p.set_defaults(_func=lambda args, exc=exc, name=name: _unavailable(name, exc))
            continue
        getattr(mod, "add_arguments_" + name, getattr(mod, "add_arguments", None))(p)
        p.set_defaults(_func=getattr(mod, "main_" + name, getattr(mod, "main", None)))
    return parser


def _unavailable(name, exc):
    print(f"lampreyib {name}: not available in this install ({exc})", file=sys.stderr)
    return 2


#: options of several commands that are counts (integers ≥ 1), numbers that must be finite and
#: > 0, and numbers that must be finite and ≥ 0 (argparse dests; each command checks its others)
COUNT_OPTIONS = ("repeat", "steps", "starts", "workers", "cells_per_d")
POSITIVE_OPTIONS = ("dt_factor", "cfl", "height")
NON_NEGATIVE_OPTIONS = ("rate_filter",)
#: the largest seed accepted (numpy takes any integer ≥ 0; 2^63 keeps it an int64 everywhere)
MAX_SEED = 2 ** 63


def check_options(args):
    """Checks of options that several commands share, before any work: no empty path or
    address (an empty --out would otherwise mean the default folder), counts ≥ 1 and finite
    numbers where they must be (COUNT_OPTIONS, POSITIVE_OPTIONS, NON_NEGATIVE_OPTIONS), a ``--seed`` in
    [0, MAX_SEED), every ``--omega`` (the relative cost of negative work) in [0, 1], and a
    figure's ``--out`` with a suffix that matplotlib can write."""
    import math

    for name in ("out", "config", "scheduler", "data", "runs", "dir"):   # paths and addresses
        if getattr(args, name, None) == "":
            raise LampreyError(f"{name if name in ('runs', 'dir') else '--' + name} is empty: give a "
                               f"{'scheduler address' if name == 'scheduler' else 'path'}, or leave the option out")
    for name in COUNT_OPTIONS:
        v = getattr(args, name, None)
        if isinstance(v, int) and v < 1:
            raise LampreyError(f"--{name.replace('_', '-')} {v}: expected an integer ≥ 1")
    for name in POSITIVE_OPTIONS + NON_NEGATIVE_OPTIONS:
        v = getattr(args, name, None)
        if isinstance(v, float) and not (math.isfinite(v) and (v > 0 or (v == 0 and name in NON_NEGATIVE_OPTIONS))):
            raise LampreyError(f"--{name.replace('_', '-')} {v}: expected a finite number "
                               f"{'≥' if name in NON_NEGATIVE_OPTIONS else '>'} 0")
    om = getattr(args, "omega", None)
    for w in (om if isinstance(om, list) else [] if om is None else [om]):
        if not (isinstance(w, float) and math.isfinite(w) and 0.0 <= w <= 1.0):
            raise LampreyError(f"--omega {w}: expected a number in [0, 1] (the cost of negative work relative "
                               "to positive work)")
    seed = getattr(args, "seed", None)
    if isinstance(seed, int) and not 0 <= seed < MAX_SEED:
        raise LampreyError(f"--seed {seed}: expected an integer in [0, 2^63)")
    if getattr(args, "muscle_command", None) == "fig4" and getattr(args, "out", None):
        import os

        ext = os.path.splitext(args.out)[1].lstrip(".").lower()
        if ext:
            from matplotlib.backend_bases import FigureCanvasBase

            known = FigureCanvasBase.get_supported_filetypes()
            if ext not in known:
                raise LampreyError(f"--out {args.out}: unknown figure format {ext!r} (known: {', '.join(sorted(known))})")


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_func", None):
        parser.print_help()
        return 0
    try:
        check_options(args)
        return int(args._func(args) or 0)
    except Terminated as exc:   # SIGTERM: the run wrote a checkpoint and stopped
        print(f"lampreyib: {exc}", file=sys.stderr)
        return 128 + 15
    except (LampreyError, FileNotFoundError) as exc:
        print(f"lampreyib: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:   # the machine's: a full disk, a read-only or missing folder, a broken pipe
        where = f": {exc.filename}" if exc.filename else ""
        print(f"lampreyib: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except MemoryError:
        print("lampreyib: error: out of memory; use a smaller problem (a coarser grid) or a larger machine",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lampreyib: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
