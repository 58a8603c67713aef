"""`lampreyib sweep`: the 24-swimmer study (or a subset) as independent jobs.

Each case is one run directory OUT/CODE (σ written as ``s``). A finished case (run.h5 present)
is skipped, an interrupted one (config.json but no run.h5) resumes from its checkpoint, and a
new one starts. Cases run on local worker processes by default, or on a Dask distributed
cluster given ``--scheduler ADDRESS`` (for SLURM or PBS, start the cluster with dask-jobqueue
and pass its scheduler address). Progress is shown per case (a line each time a case starts,
checkpoints, at most about once a minute, or ends, with its simulated time, steps/s and the
time left) and overall (a bar over the cases). The case lines come from the worker processes'
stderr (on a Dask cluster, the workers' logs).
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from .codes import ALL, parse_code
from .errors import LampreyError


def case_dir(out_root, code):
    return Path(out_root) / parse_code(code).path_name


def case_state(out_root, code):
    """'done', 'interrupted' or 'new'."""
    d = case_dir(out_root, code)
    if (d / "run.h5").exists():
        return "done"
    if (d / "config.json").exists():
        return "interrupted"
    return "new"


def case_status(out_root, code):
    """One case's progress without running it: {code, state, dir, t, t_end, wall_s}. t is the
    simulated time reached (of a finished run, or of an interrupted one's last checkpoint;
    None for a new case), wall_s the wall time spent on it so far."""
    import json

    import numpy as np

    from . import store

    code = parse_code(code).name
    d = case_dir(out_root, code)
    st = case_state(out_root, code)
    out = {"code": code, "state": st, "dir": str(d), "t": None, "t_end": None, "wall_s": None}
    if st == "done":
        r = store.Run(d)
        out.update(t=float(r.provenance.get("sim_time_s", np.nan)), t_end=float(r.config.get("t_end", np.nan)),
                   wall_s=float(r.provenance.get("wall_s", np.nan)))
    elif st == "interrupted":
        try:
            cfg = json.loads((d / store.CONFIG_FILE).read_text())
            out["t_end"] = float(cfg["t_end"])
            with np.load(d / store.CHECKPOINT_FILE, allow_pickle=False) as z:   # reads only these two entries
                out["t"] = float(z["runner__nstep"]) * float(cfg["numerics"]["dt"])
                out["wall_s"] = float(z["runner__wall_s"])
        except (OSError, KeyError, ValueError) as exc:   # no checkpoint yet, or an unreadable one
            out["state"] = f"interrupted (no readable checkpoint: {type(exc).__name__})"
    return out


def status(codes=None, out_root="runs/sweep"):
    """case_status of every case of ``codes`` (default all 24)."""
    return [case_status(out_root, c) for c in (codes or ALL)]


def run_case(code, profile_name="quick", out_root="runs/sweep", t_end=None, config=None, progress=False,
             report=False, report_every_s=60.0):
    """Run, resume or skip one case; returns a summary dict. Runs in a worker process (or on a
    Dask worker): everything it needs is in its arguments. progress: a tqdm bar (one case at a
    time only); report: a line on the worker's stderr when the case starts, about every
    ``report_every_s`` s of wall time at a checkpoint, and when it ends."""
    from .config import SwimmerConfig, profile
    from .simulation import Runner
    from .swimmer import Swimmer

    code = parse_code(code).name
    cfg = SwimmerConfig.from_dict(dict(config, code=code)) if config else profile(profile_name, code)
    if t_end is not None:
        cfg.t_end = float(t_end)
    cfg.validate()
    d = case_dir(out_root, code)
    state = case_state(out_root, code)
    if state == "done":
        return {"code": code, "status": "skipped (finished)", "dir": str(d), "wall_s": 0.0}
    t0 = time.perf_counter()
    try:
        sw = Swimmer(cfg)
        steps_ck = max(1, int(round(cfg.output.checkpoint_s / sw.dt)))
        name = parse_code(code).path_name

        def line(text):
            print(f"  {name}: {text}", file=sys.stderr, flush=True)

        r = Runner(sw, cfg.to_dict(), d, cfg.t_end, steps_ck, resume=(state == "interrupted"), progress=progress,
                   report=line if report else None, report_every_s=report_every_s)
        prov = r.run()
    except LampreyError as exc:   # e.g. a blow-up: this case failed, the others go on
        return {"code": code, "status": f"failed: {exc}", "dir": str(d), "wall_s": time.perf_counter() - t0}
    return {"code": code, "status": "resumed and finished" if state == "interrupted" else "finished",
            "dir": str(d), "wall_s": time.perf_counter() - t0, "sim_time_s": prov["sim_time_s"]}


def sweep(codes=None, profile_name="quick", out_root="runs/sweep", workers=None, scheduler=None, t_end=None,
          config=None, progress=True, log=sys.stderr, report_every_s=60.0):
    """Run every case of ``codes`` (default all 24); returns the list of case summaries. With
    ``progress``, a bar over the cases on ``log`` and, from each case, a line on its worker's
    stderr when it starts, about every ``report_every_s`` s of wall time, and when it ends."""
    codes = [parse_code(c).name for c in (codes or ALL)]
    if len(set(codes)) != len(codes):
        raise LampreyError("a code is listed twice")
    out_root = Path(out_root)
    try:
        out_root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LampreyError(f"cannot create output directory {out_root}: {exc.strerror or exc}") from None
    states = {c: case_state(out_root, c) for c in codes}
    print(f"sweep of {len(codes)} cases ({profile_name}) → {out_root}: "
          + ", ".join(f"{sum(s == k for s in states.values())} {k}" for k in ("done", "interrupted", "new")),
          file=log, flush=True)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(codes), unit="case", desc="sweep", file=log)
    results = []

    def done(res):
        results.append(res)
        if bar is not None:
            bar.update(1)
            bar.set_postfix_str(f"last: {res['code']} {res['status']}")
        print(f"  {res['code']}: {res['status']} ({res['wall_s']:.1f} s)", file=log, flush=True)

    args = dict(profile_name=profile_name, out_root=str(out_root), t_end=t_end, config=config, report=progress,
                report_every_s=report_every_s)
    try:
        if scheduler:
            from distributed import Client, as_completed

            with Client(scheduler) as client:
                futs = [client.submit(run_case, c, **args, key=f"lampreyib-{parse_code(c).path_name}-{time.time_ns()}",
                                      pure=False) for c in codes]
                for f in as_completed(futs):
                    done(f.result())
        else:
            from concurrent.futures import ProcessPoolExecutor, as_completed

            n = workers or max(1, min(len(codes), os.cpu_count() or 1))
            with ProcessPoolExecutor(max_workers=n) as ex:
                futs = [ex.submit(run_case, c, **args) for c in codes]
                for f in as_completed(futs):
                    done(f.result())
    finally:
        if bar is not None:
            bar.close()
    order = {c: i for i, c in enumerate(codes)}
    failed = [r for r in results if r["status"].startswith("failed")]
    if failed:
        print(f"sweep: {len(failed)} of {len(codes)} cases failed: " + ", ".join(r["code"] for r in failed),
              file=log, flush=True)
    return sorted(results, key=lambda r: order[r["code"]])


def add_arguments(p):
    p.add_argument("--profile", choices=["quick", "paper"], default=None,
                   help="quick (default) or paper; with --config, if given, it must be the file's profile")
    p.add_argument("--codes", nargs="+", default=None, help="codes to run (default: all 24)")
    p.add_argument("--out", default=None, help="root folder of the runs (default runs/PROFILE)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    p.add_argument("--scheduler", default=None, help="address of a Dask distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--config", default=None, help="configuration JSON (its code is replaced per case)")
    p.add_argument("--t-end", type=float, default=None, help="simulated time per case, s")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--status", action="store_true",
                   help="run nothing: list each case's state, simulated time reached and wall time so far")


def main(args):
    import json

    config = None
    if getattr(args, "config", None):   # so that --status looks where the run writes
        from .config import SwimmerConfig
        from .run_cli import config_against_profile

        cfg = config_against_profile(SwimmerConfig.load(args.config), args.profile, args.config)
        config, args.profile = cfg.to_dict(), cfg.profile
    args.profile = args.profile or "quick"
    out = args.out or f"runs/{args.profile}"
    if args.status:
        rows = status(args.codes, out)
        for r in rows:
            pr = (f"t = {r['t']:.2f} of {r['t_end']:g} s" if r["t"] is not None and r["t_end"] else "")
            wall = f", {r['wall_s'] / 60:.1f} min of wall time" if r["wall_s"] is not None else ""
            state = "unfinished" if r["state"] == "interrupted" else r["state"]   # running now, or stopped
            print(f"{parse_code(r['code']).path_name:5s} {state:12s} {pr}{wall}")
        done = sum(r["state"] == "done" for r in rows)
        print(f"{done} of {len(rows)} done; {out}")
        return 0
    if args.workers is not None and args.workers < 1:
        raise LampreyError(f"--workers must be at least 1, got {args.workers}")
    res = sweep(args.codes, args.profile, out, args.workers, args.scheduler,
                args.t_end, config, progress=not args.no_progress)
    print(json.dumps(res, indent=1, ensure_ascii=False))
    return 1 if any(r["status"].startswith("failed") for r in res) else 0
