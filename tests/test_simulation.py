"""Run loop: output format, checkpoints, resume after an interruption (bit for bit), SIGKILL,
refusal of corrupted or mismatched checkpoints, and of unusable output directories."""
import json
import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from lampreyib import simulation as sim
from lampreyib import store
from lampreyib.errors import LampreyError
from lampreyib.fluid import FluidSolver, Grid
from lampreyib.ibsolver import IBIntegrator
from lampreyib.structure import Structure


class Membrane:
    """A small elastic ellipse relaxing in a periodic box: a cheap stand-in model."""

    def __init__(self, cfg):
        n = cfg["n_nodes"]
        g = Grid(cfg["nx"], cfg["nx"], 1.0 / cfg["nx"])
        th = 2 * np.pi * np.arange(n) / n
        X = np.column_stack([0.5 + 0.25 * np.cos(th), 0.5 + 0.15 * np.sin(th)])
        s = Structure(X)
        s.add_links(np.arange(n), (np.arange(n) + 1) % n, K=cfg["K"], R=0.0 * np.ones(n))
        self.ib = IBIntegrator(FluidSolver(g, rho=1.0, mu=cfg["mu"]), s)
        self.dt = cfg["dt"]

    t = property(lambda self: self.ib.t)
    nstep = property(lambda self: self.ib.nstep)

    def step(self):
        self.ib.step(self.dt)

    def state_dict(self):
        return self.ib.state_dict()

    def load_state(self, d):
        self.ib.load_state(d)

    def outputs(self):
        return {"nodes": (3, lambda: {"X": self.ib.X.copy()}),
                "vorticity": (5, lambda: {"w": self.ib.fluid.vorticity().astype(np.float32)})}


CFG = {"nx": 32, "n_nodes": 64, "K": 1.0, "mu": 0.05, "dt": 2e-3, "t_end": 0.2, "checkpoint_every": 7}


def run(out, cfg=CFG, resume=False, stop=None):
    m = Membrane(cfg)
    r = sim.Runner(m, cfg, out, cfg["t_end"], cfg["checkpoint_every"], resume=resume, progress=False,
                   stop_after_steps=stop)
    return m, r.run()


def final(out):
    with np.load(out / sim.FINAL_STATE_FILE) as z:
        return {k: z[k] for k in z.files}


def test_uninterrupted_run_writes_h5_with_provenance(tmp_path):
    m, prov = run(tmp_path / "a")
    with h5py.File(tmp_path / "a" / store.RUN_FILE) as f:
        X = f["nodes/X"][()]
        t = f["nodes/t"][()]
        cfg = json.loads(f.attrs["config"])
        p = json.loads(f.attrs["provenance"])
    assert X.shape == (100 // 3 + 1, 64, 2) and t[0] == 0 and np.allclose(np.diff(t), 3 * 2e-3)
    assert cfg == CFG and p["wall_s"] > 0 and p["machine"]["cpus"] >= 1 and p["steps"] == 100
    assert p["package"] == os.path.dirname(os.path.realpath(store.__file__))   # where the code ran from
    assert not (tmp_path / "a" / store.CHUNK_DIR).exists()


def test_interrupted_then_resumed_is_bit_identical(tmp_path):
    run(tmp_path / "ref")
    m, r = run(tmp_path / "b", stop=45)            # stops between checkpoints (42 and 49)
    assert r is None and not (tmp_path / "b" / store.RUN_FILE).exists()
    run(tmp_path / "b", resume=True)
    a, b = final(tmp_path / "ref"), final(tmp_path / "b")
    assert set(a) == set(b)
    for k in a:
        if sim.is_state_key(k):
            assert np.array_equal(a[k], b[k]), k
    ra, rb = store.Run(tmp_path / "ref"), store.Run(tmp_path / "b")
    for g in ("nodes", "vorticity"):
        for k in ra[g]:
            assert np.array_equal(ra[g][k], rb[g][k]), (g, k)


KILL_SCRIPT = r"""
import sys; sys.path.insert(0, {tests!r})
from test_simulation import run, CFG
import pathlib
run(pathlib.Path({out!r}), {cfg!r}, resume=False)
"""
KILL_CFG = dict(CFG, t_end=6.0, checkpoint_every=20)


@pytest.mark.parametrize("n_chunks,extra", [(2, 0.0), (5, 0.013), (9, 0.031)])
def test_sigkill_then_resume(tmp_path, n_chunks, extra):
    """SIGKILL a real run at an arbitrary moment (after a few checkpoints, plus a delay that
    lands anywhere in an interval, possibly inside a write); every file left is readable, and
    --resume reaches the same final state as an uninterrupted run."""
    tests = os.path.dirname(os.path.abspath(__file__))
    cfg = KILL_CFG
    out = tmp_path / "k"
    p = subprocess.Popen([sys.executable, "-c", KILL_SCRIPT.format(tests=tests, out=str(out), cfg=cfg)])
    deadline = time.time() + 120
    while len(store.chunk_files(out)) < n_chunks and time.time() < deadline and p.poll() is None:
        time.sleep(0.005)
    time.sleep(extra)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not (out / store.RUN_FILE).exists(), "the run finished before it was killed"
    for f in store.chunk_files(out):
        store.read_h5(f)                       # every chunk left is complete
    sim.load_checkpoint(out / store.CHECKPOINT_FILE)  # and so is the checkpoint
    run(out, cfg, resume=True)
    run(tmp_path / "ref", cfg)
    a, b = final(tmp_path / "ref"), final(out)
    for k in a:
        if sim.is_state_key(k):
            assert np.array_equal(a[k], b[k]), k


def test_corrupted_checkpoint_refused(tmp_path):
    # one flipped byte in the data of a stored array (the fluid's velocity, the node positions,
    # the checksum itself), or a truncated file, is refused. (A byte of a zip header that the
    # reader does not use, such as the "version needed" field, changes nothing that is read,
    # so the test flips bytes inside the arrays' data, found from the archive's directory.)
    import zipfile

    run(tmp_path / "c", stop=10)
    ck = tmp_path / "c" / store.CHECKPOINT_FILE
    good = ck.read_bytes()
    with zipfile.ZipFile(ck) as z:
        infos = {i.filename: i for i in z.infolist()}
    for name in ("model__fluid_u.npy", "model__X.npy", "checksum.npy"):
        i = infos[name]
        # the member's data start after its local header (30 bytes, the name, the extra field)
        n, e = int.from_bytes(good[i.header_offset + 26:i.header_offset + 28], "little"), \
            int.from_bytes(good[i.header_offset + 28:i.header_offset + 30], "little")
        start = i.header_offset + 30 + n + e
        data = bytearray(good)
        data[start + i.file_size - 3] ^= 0xFF     # inside the array's values, past the .npy header
        ck.write_bytes(bytes(data))
        with pytest.raises(LampreyError, match="corrupted"):
            run(tmp_path / "c", resume=True)
    ck.write_bytes(good[: len(good) // 2])
    with pytest.raises(LampreyError, match="corrupted"):
        run(tmp_path / "c", resume=True)
    ck.write_bytes(good)
    run(tmp_path / "c", resume=True)   # the intact checkpoint resumes


def test_mismatched_configuration_refused(tmp_path):
    run(tmp_path / "d", stop=10)
    with pytest.raises(LampreyError, match="different configuration"):
        run(tmp_path / "d", dict(CFG, K=2.0), resume=True)


def test_existing_results_untouched(tmp_path):
    run(tmp_path / "e")
    before = (tmp_path / "e" / store.RUN_FILE).read_bytes()
    with pytest.raises(LampreyError, match="already holds a run"):
        run(tmp_path / "e")
    with pytest.raises(LampreyError, match="finished run"):
        run(tmp_path / "e", resume=True)
    assert (tmp_path / "e" / store.RUN_FILE).read_bytes() == before


def test_unwritable_directory(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who can write anywhere")
        with pytest.raises(LampreyError, match="cannot write"):
            run(ro / "x")
    finally:
        ro.chmod(0o700)


def test_output_path_below_a_file(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(LampreyError, match="cannot write"):
        run(f / "sub")
