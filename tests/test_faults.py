"""Runs, stores and sweeps under faults and bad input: nothing lost at the edges.

Each test injects one fault (a compact into the runs themselves, a run stopped before its first
checkpoint, a flipped byte in a chunk or the final record, a full or read-only disk, a blow-up,
a scheduler that is not one, a worker killed mid-case, SIGKILLs at random moments) or one bad
input, and asserts the error (one line, exit status 2 from the command line) and that no data
was lost: the stored files are unchanged, the last good checkpoint is kept, no temporary file is
left, and the run can always go on (--resume) or start again (--restart) to the result of an
uninterrupted run."""
import errno
import fcntl
import io
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from lampreyib import simulation as sim
from lampreyib import store
from lampreyib import sweep as sw
from lampreyib.config import profile
from lampreyib.errors import LampreyError
from lampreyib.ibsolver import BlowUp
from lampreyib.run_cli import check_resources, dumps, json_safe, memory_estimate
from lampreyib.swimmer import Swimmer

from test_simulation import CFG, Membrane, final

PY = [sys.executable, "-m", "lampreyib"]


def cli(*args, cwd=None, timeout=300):
    return subprocess.run(PY + [str(a) for a in args], capture_output=True, text=True, timeout=timeout, cwd=cwd)


class Result:
    def __init__(self, returncode, stdout, stderr):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


def cli_here(capsys, *args):
    """`lampreyib ARGS` run in this process (lampreyib.cli.main; a traceback would be an exception
    here): its exit status and output, like :func:`cli`'s."""
    from lampreyib.cli import main

    capsys.readouterr()
    try:
        rc = main([str(a) for a in args])
    except SystemExit as exc:   # argparse
        rc = exc.code
    out, err = capsys.readouterr()
    return Result(rc, out, err)


def one_line_error(r, word):
    """The command failed with exit status 2 and one line on stderr naming ``word``, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stderr[-2000:])
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert word in lines[0], lines[0]
    return lines[0]


def runner(out, cfg=CFG, model=None, **kw):
    m = model or Membrane(cfg)
    return sim.Runner(m, cfg, out, cfg["t_end"], cfg["checkpoint_every"], progress=False, **kw)


def files_of(d):
    """{relative path: bytes} of every file under d (the lock file aside)."""
    d = Path(d)
    return {str(p.relative_to(d)): p.read_bytes() for p in sorted(d.rglob("*"))
            if p.is_file() and p.name != sim.LOCK_FILE}


def no_tmp_files(d):
    return [p for p in Path(d).rglob(".*.tmp*")] == []


def same_record(a, b):
    """Two finished runs hold the same output, frame for frame, and end in the same state."""
    ra, rb = store.Run(a), store.Run(b)
    assert set(ra.groups) == set(rb.groups)
    for g in ra.groups:
        assert set(ra[g]) == set(rb[g]), g
        for k in ra[g]:
            assert np.array_equal(ra[g][k], rb[g][k]), (g, k)
    fa, fb = final(Path(a)), final(Path(b))
    for k in fa:
        if sim.is_state_key(k):
            assert np.array_equal(fa[k], fb[k]), k


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run of the membrane (CFG): what every recovered run must reproduce."""
    d = tmp_path_factory.mktemp("ref") / "run"
    runner(d).run()
    return d


def quick(code="000S", t_end=0.02):
    cfg = profile("quick", code)
    cfg.t_end = t_end
    cfg.output.checkpoint_s = 0.01
    return cfg


@pytest.fixture(scope="module")
def swimmer_runs(tmp_path_factory):
    """A runs root with one finished (tiny) quick run of 000S, as `lampreyib sweep` writes it."""
    root = tmp_path_factory.mktemp("runs")
    cfg = quick()
    sim.Runner(Swimmer(cfg), cfg.to_dict(), root / "000S", cfg.t_end, 40, progress=False).run()
    return root


# -- 1. compact and atomic writes -------------------------------------------------------------------
@pytest.mark.parametrize("where", ["same", "inside", "dot-inside"])
def test_compact_into_the_runs_root_is_refused(swimmer_runs, capsys, where):
    """`lampreyib compact RUNS OUT` with OUT the runs root or a folder inside it would replace each
    full run.h5 with its compact form: refused in one line, every file unchanged."""
    before = files_of(swimmer_runs)
    out = {"same": swimmer_runs, "inside": swimmer_runs / "compact", "dot-inside": swimmer_runs / "000S" / ".."}[where]
    args = ("compact", swimmer_runs, out)   # one case through a process of its own, as a user runs it
    one_line_error(cli(*args) if where == "same" else cli_here(capsys, *args), "would replace the full runs")
    assert files_of(swimmer_runs) == before
    assert not (swimmer_runs / "compact").exists()


def test_compact_library_refuses_the_runs_own_folder(swimmer_runs, tmp_path):
    run_dir = swimmer_runs / "000S"
    before = files_of(run_dir)
    with pytest.raises(LampreyError, match="the run's own folder"):
        store.compact(run_dir, run_dir)
    link = tmp_path / "link"          # the same folder under another name
    link.symlink_to(run_dir)
    with pytest.raises(LampreyError, match="the run's own folder"):
        store.compact(run_dir, link)
    assert files_of(run_dir) == before
    # elsewhere it works, and the compact record's checksum is verified when read
    p = store.compact(run_dir, tmp_path / "c")
    with h5py.File(p) as f:
        assert "checksum" in f.attrs
    assert store.Run(tmp_path / "c").finished


def test_compact_into_a_file_refused(swimmer_runs, tmp_path, capsys):
    f = tmp_path / "f"
    f.write_text("x")
    one_line_error(cli_here(capsys, "compact", swimmer_runs, f), "is a file, not a folder")
    assert f.read_text() == "x"


@pytest.mark.parametrize("fail", ["oserror", "enospc-partial"])
def test_atomic_write_failure_leaves_the_old_file_and_no_temporary(tmp_path, fail):
    p = tmp_path / "data.bin"
    p.write_bytes(b"old")

    def writer(tmp):
        Path(tmp).write_bytes(b"partial new")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp)) if fail == "enospc-partial" else \
            OSError(errno.EIO, "I/O error")

    with pytest.raises(OSError):
        store.atomic_write(p, writer)
    assert p.read_bytes() == b"old" and os.listdir(tmp_path) == ["data.bin"]


# -- 2. dead ends: --restart ------------------------------------------------------------------------
def test_run_stopped_before_its_first_checkpoint_restarts(tmp_path, reference):
    """config.json without a checkpoint (killed before the first one): a plain run and --resume
    both refuse, naming --restart; --restart runs it to the uninterrupted result."""
    out = tmp_path / "s"
    out.mkdir()
    (out / store.CONFIG_FILE).write_text(json.dumps(CFG))
    assert sim.dir_state(out) == "stuck"
    with pytest.raises(LampreyError, match="--restart"):
        runner(out)
    with pytest.raises(LampreyError, match="no checkpoint.*--restart"):
        runner(out, resume=True)
    runner(out, restart=True).run()
    same_record(reference, out)


def test_removed_checkpoint_with_chunks_restarts_without_stale_frames(tmp_path, reference):
    """The checkpoint removed (as a damaged one used to be) after some chunks: --restart discards
    the stale chunks too, so the record has every frame once."""
    out = tmp_path / "r"
    runner(out, stop_after_steps=45).run()
    assert len(store.chunk_files(out)) >= 5
    os.unlink(out / store.CHECKPOINT_FILE)
    with pytest.raises(LampreyError, match="--restart"):
        runner(out, resume=True)
    runner(out, restart=True).run()
    same_record(reference, out)


def test_restart_leaves_a_finished_run_alone_unless_asked(tmp_path, reference):
    out = tmp_path / "f"
    runner(out).run()
    (out / "notes.txt").write_text("mine")
    before = files_of(out)
    with pytest.raises(LampreyError, match="--discard-finished"):
        runner(out, restart=True)
    with pytest.raises(LampreyError, match="already holds a run.*--restart --discard-finished"):
        runner(out)
    assert files_of(out) == before
    runner(out, restart=True, discard_finished=True).run()
    same_record(reference, out)
    assert (out / "notes.txt").read_text() == "mine"     # files that are not the run's are kept


def test_restart_and_resume_exclude_each_other(tmp_path):
    with pytest.raises(LampreyError, match="exclude each other"):
        runner(tmp_path / "x", resume=True, restart=True)
    with pytest.raises(LampreyError, match="with --restart only"):
        runner(tmp_path / "x", discard_finished=True)
    assert not (tmp_path / "x").exists()


def test_cli_dead_end_and_restart(tmp_path, capsys):
    """Through the command line (lampreyib.cli.main, in this process): the messages name --restart,
    which then runs the case."""
    out = tmp_path / "k"
    out.mkdir()
    cfg = profile("quick", "000S")
    cfg.t_end = 0.01
    (out / store.CONFIG_FILE).write_text(cfg.to_json())
    args = ("run", "000S", "--t-end", "0.01", "--no-progress", "--out", out)
    one_line_error(cli_here(capsys, *args), "--restart")
    one_line_error(cli_here(capsys, *args, "--resume"), "--restart")
    r = cli_here(capsys, *args, "--restart")
    assert r.returncode == 0, r.stderr
    assert store.Run(out).finished
    before = (out / store.RUN_FILE).read_bytes()
    one_line_error(cli_here(capsys, *args, "--restart"), "--discard-finished")
    assert (out / store.RUN_FILE).read_bytes() == before


def test_sweep_restarts_a_case_stopped_before_its_first_checkpoint(tmp_path):
    """A sweep case left with config.json and no checkpoint used to fail on every try: it is
    restarted, and ends where an uninterrupted run ends."""
    cfg = quick()
    out = tmp_path / "sw"
    (out / "000S").mkdir(parents=True)
    (out / "000S" / store.CONFIG_FILE).write_text(cfg.to_json())
    (out / "000S" / store.CHUNK_DIR).mkdir()
    (out / "000S" / store.CHUNK_DIR / "00007.h5").write_bytes(b"stale")   # a stale chunk, discarded
    log = io.StringIO()
    res = sw.sweep(["000S"], "quick", out, workers=1, config=cfg.to_dict(), progress=False, log=log)
    assert res[0]["status"] == "restarted and finished", res
    assert "1 stuck" in log.getvalue()
    sim.Runner(Swimmer(cfg), cfg.to_dict(), tmp_path / "ref", cfg.t_end, 40, progress=False).run()
    same_record(tmp_path / "ref", out / "000S")


# -- 3. checksums of chunks and of the final record -------------------------------------------------
def flip_in_dataset(path, dataset, back=1):
    """Flip one byte inside the stored values of an uncompressed dataset (its file offset from HDF5)."""
    with h5py.File(path, "r") as f:
        d = f[dataset]
        off, n = d.id.get_offset(), d.id.get_storage_size()
    assert off is not None and n > back
    data = bytearray(Path(path).read_bytes())
    data[off + n - back] ^= 0x01
    Path(path).write_bytes(bytes(data))


def test_flipped_byte_in_a_chunk_is_named_when_resuming(tmp_path):
    out = tmp_path / "c"
    runner(out, stop_after_steps=45).run()
    bad = store.chunk_files(out)[2]
    good = Path(bad).read_bytes()
    flip_in_dataset(bad, "nodes/t")                    # a value of the frame times: readable, but wrong
    ck = (out / store.CHECKPOINT_FILE).read_bytes()
    with pytest.raises(LampreyError, match=f"{Path(bad).name} is corrupted \\(checksum mismatch\\).*--restart"):
        runner(out, resume=True).run()
    with pytest.raises(LampreyError, match="checksum mismatch"):
        store.Run(out)                                 # and when reading the unfinished run
    assert (out / store.CHECKPOINT_FILE).read_bytes() == ck       # nothing else was touched
    Path(bad).write_bytes(good)
    runner(out, resume=True).run()                     # the intact chunk resumes


def test_truncated_or_missing_chunk_is_named(tmp_path):
    out = tmp_path / "t"
    runner(out, stop_after_steps=45).run()
    files = store.chunk_files(out)
    good = Path(files[1]).read_bytes()
    Path(files[1]).write_bytes(good[: len(good) // 2])
    with pytest.raises(LampreyError, match=f"{Path(files[1]).name} is corrupted and cannot be read.*--restart"):
        runner(out, resume=True).run()
    os.unlink(files[1])
    with pytest.raises(LampreyError, match=f"{Path(files[1]).name} of the run .* is missing.*--restart"):
        runner(out, resume=True).run()


def test_flipped_byte_in_the_final_record_is_named(tmp_path, capsys):
    out = tmp_path / "f"
    runner(out).run()
    flip_in_dataset(out / store.RUN_FILE, "nodes/t")
    with pytest.raises(LampreyError, match="run.h5 is corrupted \\(checksum mismatch\\).*restore it"):
        store.Run(out)
    r = cli_here(capsys, "analyze", out, "--json")
    one_line_error(r, "checksum mismatch")


def test_records_without_a_checksum_still_read(tmp_path):
    """Files written before the checksum existed (every stored run of figures/data) read unchecked."""
    p = tmp_path / "old.h5"
    with h5py.File(p, "w") as f:
        f["g/x"] = np.arange(3.0)
        f.attrs["config"] = "{}"
    g, attrs = store.read_h5(p)
    assert np.array_equal(g["g"]["x"], np.arange(3.0)) and "checksum" not in attrs


def test_checkpoint_of_another_model_version_is_one_line(tmp_path):
    """A checkpoint whose state lacks an entry the model needs (written by another version)."""
    out = tmp_path / "v"
    runner(out, stop_after_steps=10).run()
    model, rs = sim.load_checkpoint(out / store.CHECKPOINT_FILE)
    model.pop(sorted(model)[0])
    sim.save_checkpoint(out / store.CHECKPOINT_FILE, model, rs)
    with pytest.raises(LampreyError, match="does not fit this model.*--restart"):
        runner(out, resume=True).run()


def test_checkpoint_damage_message_names_restart(tmp_path):
    out = tmp_path / "k"
    runner(out, stop_after_steps=10).run()
    ck = out / store.CHECKPOINT_FILE
    ck.write_bytes(ck.read_bytes()[:100])
    with pytest.raises(LampreyError, match="corrupted.*--restart"):
        runner(out, resume=True).run()


# -- 4. a blow-up is recorded and reported as one --------------------------------------------------
class Exploding(Membrane):
    """The membrane, blowing up at a given step."""

    def __init__(self, cfg, at):
        super().__init__(cfg)
        self.at = at

    def step(self):
        if self.nstep == self.at:
            raise BlowUp(f"blow-up at t = {self.t:.6g} s (step {self.nstep}): CFL number 9 above the limit 1",
                         t=self.t, step=self.nstep)
        super().step()


def test_blow_up_is_recorded_with_its_cause(tmp_path, capsys):
    out = tmp_path / "cases" / "000S"
    with pytest.raises(BlowUp, match="CFL number.*recorded in .*failed.json.*last checkpoint"):
        runner(out, model=Exploding(CFG, 30)).run()
    rec = sim.read_failure(out)
    assert rec["nstep"] == 30 and "CFL number" in rec["error"] and rec["checkpoint_t"] == pytest.approx(28 * 2e-3)
    sim.load_checkpoint(out / store.CHECKPOINT_FILE)          # the last good checkpoint is kept
    assert sim.dir_state(out) == "failed" and sw.case_state(out.parent, "000S") == "failed"
    with pytest.raises(LampreyError, match="blew up: blow-up at t = 0.06 s \\(step 30\\): CFL number.*--restart"):
        runner(out, resume=True)
    with pytest.raises(LampreyError, match="blew up.*--restart"):
        runner(out)
    from lampreyib.analysis import analyze

    with pytest.raises(LampreyError, match="the run blew up: blow-up at t = 0.06 s .*CFL number"):
        analyze(out)
    assert store.Run(out).failure["nstep"] == 30        # the output before the blow-up stays readable
    assert store.failure_text({"error": "the structure forces are not finite", "t": 0.5}) == \
        "blew up at t = 0.5 s: the structure forces are not finite"
    # sweep --status says so, with the cause, not "unfinished"
    from types import SimpleNamespace

    assert sw.main(SimpleNamespace(status=True, codes=["000S"], out=str(out.parent), profile="quick")) == 0
    text = capsys.readouterr().out
    assert "000S  blown up" in text and "CFL number" in text and "unfinished" not in text


def test_sweep_reports_a_blown_up_case_and_restarts_it_when_asked(tmp_path):
    """A case whose run blew up is reported as failed with the recorded cause and not run again
    (it would blow up again); --restart-failed starts it again (here with a sound configuration)."""
    out = tmp_path / "b"
    bad = quick("000S")
    bad.numerics.max_cfl = 1e-20     # any flow at all exceeds it: a blow-up in the first steps
    res = sw.sweep(["000S"], "quick", out, workers=1, config=bad.to_dict(), progress=False, log=io.StringIO())
    assert res[0]["status"].startswith("failed: blow-up at t") and "CFL" in res[0]["status"], res
    assert sw.case_state(out, "000S") == "failed"
    again = sw.sweep(["000S"], "quick", out, workers=1, config=bad.to_dict(), progress=False, log=io.StringIO())
    assert again[0]["status"].startswith("failed: blew up") and "--restart-failed" in again[0]["status"]
    assert again[0]["wall_s"] == 0.0
    good = quick("000S")
    fixed = sw.sweep(["000S"], "quick", out, workers=1, config=good.to_dict(), progress=False, log=io.StringIO(),
                     restart_failed=True)
    assert fixed[0]["status"] == "restarted and finished" and sw.case_state(out, "000S") == "done"
    assert not (out / "000S" / sim.FAILED_FILE).exists()


def test_sweep_restart_failed_takes_a_case_of_another_configuration(tmp_path):
    cfg = quick("000S")
    out = tmp_path / "m"
    sim.Runner(Swimmer(cfg), cfg.to_dict(), out / "000S", cfg.t_end, 40, progress=False, stop_after_steps=50).run()
    other = quick("000S")
    other.numerics.max_strain = 0.8
    res = sw.sweep(["000S"], "quick", out, workers=1, config=other.to_dict(), progress=False, log=io.StringIO())
    assert res[0]["status"].startswith("failed: --resume") and "different configuration" in res[0]["status"]
    assert "--restart-failed" in res[0]["status"] and sw.case_state(out, "000S") == "interrupted"
    res = sw.sweep(["000S"], "quick", out, workers=1, config=other.to_dict(), progress=False, log=io.StringIO(),
                   restart_failed=True)
    assert res[0]["status"] == "restarted and finished"
    assert store.Run(out / "000S").config["numerics"]["max_strain"] == 0.8


# -- 5. a full disk, a read-only folder ------------------------------------------------------------
def full_disk_after(monkeypatch, n_ok, err=errno.ENOSPC, only=None):
    """store.atomic_write fails like a full disk (a partial temporary file, then OSError) from the
    (n_ok + 1)-th write on (of files named ``only``, if given)."""
    real = store.atomic_write
    count = {"n": 0}

    def atomic_write(path, writer):
        if only is None or Path(path).name.endswith(only):
            count["n"] += 1
            if count["n"] > n_ok:
                def broken(tmp):
                    Path(tmp).write_bytes(b"\0" * 100)
                    raise OSError(err, os.strerror(err), str(tmp))

                return real(path, broken)
        return real(path, writer)

    monkeypatch.setattr(store, "atomic_write", atomic_write)


@pytest.mark.parametrize("what,n_ok,only", [("chunk", 3, ".h5"), ("checkpoint", 3, ".npz"), ("final record", 0, "run.h5"),
                                             ("configuration", 0, "config.json")])
def test_full_disk_stops_cleanly_and_resumes(tmp_path, monkeypatch, reference, what, n_ok, only):
    """ENOSPC while writing a chunk, a checkpoint, run.h5 or config.json: a one-line error naming
    it, the last good checkpoint kept (it resumes to the uninterrupted result), no temporary file."""
    out = tmp_path / "d"
    full_disk_after(monkeypatch, n_ok, only=only)
    with pytest.raises(LampreyError, match="No space left on device") as e:
        runner(out).run()
    assert no_tmp_files(out)
    monkeypatch.undo()
    if what == "configuration":
        assert "--restart" in str(e.value)
        runner(out, restart=True).run()
    else:
        assert "last good checkpoint" in str(e.value) and "--resume" in str(e.value)
        sim.load_checkpoint(out / store.CHECKPOINT_FILE)
        runner(out, resume=True).run()
    same_record(reference, out)


def test_full_disk_in_compact_is_one_line_and_keeps_the_old_record(swimmer_runs, tmp_path, monkeypatch, capsys):
    out = tmp_path / "c"
    (out / "000S").mkdir(parents=True)
    (out / "000S" / store.RUN_FILE).write_bytes(b"an older compact record")
    before = files_of(swimmer_runs)
    full_disk_after(monkeypatch, 0)
    one_line_error(cli_here(capsys, "compact", swimmer_runs, out), "No space left on device")
    assert (out / "000S" / store.RUN_FILE).read_bytes() == b"an older compact record" and no_tmp_files(out)
    assert files_of(swimmer_runs) == before


def test_read_only_output_stops_cleanly(tmp_path, monkeypatch, reference):
    out = tmp_path / "ro"
    full_disk_after(monkeypatch, 4, err=errno.EROFS)
    with pytest.raises(LampreyError, match="Read-only file system.*--resume"):
        runner(out).run()
    assert no_tmp_files(out)
    monkeypatch.undo()
    runner(out, resume=True).run()
    same_record(reference, out)


@pytest.fixture
def small_tmpfs(tmp_path):
    """A 1 MiB tmpfs (where this user may mount one)."""
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_really_full_filesystem(small_tmpfs, reference):
    """The membrane's output (1.7 MB at its peak: chunks, checkpoint, run.h5) on a 1 MiB filesystem: a one-line
    error, no temporary file; with the space back (a larger filesystem: the files moved), it
    resumes to the uninterrupted result."""
    out = small_tmpfs / "run"
    cfg = dict(CFG, t_end=1.0)
    ref = reference.parent / "ref_1s"
    if not ref.exists():
        runner(ref, cfg).run()
    with pytest.raises(LampreyError, match="No space left on device.*last good checkpoint.*--resume"):
        runner(out, cfg).run()
    assert no_tmp_files(out)
    sim.load_checkpoint(out / store.CHECKPOINT_FILE)
    moved = reference.parent / "moved"
    subprocess.run(["cp", "-a", str(out), str(moved)], check=True)
    runner(moved, cfg, resume=True).run()
    same_record(ref, moved)


def test_read_only_remount(small_tmpfs, reference, capsys):
    out = small_tmpfs / "run"
    runner(out, stop_after_steps=45).run()
    before = files_of(out)
    if subprocess.run(["mount", "-o", "remount,ro", str(small_tmpfs)], capture_output=True).returncode != 0:
        pytest.skip("cannot remount read-only")
    try:
        with pytest.raises(LampreyError, match="[Rr]ead-only"):
            runner(out, resume=True).run()
        r = cli_here(capsys, "run", "000S", "--t-end", "0.01", "--out", small_tmpfs / "new")
        one_line_error(r, "Read-only")
    finally:
        subprocess.run(["mount", "-o", "remount,rw", str(small_tmpfs)], capture_output=True)
    assert files_of(out) == before
    runner(out, resume=True).run()
    same_record(reference, out)


# -- 6. two processes on one run, and what a killed one leaves ----------------------------------
def test_a_run_being_written_is_refused(tmp_path):
    out = tmp_path / "l"
    runner(out, stop_after_steps=10).run()
    with open(out / sim.LOCK_FILE, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)     # another process's lock
        before = files_of(out)
        with pytest.raises(LampreyError, match="being written by another process"):
            runner(out, resume=True).run()
        assert files_of(out) == before
    runner(out, resume=True).run()


def test_temporary_files_of_a_killed_writer_are_removed_on_resume(tmp_path, reference):
    out = tmp_path / "t"
    runner(out, stop_after_steps=45).run()
    for p in (out / ".checkpoint.npz.tmp99999", out / store.CHUNK_DIR / ".00009.h5.tmp99999",
              out / ".write-test-99999"):
        p.write_bytes(b"half")
    runner(out, resume=True).run()
    assert no_tmp_files(out) and not (out / ".write-test-99999").exists()
    same_record(reference, out)


# -- 7. up-front checks: memory, time step -----------------------------------------------------------
def test_memory_estimate_is_checked_before_allocation(tmp_path, capsys):
    cfg = quick()
    need, what = memory_estimate(cfg)
    assert "192 × 80" in what
    with pytest.raises(LampreyError, match=r"needs about [0-9.]+ GB of memory .* more than the 0.001 GB available"):
        check_resources(cfg, available=1e6)
    assert check_resources(cfg, available=1e12) == need
    huge = profile("quick", "000S")
    huge.fluid.nx = 200000
    path = tmp_path / "huge.json"
    path.write_text(huge.to_json())
    t = time.perf_counter()
    line = one_line_error(cli_here(capsys, "run", "000S", "--config", path, "--out", tmp_path / "h"), "GB of memory")
    assert "grid 200000 × 80000" in line and time.perf_counter() - t < 30
    assert not (tmp_path / "h").exists()


def test_memory_estimate_covers_what_the_solver_allocates():
    """The estimate (less the interpreter's share) is at least what the swimmer allocates at its
    peak on a larger grid, and not more than three times as much."""
    import tracemalloc

    cfg = quick()
    cfg.fluid.nx = 1024
    tracemalloc.start()
    try:
        s = Swimmer(cfg, check_dt=False)
        for _ in range(2):
            s.step()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    need = memory_estimate(cfg)[0] - 150e6
    assert peak <= need <= 3 * peak, (peak, need)


def test_t_end_below_one_step_is_refused(tmp_path, capsys):
    with pytest.raises(LampreyError, match="less than one time step"):
        runner(tmp_path / "z", dict(CFG, t_end=1e-4))
    one_line_error(cli_here(capsys, "run", "000S", "--t-end", "1e-6", "--out", tmp_path / "z"), "less than one time step")
    assert not (tmp_path / "z").exists()


# -- 8. one-line errors for bad input ---------------------------------------------------------------
def _config_file(tmp_path, name, **changes):
    d = profile("quick", "000S").to_dict()
    for k, v in changes.items():
        sec, _, key = k.rpartition("__")
        (d[sec] if sec else d)[key] = v
    p = tmp_path / name
    p.write_text(json.dumps(d))
    return p


BAD_INPUTS = [
    ("non-UTF-8 config", lambda t: ["run", "000S", "--config", _bytes(t / "b.json", b"\xff\xfe{}"), "--out", t / "o"],
     "not UTF-8"),
    ("config is a folder", lambda t: ["run", "000S", "--config", t, "--out", t / "o"], "is a folder"),
    ("unknown profile in config", lambda t: ["run", "000S", "--config", _config_file(t, "p.json", profile="bogus"),
                                             "--out", t / "o"], "profile = 'bogus'"),
    ("negative seed", lambda t: ["run", "000S", "--config", _config_file(t, "s.json", numerics__perturb_seed=-1),
                                 "--out", t / "o"], "perturb_seed"),
    ("seed beyond int64", lambda t: ["run", "000S", "--config", _config_file(t, "s.json", numerics__perturb_seed=2 ** 70),
                                     "--out", t / "o"], "perturb_seed"),
    ("fractional seed", lambda t: ["run", "000S", "--config", _config_file(t, "s.json", numerics__perturb_seed=1.5),
                                   "--out", t / "o"], "perturb_seed"),
    ("--out is a file", lambda t: ["run", "000S", "--t-end", "0.01", "--out", _bytes(t / "f", b"x")], "is a file"),
    ("--out below a file", lambda t: ["run", "000S", "--t-end", "0.01", "--out", _bytes(t / "f", b"x") / "sub"],
     "cannot write"),
    ("--resume with a corrupt config.json", lambda t: ["run", "000S", "--resume", "--out", _stored(t, b"{corrupt")],
     "config.json is corrupted"),
    ("--resume with a non-UTF-8 config.json", lambda t: ["run", "000S", "--resume", "--out", _stored(t, b"\xff\xff")],
     "config.json is corrupted"),
    ("--resume where nothing is", lambda t: ["run", "000S", "--resume", "--out", t / "none"], "holds no run"),
    ("--resume and --restart", lambda t: ["run", "000S", "--resume", "--restart", "--out", t / "o"], "exclude each other"),
    ("--discard-finished alone", lambda t: ["run", "000S", "--discard-finished", "--out", t / "o"], "with --restart only"),
    ("t_end below one step", lambda t: ["run", "000S", "--t-end", "1e-7", "--out", t / "o"], "less than one time step"),
    ("analyze --omega nan", lambda t: ["analyze", t, "--omega", "nan", "--json"], "--omega nan"),
    ("analyze --omega inf", lambda t: ["analyze", t, "--omega", "inf"], "--omega inf"),
    ("analyze --omega negative", lambda t: ["analyze", t, "--omega", "-0.2"], "--omega -0.2"),
    ("analyze --omega above 1", lambda t: ["analyze", t, "--omega", "1.5"], "[0, 1]"),
    ("analyze a file", lambda t: ["analyze", _bytes(t / "f", b"x")], "not a run directory"),
    ("muscle energetics --omega above 1", lambda t: ["muscle", "energetics", "--omega", "0.2", "2"], "--omega 2.0"),
    ("muscle energetics --omega nan", lambda t: ["muscle", "energetics", "--omega", "nan"], "--omega nan"),
    ("sweep --t-end below one step", lambda t: ["sweep", "--codes", "000S", "--t-end", "1e-7", "--out", t / "o"],
     "less than one time step"),
    ("muscle fit --seed negative", lambda t: ["muscle", "fit", "--seed", "-1"], "--seed -1"),
    ("muscle fit --seed huge", lambda t: ["muscle", "fit", "--seed", str(2 ** 64)], "--seed"),
    ("muscle fig4 --out unknown suffix", lambda t: ["muscle", "fig4", "--out", t / "fig.xyz"], "unknown figure format"),
    ("sweep --out is a file", lambda t: ["sweep", "--codes", "000S", "--out", _bytes(t / "f", b"x")], "is a file"),
    ("sweep --status --out is a file", lambda t: ["sweep", "--status", "--out", _bytes(t / "f", b"x")], "is a file"),
    ("sweep --scheduler-timeout nan", lambda t: ["sweep", "--codes", "000S", "--out", t / "o", "--scheduler",
                                                 "tcp://127.0.0.1:1", "--scheduler-timeout", "nan"], "scheduler_timeout"),
    ("sweep --scheduler malformed", lambda t: ["sweep", "--codes", "000S", "--out", t / "o", "--scheduler",
                                               "nonsense://x"], "no Dask scheduler answered"),
    ("compact a file", lambda t: ["compact", _bytes(t / "f", b"x"), t / "o"], "not a folder of runs"),
    ("run --out empty", lambda t: ["run", "000S", "--out", ""], "--out is empty"),
    ("run --config empty", lambda t: ["run", "000S", "--config", "", "--out", t / "o"], "--config is empty"),
    ("sweep --scheduler empty", lambda t: ["sweep", "--codes", "000S", "--scheduler", "", "--out", t / "o"],
     "--scheduler is empty"),
    ("config section body not an object", lambda t: ["run", "000S", "--config", _config_file(t, "b.json", body=3),
                                                     "--out", t / "o"], "section 'body'"),
    ("config section muscle not an object", lambda t: ["run", "000S", "--config",
                                                       _config_file(t, "m.json", muscle="x"), "--out", t / "o"],
     "section 'muscle'"),
    ("config fluid.kernel a list", lambda t: ["run", "000S", "--config", _config_file(t, "k.json", fluid__kernel=[]),
                                              "--out", t / "o"], "fluid.kernel"),
    ("config fluid.head_x_L outside the domain", lambda t: ["run", "000S", "--config",
                                                            _config_file(t, "h.json", fluid__head_x_L=1e300),
                                                            "--out", t / "o"], "head_x_L"),
    ("config fluid.nx 1e300", lambda t: ["run", "000S", "--config", _config_file(t, "n.json", fluid__nx=1e300),
                                         "--out", t / "o"], "GB of memory"),
    ("bench --repeat 0", lambda t: ["bench", "muscle", "--repeat", "0"], "--repeat 0: expected an integer ≥ 1"),
    ("bench --steps 0", lambda t: ["bench", "swimmer", "--steps", "0"], "--steps 0"),
    ("bench --code unknown", lambda t: ["bench", "swimmer", "--code", "XX"], "unknown swimmer code 'XX'"),
    ("bench --dt-factor nan", lambda t: ["bench", "swimmer", "--dt-factor", "nan"], "--dt-factor nan"),
    ("bench --rate-filter negative", lambda t: ["bench", "swimmer", "--rate-filter", "-1"], "--rate-filter -1.0"),
    ("validate --cfl nan", lambda t: ["validate", "cylinder", "--size", "small", "--cfl", "nan"], "--cfl nan"),
    ("validate --cells-per-d 0", lambda t: ["validate", "cylinder", "--size", "small", "--cells-per-d", "0"],
     "--cells-per-d 0"),
    ("book --workers 0", lambda t: ["book", "--quick", "--workers", "0"], "--workers 0"),
    ("sweep --workers 0", lambda t: ["sweep", "--workers", "0", "--codes", "000S", "--out", t / "o"], "--workers 0"),
    ("muscle fit --starts 0", lambda t: ["muscle", "fit", "--starts", "0"], "--starts 0"),
    ("config t_end nan", lambda t: ["run", "000S", "--config", _config_file(t, "t.json", t_end=float("nan")),
                                    "--out", t / "o"], "configuration t_end"),
]


def _bytes(p, b):
    Path(p).write_bytes(b)
    return p


def _stored(t, cfg_bytes):
    d = t / "stored"
    d.mkdir()
    (d / store.CONFIG_FILE).write_bytes(cfg_bytes)
    return d


@pytest.mark.parametrize("name,argv,word", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, name, argv, word):
    args = argv(tmp_path)
    before = files_of(tmp_path)
    one_line_error(cli_here(capsys, *args), word)
    assert files_of(tmp_path) == before and not (tmp_path / "o").exists()


@pytest.mark.parametrize("omega,word", [(float("nan"), "finite"), (-0.1, "≥ 0"), (1.01, "[0, 1]"), ("0.2", "finite")])
def test_analyze_refuses_omega_outside_0_1(swimmer_runs, omega, word):
    from lampreyib.analysis import analyze

    with pytest.raises(LampreyError, match=f"omega = .*{re.escape(word)}"):
        analyze(swimmer_runs / "000S", omega=omega)


def test_json_output_is_always_valid_json():
    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"invalid JSON token {c}"))

    obj = {"a": float("nan"), "b": [1.0, float("inf"), -float("inf")], "c": np.float64("nan"), "d": np.arange(2),
           "e": (np.float32(1.5), "σ"), "f": None}
    out = strict(dumps(obj))
    assert out == {"a": None, "b": [1.0, None, None], "c": None, "d": [0, 1], "e": [1.5, "σ"], "f": None}
    assert json_safe(float("nan")) is None
    with pytest.raises(TypeError):
        dumps({"x": object()})


# -- 9. a scheduler that is not one ---------------------------------------------------------------------
def _free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class FakeServer:
    """A TCP server on localhost that accepts connections and then says nothing, or garbage."""

    def __init__(self, reply=b""):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.conns = []
        self.reply = reply
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.reply:
                try:
                    c.sendall(self.reply)
                except OSError:
                    pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("kind", ["closed port", "silent server", "garbage server"])
def test_scheduler_that_is_not_one_times_out(tmp_path, kind):
    pytest.importorskip("distributed")
    srv = None
    if kind == "closed port":
        addr = f"tcp://127.0.0.1:{_free_port()}"
    else:
        srv = FakeServer(b"HTTP/1.1 200 OK\r\n\r\nhello" * 100 if kind == "garbage server" else b"")
        addr = f"tcp://127.0.0.1:{srv.port}"
    try:
        t = time.perf_counter()
        with pytest.raises(LampreyError, match=f"no Dask scheduler answered at {addr} within 2 s"):
            sw.sweep(["000S"], "quick", tmp_path / "o", scheduler=addr, t_end=0.01, progress=False,
                     log=io.StringIO(), scheduler_timeout=2)
        assert time.perf_counter() - t < 15
    finally:
        if srv is not None:
            srv.close()
    assert not (tmp_path / "o").exists()


def test_scheduler_timeout_through_the_command_line(tmp_path):
    pytest.importorskip("distributed")
    srv = FakeServer()
    try:
        t = time.perf_counter()
        r = cli("sweep", "--codes", "000S", "--t-end", "0.01", "--no-progress", "--out", tmp_path / "o",
                "--scheduler", f"tcp://127.0.0.1:{srv.port}", "--scheduler-timeout", "1", timeout=60)
        one_line_error(r, "no Dask scheduler answered")
        assert time.perf_counter() - t < 30
    finally:
        srv.close()


# -- 10. a worker killed mid-case --------------------------------------------------------------------
_real_run_case = sw.run_case


def _run_case_killed_once(code, **kw):
    """run_case, but the first time for a case its worker process is SIGKILLed after the case has
    written two chunks (a worker lost mid-case)."""
    d = sw.case_dir(kw["out_root"], code)
    marker = Path(kw["out_root"]) / f"killed-{parse(code)}"
    if not marker.exists():
        marker.write_text("x")

        def killer():
            while len(store.chunk_files(d)) < 2:
                time.sleep(0.002)
            os.kill(os.getpid(), signal.SIGKILL)

        threading.Thread(target=killer, daemon=True).start()
    return _real_run_case(code, **kw)


def parse(code):
    from lampreyib.codes import parse_code

    return parse_code(code).path_name


def test_local_sweep_survives_a_worker_killed_mid_case(tmp_path, monkeypatch):
    cfg = quick("000S", t_end=0.05)
    out = tmp_path / "w"
    monkeypatch.setattr(sw, "run_case", _run_case_killed_once)
    log = io.StringIO()
    res = sw.sweep(["000S"], "quick", out, workers=1, config=cfg.to_dict(), progress=False, log=log)
    assert "its worker process died (killed, or out of memory?); running the case again" in log.getvalue()
    assert res[0]["status"] == "resumed and finished", res
    sim.Runner(Swimmer(cfg), cfg.to_dict(), tmp_path / "ref", cfg.t_end, 40, progress=False).run()
    same_record(tmp_path / "ref", out / "000S")


# -- SIGTERM: a checkpoint where the run stands ------------------------------------------------------
def test_sigterm_writes_a_checkpoint_and_resumes_to_the_same_record(tmp_path):
    """`lampreyib run` sent SIGTERM (a batch system's time limit) between checkpoints: it writes a
    checkpoint at the step it reached, says so in one line and exits with 143; --resume ends in
    the uninterrupted run's record."""
    cfg = quick("000S", t_end=0.06)
    path = tmp_path / "c.json"
    path.write_text(cfg.to_json())
    out = tmp_path / "t"
    args = [*PY, "run", "000S", "--config", str(path), "--out", str(out), "--no-progress"]
    p = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while len(store.chunk_files(out)) < 3 and time.time() < deadline and p.poll() is None:
        time.sleep(0.001)
    time.sleep(0.005)
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 143, err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("lampreyib: terminated (SIGTERM) at t = ") and "--resume" in lines[-1], err
    assert "Traceback" not in err and not (out / store.RUN_FILE).exists()
    _, rs = sim.load_checkpoint(out / store.CHECKPOINT_FILE)
    t_stop = float(lines[-1].split("t = ")[1].split()[0])
    assert int(rs["nstep"]) * cfg.numerics.dt == pytest.approx(t_stop, abs=1e-4)   # written where it stopped
    r = subprocess.run(args + ["--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    sim.Runner(Swimmer(cfg), cfg.to_dict(), tmp_path / "ref", cfg.t_end, 40, progress=False).run()
    same_record(tmp_path / "ref", out)


# -- 11. the soak: 20 SIGKILLs at random moments ------------------------------------------------------
SOAK_CFG = dict(CFG, t_end=1.0, checkpoint_every=10)   # 500 steps, 50 checkpoints


def _session(out, mode):
    """One process's part of the soak: start, resume or restart the run in ``out`` (forked, so
    that it starts in milliseconds; it exits without cleanup)."""
    pid = os.fork()
    if pid == 0:   # the child
        try:
            m = Membrane(SOAK_CFG)
            sim.Runner(m, SOAK_CFG, out, SOAK_CFG["t_end"], SOAK_CFG["checkpoint_every"], progress=False,
                       resume=mode == "resume", restart=mode == "restart").run()
            os._exit(0)
        except BaseException:
            os._exit(3)
    return pid


def _checkpoint_id(out):
    try:
        st = os.stat(out / store.CHECKPOINT_FILE)
    except FileNotFoundError:
        return None
    return st.st_ino, st.st_mtime_ns


def test_soak_twenty_sigkills_then_identical_record(tmp_path):
    """20 SIGKILLs at random moments of one run, each followed by what the directory calls for
    (--resume, or --restart where the kill came before the first checkpoint): one kill in five at
    a random moment of a session's start-up (before or inside its first writes), the others at a
    random moment after the session has written a checkpoint of its own (so that the run goes on;
    inside later writes too). The run ends in a record identical, frame for frame and bit for bit,
    to the uninterrupted run's."""
    rng = random.Random(31)
    out = tmp_path / "soak"
    ref = tmp_path / "ref"
    t0 = time.perf_counter()
    pid = _session(ref, "new")
    while _checkpoint_id(ref) is None:
        time.sleep(0.001)
    startup = time.perf_counter() - t0
    assert os.waitpid(pid, 0)[1] == 0
    stepping = time.perf_counter() - t0 - startup
    kills, modes = 0, []
    while kills < 20:
        st = sim.dir_state(out)
        assert st in ("new", "stuck", "interrupted"), st
        mode = {"new": "new", "stuck": "restart", "interrupted": "resume"}[st]
        before = _checkpoint_id(out)
        pid = _session(out, mode)
        if rng.random() < 0.2:
            time.sleep(rng.uniform(0.0, startup))
        else:
            deadline = time.perf_counter() + 60
            while _checkpoint_id(out) in (before, None) and time.perf_counter() < deadline:
                time.sleep(0.0005)
            time.sleep(rng.uniform(0.0, stepping / 50))   # about 10 steps more
        os.kill(pid, signal.SIGKILL)
        _, status = os.waitpid(pid, 0)
        assert not os.WIFEXITED(status), f"session {kills} ended before its kill (status {status})"
        kills += 1
        modes.append(mode)
        for f in store.chunk_files(out):            # whatever the kill left is readable
            store.read_h5(f)
        if (out / store.CHECKPOINT_FILE).exists():
            sim.load_checkpoint(out / store.CHECKPOINT_FILE)
    st = sim.dir_state(out)
    assert st == "interrupted"
    lines = []
    sim.Runner(Membrane(SOAK_CFG), SOAK_CFG, out, SOAK_CFG["t_end"], SOAK_CFG["checkpoint_every"], progress=False,
               resume=True, report=lines.append).run()
    assert lines[0].startswith("resumed at t = ") and float(lines[0].split()[4]) > 0, lines[0]   # not from 0
    assert no_tmp_files(out)
    same_record(ref, out)
    assert modes.count("resume") >= 10, modes
    print(f"soak: {kills} SIGKILLs; sessions started as " +
          ", ".join(f"{m} {modes.count(m)}" for m in ("new", "restart", "resume")) + "; record identical")


def _run_case_killing_its_worker(code, **kw):
    """run_case for 000S kills its worker at once, every time; the other cases run as they should."""
    if code == "000S":
        os.kill(os.getpid(), signal.SIGKILL)
    return _real_run_case(code, **kw)


def test_a_case_that_always_kills_its_worker_fails_alone(tmp_path, monkeypatch):
    """Each case has a worker process of its own: the one whose worker always dies is tried
    1 + retries times and reported as failed, and the case beside it finishes untouched."""
    cfg = quick("000S")
    monkeypatch.setattr(sw, "run_case", _run_case_killing_its_worker)
    log = io.StringIO()
    res = sw.sweep(["000S", "0000"], "quick", tmp_path / "a", workers=2, config=cfg.to_dict(), progress=False,
                   log=log, retries=1)
    assert res[0]["status"] == "failed: its worker process died (killed, or out of memory?), 2 times", res
    assert res[1]["status"] == "finished", res
    assert log.getvalue().count("000S: its worker process died") == 1 and "1 of 2 cases failed: 000S" in log.getvalue()


@pytest.mark.slow
def test_dask_sweep_survives_a_worker_killed_mid_case(tmp_path):
    """On a Dask cluster a worker process killed mid-case (here by the case itself, once) is
    replaced by its nanny and the scheduler runs the case again, which resumes from its
    checkpoint and ends where an uninterrupted run ends."""
    distributed = pytest.importorskip("distributed")
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])   # the workers need not import this file
    try:
        cfg = quick("000S", t_end=0.05)
        out = tmp_path / "dk"
        with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                                      silence_logs=50) as c:
            orig = sw.run_case
            sw.run_case = _run_case_killed_once
            try:
                res = sw.sweep(["000S"], "quick", out, scheduler=c.scheduler_address, config=cfg.to_dict(),
                               progress=False, log=io.StringIO())
            finally:
                sw.run_case = orig
    finally:
        cloudpickle.unregister_pickle_by_value(sys.modules[__name__])
    assert (out / "killed-000S").exists()
    assert res[0]["status"] == "resumed and finished", res
    sim.Runner(Swimmer(cfg), cfg.to_dict(), tmp_path / "ref", cfg.t_end, 40, progress=False).run()
    same_record(tmp_path / "ref", out / "000S")


def test_time_step_refused_before_the_fluid_is_planned(monkeypatch):
    """An unstable dt is refused by the stiff-link check before the fluid solver (and its FFT
    plans, minutes on a large grid) is made: FluidSolver is never constructed."""
    from lampreyib import swimmer as S
    from lampreyib.config import profile
    from lampreyib.errors import LampreyError

    def boom(*a, **k):
        raise AssertionError("the fluid solver was built before the time-step check")

    monkeypatch.setattr(S, "FluidSolver", boom)
    cfg = profile("quick", "VLWσ")
    cfg.numerics.dt = 0.01
    with pytest.raises(LampreyError, match="unstable configuration"):
        S.Swimmer(cfg)
