"""Energetics and kinematics on synthetic inputs with known answers."""
import numpy as np
import pytest

from lampreyib import energetics as en
from lampreyib import kinematics as kin
from lampreyib.errors import LampreyError

L = 4 * np.pi


def travelling_wave(U=0.5 * L, lam=0.8 * L, f=1.0, a=lambda s: 0.02 * L + 0.04 * s, n=641, T=4.0, fps=50):
    """Midline swimming along +x at speed U, head at index 0, with y = a(s) sin(2π(s/λ − f t))."""
    t = np.arange(int(T * fps) + 1) / fps
    s = np.linspace(0, L, n)
    X = np.empty((t.size, n, 2))
    X[..., 0] = U * t[:, None] - s[None, :]
    X[..., 1] = a(s)[None, :] * np.sin(2 * np.pi * (s[None, :] / lam - f * t[:, None]))
    return t, X


def test_speed_amplitude_strouhal_reynolds():
    """Constant envelope a and λ = L: COM moves straight at U, the tail tip sweeps ±a, so A = 2a."""
    a = 0.06 * L
    t, X = travelling_wave(lam=L, a=lambda s: np.full_like(s, a), fps=100)
    out = kin.summary(t, X, L, 1.0, 4.0, frequency=1.0, nu=0.01, v_act=1.0 * L)
    assert out["U_Ls"] == pytest.approx(0.5, rel=1e-6)
    assert out["A"] == pytest.approx(2 * a, rel=2e-3)
    assert out["St"] == pytest.approx(2 * a / (0.5 * L), rel=2e-3)
    assert out["Re"] == pytest.approx(0.5 * L * L / 0.01, rel=1e-6)
    assert out["direction"] == pytest.approx([1.0, 0.0], abs=1e-9)


@pytest.mark.parametrize("lam_L", [1.0, 0.8])
def test_amplitude_envelope_of_a_travelling_wave(lam_L):
    """y = a(s) sin(2π(s/λ − t)) with a growing envelope: relative to the centre of mass (the mean
    node, which sways with mean_s[a e^{iφ}]) each node sweeps 2 |a(s) e^{iφ(s)} − mean_s[a e^{iφ}]|
    peak to peak, φ = 2πs/λ; the last node's value is the tail-beat amplitude."""
    lam = lam_L * L
    t, X = travelling_wave(lam=lam, fps=400)
    s = np.linspace(0, L, X.shape[1])
    z = (0.02 * L + 0.04 * s) * np.exp(2j * np.pi * s / lam)
    want = 2 * np.abs(z - z.mean())
    frac, A = kin.amplitude_envelope(t, X, 1.0, 4.0)
    # arclength along the wavy midline, from the analytic slope y_s (each frame, then their mean)
    k = 2 * np.pi / lam
    ph = k * s[None, :] - 2 * np.pi * t[(t >= 1.0 - 1e-9) & (t <= 4.0 + 1e-9), None]
    ys = 0.04 * np.sin(ph) + (0.02 * L + 0.04 * s) * k * np.cos(ph)
    g = np.sqrt(1 + ys ** 2)
    arc = np.concatenate([np.zeros((g.shape[0], 1)), np.cumsum(0.5 * (g[:, 1:] + g[:, :-1]) * np.diff(s), 1)], 1)
    assert frac == pytest.approx(arc.mean(0) / arc.mean(0)[-1], abs=1e-5)
    assert np.max(np.abs(frac - s / L)) > 1e-3   # (the wave's arclength is not s: the check has teeth)
    # sampling a sinusoid at 400 frames per period misses its extremes by at most 1 − cos(π/400)
    assert np.max(np.abs(A - want)) <= 1e-4 * want.max()
    tail = kin.tail_amplitude(t, X[:, -1], X.mean(1), np.array([1.0, 0.0]), 1.0, 4.0)
    assert A[-1] == pytest.approx(tail, rel=1e-12)
    with pytest.raises(LampreyError, match="no whole cycle"):
        kin.amplitude_envelope(t, X, 1.0, 1.5)


@pytest.mark.parametrize("lam_L,f", [(0.8, 1.0), (0.67, 1.0), (1.0, 0.8)])
def test_wavelength_and_wave_speed(lam_L, f):
    """A small-amplitude travelling wave (arclength ≈ x-extent): wavelength and wave speed λf
    within 1%, and the phase lag 1 − V_mech/V_act from the measured speed."""
    lam = lam_L * L
    t, X = travelling_wave(lam=lam, f=f, a=lambda s: np.full_like(s, 0.01 * L), fps=100)
    w, c = kin.body_wave(t, X, L, 1.0, 4.0)
    assert w == pytest.approx(lam, rel=0.01)
    assert c == pytest.approx(lam * f, rel=0.01)
    out = kin.summary(t, X, L, 1.0, 4.0, frequency=f, v_act=0.93 * L)
    assert out["phase_lag"] == pytest.approx(1 - c / (0.93 * L), rel=1e-12)


def test_body_wave_with_node_scale_noise():
    """An IB midline carries kinks at the node scale (here lateral noise of 3e-4 cm on nodes
    0.02 cm apart, as on the paper-profile swimmer, whose raw curvature it would dominate).
    The smoothed curvature still gives λ and the wave speed within 3%."""
    lam = 0.8 * L
    t, X = travelling_wave(lam=lam, a=lambda s: np.full_like(s, 0.03 * L), fps=50)
    rng = np.random.default_rng(1)
    X = X.copy()
    X[..., 1] += 3e-4 * rng.standard_normal(X.shape[:2])
    k_raw, _ = kin.curvature(X[:1])
    k_true = (0.03 * L) * (2 * np.pi / lam) ** 2
    assert np.std(k_raw[0]) > 3 * k_true        # the noise swamps the raw curvature
    w, c = kin.body_wave(t, X, L, 1.0, 4.0)
    assert w == pytest.approx(lam, rel=0.03)
    assert c == pytest.approx(lam, rel=0.03)


def test_wave_speed_with_growing_envelope():
    """With an amplitude growing fivefold towards the tail, the extrema of curvature are no longer
    at fixed phases of the wave, so peak tracking (the paper's method) is biased: here the speed
    comes out about 5% and the wavelength about 7% below λf and λ. The test bounds the bias
    (8% and 10%) so that a change of method that makes it worse is caught."""
    lam = 0.8 * L
    t, X = travelling_wave(lam=lam, a=lambda s: 0.01 * L + 0.04 * s, fps=100)
    w, c = kin.body_wave(t, X, L, 1.0, 4.0)
    assert c == pytest.approx(lam, rel=0.08)
    assert w == pytest.approx(lam, rel=0.10)


def test_curvature_of_circle():
    th = np.linspace(0, np.pi, 400)
    X = np.stack([3 * np.cos(th), 3 * np.sin(th)], axis=-1)[None]
    k, s = kin.curvature(X)
    np.testing.assert_allclose(k[0, 2:-2], 1 / 3, rtol=1e-4)
    assert s[0, -1] == pytest.approx(3 * np.pi, rel=2e-3)  # (midpoint of the last segment)
    # resampled and smoothed, with node-scale noise of 1e-4 of the radius added
    rng = np.random.default_rng(0)
    Xn = X + 3e-4 * rng.standard_normal(X.shape)
    k2, _ = kin.curvature(Xn, n=201, window=2.0)
    np.testing.assert_allclose(k2[0, 10:-10], 1 / 3, rtol=2e-2)
    k3, _ = kin.curvature(Xn)
    assert np.abs(k3[0] - 1 / 3).max() > 0.1  # unsmoothed differences amplify the noise


def test_work_and_cost_of_transport():
    """A segment with F = F0 (1 + sin ωt)/2 and L = L0 + a cos ωt over whole cycles:
    analytic W+ and W−; CoT and C_P from their definitions."""
    t = np.linspace(0, 2, 20001)
    w = 2 * np.pi
    F0, a = 100.0, 0.1
    F = F0 * (1 + np.sin(w * t)) / 2
    dL = -a * w * np.sin(w * t)
    # the power is −F·dL/dt = F0 a w (sin + sin²)/2
    # per cycle: ∫ (sin + sin²) over the positive/negative parts, done numerically on a fine grid
    tt = np.linspace(0, 1, 200001)
    p = F0 * a * w * (np.sin(w * tt) + np.sin(w * tt) ** 2) / 2
    wp = np.trapezoid(np.maximum(p, 0), tt) * 2
    wn = np.trapezoid(np.minimum(p, 0), tt) * 2
    r = en.work(t, F[:, None], dL[:, None], 0, 2, omega=0.2)
    assert r["W_pos"] == pytest.approx(wp, rel=1e-6)
    assert r["W_neg"] == pytest.approx(wn, rel=1e-6)
    assert r["W_pos"] + r["W_neg"] == pytest.approx(F0 * a * w / 2 * 0.5 * 2, rel=1e-6)  # net = ∫ sin²
    c = en.cost_of_transport(t, F[:, None], dL[:, None], U=2.0, body_mass=3.0, perimeter=5.0, t0=0, t1=2)
    P_mean = (wp + 0.2 * abs(wn)) / 2
    assert c["P"] == pytest.approx(P_mean, rel=1e-6)
    assert c["CoT"] == pytest.approx(P_mean / (2.0 * 3.0) * 1e-4, rel=1e-6)
    assert c["CP"] == pytest.approx(P_mean / (0.5 * 5.0 * 8.0), rel=1e-6)


def test_bad_input():
    t, X = travelling_wave()
    with pytest.raises(LampreyError, match="frames"):
        kin.summary(t[:-1], X, L, 1, 3)
    with pytest.raises(LampreyError, match="omega"):
        en.work(t, np.ones((t.size, 1)), np.ones((t.size, 1)), 0, 1, omega=-1)
    with pytest.raises(LampreyError, match="positive"):
        en.cost_of_transport(t, np.ones((t.size, 1)), np.ones((t.size, 1)), U=0, body_mass=1,
                             perimeter=1, t0=0, t1=1)


def test_analysis_window_after_six_beats():
    """The paper measures after 6 tail beats: a 10-s run is analysed over 6–10 s; runs too short
    for that use their second half (whole cycles)."""
    from lampreyib.analysis import analysis_window
    assert analysis_window(10.0) == (6.0, 10.0)
    assert analysis_window(7.0) == (6.0, 7.0)
    assert analysis_window(3.0) == (1.0, 3.0)
    assert analysis_window(6.5) == (3.0, 6.0)
    with pytest.raises(LampreyError):
        analysis_window(0.9)


@pytest.mark.parametrize("fps", [25, 100])
def test_wave_speed_does_not_depend_on_the_frame_rate(fps):
    """The crest tracker fits each crest's whole passage, so sampling the same growing-envelope
    wave at 25 or 100 frames/s instead of 50 moves the wave speed by less than 0.5 %."""
    wave = dict(lam=0.8 * L, a=lambda s: 0.01 * L + 0.04 * s)
    c50 = kin.body_wave(*travelling_wave(fps=50, **wave), L, 1.0, 4.0)[1]
    c = kin.body_wave(*travelling_wave(fps=fps, **wave), L, 1.0, 4.0)[1]
    assert c == pytest.approx(c50, rel=5e-3)


def test_wave_speed_of_a_wave_that_speeds_up_along_the_body():
    """A wave whose crests speed up from 0.6 to 1.4 L/s along the body (y = a sin 2πf(τ(s) − t),
    τ' = 1/c(s)). The tracker's speed is the duration-weighted mean of least-squares slopes
    of s(t) over each crest's passage: computed here from the exact crest paths between 0.15 L
    and 0.95 L, the estimate is within 3 % of it."""
    c0, c1 = 0.6 * L, 1.4 * L
    s = np.linspace(0, L, 641)
    c_s = c0 + (c1 - c0) * s / L
    tau = np.concatenate([[0.0], np.cumsum(np.diff(s) / (0.5 * (c_s[1:] + c_s[:-1])))])
    fps, T = 50, 6.0
    t = np.arange(int(T * fps) + 1) / fps
    X = np.empty((t.size, s.size, 2))
    X[..., 0] = -s[None, :]
    X[..., 1] = 0.01 * L * np.sin(2 * np.pi * (tau[None, :] - t[:, None]))
    lam, c = kin.body_wave(t, X, L, 1.0, 5.0)
    # exact crest paths: s(t) where τ(s) = t − k/2, sampled at the frames inside [1, 5] s
    slopes, w = [], []
    for k in range(-20, 20):
        ts = t[(t >= 1.0 - 1e-9) & (t <= 5.0 + 1e-9)]
        ss = np.interp(ts - 0.5 * k, tau, s, left=np.nan, right=np.nan)
        ok = np.isfinite(ss) & (ss > 0.15 * L) & (ss < 0.95 * L)
        if ok.sum() >= 3 and np.ptp(ss[ok]) >= 0.3 * L:
            slopes.append(np.polyfit(ts[ok], ss[ok], 1)[0])
            w.append(np.ptp(ts[ok]))
    ref = np.dot(slopes, w) / np.sum(w)
    # (measured: 2.4 % low; the curvature extrema sit slightly off the crests of y where the
    # wavelength changes along the body, and the last ones are lost near 0.95 L)
    assert c == pytest.approx(ref, rel=0.03)


def test_centreline_between_the_sides():
    """With lateral nodes the centreline is their midpoint; without, the stored midline."""
    rng = np.random.default_rng(0)
    X = rng.standard_normal((4, 9, 2))
    static = {"midline": np.array([0, 1, 2]), "left": np.array([3, 4, 5]), "right": np.array([6, 7, 8])}
    np.testing.assert_allclose(kin.centreline(X, static), 0.5 * (X[:, 3:6] + X[:, 6:9]))
    np.testing.assert_array_equal(kin.centreline(X, {"midline": np.array([2, 0])}), X[:, [2, 0]])


def test_body_wave_rejects_an_unknown_method():
    t, X = travelling_wave(fps=50)
    with pytest.raises(LampreyError, match="method"):
        kin.body_wave(t, X, L, 1.0, 4.0, method="phase")
