"""The run loop: output, checkpoints, resume and progress, for any model with the protocol

    model.t, model.nstep, model.dt           time (s), step count, step size
    model.step()                             advance by dt
    model.state_dict() / load_state(d)       the complete prognostic state as arrays
    model.outputs() -> {group: (stride, sample)}   sample() returns {name: array} for one
                                             frame; it is called every `stride` steps

Every ``checkpoint_every`` steps the frames gathered since the previous checkpoint are
written as one chunk file, then the state as checkpoint.npz — both atomically, in that order —
so a run killed at any moment (SIGKILL included) loses at most one checkpoint interval and
never leaves a broken file. ``resume`` reloads the checkpoint, discards any chunk written
after it, and continues; since everything is decided by integer step counts and the kernels
are deterministic, the resumed run ends in exactly the state of an uninterrupted one.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from . import store
from .errors import LampreyError

FINAL_STATE_FILE = "final_state.npz"


def is_state_key(k):
    """Whether key `k` of a checkpoint or final-state file is part of the state that a resumed
    run must reproduce bit for bit: not the checksum, the wall-clock times, or the FFTW wisdom
    (the record of every FFT plan the process measured, other grid sizes included; the plans
    of the run's own grid come from it and are the same)."""
    return k != "checksum" and not k.startswith("runner__wall") and not k.endswith("fft_wisdom")
STARTED_FILE = "started.json"  #: the source commit a run started from


def _checksum(d):
    h = hashlib.sha256()
    for k in sorted(d):
        a = np.ascontiguousarray(d[k])
        h.update(k.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_checkpoint(path, model_state, runner_state):
    d = {"model__" + k: np.asarray(v) for k, v in model_state.items()}
    d.update({"runner__" + k: np.asarray(v) for k, v in runner_state.items()})
    d["checksum"] = np.array(_checksum(d))

    def w(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **d)

    store.atomic_write(path, w)


def load_checkpoint(path):
    try:
        with open(path, "rb") as fh, np.load(fh, allow_pickle=False) as z:   # the file closed on failure too
            d = {k: z[k] for k in z.files}
    except Exception as exc:  # zipfile.BadZipFile, ValueError, EOFError, OSError ...
        raise LampreyError(f"checkpoint {path} is corrupted and cannot be read ({type(exc).__name__}: {exc}); "
                           "delete it to start the run again") from None
    if "checksum" not in d:
        raise LampreyError(f"checkpoint {path} has no checksum: not a lampreyib checkpoint")
    want = str(d.pop("checksum"))
    if _checksum(d) != want:
        raise LampreyError(f"checkpoint {path} is corrupted (checksum mismatch); delete it to start again")
    model = {k[len("model__"):]: v for k, v in d.items() if k.startswith("model__")}
    runner = {k[len("runner__"):]: v for k, v in d.items() if k.startswith("runner__")}
    return model, runner


def prepare_dir(out_dir, config, resume):
    """Check the output directory before anything is computed. Returns the Path.

    New run: the directory must be creatable and writable, and must not hold a run already.
    Resume: it must hold a run of exactly this configuration."""
    out = Path(out_dir)
    cfg_path = out / store.CONFIG_FILE
    if resume:
        if not cfg_path.exists():
            raise LampreyError(f"--resume: {out} holds no run to resume (no {store.CONFIG_FILE})")
        old = json.loads(cfg_path.read_text())
        if config is not None and store.config_hash(old) != store.config_hash(config):
            diff = sorted(_diff(old, config))[:4]
            raise LampreyError(f"--resume: {out} holds a run of a different configuration "
                               f"(differs in {', '.join(diff)}); use another --out or the same configuration")
        return out
    if cfg_path.exists() or (out / store.RUN_FILE).exists():
        raise LampreyError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("x")
        probe.unlink()
    except OSError as exc:
        raise LampreyError(f"cannot write to output directory {out}: {exc.strerror or exc}") from None
    return out


def _diff(a, b, prefix=""):
    keys = set(a) | set(b) if isinstance(a, dict) and isinstance(b, dict) else set()
    if not keys:
        return [prefix or "(value)"] if a != b else []
    out = []
    for k in keys:
        if k not in a or k not in b:
            out.append(prefix + k)
        else:
            out += _diff(a[k], b[k], prefix + k + ".")
    return out


class Runner:
    """Drive ``model`` to ``t_end`` writing into ``out_dir`` (see the module docstring)."""

    def __init__(self, model, config, out_dir, t_end, checkpoint_every, resume=False, progress=True,
                 stop_after_steps=None, report=None, report_every_s=60.0):
        """progress: a tqdm bar of the simulated time on stderr. report: a callable given one line
        of text when the run starts or resumes, at the first checkpoint at least
        ``report_every_s`` seconds of wall time after the previous line, and when it ends
        (simulated time, steps/s, the wall time left): for runs whose output is a log, e.g. the
        cases of a sweep, where bars of several processes would mix."""
        self.model = model
        self.config = config
        self.t_end = float(t_end)
        self.checkpoint_every = int(checkpoint_every)
        if self.checkpoint_every < 1:
            raise LampreyError("checkpoint interval must be at least one step")
        self.n_total = int(round(self.t_end / model.dt))
        self.progress = progress
        self.stop_after_steps = stop_after_steps  # for tests: stop (as if killed) after this many steps
        self.out = prepare_dir(out_dir, config, resume)
        self.resume = resume
        self.outputs = model.outputs()
        self.buffers = {g: {} for g in self.outputs}
        self.next_chunk = 0
        self.wall_before = 0.0
        self.report = report
        self.report_every_s = float(report_every_s)

    # -- buffers ---------------------------------------------------------------------
    def _sample(self):
        n = self.model.nstep
        for g, (stride, fn) in self.outputs.items():
            if n % stride == 0:
                fr = fn()
                buf = self.buffers[g]
                buf.setdefault("t", []).append(np.float64(self.model.t))
                for k, v in fr.items():
                    buf.setdefault(k, []).append(np.asarray(v))

    def _flush(self):
        groups = {g: {k: np.stack(v) for k, v in buf.items()} for g, buf in self.buffers.items() if buf}
        if groups:
            (self.out / store.CHUNK_DIR).mkdir(exist_ok=True)
            store.write_h5(store.chunk_path(self.out, self.next_chunk), groups)
            self.next_chunk += 1
        self.buffers = {g: {} for g in self.outputs}

    def _checkpoint(self, wall):
        self._flush()
        save_checkpoint(self.out / store.CHECKPOINT_FILE, self.model.state_dict(),
                        {"next_chunk": self.next_chunk, "nstep": self.model.nstep,
                         "wall_s": self.wall_before + wall, "config_hash": store.config_hash(self.config)})

    # -- the loop --------------------------------------------------------------------
    def run(self):
        m = self.model
        cfg_path = self.out / store.CONFIG_FILE
        if self.resume:
            ck = self.out / store.CHECKPOINT_FILE
            if (self.out / store.RUN_FILE).exists():
                raise LampreyError(f"{self.out} holds a finished run; nothing to resume")
            if not ck.exists():
                raise LampreyError(f"--resume: {self.out} has no checkpoint yet; start the run again")
            state, rs = load_checkpoint(ck)
            if str(rs["config_hash"]) != store.config_hash(self.config):
                raise LampreyError(f"checkpoint in {self.out} belongs to a different configuration")
            m.load_state(state)
            self.next_chunk = int(rs["next_chunk"])
            self.wall_before = float(rs["wall_s"])
            for f in store.chunk_files(self.out):  # chunks written after the checkpoint are stale
                if int(Path(f).stem) >= self.next_chunk:
                    os.unlink(f)
        else:
            def w(tmp):
                Path(tmp).write_text(json.dumps(self.config, indent=1, sort_keys=True))
            store.atomic_write(cfg_path, w)
            # the source the run starts from (provenance names it, not the tree at the end)
            commit, dirty = store.git_commit(paths=["lampreyib", "ext", "setup.py"])

            def ws(tmp):
                Path(tmp).write_text(json.dumps({"git_commit": commit, "git_dirty": dirty,
                                                 "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}))
            store.atomic_write(self.out / STARTED_FILE, ws)
            self._sample()  # the initial frame
            self._checkpoint(0.0)
        bar = self._bar()
        t0 = time.perf_counter()
        steps_this_session = 0
        if self.report is not None:
            self.report(f"{'resumed at' if self.resume else 'started,'} t = {m.t:.3f} of {self.t_end:g} s "
                        f"({self.n_total} steps of {m.dt:g} s) in {self.out}")
        last_report = t0
        try:
            while m.nstep < self.n_total:
                m.step()
                steps_this_session += 1
                self._sample()
                if m.nstep % self.checkpoint_every == 0 or m.nstep == self.n_total:
                    now = time.perf_counter()
                    self._checkpoint(now - t0)
                    if self.report is not None and now - last_report >= self.report_every_s \
                            and m.nstep < self.n_total:
                        last_report = now
                        self.report(self._report_line(steps_this_session, now - t0))
                if bar is not None:
                    bar.update(m.dt)
                    if steps_this_session % 50 == 0:
                        bar.set_postfix_str(f"{steps_this_session / (time.perf_counter() - t0):.0f} steps/s")
                if self.stop_after_steps is not None and steps_this_session >= self.stop_after_steps:
                    return None
        finally:
            if bar is not None:
                bar.close()
        wall = self.wall_before + time.perf_counter() - t0
        prov = self._finish(wall)
        if self.report is not None:
            self.report(f"finished, t = {m.t:.3f} s, {wall:.0f} s of wall time in all")
        return prov

    def _report_line(self, steps, elapsed):
        """'t = … of … s simulated (…%), … steps/s, about … left' for :attr:`report`."""
        m = self.model
        rate = steps / max(elapsed, 1e-9)
        left = (self.n_total - m.nstep) / max(rate, 1e-9)
        left_txt = f"{left / 3600:.1f} h" if left >= 5400 else (f"{left / 60:.0f} min" if left >= 90 else f"{left:.0f} s")
        return (f"t = {m.t:.3f} of {self.t_end:g} s simulated ({100 * m.nstep / self.n_total:.0f}%), "
                f"{rate:.0f} steps/s, about {left_txt} left")

    def _bar(self):
        if not self.progress:
            return None
        from tqdm import tqdm

        return tqdm(total=round(self.t_end, 6), initial=round(self.model.t, 6), unit="s sim",
                    bar_format="{l_bar}{bar}| {n:.3f}/{total:.2f} s simulated [{elapsed}<{remaining}, {postfix}]",
                    file=sys.stderr, dynamic_ncols=True)

    def _finish(self, wall):
        groups = store.concatenate(store.chunk_files(self.out))
        prov = store.provenance(self.config, wall, {"sim_time_s": self.model.t, "steps": self.model.nstep})
        started = self.out / STARTED_FILE
        if started.exists():   # the commit the run started from; the one at the end if it differs
            st = json.loads(started.read_text())
            if st.get("git_commit") != prov["git_commit"] or st.get("git_dirty") != prov["git_dirty"]:
                prov["git_commit_at_end"], prov["git_dirty_at_end"] = prov["git_commit"], prov["git_dirty"]
            prov["git_commit"], prov["git_dirty"] = st.get("git_commit"), st.get("git_dirty")
            prov["started"] = st.get("started")
        attrs = {"config": self.config, "provenance": prov}
        if hasattr(self.model, "static_arrays"):   # time-independent arrays (e.g. the body's indices)
            groups["static"] = self.model.static_arrays()
        if hasattr(self.model, "metadata"):
            attrs["metadata"] = self.model.metadata()
        store.write_h5(self.out / store.RUN_FILE, groups, attrs)
        # the last checkpoint is the final state: kept (to compare or extend runs), chunks removed
        os.replace(self.out / store.CHECKPOINT_FILE, self.out / FINAL_STATE_FILE)
        shutil.rmtree(self.out / store.CHUNK_DIR, ignore_errors=True)
        return prov
