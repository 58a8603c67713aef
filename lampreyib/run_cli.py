"""`lampreyib run`, `lampreyib config`, `lampreyib analyze`."""
import json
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


def main_run(args):
    from .simulation import Runner
    from .swimmer import Swimmer

    cfg = make_config(args)
    out = Path(args.out) if args.out else Path("runs") / cfg.profile / cfg.code.replace("σ", "s")
    from .simulation import prepare_dir
    prepare_dir(out, cfg.to_dict(), args.resume)     # refuse bad output dirs before any work
    sw = Swimmer(cfg)
    print(f"lampreyib run {cfg.code} ({cfg.profile}): grid {sw.grid.nx} × {sw.grid.ny}, h = {sw.grid.h:.4g} cm, "
          f"dt = {sw.dt:g} s (stiff-link limit {sw.dt_limit:.3g} s), {sw.ib.n_nodes} nodes, "
          f"{sw.muscle_links.size} muscles → {out}", file=sys.stderr)
    steps_ck = max(1, int(round(cfg.output.checkpoint_s / sw.dt)))
    r = Runner(sw, cfg.to_dict(), out, cfg.t_end, steps_ck, resume=args.resume, progress=not args.no_progress)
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
    p.add_argument("--omega", type=float, default=0.2, help="relative cost of negative work (default 0.2)")


def main_analyze(args):
    from .analysis import analyze

    if not Path(args.dir).is_dir():
        raise LampreyError(f"{args.dir} is not a run directory")
    res = analyze(args.dir, omega=args.omega)
    if args.json:
        print(json.dumps(res, indent=1, ensure_ascii=False))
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
    from pathlib import Path

    from . import store
    from .codes import ALL, parse_code

    root = Path(args.runs)
    if not root.is_dir():
        raise LampreyError(f"{root} is not a folder of runs")
    codes = [parse_code(c).name for c in args.codes] if args.codes else \
        [c for c in ALL if (root / parse_code(c).path_name / store.RUN_FILE).exists()]
    if not codes:
        raise LampreyError(f"no finished runs under {root}")
    kw = dict(COMPACT_PAPER)
    if args.full_muscle:
        kw["muscle_window"] = None
    for c in codes:
        name = parse_code(c).path_name
        p = store.compact(root / name, Path(args.out) / name, vorticity=c in MOVIE_CODES, **kw)
        print(f"{c}: {p} ({p.stat().st_size / 1e6:.2f} MB)")
    return 0
