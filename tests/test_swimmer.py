"""The coupled swimmer at a small size: free-swimmer balance, exact resume (also after SIGKILL,
through the command line), bad input."""
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lampreyib import store
from lampreyib.config import profile
from lampreyib.errors import LampreyError
from lampreyib.simulation import FINAL_STATE_FILE, is_state_key, Runner
from lampreyib.swimmer import Swimmer


def small(code="VLWσ", t_end=0.2):
    cfg = profile("quick", code)
    cfg.t_end = t_end
    cfg.output.checkpoint_s = 0.05
    return cfg


def stepped_forces(sw, steps):
    """Step the swimmer, recording (X^{n+1/2}, internal force) at every step."""
    seen = []
    orig = sw._forces

    def spy(t, X, V):
        F = orig(t, X, V)
        seen.append((X.copy(), F.copy()))
        return F

    sw.ib.force_fn = spy
    for _ in range(steps):
        sw.step()
    return seen


@pytest.mark.parametrize("spacing_c, beta, bend", [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 2e-5, 0.0),
                                                   (1.0, 2e-5, 0.01)])
def test_internal_forces_sum_to_zero_force_and_torque(spacing_c, beta, bend):
    """Springs plus muscles (and the lateral spacing regulariser, the link damping and the
    spine's bending where they are on): Σ F = 0 and Σ X × F = 0 at every step (relative to
    Σ|F|)."""
    cfg = small()
    cfg.numerics.lateral_spacing_c = spacing_c
    cfg.numerics.link_damping_s = beta
    cfg.numerics.spine_bending_c = bend
    sw = Swimmer(cfg)
    assert (sw.spacing is not None) == (spacing_c > 0)
    assert (sw.bending is not None) == (bend > 0)
    seen = stepped_forces(sw, 800)   # 0.2 s: the wave reaches the first active muscles at 0.13 s
    assert max(sw.force) > 0  # the muscles are pulling
    for X, F in seen:
        scale = np.abs(F).sum()
        tot = F.sum(axis=0)
        torque = np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0])
        assert np.all(np.abs(tot) <= 1e-12 * scale)
        assert abs(torque) <= 1e-12 * scale * np.abs(X).max()


def test_filament_smoothing_leaves_the_fluid_zero_net_force_and_torque():
    """numerics.filament_smooth_h = 1: the grid receives M F (lampreyib.ibsolver.NodeFilter on
    the body's filament filter), and M F of the swimmer's internal forces still sums to zero
    force and zero torque at every step (relative to Σ|F|), while it differs from F by a sizeable
    fraction (the smoothing acts). Bad values are refused."""
    cfg = small()
    cfg.numerics.filament_smooth_h = 1.0
    sw = Swimmer(cfg)
    M = sw.ib.node_filter
    assert M is not None
    seen = stepped_forces(sw, 800)
    assert max(sw.force) > 0
    changed = 0.0
    for X, F in seen:
        G = M.forces(F, X)
        scale = np.abs(F).sum()
        assert np.all(np.abs(G.sum(axis=0)) <= 1e-12 * scale)
        assert abs(np.sum(X[:, 0] * G[:, 1] - X[:, 1] * G[:, 0])) <= 1e-12 * scale * np.abs(X).max()
        changed = max(changed, np.abs(G - F).sum() / scale)
    assert changed > 0.1
    cfg.numerics.filament_smooth_h = -1.0
    with pytest.raises(LampreyError, match="filament_smooth_h"):
        cfg.validate()
        Swimmer(cfg)


def test_coupling_width_keeps_the_fluid_free_of_net_force_and_torque():
    """numerics.coupling_width = 0.5: the fluid sees the sides at half their distance from the
    spine (lampreyib.ibsolver.WidthCoupling), and what it receives of the swimmer's internal
    forces still sums to zero force and zero torque at every step, while it differs from F;
    the key is written only when set; bad values, and the key together with the filament
    smoothing, are refused; c = 0 couples the spine alone (lampreyib.ibsolver.SectionCoupling)."""
    import dataclasses

    from lampreyib.config import SwimmerConfig

    cfg = small()
    assert "coupling_width" not in cfg.to_dict()["numerics"]
    cfg.numerics.coupling_width = 0.5
    assert cfg.to_dict()["numerics"]["coupling_width"] == 0.5
    assert SwimmerConfig.from_dict(cfg.to_dict()).numerics.coupling_width == 0.5
    sw = Swimmer(cfg)
    A = sw.ib.node_filter
    assert A is not None and A.c == 0.5
    seen = stepped_forces(sw, 800)
    assert max(sw.force) > 0
    changed = 0.0
    for X, F in seen:
        G = A.forces(F)
        P = A.positions(X)
        scale = np.abs(G).sum()
        assert np.all(np.abs(G.sum(axis=0)) <= 1e-12 * scale)
        assert abs(np.sum(P[:, 0] * G[:, 1] - P[:, 1] * G[:, 0])) <= 1e-12 * scale * np.abs(X).max()
        changed = max(changed, np.abs(G - F).sum() / scale)
    assert changed > 0.1
    for bad in (1.2, -1.0, -0.1):
        cfg.numerics = dataclasses.replace(cfg.numerics, coupling_width=bad)
        with pytest.raises(LampreyError, match="coupling_width"):
            cfg.validate()
    cfg.numerics = dataclasses.replace(cfg.numerics, coupling_width=0.5, filament_smooth_h=0.5)
    with pytest.raises(LampreyError, match="cannot both be set"):
        cfg.validate()
    from lampreyib.ibsolver import SectionCoupling

    cfg.numerics = dataclasses.replace(cfg.numerics, coupling_width=0.0, filament_smooth_h=0.0, dt=4e-5)
    assert isinstance(Swimmer(cfg).ib.node_filter, SectionCoupling)


def test_ensemble_perturbation_displaces_the_nodes_as_configured():
    """numerics.perturb_nodes_h = ε, perturb_seed = k: at t = 0 every node coordinate is off the
    straight body by a Gaussian of standard deviation ε h (the sample's within 10 % over 2 × 1283
    values), the same for the same seed and independent for another; the rest shape (X0) is
    untouched; at ε = 0 (the default) neither key is written, and the nodes are exactly X0."""
    cfg = small()
    base = Swimmer(cfg)
    assert np.array_equal(base.ib.X, base.X0)
    assert "perturb" not in cfg.to_json()
    cfg.numerics.perturb_nodes_h = 1e-3
    members = []
    for seed in (1, 1, 2):
        cfg.numerics.perturb_seed = seed
        sw = Swimmer(cfg)
        assert np.array_equal(sw.X0, base.X0)
        members.append((sw.ib.X - sw.X0) / (1e-3 * sw.grid.h))
    assert "perturb_seed" in cfg.to_json()
    d1, d1b, d2 = members
    assert np.array_equal(d1, d1b)
    assert abs(d1.std() - 1.0) < 0.1 and abs(d1.mean()) < 0.1
    assert abs(np.corrcoef(d1.ravel(), d2.ravel())[0, 1]) < 0.1


def test_spine_bending_enters_the_forces_and_the_time_step_check():
    """numerics.spine_bending_c = c adds SpineBending's force to the swimmer's (the difference of
    the forces with and without it, at one state, is that force, to 1e-10 of the largest total
    force), and the start-up stiff-link check includes its stiffness: a strong bending (c = 1 on
    the quick profile's wide body) lowers the limit on the quick grid."""
    from lampreyib.body import SpineBending

    cfg = small(t_end=0.3)
    cfg.numerics.spine_bending_c = 0.0   # the profiles have it on: compare with none
    sw = Swimmer(cfg)
    assert sw.bending is None
    for _ in range(600):
        sw.step()
    X, V = sw.ib.X.copy(), sw.ib.U.copy()
    state = sw.state_dict()
    F0 = sw._forces(sw.t, X, V).copy()
    cfg_b = small(t_end=0.3)
    cfg_b.numerics.spine_bending_c = 1.0
    sb = Swimmer(cfg_b)
    sb.load_state(state)
    F1 = sb._forces(sb.t, X, V).copy()
    Fb = SpineBending(sw.body, 1.0).add_forces(X, np.zeros_like(X))
    np.testing.assert_allclose(F1 - F0, Fb, rtol=0, atol=1e-10 * np.abs(F0).max())
    assert np.abs(Fb).max() > 1e3 * 1e-10 * np.abs(F0).max()
    assert sb.dt_limit < 0.9 * sw.dt_limit


def test_link_damping_is_a_dissipative_tension_along_the_links():
    """numerics.link_damping_s = β adds the tension β·K·dℓ/dt on every link: the difference of the
    forces with and without it, at one state, is the force of that tension (to 1e-10 of the
    largest total force: the round-off of a difference of two totals), and its power on the
    nodes is ≤ 0 (it only removes energy)."""
    cfg = small(t_end=0.3)
    sw = Swimmer(cfg)
    for _ in range(1000):   # into the motion: the muscles are on from 0.13 s
        sw.step()
    X, V = sw.ib.X.copy(), sw.ib.U.copy()
    st = sw.ib.structure
    state = sw.state_dict()
    F0 = sw._forces(sw.t, X, V).copy()
    cfg_b = small(t_end=0.3)
    cfg_b.numerics.link_damping_s = 2e-5
    sb = Swimmer(cfg_b)
    sb.load_state(state)
    F1 = sb._forces(sb.t, X, V).copy()
    T = 2e-5 * st.link_K * st.link_rates(X, V)
    Fd = st.forces(X, link_tension=T) - st.forces(X)
    np.testing.assert_allclose(F1 - F0, Fd, rtol=0, atol=1e-10 * np.abs(F0).max())
    assert np.abs(Fd).max() > 1e3 * 1e-10 * np.abs(F0).max()   # the damping is well above that tolerance
    assert float(np.sum(Fd * V)) <= 0.0


def final(d):
    with np.load(d / FINAL_STATE_FILE) as z:
        return {k: z[k] for k in z.files if is_state_key(k)}


def test_resume_is_bit_identical(tmp_path):
    cfg = small()
    a = Swimmer(cfg)
    Runner(a, cfg.to_dict(), tmp_path / "a", cfg.t_end, 80, progress=False).run()
    b = Swimmer(cfg)
    Runner(b, cfg.to_dict(), tmp_path / "b", cfg.t_end, 80, progress=False, stop_after_steps=210).run()
    b2 = Swimmer(cfg)
    Runner(b2, cfg.to_dict(), tmp_path / "b", cfg.t_end, 80, resume=True, progress=False).run()
    fa, fb = final(tmp_path / "a"), final(tmp_path / "b")
    assert set(fa) == set(fb)
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k
    ra, rb = store.Run(tmp_path / "a"), store.Run(tmp_path / "b")
    for g in ("nodes", "muscle", "energy", "vorticity"):
        for k in ra[g]:
            assert np.array_equal(ra[g][k], rb[g][k]), (g, k)


def cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "lampreyib", *args], capture_output=True, text=True,
                          timeout=600, **kw)


def test_sigkill_and_resume_through_cli(tmp_path):
    """`lampreyib run` killed with SIGKILL after a few checkpoints, then `--resume`: the final
    state equals that of an uninterrupted run, bit for bit."""
    cfg = small("VLWσ", t_end=0.6)
    path = tmp_path / "c.json"
    path.write_text(cfg.to_json())
    args = ["run", "VLWs", "--config", str(path), "--no-progress"]
    p = subprocess.Popen([sys.executable, "-m", "lampreyib", *args, "--out", str(tmp_path / "k")],
                         stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while len(store.chunk_files(tmp_path / "k")) < 4 and time.time() < deadline and p.poll() is None:
        time.sleep(0.005)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert not (tmp_path / "k" / store.RUN_FILE).exists(), "the run ended before it was killed"
    r = cli(*args, "--out", str(tmp_path / "k"), "--resume")
    assert r.returncode == 0, r.stderr
    r = cli(*args, "--out", str(tmp_path / "ref"))
    assert r.returncode == 0, r.stderr
    fa, fb = final(tmp_path / "ref"), final(tmp_path / "k")
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k
    # too short for the analysis (no whole cycle): a one-line error
    r = cli("analyze", str(tmp_path / "k"), "--json")
    assert r.returncode == 2 and "too short" in r.stderr


@pytest.mark.parametrize("args,word", [
    (["run", "VLX"], "unknown swimmer code"),
    (["run", "VLWσ", "--t-end", "-1"], "t_end"),
])
def test_bad_run_input(tmp_path, args, word):
    r = cli(*args, "--out", str(tmp_path / "x"))
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], r.stderr
    assert not (tmp_path / "x").exists()


def test_profile_that_a_configuration_file_would_override_is_refused(tmp_path):
    """--config is the whole configuration: a --profile naming another profile than the file's
    would be ignored, so it is refused in one line (run and sweep), and nothing is written; the
    file's own profile, or none, is accepted (the run then fails only on its impossible t_end)."""
    path = tmp_path / "c.json"
    path.write_text(profile("paper", "VLWσ").to_json())
    for cmd in (["run", "VLWσ"], ["sweep", "--codes", "VLWσ"]):
        r = cli(*cmd, "--profile", "quick", "--config", str(path), "--out", str(tmp_path / "x"))
        assert r.returncode == 2 and r.stdout == "", (cmd, r.stdout)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "--profile quick does not apply with --config" in lines[0], r.stderr
        assert "profile 'paper'" in lines[0]
        assert not (tmp_path / "x").exists()
    for extra in (["--profile", "paper"], []):
        r = cli("run", "VLWσ", *extra, "--config", str(path), "--t-end", "-1", "--out", str(tmp_path / "y"))
        assert r.returncode == 2 and "t_end" in r.stderr and "does not apply" not in r.stderr, r.stderr


def test_unstable_configuration_refused(tmp_path):
    cfg = small()
    cfg.numerics.dt = 5e-3
    path = tmp_path / "c.json"
    path.write_text(cfg.to_json())
    r = cli("run", "VLWσ", "--config", str(path), "--out", str(tmp_path / "u"))
    assert r.returncode == 2 and "unstable configuration" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_unwritable_output_and_mismatched_resume(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    r = cli("run", "000S", "--t-end", "0.05", "--out", str(f / "sub"))
    assert r.returncode == 2 and "cannot write" in r.stderr
    out = tmp_path / "r"
    r = cli("run", "000S", "--t-end", "0.05", "--no-progress", "--out", str(out))
    assert r.returncode == 0, r.stderr
    before = (out / store.RUN_FILE).read_bytes()
    r = cli("run", "VLWσ", "--t-end", "0.05", "--out", str(out), "--resume")
    assert r.returncode == 2 and "different configuration" in r.stderr
    r = cli("run", "000S", "--t-end", "0.05", "--out", str(out))
    assert r.returncode == 2 and "already holds a run" in r.stderr
    assert (out / store.RUN_FILE).read_bytes() == before


def test_compact_run_analyses_like_the_full_one(tmp_path):
    """A 1-s quick run, compacted (midline every 4th node, summed work, muscles every 2nd
    segment): the analysis gives the same speed and energetics, and kinematics within 2%."""
    from lampreyib.analysis import analyze

    cfg = small("VLWσ", t_end=1.0)
    cfg.output.checkpoint_s = 0.5
    Runner(Swimmer(cfg), cfg.to_dict(), tmp_path / "full", cfg.t_end, 2000, progress=False).run()
    store.compact(tmp_path / "full", tmp_path / "compact")
    a = analyze(tmp_path / "full", skip_cycles=0)
    b = analyze(tmp_path / "compact", skip_cycles=0)
    for k in ("U_Ls", "CoT", "CP", "W_pos", "W_neg", "Re", "W_pos_mrate", "W_neg_mrate", "CoT_mrate",
              "W_pos_win", "W_neg_win", "CoT_win"):
        assert b[k] == pytest.approx(a[k], rel=1e-9), k
    # the windowed, pooled split: exact net work, and less positive work than the per-step split
    assert a["W_pos_win"] + a["W_neg_win"] == pytest.approx(a["W_pos"] + a["W_neg"], rel=1e-9)
    assert 0 < a["W_pos_win"] < a["W_pos"]
    for k in ("A_L", "St"):
        assert b[k] == pytest.approx(a[k], rel=0.02), k
    run = store.Run(tmp_path / "compact")
    assert run["nodes"]["X"].shape[1] == 161 and run["muscle"]["Pc"].shape[1] == sum(1 for _ in range(0, 564, 2))
    assert run.provenance["compacted_from"].endswith("full")


@pytest.mark.parametrize("filtered", [True, False])
def test_work_split_at_two_rates(filtered):
    """The work is split by sign at each step's link rate and, beside it, at the rate the
    muscles see. Without smoothing and filter the two are the same to the bit; with them the
    split at the smoothed rate is smaller in both parts (the raw rate's jitter is left out)."""
    cfg = small("VLWσ", t_end=0.6)
    if not filtered:
        cfg.numerics.muscle_rate_filter_s = 0.0
        cfg.numerics.muscle_rate_smooth_h = 0.0
    sw = Swimmer(cfg)
    while sw.t < 0.6 - 0.5 * sw.dt:
        sw.step()
    wp, wn, mp, mn = (getattr(sw, k).sum() for k in ("W_pos", "W_neg", "W_pos_mrate", "W_neg_mrate"))
    assert wp > 0 and wn < 0
    if not filtered:
        assert np.array_equal(sw.W_pos, sw.W_pos_mrate) and np.array_equal(sw.W_neg, sw.W_neg_mrate)
    else:
        assert mp < wp and mn > wn


def test_work_splits_reads_both_layouts():
    """store.work_splits gives the standard names for runs of either layout."""
    rng = np.random.default_rng(0)
    a, b = np.cumsum(rng.uniform(0, 1, (5, 3)), axis=0), -np.cumsum(rng.uniform(0, 1, (5, 3)), axis=0)
    new = store.work_splits({"W_pos": a, "W_neg": b, "W_pos_mrate": a.sum(1) / 2, "W_neg_mrate": b.sum(1) / 2},
                            total=True)
    old = store.work_splits({"W_pos": a / 2, "W_neg": b / 2, "W_pos_raw": a.sum(1), "W_neg_raw": b.sum(1)},
                            total=True)
    for k in ("W_pos", "W_neg", "W_pos_mrate", "W_neg_mrate"):
        np.testing.assert_allclose(new[k], old[k], rtol=1e-14)
    for k in ("W_pos_win", "W_neg_win"):   # only the new layout holds the per-step split per segment
        assert k in new and k not in old
    # pooled over groups of segments: the same net work, at most the unpooled positive work
    g = store.work_splits({"W_pos": a, "W_neg": b}, groups=np.array([0, 0, 1]))
    assert g["W_pos_win"][-1] <= new["W_pos_win"][-1] + 1e-12
    np.testing.assert_allclose(g["W_pos_win"] + g["W_neg_win"], new["W_pos_win"] + new["W_neg_win"], rtol=1e-13)
    plain = store.work_splits({"W_pos": a, "W_neg": b})
    assert set(plain) == {"W_pos", "W_neg", "W_pos_win", "W_neg_win"} and plain["W_pos"].shape == (5, 3)
    np.testing.assert_allclose(plain["W_pos_win"][-1] + plain["W_neg_win"][-1], (a + b)[-1].sum() - (a + b)[0].sum(),
                               rtol=1e-13)


def test_window_split_known_answer():
    """Per-step work of two segments: a 1-s sine (opposite phases) plus a jitter of ±J that
    alternates every step. Split per step, the jitter adds ≈ J per step to each part; split over
    10-ms sampling intervals (100 steps, sign changes on interval boundaries) it cancels, and
    the parts are those of the sines alone, to round-off. The net work is the same in both."""
    dt, A, J = 1e-4, 2.0, 5.0
    n = 20000
    t = (np.arange(n) + 0.5) * dt
    smooth = A * dt * np.column_stack([np.sin(2 * np.pi * t), -np.sin(2 * np.pi * t)])
    jit = J * dt * np.where(np.arange(n) % 2 == 0, 1.0, -1.0)[:, None] * np.ones((1, 2))
    p = smooth + jit
    zero = np.zeros((1, 2))
    Wp = np.concatenate([zero, np.cumsum(np.maximum(p, 0), axis=0)])[::100]
    Wn = np.concatenate([zero, np.cumsum(np.minimum(p, 0), axis=0)])[::100]
    wp, wn = store.window_split(Wp, Wn)
    exact_pos = np.maximum(smooth, 0).sum()
    assert abs(wp[-1] - exact_pos) < 1e-12 * exact_pos
    assert abs(wn[-1] + np.maximum(-smooth, 0).sum()) < 1e-12 * exact_pos
    assert abs(exact_pos - 2 * 2 * A / np.pi) < 1e-6 * exact_pos     # ∫ of the sines' positive parts, 2 s
    assert Wp[-1].sum() > 2.0 * wp[-1]                              # the per-step split counts the jitter
    np.testing.assert_allclose(wp[-1] + wn[-1], Wp[-1].sum() + Wn[-1].sum(), rtol=1e-12, atol=1e-12)


def test_pooled_window_split_known_answer():
    """Segments 0 and 1 (one stretch) exchange work: +q and −q every step; segment 2 (another
    stretch) does +p. Pooled, the exchange cancels and the positive work is p's alone; per
    segment it counts q. pool_groups puts segments 0.2 h apart into stretches of 2 h (ten
    each), per side."""
    n, q, p = 1000, 3.0, 0.5
    steps = np.column_stack([np.full(n, q), np.full(n, -q), np.full(n, p)])
    zero = np.zeros((1, 3))
    Wp = np.concatenate([zero, np.cumsum(np.maximum(steps, 0), axis=0)])[::10]
    Wn = np.concatenate([zero, np.cumsum(np.minimum(steps, 0), axis=0)])[::10]
    wp, wn = store.window_split(Wp, Wn, groups=np.array([7, 7, 9]))
    assert wp[-1] == pytest.approx(n * p, rel=1e-12) and wn[-1] == 0.0
    wp1, _ = store.window_split(Wp, Wn)
    assert wp1[-1] == pytest.approx(n * (p + q), rel=1e-12)
    h = 0.5
    side = np.r_[np.zeros(40, int), np.ones(40, int)]
    s = np.r_[np.arange(40), np.arange(40)] * 0.2 * h + 1.0
    lab = store.pool_groups(side, s, h, pool_h=2.0)
    assert len(np.unique(lab)) == 8
    for g in np.unique(lab):
        assert (lab == g).sum() == 10 and len(np.unique(side[lab == g])) == 1
    with pytest.raises(LampreyError):
        store.window_split(Wp, Wn, groups=np.array([0, 1]))


def test_grid_rows_are_even_and_fft_friendly():
    """The swimmer's number of grid rows is the smallest even number ≥ the domain height in
    cells with no prime factor above 5: 614.4 cells (a 9 L high paper-profile domain) gives 640,
    not 626 = 2 · 313 (an odd fast size plus one), and the paper profile's 204.8 gives 216."""
    from lampreyib.swimmer import fft_rows

    def smooth(m):
        for p in (2, 3, 5):
            while m % p == 0:
                m //= p
        return m == 1

    for n in range(2, 3000):
        ny = fft_rows(n)
        assert ny >= n and ny % 2 == 0 and smooth(ny), n
        assert not any(m % 2 == 0 and smooth(m) for m in range(n, ny)), n
    assert fft_rows(614.4) == 640 and fft_rows(204.8) == 216


def test_advection_kappa_setting():
    """fluid.kappa (the advection scheme's κ) reaches the fluid solver; at its default of 1/3 it is
    left out of the written configuration, so the configuration hashes of runs stored before the
    setting existed are unchanged (a configuration written before it reads back to the same dict);
    out of [-1, 1] it is refused with a message naming it."""
    import json
    import os

    cfg = small()
    assert "kappa" not in cfg.to_dict()["fluid"] and Swimmer(cfg).ib.fluid.kappa == pytest.approx(1.0 / 3.0)
    cfg.fluid.kappa = 1.0
    d = cfg.to_dict()
    assert d["fluid"]["kappa"] == 1.0
    from lampreyib.config import SwimmerConfig

    back = SwimmerConfig.from_dict(json.loads(json.dumps(d)))
    assert back.fluid.kappa == 1.0 and Swimmer(back).ib.fluid.kappa == 1.0
    for bad in (1.5, -2.0, True, "1/3"):
        cfg.fluid.kappa = bad
        with pytest.raises(LampreyError, match="fluid.kappa"):
            cfg.validate()
    # a configuration written before the setting existed (the L/137 sweep's) reads back to the same
    # dict, so runs started from it can be resumed
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "dev", "swimming",
                        "sweep_nx1024_cb.json")
    with open(path, encoding="utf-8") as f:
        old = json.load(f)
    assert SwimmerConfig.load(path).to_dict() == old
    assert store.config_hash(SwimmerConfig.load(path).to_dict()) == store.config_hash(old)
    # so does numerics.spine_bending_c at its default (0), and a non-zero one is written
    no_bend = small()
    no_bend.numerics.spine_bending_c = 0.0
    assert "spine_bending_c" not in no_bend.to_dict()["numerics"]
    assert SwimmerConfig.from_dict(json.loads(json.dumps(no_bend.to_dict()))).numerics.spine_bending_c == 0.0
    # the profiles have it on, and it is written
    with_bend = small()
    assert with_bend.to_dict()["numerics"]["spine_bending_c"] == 0.01
    assert SwimmerConfig.from_dict(json.loads(json.dumps(with_bend.to_dict()))).numerics.spine_bending_c == 0.01


def test_link_damping_lowers_the_checked_dt_limit():
    """With the links' explicit damping the run's stability check uses the damped limit
    (lampreyib.ibsolver.damped_dt_limit): a time step the undamped body allows is refused, with
    a message naming the damping, once β is large enough to make it unstable."""
    cfg = small()
    sw = Swimmer(cfg)
    dt_c = sw.dt_limit
    assert cfg.numerics.dt < dt_c
    # β with −β + sqrt(β² + dt_c²) = dt/2: unstable at this dt
    dt = cfg.numerics.dt
    cfg.numerics.link_damping_s = (dt_c ** 2 - (dt / 2) ** 2) / dt
    with pytest.raises(LampreyError, match="unstable configuration.*link damping"):
        Swimmer(cfg)
