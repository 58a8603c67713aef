"""lampreyib.knobs and lampreyib.records: the runs with each numerical regularisation off, and the
compact records read from stored runs.

Tolerances: configuration entries compared exactly; a stored run's simulated time to 1e-9 s."""
import json
import math

import pytest

from lampreyib import knobs, records
from lampreyib.config import profile


def _flat(d, prefix=()):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, prefix + (k,)))
        else:
            out[prefix + (k,)] = v
    return out


def test_variants_switch_off_one_regularisation_each():
    """From the paper profile: the base configuration as it is, and one variant for each
    regularisation on in it, differing from the base in that entry alone, set to its off value."""
    base = profile("paper").to_dict()
    v = knobs.variants(base)
    on = {k for k, off in knobs.KNOBS.items() if base["numerics"].get(k, off) != off}
    assert on and set(v) == {"base"} | {f"no {k}" for k in on}
    assert _flat(v["base"]) == _flat(base)
    for k in on:
        got, want = _flat(v[f"no {k}"]), _flat(base)
        diff = {key for key in want if got[key] != want[key]}
        assert diff == {("numerics", k)} and got[("numerics", k)] == knobs.KNOBS[k]
    base["numerics"]["spine_bending_c"] = 0.0
    assert "no spine_bending_c" not in knobs.variants(base)


def test_summary_of_a_finished_and_of_a_blown_up_run(tmp_path):
    """A finished short run: its simulated time, one speed and one muscle power per window, no
    failure. A run stopped by its strain limit: the failure recorded, blown up."""
    from lampreyib.sweep import run_case

    cfg = profile("quick", "VLWσ")
    cfg.t_end = 0.2
    cfg.output.checkpoint_s = 0.1
    run_case("VLWσ", config=cfg.to_dict(), out_root=str(tmp_path / "ok"))
    (d,) = [p for p in (tmp_path / "ok").iterdir() if p.is_dir()]
    s = records.summary(d, width=0.1)
    assert s["finished"] and s["failure"] is None and not s["blew_up"]
    assert s["lowest_power_erg_s"] == min(s["power_erg_s"])
    from lampreyib.activation import default_fmax
    from lampreyib.body import BodyConfig, build_body

    assert s["Fmax"] == pytest.approx(default_fmax(build_body(BodyConfig(**cfg.body))), rel=1e-12)
    assert s["t_reached"] == pytest.approx(0.2, abs=1e-9)
    assert len(s["speed_Ls"]) == len(s["power_erg_s"]) == 2
    assert all(math.isfinite(x) for x in s["speed_Ls"] + s["power_erg_s"])
    assert "analysis" not in s   # under a second: nothing to analyse
    out = tmp_path / "rec.json"
    assert records.main([str(out), str(d), f"base={d}", "--t0", "0.5"]) == 0
    doc = json.loads(out.read_text())
    assert [r["dir"] for r in doc["runs"]] == [str(d)] * 2 and doc["provenance"]["config_hash"]
    assert "name" not in doc["runs"][0] and doc["runs"][1]["name"] == "base"
    cfg.numerics.max_strain = 1e-6
    run_case("VLWσ", config=cfg.to_dict(), out_root=str(tmp_path / "bad"))
    (d,) = [p for p in (tmp_path / "bad").iterdir() if p.is_dir()]
    s = records.summary(d, width=0.1)
    assert s["failure"] is not None and s["blew_up"] and not s["finished"]


def test_records_write_valid_json_where_a_number_is_not_finite(tmp_path, monkeypatch):
    """A record holding NaN or inf (a run that did not move has St = inf) is written as JSON
    null, not as the NaN and Infinity tokens that JSON does not have."""
    monkeypatch.setattr(records, "summary", lambda d, t0=1.0: {"dir": d, "St": float("inf"), "U": float("nan")})
    out = tmp_path / "r.json"
    assert records.main([str(out), str(tmp_path)]) == 0

    def no_constants(name):
        raise AssertionError(f"{name} in the JSON")

    doc = json.loads(out.read_text(), parse_constant=no_constants)
    assert doc["runs"][0]["St"] is None and doc["runs"][0]["U"] is None
