"""`lampreyib sweep`: the 24-swimmer study (or a subset) as independent jobs.

Each case is one run directory OUT/CODE (σ written as ``s``). A finished case (run.h5 present)
is skipped, an interrupted one (config.json and a checkpoint, no run.h5) resumes from its
checkpoint, one that cannot be resumed because it stopped before its first checkpoint starts
again, and a new one starts. A case that blew up (failed.json) is reported with its recorded
cause and not run again, and one whose stored run cannot be resumed (another configuration, a
damaged file) fails with the reason; ``--restart-failed`` starts both again. A case whose
worker process dies (killed, out of memory) is run again, resuming from its checkpoint, up to
``retries`` times; on a Dask cluster the scheduler does the same. Cases run on local worker
processes by default, or on a Dask distributed cluster given ``--scheduler ADDRESS`` (for SLURM
or PBS, start the cluster with dask-jobqueue and pass its scheduler address). Progress is shown
per case (a line each time a case starts, checkpoints, at most about once a minute, or ends,
with its simulated time, steps/s and the time left) and overall (a bar over the cases). The
case lines come from the worker processes' stderr (on a Dask cluster, the workers' logs).
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from .codes import ALL, parse_code
from .errors import LampreyError, Terminated

#: seconds to wait for a Dask scheduler to answer (sweep --scheduler-timeout)
SCHEDULER_TIMEOUT_S = 10.0


def case_dir(out_root, code):
    return Path(out_root) / parse_code(code).path_name


def case_state(out_root, code):
    """'done', 'failed' (blew up), 'interrupted' (resumable), 'stuck' (stopped before its first
    checkpoint: it starts again) or 'new' (:func:`lampreyib.simulation.dir_state`)."""
    from .simulation import dir_state

    return dir_state(case_dir(out_root, code))


def case_status(out_root, code):
    """One case's progress without running it: {code, state, dir, t, t_end, wall_s}. t is the
    simulated time reached (of a finished run, or of an interrupted one's last checkpoint;
    None for a new case), wall_s the wall time spent on it so far."""
    import json

    import numpy as np

    from . import store

    from .store import failure_text, read_failure

    code = parse_code(code).name
    d = case_dir(out_root, code)
    st = case_state(out_root, code)
    out = {"code": code, "state": st, "dir": str(d), "t": None, "t_end": None, "wall_s": None}
    if st == "failed":
        rec = read_failure(d)
        out.update(error=failure_text(rec), t=rec.get("t") if isinstance(rec.get("t"), (int, float)) else None)
        try:
            out["t_end"] = float(store.read_config(d / store.CONFIG_FILE)["t_end"])
        except (LampreyError, KeyError, TypeError, ValueError):
            pass
    elif st == "done":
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
        except (OSError, KeyError, ValueError, TypeError) as exc:   # an unreadable checkpoint or configuration
            out["state"] = f"interrupted (no readable checkpoint: {type(exc).__name__})"
    return out


def status(codes=None, out_root="runs/sweep"):
    """case_status of every case of ``codes`` (default all 24)."""
    out_root = Path(out_root)
    if out_root.exists() and not out_root.is_dir():
        raise LampreyError(f"{out_root} is a file, not a folder of runs")
    return [case_status(out_root, c) for c in (codes or ALL)]


def run_case(code, profile_name="quick", out_root="runs/sweep", t_end=None, config=None, progress=False,
             report=False, report_every_s=60.0, restart_failed=False):
    """Run, resume, restart or skip one case; returns a summary dict. Runs in a worker process
    (or on a Dask worker): everything it needs is in its arguments. progress: a tqdm bar (one
    case at a time only); report: a line on the worker's stderr when the case starts, about
    every ``report_every_s`` s of wall time at a checkpoint, and when it ends. A case stopped
    before its first checkpoint starts again; one that blew up is reported, not run, unless
    ``restart_failed``, which also starts again a case whose stored run cannot be resumed."""
    from .config import SwimmerConfig, profile
    from .run_cli import check_resources
    from .simulation import Runner, dir_state
    from .store import failure_text, read_failure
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
    if state == "failed" and not restart_failed:
        return {"code": code, "status": f"failed: {failure_text(read_failure(d))} (recorded in an earlier try; "
                f"--restart-failed starts it again)", "dir": str(d), "wall_s": 0.0}
    t0 = time.perf_counter()
    name = parse_code(code).path_name

    def line(text):
        print(f"  {name}: {text}", file=sys.stderr, flush=True)

    restart = state in ("stuck", "failed")
    runner = None
    try:
        check_resources(cfg)
        sw = Swimmer(cfg)
        steps_ck = max(1, int(round(cfg.output.checkpoint_s / sw.dt)))
        try:
            runner = Runner(sw, cfg.to_dict(), d, cfg.t_end, steps_ck, resume=(state == "interrupted"),
                            progress=progress, report=line if report else None, report_every_s=report_every_s,
                            restart=restart)
            prov = runner.run()
        except LampreyError as exc:
            # a stored run that cannot be resumed (refused before any step: another configuration, a
            # damaged file), not a failure of this try (a blow-up, a full disk)
            if not (restart_failed and state == "interrupted" and (runner is None or not runner.prepared)):
                raise
            line(f"cannot be resumed ({exc}); starting again")
            restart = True
            sw = Swimmer(cfg)
            prov = Runner(sw, cfg.to_dict(), d, cfg.t_end, steps_ck, progress=progress,
                          report=line if report else None, report_every_s=report_every_s, restart=True).run()
    except Terminated as exc:   # SIGTERM: a checkpoint was written, the case resumes in a later sweep
        return {"code": code, "status": f"stopped: {exc} (a later sweep resumes it)", "dir": str(d),
                "wall_s": time.perf_counter() - t0}
    except LampreyError as exc:   # e.g. a blow-up: this case failed, the others go on
        now = dir_state(d)
        refused = runner is None or not runner.prepared   # before any step: the stored run cannot go on
        hint = " (--restart-failed starts it again)" if now == "failed" or (now == "interrupted" and refused) else \
            (" (a later sweep resumes it)" if now == "interrupted" else "")
        return {"code": code, "status": f"failed: {exc}{hint}", "dir": str(d), "wall_s": time.perf_counter() - t0}
    how = "restarted and finished" if restart else \
        ("resumed and finished" if state == "interrupted" else "finished")
    return {"code": code, "status": how, "dir": str(d), "wall_s": time.perf_counter() - t0,
            "sim_time_s": prov["sim_time_s"]}


def _local(codes, args, workers, retries, done, out_root, log):
    """Run the cases on local processes, at most ``workers`` at a time, each in a process of its
    own (a pool of one worker), so that a worker that dies (killed, out of memory) takes only
    its own case with it: that case is run again, resuming from its checkpoint, up to
    ``retries`` times, and then reported as failed; the others go on. ``done`` is given each
    case's summary as it ends."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    n = workers or max(1, min(len(codes), os.cpu_count() or 1))
    pending, running, died = list(codes), {}, {}
    try:
        while pending or running:
            while pending and len(running) < n:
                c = pending.pop(0)
                ex = ProcessPoolExecutor(max_workers=1)
                running[ex.submit(run_case, c, **args)] = (c, ex)
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in finished:
                c, ex = running.pop(f)
                ex.shutdown(wait=True)
                try:
                    res = f.result()
                except BrokenProcessPool:
                    died[c] = died.get(c, 0) + 1
                    if died[c] <= retries:
                        print(f"  {c}: its worker process died (killed, or out of memory?); running the case "
                              f"again (it resumes from its checkpoint)", file=log, flush=True)
                        pending.append(c)
                        continue
                    res = {"code": c, "status": f"failed: its worker process died (killed, or out of memory?), "
                           f"{died[c]} times", "dir": str(case_dir(out_root, c)), "wall_s": 0.0}
                done(res)
    finally:
        for _, ex in running.values():
            ex.shutdown(wait=False, cancel_futures=True)


def _check_cases(code, profile_name, t_end, config):
    """The up-front checks of `lampreyib run` (:func:`lampreyib.run_cli.check_resources`: at
    least one step, memory) on the configuration of one case; the cases differ only in their
    code, which changes neither."""
    from .config import SwimmerConfig, profile
    from .run_cli import check_resources

    cfg = SwimmerConfig.from_dict(dict(config, code=code)) if config else profile(profile_name, code)
    if t_end is not None:
        cfg.t_end = float(t_end)
    check_resources(cfg.validate())


def _client(scheduler, timeout):
    """A dask.distributed Client of ``scheduler``, or a one-line LampreyError when none answers
    there within ``timeout`` seconds (a closed port, a server that is not a Dask scheduler, a
    malformed address). The Client is made in a thread of its own, waited for at most
    ``timeout`` + 2 s: distributed waits forever for a server that accepts the connection and
    then says nothing, and reads a garbled answer as a message gigabytes long."""
    import threading

    from distributed import Client

    box = {}

    def connect():
        try:
            box["client"] = Client(scheduler, timeout=timeout)
        except BaseException as exc:   # MemoryError included (a garbled length prefix)
            box["error"] = exc

    th = threading.Thread(target=connect, name="lampreyib-dask-connect", daemon=True)
    th.start()
    th.join(timeout + 2.0)
    advice = ("check the address (e.g. tcp://host:8786) and that a Dask scheduler runs there, or leave "
              "--scheduler out to run on local processes")
    if th.is_alive():
        raise LampreyError(f"no Dask scheduler answered at {scheduler} within {timeout:g} s (something there "
                           f"accepted the connection but did not answer as a scheduler); {advice}")
    if "error" in box:
        exc = box["error"]
        why = f"{type(exc).__name__}: {exc}".strip().rstrip(":").replace("\n", " ")
        raise LampreyError(f"no Dask scheduler answered at {scheduler} within {timeout:g} s ({why[:200]}); "
                           f"{advice}") from None
    return box["client"]


def sweep(codes=None, profile_name="quick", out_root="runs/sweep", workers=None, scheduler=None, t_end=None,
          config=None, progress=True, log=sys.stderr, report_every_s=60.0, restart_failed=False,
          scheduler_timeout=SCHEDULER_TIMEOUT_S, retries=2):
    """Run every case of ``codes`` (default all 24); returns the list of case summaries. With
    ``progress``, a bar over the cases on ``log`` and, from each case, a line on its worker's
    stderr when it starts, about every ``report_every_s`` s of wall time, and when it ends.
    restart_failed: start again the cases that blew up or cannot be resumed (:func:`run_case`);
    scheduler_timeout: seconds to wait for the Dask scheduler; retries: how many times a case
    whose local worker process died is run again (it resumes from its checkpoint)."""
    from .errors import check_number

    check_number("sweep", "scheduler_timeout", scheduler_timeout)
    codes = [parse_code(c).name for c in (codes or ALL)]
    if len(set(codes)) != len(codes):
        raise LampreyError("a code is listed twice")
    out_root = Path(out_root)
    if out_root.exists() and not out_root.is_dir():
        raise LampreyError(f"output root {out_root} is a file, not a folder; choose another --out")
    _check_cases(codes[0], profile_name, t_end, config)   # what no case could run: refused before anything
    # then the scheduler: an address where none answers is refused before anything is written
    client = _client(scheduler, scheduler_timeout) if scheduler else None
    try:
        out_root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LampreyError(f"cannot create output directory {out_root}: {exc.strerror or exc}") from None
    states = {c: case_state(out_root, c) for c in codes}
    print(f"sweep of {len(codes)} cases ({profile_name}) → {out_root}: "
          + ", ".join(f"{sum(s == k for s in states.values())} {k}" for k in ("done", "interrupted", "new"))
          + "".join(f", {n} {k}" for k in ("stuck", "failed") if (n := sum(s == k for s in states.values()))),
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
                report_every_s=report_every_s, restart_failed=restart_failed)
    try:
        if scheduler:
            from distributed import as_completed

            with client:
                futs = [client.submit(run_case, c, **args, key=f"lampreyib-{parse_code(c).path_name}-{time.time_ns()}",
                                      pure=False) for c in codes]
                for f in as_completed(futs):
                    done(f.result())
        else:
            _local(codes, args, workers, retries, done, out_root, log)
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
    p.add_argument("--scheduler-timeout", type=float, default=SCHEDULER_TIMEOUT_S,
                   help=f"seconds to wait for the scheduler to answer (default {SCHEDULER_TIMEOUT_S:g})")
    p.add_argument("--restart-failed", action="store_true",
                   help="start again the cases that blew up or whose stored run cannot be resumed (another "
                        "configuration, a damaged file), discarding their partial output")
    p.add_argument("--config", default=None, help="configuration JSON (its code is replaced per case)")
    p.add_argument("--t-end", type=float, default=None, help="simulated time per case, s")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--status", action="store_true",
                   help="run nothing: list each case's state, simulated time reached and wall time so far")


def main(args):
    from .run_cli import dumps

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
            # interrupted: running now, or stopped; stuck: stopped before its first checkpoint
            state = {"interrupted": "unfinished", "failed": "blown up"}.get(r["state"], r["state"])
            why = f" — {r['error']}" if r.get("error") else ""
            print(f"{parse_code(r['code']).path_name:5s} {state:12s} {pr}{wall}{why}")
        done = sum(r["state"] == "done" for r in rows)
        print(f"{done} of {len(rows)} done; {out}")
        return 0
    if args.workers is not None and args.workers < 1:
        raise LampreyError(f"--workers must be at least 1, got {args.workers}")
    res = sweep(args.codes, args.profile, out, args.workers, args.scheduler,
                args.t_end, config, progress=not args.no_progress, restart_failed=args.restart_failed,
                scheduler_timeout=args.scheduler_timeout)
    print(dumps(res, indent=1))
    return 1 if any(r["status"].startswith(("failed", "stopped")) for r in res) else 0
