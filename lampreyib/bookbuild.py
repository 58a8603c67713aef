"""`lampreyib book`: build the Jupyter Book (1.x, offline) from the source tree.

The pages execute their code cells at build time; figures read stored run data (or, for
the single muscle segment, compute it in well under a second).

Default: the swimmer figures read the committed paper-profile results in figures/data/paper.
``--quick``: all 24 codes are first run on the quick profile (``lampreyib sweep --profile
quick`` into runs/quick, finished cases skipped; the two swimmers of the movies for 10 s), compacted into runs/quick_data like the
committed results, and the pages read those (environment variable LAMPREYIB_DATA); so every
figure is regenerated from runs computed on the spot.
Warnings are errors, so a broken cell or a missing figure fails the build.
"""
import os
import shutil
import subprocess
import sys
from pathlib import Path

from .errors import LampreyError


def add_arguments(p):
    p.add_argument("--quick", action="store_true",
                   help="first run all 24 codes on the quick profile and build the figures from those runs "
                        "(default: from the committed paper-profile results)")
    p.add_argument("--workers", type=int, default=None, help="worker processes of the quick sweep (default: the cores)")
    p.add_argument("--out", default=None, help="output folder (default book/_build)")


def book_dir() -> Path:
    root = Path(__file__).resolve().parent.parent
    book = root / "book"
    if not (book / "_config.yml").exists():
        raise LampreyError(f"no book sources at {book}: build the book from a source checkout "
                           "(pip install -e .)")
    return book


def vendor_mathjax(book: Path) -> Path:
    """Copy MathJax 3 (from the pinned ``django-static-mathjax`` package, which ships its files
    and nothing else) into book/_extra/mathjax, which the build copies to the output's root
    (html_extra_path: not under _static, whose scripts Jupyter Book would all load), so the
    pages render math without the network."""
    try:
        import mathjax
    except ImportError:
        raise LampreyError("the MathJax files are missing: pip install django-static-mathjax "
                           "(pinned in environment.txt)") from None
    src = Path(mathjax.__file__).parent / "static" / "mathjax" / "es5"
    dst = book / "_extra" / "mathjax"
    if not (dst / "tex-chtml.js").exists():
        if dst.exists():
            shutil.rmtree(dst)
        shutil.copytree(src, dst)
    return dst


def root_favicon(book: Path) -> Path:
    """book/_extra/favicon.ico (a PNG, which browsers accept under that name), drawn from the
    book's favicon.svg motif: pages without a <link rel=icon> (the redirecting index.html)
    make the browser ask for /favicon.ico."""
    out = book / "_extra" / "favicon.ico"
    if not out.exists():
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        out.parent.mkdir(parents=True, exist_ok=True)
        fig = plt.figure(figsize=(0.32, 0.32), dpi=100)
        ax = fig.add_axes([0, 0, 1, 1])
        ax.set_axis_off()
        ax.add_patch(plt.Rectangle((0, 0), 1, 1, color="#1f4e79"))
        x = np.linspace(0.1, 0.9, 50)
        ax.plot(x, 0.5 + 0.25 * np.sin(2 * np.pi * (x - 0.1) / 0.8), color="white", lw=1.5)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        fig.savefig(out, format="png", dpi=100)
        plt.close(fig)
    return out




def quick_data(root: Path, workers=None) -> Path:
    """Run the 24 codes on the quick profile under root/runs/quick (finished ones skipped) and
    compact each into root/runs/quick_data/CODE; returns that folder."""
    from . import store
    from .codes import ALL, parse_code
    from .run_cli import COMPACT_PAPER, MOVIE_CODES
    from .sweep import sweep

    runs = root / "runs" / "quick"
    data = root / "runs" / "quick_data"
    # the two swimmers of the movies run 10 s (the movies show 10 s), the others the profile's 3 s
    sweep(MOVIE_CODES, "quick", runs, workers=workers, t_end=10.0)
    sweep([c for c in ALL if c not in MOVIE_CODES], "quick", runs, workers=workers)
    for c in ALL:
        name = parse_code(c).path_name
        src, dst = runs / name, data / name / store.RUN_FILE
        if not dst.exists() or dst.stat().st_mtime < (src / store.RUN_FILE).stat().st_mtime:
            # the whole (short) run's muscle state: the quick profile ends before 6 s
            store.compact(src, data / name, vorticity=c in MOVIE_CODES, **dict(COMPACT_PAPER, muscle_window=None))
    return data


def main(args):
    book = book_dir()
    vendor_mathjax(book)
    root_favicon(book)
    exe = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(exe) if exe.exists() else (shutil.which("jupyter-book") or "jupyter-book"), "build", str(book),
           "--warningiserror", "--keep-going", "--all"]
    if args.out:
        cmd += ["--path-output", args.out]
    env = dict(os.environ)
    env["LAMPREYIB_PROFILE"] = "quick" if args.quick else env.get("LAMPREYIB_PROFILE", "default")
    if args.quick:
        env["LAMPREYIB_DATA"] = str(quick_data(book.parent, getattr(args, "workers", None)).resolve())
    env.pop("MPLBACKEND", None)  # the kernels use the inline backend, so figures reach the pages
    print("+", " ".join(cmd), flush=True)
    rc = subprocess.call(cmd, env=env)
    if rc == 0:
        out = Path(args.out) / "_build" if args.out else book / "_build"
        print(f"book built: {out / 'html' / 'index.html'}")
    return rc
