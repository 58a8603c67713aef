"""Soak: SIGKILL `lampreyib run` at random moments, resume each time, compare with the
uninterrupted run.

    python tests/soak_sigkill.py [--kills 20] [--code 000S] [--t-end 1.0] [--seed 31] [--dir DIR]

A small quick-profile swimmer (its grid, 1 s, a checkpoint every 0.02 s) is run once
uninterrupted, then again under ``--kills`` SIGKILLs: each session is started as the run
directory calls for (a plain run, ``--resume``, or ``--restart`` where a kill came before the
first checkpoint) and killed at a random moment: one kill in five anywhere in its start-up
(interpreter, FFT plans, the first checkpoint), the others up to a twenty-fifth of the run's
stepping after it, so the kills land in the start-up, inside checkpoint writes and between
them. After the last kill the run is resumed to its end. The record (run.h5: every group, every
dataset) and the final state must equal the uninterrupted run's bit for bit. Prints one JSON
line; exit status 0 when they do.
(tests/test_faults.py runs the same soak in-process on a small membrane, in CI.)
"""
import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from lampreyib import simulation as sim
from lampreyib import store
from lampreyib.config import profile


def lampreyib_run(code, cfg_path, out, *extra):
    return [sys.executable, "-m", "lampreyib", "run", code, "--config", str(cfg_path), "--out", str(out),
            "--no-progress", *extra]


def compare(a, b):
    """The names of the datasets and state entries in which runs a and b differ (none: identical)."""
    ra, rb = store.Run(a), store.Run(b)
    bad = [g for g in set(ra.groups) ^ set(rb.groups)]
    for g in set(ra.groups) & set(rb.groups):
        for k in set(ra[g]) | set(rb[g]):
            if k not in ra[g] or k not in rb[g] or not np.array_equal(ra[g][k], rb[g][k]):
                bad.append(f"{g}/{k}")
    with np.load(Path(a) / sim.FINAL_STATE_FILE) as za, np.load(Path(b) / sim.FINAL_STATE_FILE) as zb:
        for k in za.files:
            if sim.is_state_key(k) and (k not in zb.files or not np.array_equal(za[k], zb[k])):
                bad.append(f"state/{k}")
    return sorted(bad)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--code", default="000S")
    ap.add_argument("--t-end", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--dir", default=None, help="work folder (default: a temporary one)")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    work = Path(args.dir or tempfile.mkdtemp(prefix="lampreyib-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    cfg = profile("quick", args.code)
    cfg.t_end = args.t_end
    cfg.output.checkpoint_s = 0.02
    cfg_path = work / "config.json"
    cfg_path.write_text(cfg.to_json())

    ref, out = work / "ref", work / "killed"
    t0 = time.perf_counter()
    p = subprocess.Popen(lampreyib_run(args.code, cfg_path, ref), stderr=subprocess.DEVNULL)
    while not (ref / store.CHECKPOINT_FILE).exists() and p.poll() is None:
        time.sleep(0.002)
    startup = time.perf_counter() - t0
    if p.wait() != 0:
        raise SystemExit("the uninterrupted run failed")
    stepping = time.perf_counter() - t0 - startup

    kills, modes, at = 0, [], []
    while kills < args.kills:
        state = sim.dir_state(out)
        if state == "done":   # a session ended just before its kill
            break
        mode = {"new": [], "stuck": ["--restart"], "interrupted": ["--resume"]}[state]
        # one kill in five in the start-up, the others in the stepping (and its checkpoint writes)
        delay = rng.uniform(0.0, startup) if rng.random() < 0.2 else startup + rng.uniform(0.0, stepping / 25)
        log = work / f"session{kills:02d}.log"
        with open(log, "w") as fh:
            p = subprocess.Popen(lampreyib_run(args.code, cfg_path, out, *mode), stderr=fh)
            time.sleep(delay)
        if p.poll() is not None:
            if p.returncode != 0:
                raise SystemExit(f"a session ({' '.join(mode) or 'new'}) failed with exit status {p.returncode}: "
                                 f"{log.read_text()[-3000:]}")
            break   # the run ended before the kill
        p.send_signal(signal.SIGKILL)
        p.wait()
        kills += 1
        modes.append(state)
        at.append(round(delay, 3))
    state = sim.dir_state(out)
    if state != "done":
        extra = {"stuck": ["--restart"], "interrupted": ["--resume"]}[state]
        r = subprocess.run(lampreyib_run(args.code, cfg_path, out, *extra), capture_output=True, text=True)
        if r.returncode != 0:
            raise SystemExit(f"the final resume failed: {r.stderr.strip()}")
    left = [str(f) for f in out.rglob(".*.tmp*")]
    diff = compare(ref, out)
    res = {"kills": kills, "sessions_by_state": {k: modes.count(k) for k in ("new", "stuck", "interrupted")},
           "kill_after_s": at, "startup_s": round(startup, 2), "stepping_s": round(stepping, 2),
           "temporary_files_left": left, "differences": diff, "identical": not diff and not left,
           "steps": int(round(cfg.t_end / cfg.numerics.dt)), "dir": str(work)}
    print(json.dumps(res))
    return 0 if res["identical"] and kills == args.kills else 1


if __name__ == "__main__":
    sys.exit(main())
