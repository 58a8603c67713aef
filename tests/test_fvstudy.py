"""The open-loop force–velocity study and the ω sensitivity, on stored runs (skipped when the
data root holds none: set LAMPREYIB_DATA, e.g. to /tmp/dev/sample)."""
import os

import numpy as np
import pytest

from lampreyib import fvstudy as F
from lampreyib.analysis import analyze
from lampreyib.codes import ALL
from lampreyib.muscle import TABLE1

ROOT = os.environ.get("LAMPREYIB_DATA", os.path.join(os.path.dirname(__file__), "..", "figures", "data", "paper"))


def _stored():
    return [c for c in ALL if os.path.exists(os.path.join(F.run_dir(c, ROOT), "run.h5"))]


def _with_V():
    """A stored run whose muscles have velocity dependence (the study's subject)."""
    for c in ["VLWσ"] + _stored():
        if c in _stored():
            d = F.run_dir(c, ROOT)
            if analyze(d)["code"].startswith("V"):
                return d
    return None


needs_runs = pytest.mark.skipif(not _stored(), reason=f"no stored swimmer runs under {ROOT}")

#: measured on the 3-s sample runs (50-Hz muscle samples, every 4th segment): force RMS 10 %,
#: W+ and W− at the samples within 3 %
# The replay restarts from rest with the stored cycles (every 4th segment at 50 Hz), so it does
# not reproduce the run exactly. Measured: on 3-s sample runs (muscle data from t = 0) force rms
# 10 %, W+ and W- 3 %; on the 10-s paper-profile VLWσ (muscle data 6-10 s only, two warm-up
# cycles) force rms 18 %, W- 9 %. The bounds sit above both.
FORCE_RMS_TOL, WORK_TOL = 0.25, 0.12


def test_variant_params():
    p, noV = F.variant_params(TABLE1, {"scale": {"alpha_m": 2.0}, "set": {"alpha_max": 1.4}})
    assert p.alpha_m == pytest.approx(2 * TABLE1.alpha_m) and p.alpha_max == 1.4 and p.alpha_p == TABLE1.alpha_p
    assert not noV
    assert F.VARIANTS[0]["scale"] == {} and len({v["name"] for v in F.VARIANTS}) == len(F.VARIANTS)


@needs_runs
def test_replay_reproduces_the_run():
    d = _with_V()
    if d is None:
        pytest.skip("no stored run with velocity dependence")
    rp = F.Replay(d)
    c = F.consistency(rp)
    assert c["samples"] > 10
    assert c["stim_mismatch"] < 0.01
    assert c["force_rms_rel"] < FORCE_RMS_TOL, c
    assert c["W_pos_rel"] < WORK_TOL, c
    assert c["W_neg_rel"] < WORK_TOL, c


@needs_runs
def test_variants_finite_and_ordered():
    d = _with_V()
    if d is None:
        pytest.skip("no stored run with velocity dependence")
    vs = [F.VARIANTS[0], {"name": "αm ×2", "scale": {"alpha_m": 2.0}}, {"name": "α ≡ 1", "no_V": True}]
    s = F.study(run_dir_=d, variants=vs)
    for v in s["variants"]:
        for k in ("W_pos", "W_neg", "E", "CoT", "CoT_rel"):
            assert np.isfinite(v[k]), (v["name"], k)
        assert v["W_pos"] > 0 and v["W_neg"] <= 0 and v["E"] > 0
    assert s["variants"][0]["CoT_rel"] == 1.0
    assert s["variants"][1]["CoT"] != s["variants"][0]["CoT"]


@needs_runs
def test_omega_sensitivity_linear_and_equal_to_analyze():
    om = np.linspace(0, 1, 11)
    res = F.omega_sensitivity(ROOT, om)
    assert set(res) == set(_stored())
    for code, r in res.items():
        cot = r["CoT"]
        assert np.all(np.isfinite(cot))
        assert np.allclose(np.diff(cot, 2), 0, atol=1e-12 * abs(cot).max())
        assert np.interp(0.2, om, cot) == pytest.approx(r["CoT_analyze"], rel=1e-9)
        assert np.all(np.diff(cot) >= 0)   # negative work only adds cost
