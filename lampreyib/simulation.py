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

Every file is checked when it is read (checkpoint and chunks carry a SHA-256 checksum), and a
run directory is never stuck: ``restart`` (``lampreyib run --restart``) discards the partial
output of a run that cannot be resumed (stopped before its first checkpoint, a damaged file)
and starts it again; it leaves a finished run alone unless ``discard_finished`` is given too.
A run whose model fails (a blow-up) records the cause in failed.json, keeping its last good
checkpoint; a write that fails (a full disk, a read-only folder) stops the run with the last
good checkpoint kept and no temporary file left.
"""
from __future__ import annotations

import glob
import json
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from . import store
from .errors import LampreyError, Terminated

FINAL_STATE_FILE = "final_state.npz"


def is_state_key(k):
    """Whether key `k` of a checkpoint or final-state file is part of the state that a resumed
    run must reproduce bit for bit: not the checksum, the wall-clock times, or the FFTW wisdom
    (the record of every FFT plan the process measured, other grid sizes included; the plans
    of the run's own grid come from it and are the same)."""
    return k != "checksum" and not k.startswith("runner__wall") and not k.endswith("fft_wisdom")
STARTED_FILE = "started.json"  #: the source commit a run started from
FAILED_FILE = store.FAILED_FILE
read_failure, failure_text = store.read_failure, store.failure_text
LOCK_FILE = ".lock"            #: held (flock) by the process that writes the run

_checksum = store.checksum     # the checkpoint's checksum: one over its flat mapping of arrays

#: the advice of every message about a run directory that cannot go on as it is
RESTART_ADVICE = "start it again with --restart (it discards the partial output)"


def steps_for(t_end, dt):
    """The number of steps of a run to ``t_end`` with step ``dt`` (t_end / dt, rounded); a
    LampreyError when that is not at least one step."""
    n = int(round(float(t_end) / float(dt)))
    if n < 1:
        raise LampreyError(f"t_end = {t_end:g} s is less than one time step (dt = {dt:g} s): nothing to run")
    return n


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
                           f"{RESTART_ADVICE}") from None
    if "checksum" not in d:
        raise LampreyError(f"checkpoint {path} has no checksum: not a lampreyib checkpoint; {RESTART_ADVICE}")
    want = str(d.pop("checksum"))
    if _checksum(d) != want:
        raise LampreyError(f"checkpoint {path} is corrupted (checksum mismatch); {RESTART_ADVICE}")
    model = {k[len("model__"):]: v for k, v in d.items() if k.startswith("model__")}
    runner = {k[len("runner__"):]: v for k, v in d.items() if k.startswith("runner__")}
    return model, runner


def dir_state(out_dir):
    """What a run directory holds: 'new' (nothing of a run), 'done' (run.h5), 'failed' (a
    blow-up recorded in failed.json), 'interrupted' (config.json and a checkpoint: resumable)
    or 'stuck' (partial output that cannot be resumed: no checkpoint yet, or no config.json;
    :func:`prepare_dir` with ``restart``)."""
    out = Path(out_dir)
    if (out / store.RUN_FILE).exists():
        return "done"
    has_cfg = (out / store.CONFIG_FILE).exists()
    if has_cfg and (out / FAILED_FILE).exists():
        return "failed"
    if has_cfg and (out / store.CHECKPOINT_FILE).exists():
        return "interrupted"
    if has_cfg or (out / store.CHECKPOINT_FILE).exists() or store.chunk_files(out):
        return "stuck"
    return "new"


def prepare_dir(out_dir, config, resume, restart=False, discard_finished=False):
    """Check the output directory before anything is computed (nothing is changed). Returns
    the Path.

    New run: the directory must be creatable and writable, and must not hold a run already.
    Resume: it must hold a resumable run of exactly this configuration. Restart: any run
    directory that does not hold a finished run (or one that does, with ``discard_finished``);
    :class:`Runner` discards its partial output when it starts."""
    out = Path(out_dir)
    cfg_path = out / store.CONFIG_FILE
    if resume and restart:
        raise LampreyError("--resume and --restart exclude each other: --resume continues a run, --restart "
                           "starts it again")
    if discard_finished and not restart:
        raise LampreyError("--discard-finished goes with --restart only")
    if out.exists() and not out.is_dir():
        raise LampreyError(f"output directory {out} is a file, not a folder; choose another --out")
    state = dir_state(out)
    if resume:
        if cfg_path.exists():
            old = store.read_config(cfg_path)
            if config is not None and store.config_hash(old) != store.config_hash(config):
                diff = sorted(_diff(old, config))[:4]
                raise LampreyError(f"--resume: {out} holds a run of a different configuration "
                                   f"(differs in {', '.join(diff)}); use another --out or the same configuration")
        if state == "done":
            raise LampreyError(f"{out} holds a finished run; nothing to resume")
        if not cfg_path.exists():
            more = f"; {RESTART_ADVICE}" if state == "stuck" else ""
            raise LampreyError(f"--resume: {out} holds no run to resume (no {store.CONFIG_FILE}){more}")
        if state == "failed":
            raise LampreyError(f"--resume: the run in {out} {failure_text(read_failure(out))}; resuming would "
                               f"repeat it (delete {out / FAILED_FILE} to try anyway); change the configuration "
                               f"and start it again with --restart")
        if state == "stuck":
            raise LampreyError(f"--resume: {out} has no checkpoint (the run stopped before its first one, or the "
                               f"checkpoint was removed); {RESTART_ADVICE}")
        _check_writable(out)
        return out
    if restart:
        if state == "done" and not discard_finished:
            raise LampreyError(f"{out} holds a finished run ({store.RUN_FILE}); --restart leaves finished runs "
                               f"alone: add --discard-finished to replace it, or choose another --out")
    elif state == "done":
        raise LampreyError(f"{out} already holds a run (finished); choose another --out, or replace it with "
                           f"--restart --discard-finished")
    elif state == "interrupted":
        raise LampreyError(f"{out} already holds a run (unfinished); pass --resume to continue it, --restart to "
                           f"start it again, or choose another --out")
    elif state == "failed":
        raise LampreyError(f"{out} already holds a run, which {failure_text(read_failure(out))}; pass --restart "
                           f"to start it again, or choose another --out")
    elif state == "stuck":
        raise LampreyError(f"{out} already holds a run stopped before its first checkpoint (or partial output "
                           f"without its checkpoint or configuration); pass --restart to start it again, or "
                           f"choose another --out")
    return _check_writable(out)


def _check_writable(out):
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_text("x")
        probe.unlink()
    except OSError as exc:
        raise LampreyError(f"cannot write to output directory {out}: {exc.strerror or exc}") from None
    return out


def discard_run_files(out_dir, finished=False):
    """Remove what a run writes in ``out_dir`` (its partial output: checkpoint, failed.json,
    started.json, chunks, left-over temporary files), and with ``finished`` the finished run too
    (run.h5, final_state.npz). The checkpoint goes first and config.json last, so that a restart
    killed half-way leaves a directory that cannot be taken for a resumable one and that
    --restart takes again. Other files are left alone."""
    out = Path(out_dir)

    def rm(paths):
        for p in paths:
            try:
                os.unlink(p)
            except FileNotFoundError:
                pass

    names = [store.CHECKPOINT_FILE, FAILED_FILE, STARTED_FILE]
    if finished:
        names = [store.RUN_FILE, FINAL_STATE_FILE] + names
    rm(out / n for n in names)
    rm(store.chunk_files(out) + store.stale_tmp_files(out / store.CHUNK_DIR) + store.stale_tmp_files(out))
    try:
        (out / store.CHUNK_DIR).rmdir()
    except OSError:   # absent, or holding files of someone else's
        pass
    rm([out / store.CONFIG_FILE])


def _diff(a, b, prefix=""):
    keys = set(a) | set(b) if isinstance(a, dict) and isinstance(b, dict) else set()
    if not keys:
        return [prefix.rstrip(".") or "(value)"] if a != b else []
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
                 stop_after_steps=None, report=None, report_every_s=60.0, restart=False, discard_finished=False):
        """progress: a tqdm bar of the simulated time on stderr. report: a callable given one line
        of text when the run starts or resumes, at the first checkpoint at least
        ``report_every_s`` seconds of wall time after the previous line, and when it ends
        (simulated time, steps/s, the wall time left): for runs whose output is a log, e.g. the
        cases of a sweep, where bars of several processes would mix. restart: discard the
        partial output in ``out_dir`` and start again (``discard_finished``: a finished run too;
        :func:`prepare_dir`)."""
        self.model = model
        self.config = config
        self.t_end = float(t_end)
        self.checkpoint_every = int(checkpoint_every)
        if self.checkpoint_every < 1:
            raise LampreyError("checkpoint interval must be at least one step")
        self.n_total = steps_for(self.t_end, model.dt)
        self.progress = progress
        self.stop_after_steps = stop_after_steps  # for tests: stop (as if killed) after this many steps
        self.out = prepare_dir(out_dir, config, resume, restart, discard_finished)
        self.resume = resume
        self.restart = restart
        self.discard_finished = discard_finished
        self._ck_t = None   # simulated time of the last checkpoint written
        self.prepared = False   # whether run() got past reading (or starting) the stored run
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
        try:
            self._flush()
            save_checkpoint(self.out / store.CHECKPOINT_FILE, self.model.state_dict(),
                            {"next_chunk": self.next_chunk, "nstep": self.model.nstep,
                             "wall_s": self.wall_before + wall, "config_hash": store.config_hash(self.config)})
        except OSError as exc:
            raise self._write_error(exc) from None
        self._ck_t = self.model.t

    def _write_error(self, exc):
        """A one-line LampreyError for a failed write (a full disk, a read-only folder)."""
        kept = (f"the last good checkpoint (t = {self._ck_t:.4f} s) is kept: free space (or make the folder "
                f"writable) and continue with --resume") if self._ck_t is not None else \
            f"no checkpoint was written: free space (or make the folder writable) and {RESTART_ADVICE}"
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        return LampreyError(f"cannot write the output of the run in {self.out}: {exc.strerror or exc}{where}; "
                            f"the run stopped at t = {self.model.t:.4f} s; {kept}")

    def _record_failure(self, exc):
        """failed.json: the model's error (a blow-up), when and where; the last checkpoint stays."""
        m = self.model
        rec = {"error": str(exc), "kind": type(exc).__name__, "t": float(m.t), "nstep": int(m.nstep),
               "checkpoint_t": self._ck_t, "written": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        try:
            store.write_json(self.out / FAILED_FILE, rec)
        except OSError:   # a full disk too: the error is raised all the same
            pass

    def _lock(self):
        """Hold an exclusive lock on the run directory while this process writes it: two
        processes on one run (a sweep started twice, a Dask task run again while its first
        worker still runs) would mix their output."""
        import fcntl

        fh = open(self.out / LOCK_FILE, "a")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise LampreyError(f"{self.out} is being written by another process (it holds {LOCK_FILE}); "
                               "wait for it to end, or stop it") from None
        return fh

    # -- the loop --------------------------------------------------------------------
    def run(self):
        """Run (or resume, or restart) to t_end; returns the provenance, or None where
        ``stop_after_steps`` stopped it. SIGTERM, in the main thread, stops the run at the end
        of the step it is in, with a checkpoint written there (:class:`lampreyib.errors.Terminated`);
        a second SIGTERM ends the process at once."""
        import signal
        import threading

        self.out.mkdir(parents=True, exist_ok=True)
        lock = self._lock()
        self._terminate = False
        old = None
        if threading.current_thread() is threading.main_thread():
            def on_term(signum, frame):
                self._terminate = True
                signal.signal(signal.SIGTERM, signal.SIG_DFL)

            old = signal.signal(signal.SIGTERM, on_term)
        try:
            return self._run()
        finally:
            if old is not None:
                signal.signal(signal.SIGTERM, old)
            lock.close()

    def _run(self):
        m = self.model
        cfg_path = self.out / store.CONFIG_FILE
        # what an earlier process killed inside a write left (a write in progress is this process's)
        for f in store.stale_tmp_files(self.out) + store.stale_tmp_files(self.out / store.CHUNK_DIR) + \
                [p for p in glob.glob(str(self.out / ".write-test-*")) if not p.endswith(f"-{os.getpid()}")]:
            os.unlink(f)
        if self.resume:
            # prepare_dir is checked again: the directory may have changed since the Runner was made
            prepare_dir(self.out, self.config, True)
            ck = self.out / store.CHECKPOINT_FILE
            state, rs = load_checkpoint(ck)
            if str(rs["config_hash"]) != store.config_hash(self.config):
                raise LampreyError(f"checkpoint in {self.out} belongs to a different configuration; {RESTART_ADVICE}")
            try:
                m.load_state(state)
            except (KeyError, ValueError, TypeError, IndexError) as exc:   # LampreyError is a ValueError too
                if isinstance(exc, LampreyError):
                    raise
                raise LampreyError(f"checkpoint {ck} does not fit this model ({type(exc).__name__}: {exc}; written "
                                   f"by another version of lampreyib?); {RESTART_ADVICE}") from None
            self.next_chunk = int(rs["next_chunk"])
            self.wall_before = float(rs["wall_s"])
            self._ck_t = m.t
            have = {int(Path(f).stem): f for f in store.chunk_files(self.out)}
            for i, f in have.items():  # chunks written after the checkpoint are stale
                if i >= self.next_chunk:
                    os.unlink(f)
            missing = [i for i in range(self.next_chunk) if i not in have]
            if missing:
                raise LampreyError(f"chunk {store.chunk_path(self.out, missing[0])} of the run in {self.out} is "
                                   f"missing ({len(missing)} of {self.next_chunk}); {store.CHUNK_ADVICE}")
            for i in range(self.next_chunk):   # the output so far is checked now, not at the end
                store.read_h5(have[i], store.CHUNK_ADVICE)
        else:
            if self.restart:
                discard_run_files(self.out, finished=self.discard_finished)
            try:
                def w(tmp):
                    Path(tmp).write_text(json.dumps(self.config, indent=1, sort_keys=True))
                store.atomic_write(cfg_path, w)
                # the source the run starts from (provenance names it, not the tree at the end)
                commit, dirty = store.git_commit(paths=["lampreyib", "ext", "setup.py"])

                def ws(tmp):
                    Path(tmp).write_text(json.dumps({"git_commit": commit, "git_dirty": dirty,
                                                     "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}))
                store.atomic_write(self.out / STARTED_FILE, ws)
            except OSError as exc:
                raise self._write_error(exc) from None
            self._sample()  # the initial frame
            self._checkpoint(0.0)
        self.prepared = True
        bar = self._bar()
        t0 = time.perf_counter()
        steps_this_session = 0
        if self.report is not None:
            self.report(f"{'resumed at' if self.resume else 'started,'} t = {m.t:.3f} of {self.t_end:g} s "
                        f"({self.n_total} steps of {m.dt:g} s) in {self.out}")
        last_report = t0
        try:
            while m.nstep < self.n_total:
                try:
                    m.step()
                except LampreyError as exc:   # the model failed (a blow-up): recorded, the checkpoint kept
                    self._record_failure(exc)
                    kept = f"; the last checkpoint (t = {self._ck_t:.4f} s) is kept" if self._ck_t is not None else ""
                    exc.args = (f"{exc} (recorded in {self.out / FAILED_FILE}{kept})",) + exc.args[1:]
                    raise
                steps_this_session += 1
                self._sample()
                if m.nstep % self.checkpoint_every == 0 or m.nstep == self.n_total:
                    now = time.perf_counter()
                    self._checkpoint(now - t0)
                    if self.report is not None and now - last_report >= self.report_every_s \
                            and m.nstep < self.n_total:
                        last_report = now
                        self.report(self._report_line(steps_this_session, now - t0))
                if self._terminate and m.nstep < self.n_total:
                    if m.nstep % self.checkpoint_every:
                        self._checkpoint(time.perf_counter() - t0)
                    raise Terminated(f"terminated (SIGTERM) at t = {m.t:.4f} s; a checkpoint was written there: "
                                     "continue the run with --resume")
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
        try:
            return self._write_final(wall)
        except OSError as exc:
            raise self._write_error(exc) from None

    def _write_final(self, wall):
        groups = store.concatenate(store.chunk_files(self.out))
        prov = store.provenance(self.config, wall, {"sim_time_s": self.model.t, "steps": self.model.nstep})
        started = self.out / STARTED_FILE
        try:   # the commit the run started from; the one at the end if it differs
            st = json.loads(started.read_text())
            if not isinstance(st, dict):
                raise ValueError(started)
        except (OSError, ValueError):   # absent or unreadable: the commit at the end only
            st = None
        if st is not None:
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
