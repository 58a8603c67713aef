"""`lampreyib run`, `lampreyib config`, `lampreyib analyze`, `lampreyib compact`."""
import json
import math
import os
import sys
from pathlib import Path

from .config import SwimmerConfig, profile
from .errors import LampreyError


def add_arguments_run(p):
    p.add_argument("code", help="swimmer code, e.g. VLWσ, VLWs, 000S (s or sigma for σ)")
    p.add_argument("--profile", choices=["quick", "paper"], default=None,
                   help="quick: coarse grid, 3 s (default); paper: the paper's grid, 10 s. With --config "
                        "the file is the whole configuration, and --profile, if given, must be its profile")
    p.add_argument("--config", default=None, help="configuration JSON (from `lampreyib config`); "
                   "its code is replaced by CODE, and entries it lacks take the defaults of "
                   "lampreyib.config, not of a profile")
    p.add_argument("--out", default=None, help="run directory (default runs/PROFILE/CODE)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--restart", action="store_true",
                   help="start the run in --out again, discarding its partial output (for a run that cannot be "
                        "resumed: stopped before its first checkpoint, a damaged file, a blow-up, another "
                        "configuration); a finished run is left alone unless --discard-finished is given too")
    p.add_argument("--discard-finished", action="store_true",
                   help="with --restart: also discard a finished run (run.h5) in --out")
    p.add_argument("--t-end", type=float, default=None, help="simulated time, s (default: the profile's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def config_against_profile(cfg, requested, path):
    """A configuration file is a whole configuration: refuse a --profile that names another
    profile than the file's, which would otherwise be ignored without a word."""
    if requested is not None and requested != cfg.profile:
        raise LampreyError(f"--profile {requested} does not apply with --config {path}, a whole configuration of "
                           f"profile {cfg.profile!r}; write the profile's configuration with `lampreyib config "
                           f"--profile {requested}` and change its entries instead")
    return cfg


def make_config(args):
    if args.config:
        cfg = config_against_profile(SwimmerConfig.load(args.config), args.profile, args.config)
        cfg.code = args.code
    else:
        cfg = profile(args.profile or "quick", args.code)
    if args.t_end is not None:
        cfg.t_end = args.t_end
    return cfg.validate()


#: bytes per grid cell that the fluid solver and the immersed boundary hold (measured: 117 on
#: grids of 10^5 to 10^7 cells), with a margin
BYTES_PER_CELL = 128
#: bytes of the Python process before the run allocates anything (interpreter, numpy, kernels)
BASE_BYTES = 150e6


def memory_estimate(cfg):
    """(bytes, text): about how much memory a run of ``cfg`` needs at its peak, from the grid
    and the body, before anything is allocated: the solver's arrays (BYTES_PER_CELL a cell),
    the body's dense smoothing matrix, and the output at the end of the run, when the chunks
    are read, joined and written into run.h5 (three copies at most)."""
    from .body import BodyConfig, build_body
    from .swimmer import fft_rows

    try:
        body = build_body(BodyConfig(**cfg.body))
    except TypeError as exc:
        raise LampreyError(f"bad body configuration: {exc}") from None
    fc, o = cfg.fluid, cfg.output
    h = fc.Lx_L * body.length / fc.nx
    rows = fc.Ly_L * body.length / h
    # the swimmer's FFT-friendly row count, or (for grids far beyond any machine) the rows as they are
    nx, ny = int(fc.nx), (fft_rows(rows) if fc.nx * rows < 1e13 else int(math.ceil(rows)))
    cells = float(nx) * float(ny)
    n = body.structure.n_nodes
    n_mus = n // 2   # the muscle segments: at most one per lateral link, about half the nodes

    def frames(hz):
        return cfg.t_end * hz + 1

    output = (frames(o.vorticity_hz) * 4 * cells + frames(o.nodes_hz) * 32 * n
              + frames(o.muscle_hz) * 37 * n_mus + frames(o.energy_hz) * 16 * (n_mus + 8))
    need = BASE_BYTES + BYTES_PER_CELL * cells + 24 * n_mus ** 2 + 3 * output
    grid = f"{nx} × {ny}" if cells < 1e13 else f"{float(nx):.3g} × {float(ny):.3g}"
    return need, f"grid {grid}, {n} nodes, {cfg.t_end:g} s of output"


def available_memory():
    """Bytes this process may still allocate: the system's MemAvailable, or less where a
    control group limits the process; None where neither can be read."""
    avail = []
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    avail.append(int(line.split()[1]) * 1024)
    except (OSError, ValueError, IndexError):
        pass
    try:
        lim = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if lim != "max":
            avail.append(int(lim) - int(Path("/sys/fs/cgroup/memory.current").read_text()))
    except (OSError, ValueError):
        pass
    return min(avail) if avail else None


def check_resources(cfg, available=None):
    """Refuse, before anything is allocated, a run that cannot fit: one that would run no step
    (t_end below one time step), or whose memory estimate (:func:`memory_estimate`) exceeds
    the memory available (``available`` bytes, default :func:`available_memory`)."""
    from .simulation import steps_for

    steps_for(cfg.t_end, cfg.numerics.dt)
    need, what = memory_estimate(cfg)
    have = available_memory() if available is None else available
    if have is not None and need > have:
        raise LampreyError(f"the run needs about {need / 1e9:.3g} GB of memory ({what}), more than the "
                           f"{have / 1e9:.3g} GB available; use a coarser grid (fluid.nx) or a larger machine")
    return need


def main_run(args):
    from .simulation import Runner, prepare_dir
    from .swimmer import Swimmer

    cfg = make_config(args)
    out = Path(args.out) if args.out else Path("runs") / cfg.profile / cfg.code.replace("σ", "s")
    check_resources(cfg)                              # refuse what cannot run before any work
    prepare_dir(out, cfg.to_dict(), args.resume, args.restart, args.discard_finished)   # and bad output dirs
    sw = Swimmer(cfg)
    print(f"lampreyib run {cfg.code} ({cfg.profile}): grid {sw.grid.nx} × {sw.grid.ny}, h = {sw.grid.h:.4g} cm, "
          f"dt = {sw.dt:g} s (stiff-link limit {sw.dt_limit:.3g} s), {sw.ib.n_nodes} nodes, "
          f"{sw.muscle_links.size} muscles → {out}", file=sys.stderr)
    steps_ck = max(1, int(round(cfg.output.checkpoint_s / sw.dt)))
    r = Runner(sw, cfg.to_dict(), out, cfg.t_end, steps_ck, resume=args.resume, progress=not args.no_progress,
               restart=args.restart, discard_finished=args.discard_finished)
    prov = r.run()
    print(f"done: {prov['sim_time_s']:.3f} s simulated in {prov['wall_s']:.1f} s → {out / 'run.h5'}", file=sys.stderr)
    return 0


def add_arguments_config(p):
    p.add_argument("--profile", choices=["quick", "paper"], default="paper")
    p.add_argument("--code", default="VLWσ")


def main_config(args):
    print(profile(args.profile, args.code).to_json())
    return 0


def add_arguments_analyze(p):
    p.add_argument("dir", help="a run directory")
    p.add_argument("--json", action="store_true")
    p.add_argument("--omega", type=float, default=0.2,
                   help="relative cost of negative work, in [0, 1] (default 0.2)")


def json_safe(obj):
    """``obj`` with every non-finite float (NaN, ±inf) as None, so that json.dumps writes valid
    JSON (null) instead of the NaN and Infinity tokens that JSON does not have."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):   # numpy scalars and arrays
        return json_safe(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def dumps(obj, **kw):
    """json.dumps of :func:`json_safe` (obj), refusing anything else that is not JSON."""
    return json.dumps(json_safe(obj), allow_nan=False, ensure_ascii=False, **kw)


def main_analyze(args):
    from .analysis import analyze

    if not Path(args.dir).is_dir():
        raise LampreyError(f"{args.dir} is not a run directory")
    res = analyze(args.dir, omega=args.omega)
    if args.json:
        print(dumps(res, indent=1))
    else:
        for k, v in res.items():
            print(f"{k:>14}: {v:.4g}" if isinstance(v, float) else f"{k:>14}: {v}")
    return 0


# -- lampreyib compact ----------------------------------------------------------------------
#: what the committed paper-profile results keep (figures/data/paper): the midline every 4th
#: node at 50 Hz, every 4th muscle at 50 Hz over the steady cycles 6–10 s, vorticity for the
#: two swimmers of the movies
COMPACT_PAPER = dict(midline_every=4, muscle_every=4, muscle_stride=2, muscle_window=(6.0, 10.0))
MOVIE_CODES = ("000S", "VLWσ")


def add_arguments_compact(p):
    p.add_argument("runs", help="root folder of finished runs (one sub-folder per code, as `lampreyib sweep` writes)")
    p.add_argument("out", help="root folder of the compact results (e.g. figures/data/paper)")
    p.add_argument("--codes", nargs="+", default=None, help="codes to compact (default: every finished run)")
    p.add_argument("--full-muscle", action="store_true", help="keep the muscle state over the whole run")


def main_compact(args):
    from . import store
    from .codes import ALL, parse_code

    root = Path(args.runs)
    if not root.is_dir():
        raise LampreyError(f"{root} is not a folder of runs")
    out_root = Path(args.out)
    if out_root.exists() and not out_root.is_dir():
        raise LampreyError(f"{out_root} is a file, not a folder; choose another output root")
    # the compact form replaces run.h5 in its folder: written into the runs themselves it would
    # replace each full record with its compact form
    r, o = root.resolve(), out_root.resolve()
    if o == r or r in o.parents:
        raise LampreyError(f"the output root {out_root} is {'the runs root' if o == r else 'inside the runs root'} "
                           f"{root}: the compact files would replace the full runs; choose an output root outside it")
    codes = [parse_code(c).name for c in args.codes] if args.codes else \
        [c for c in ALL if (root / parse_code(c).path_name / store.RUN_FILE).exists()]
    if not codes:
        raise LampreyError(f"no finished runs under {root}")
    kw = dict(COMPACT_PAPER)
    if args.full_muscle:
        kw["muscle_window"] = None
    for c in codes:
        name = parse_code(c).path_name
        p = store.compact(root / name, out_root / name, vorticity=c in MOVIE_CODES, **kw)
        print(f"{c}: {p} ({p.stat().st_size / 1e6:.2f} MB)")
    return 0
