"""The validation cases at their small sizes (the book shows the full sizes): each against an
external reference, with stated tolerances."""
import json

import numpy as np
import pytest

from lampreyib import validate

pytest.importorskip("lampreyib._fluid")


def test_taylor_green_small():
    """Exact translating Taylor-Green vortex on 32, 64, 128 cells (ν = 0.05, dt ∝ h): order of
    the rms velocity error ≥ 1.7 (second-order scheme); temporal order 2 ± 0.2; divergence at
    round-off."""
    r = validate.run_case("taylor-green", "small")
    assert 1.7 <= r["order"] <= 2.5, r["order"]
    assert abs(r["order_time"] - 2.0) < 0.2, r["order_time"]
    assert r["max_divergence"] < 1e-10


def test_membrane_small():
    """Ellipse relaxing to a circle (32² grid): area drift below 2 %, final radius within 2 %
    of sqrt(A0/π), and round: (r_max − r_min) below 5 % of the radius."""
    r = validate.run_case("membrane", "small")
    assert abs(r["area_drift"]) < 0.02 and r["area_drift_max"] < 0.02
    assert abs(r["radius_error"]) < 0.02
    assert (r["r_final_max"] - r["r_final_min"]) < 0.05 * r["r_equilibrium_predicted"]


@pytest.mark.slow
def test_cylinder_small():
    """Re = 100 on a coarse grid (12 cells per diameter, 16 D × 8 D, so a 1/8 blockage): the
    wake sheds (lift amplitude > 0.2), St within 0.14–0.19 (published 0.155–0.175), mean drag
    within 1.2–2.2 (published 1.30–1.45; coarse grid and blockage raise it), the body stays
    within half a cell of its target points."""
    r = validate.run_case("cylinder", "small")
    assert r["Cl_amplitude"] > 0.2
    assert 0.14 < r["St"] < 0.19, r["St"]
    assert 1.2 < r["Cd"] < 2.2, r["Cd"]
    assert r["max_target_displacement_over_h"] < 0.5


def test_stability_small():
    """The measured stiff-link dt limit is within 0.9–1.2 of the ARPACK estimate."""
    r = validate.run_case("stability", "small")
    for x in r["ratio_measured_over_estimate"]:
        assert 0.9 < x < 1.2, x


def test_body_stability_small():
    """The thin lamprey body's measured stiff-link dt limit (a 256-cell grid, passive body) is
    within 0.9–1.2 of the ARPACK estimate the swimmer refuses a time step by; bisected to 1.4 %
    of the estimate, and bracketed (stable below, unstable above)."""
    r = validate.run_case("body-stability", "small")
    (row,) = r["rows"]
    assert row["width_profile"] == "thin" and row["nx"] == 256
    assert row["dt_measured_stable"] < row["dt_measured_unstable"] <= row["dt_measured_stable"] + 0.015 * row["dt_limit_estimate"]
    assert 0.9 < row["measured_over_estimate"] < 1.2, row


def test_strouhal_from_a_sine():
    t = np.linspace(0, 50, 5001)
    St, n = validate.strouhal(t, 0.3 * np.sin(2 * np.pi * 0.17 * t + 0.4))
    assert abs(St - 0.17) < 1e-4 and n >= 7


def test_cli_json(capsys):
    import argparse

    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    args = p.parse_args(["membrane", "--size", "small", "--json"])
    assert validate.main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["case"] == "membrane" and "area_drift" in out


def test_cli_out_file_has_provenance(tmp_path, capsys):
    import argparse

    p = argparse.ArgumentParser()
    validate.add_arguments(p)
    f = tmp_path / "tg.json"
    args = p.parse_args(["taylor-green", "--size", "small", "--out", str(f)])
    assert validate.main(args) == 0
    d = json.loads(f.read_text())
    for k in ("git_commit", "machine", "cpu", "date_utc"):
        assert k in d["provenance"]
    assert "config" in d and "order" in d


def test_cylinder_checkpoint_resume(tmp_path, monkeypatch):
    """An interrupted cylinder run resumes from its checkpoint and gives the same series."""
    monkeypatch.chdir(tmp_path)
    small = validate.cylinder_config("small")

    def cfg(size):
        c = dict(small)
        c.update(T=3.0, T_avg=1.0, cells_per_D=8)
        return c

    monkeypatch.setattr(validate, "cylinder_config", cfg)
    out = str(tmp_path / "cyl.json")
    r1 = validate.cylinder_case("small", out=out)
    ck = tmp_path / "runs" / "validation" / "cyl.ckpt.npz"
    assert ck.exists()
    # cut the checkpoint back to mid-run: rerun with the loop interrupted half-way
    import lampreyib.ibsolver as ibs

    calls = {"n": 0}
    orig = ibs.IBIntegrator.step

    def step(self, dt):
        calls["n"] += 1
        if calls["n"] > r1["steps"] // 2 + 3:
            raise KeyboardInterrupt
        return orig(self, dt)

    ck.unlink()
    monkeypatch.setattr(ibs.IBIntegrator, "step", step)
    with pytest.raises(KeyboardInterrupt):
        validate.cylinder_case("small", out=out)
    monkeypatch.setattr(ibs.IBIntegrator, "step", orig)
    msgs = []
    r2 = validate.cylinder_case("small", out=out, log=msgs.append)
    assert any("resumed" in m for m in msgs)
    assert r2["series"]["Cd"] == r1["series"]["Cd"] and r2["Cd"] == r1["Cd"]


def test_cylinder_checkpoint_of_other_solver_code_is_not_resumed(tmp_path, monkeypatch):
    """A checkpoint written by other solver code (another fingerprint) is not resumed: the run
    starts afresh and says so."""
    monkeypatch.chdir(tmp_path)
    small = validate.cylinder_config("small")
    monkeypatch.setattr(validate, "cylinder_config", lambda size: dict(small, T=1.0, T_avg=0.5, cells_per_D=8))
    out = str(tmp_path / "cyl.json")
    validate.cylinder_case("small", out=out)
    monkeypatch.setattr(validate, "solver_fingerprint", lambda: "another-solver")
    msgs = []
    validate.cylinder_case("small", out=out, log=msgs.append)
    assert any("starting afresh" in m for m in msgs) and not any("resumed" in m for m in msgs)
