"""The sweep: cases as independent jobs, finished ones skipped, interrupted ones resumed (to the
same final state), on local processes and on a Dask distributed cluster."""
import io

import numpy as np
import pytest

from lampreyib import sweep as sw
from lampreyib.config import profile
from lampreyib.errors import LampreyError
from lampreyib.simulation import FINAL_STATE_FILE, is_state_key, Runner
from lampreyib.swimmer import Swimmer

T = 0.05


def final(d):
    with np.load(d / FINAL_STATE_FILE) as z:
        return {k: z[k] for k in z.files if is_state_key(k)}


def test_local_processes_skip_and_resume(tmp_path):
    out = tmp_path / "s"
    # an interrupted case, as a killed run leaves it
    cfg = profile("quick", "000S")
    cfg.t_end = T
    cfg.output.checkpoint_s = 0.02
    Runner(Swimmer(cfg), cfg.to_dict(), out / "000S", T, 80, progress=False, stop_after_steps=110).run()
    assert sw.case_state(out, "000S") == "interrupted"
    log = io.StringIO()
    res = sw.sweep(["VLWs", "000S"], "quick", out, workers=2, t_end=T, config=cfg.to_dict(), progress=False, log=log)
    assert [r["code"] for r in res] == ["VLWσ", "000S"]
    assert res[0]["status"] == "finished" and res[1]["status"] == "resumed and finished"
    assert "1 interrupted, 1 new" in log.getvalue()
    # the resumed case ends exactly where an uninterrupted run ends
    Runner(Swimmer(cfg), cfg.to_dict(), tmp_path / "ref", T, 80, progress=False).run()
    a, b = final(tmp_path / "ref"), final(out / "000S")
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    again = sw.sweep(["VLWs", "000S"], "quick", out, workers=1, t_end=T, config=cfg.to_dict(), progress=False,
                     log=io.StringIO())
    assert all(r["status"].startswith("skipped") for r in again)


def test_dask_scheduler(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as c:
        res = sw.sweep(["0000"], "quick", tmp_path / "d", scheduler=c.scheduler_address, t_end=T, progress=False,
                       log=io.StringIO())
    assert res[0]["status"] == "finished" and sw.case_state(tmp_path / "d", "0000") == "done"


def test_bad_input(tmp_path):
    with pytest.raises(LampreyError, match="unknown swimmer code"):
        sw.sweep(["VLX"], "quick", tmp_path, progress=False)
    with pytest.raises(LampreyError, match="twice"):
        sw.sweep(["VLWs", "VLWσ"], "quick", tmp_path, progress=False)


def test_failed_case_is_reported_and_does_not_stop_the_sweep(tmp_path):
    """A case that cannot run (here: a time step above the stiff-link limit) is reported as failed
    with its one-line reason; the sweep returns the other results instead of raising."""
    cfg = profile("quick", "000S")
    cfg.t_end = 0.02
    cfg.numerics.dt = 0.01
    log = io.StringIO()
    res = sw.sweep(["000S", "V000"], "quick", tmp_path / "f", workers=1, config=cfg.to_dict(), progress=False, log=log)
    assert [r["code"] for r in res] == ["000S", "V000"]
    assert all(r["status"].startswith("failed: unstable configuration") for r in res)
    assert "2 of 2 cases failed" in log.getvalue()


def test_cases_report_their_progress(tmp_path, capfd):
    """With progress on, every case reports from its worker process when it starts, at its
    checkpoints (here at each one: report_every_s = 0) with the simulated time, the rate and
    the time left, and when it ends; a resumed case says where it resumed."""
    cfg = profile("quick", "000S")
    cfg.t_end = T
    cfg.output.checkpoint_s = 0.02
    out = tmp_path / "p"
    Runner(Swimmer(cfg), cfg.to_dict(), out / "000S", T, 80, progress=False, stop_after_steps=110).run()
    res = sw.sweep(["000S", "VLWs"], "quick", out, workers=2, t_end=T, config=cfg.to_dict(), progress=True,
                   log=io.StringIO(), report_every_s=0.0)
    assert all(r["status"].endswith("finished") for r in res)
    err = capfd.readouterr().err
    for name in ("000S", "VLWs"):
        lines = [ln.strip() for ln in err.splitlines() if ln.strip().startswith(name + ":")]
        assert lines[0].startswith(f"{name}: {'resumed at' if name == '000S' else 'started,'} t = "), lines
        assert any(f"of {T:g} s simulated" in ln and "steps/s" in ln and "left" in ln for ln in lines[1:-1]), lines
        assert lines[-1].startswith(f"{name}: finished, t = {T:.3f} s"), lines


def test_status_reads_progress_without_running(tmp_path, capsys):
    """`lampreyib sweep --status`: a finished case reports its simulated time, an interrupted one
    the time of its last checkpoint (here 80 steps, the run having been stopped after 110), a new
    one nothing; nothing is run or written."""
    from types import SimpleNamespace

    cfg = profile("quick", "000S")
    cfg.t_end = T
    out = tmp_path / "st"
    Runner(Swimmer(cfg), cfg.to_dict(), out / "000S", T, 80, progress=False, stop_after_steps=110).run()
    cfg0 = profile("quick", "0000")
    cfg0.t_end = T
    Runner(Swimmer(cfg0), cfg0.to_dict(), out / "0000", T, 80, progress=False).run()
    before = sorted(p.name for p in out.rglob("*"))
    rows = {r["code"]: r for r in sw.status(["000S", "0000", "VLWs"], out)}
    dt = cfg.numerics.dt
    assert rows["000S"]["state"] == "interrupted" and rows["000S"]["t"] == pytest.approx(80 * dt, rel=1e-12)
    assert rows["0000"]["state"] == "done" and rows["0000"]["t"] == pytest.approx(T, rel=1e-9)
    assert rows["VLWσ"]["state"] == "new" and rows["VLWσ"]["t"] is None
    args = SimpleNamespace(status=True, codes=["000S", "0000", "VLWs"], out=str(out), profile="quick")
    assert sw.main(args) == 0
    text = capsys.readouterr().out
    assert f"000S  unfinished   t = {80 * dt:.2f} of {T:g} s" in text and "1 of 3 done" in text
    assert sorted(p.name for p in out.rglob("*")) == before
