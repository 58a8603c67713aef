"""Tests of lampreyib.body and lampreyib.activation: the lamprey body, its calibration, the wave.

Tolerances
- counts and index arrays: exact.
- widths against the closed-form Kern & Koumoutsakos profile: 1e-12 cm; area against the
  closed form: 1e-6 relative (composite trapezoid on 20001 clustered points).
- rest body force: |F| ≤ 1e-12·Σ K·R (round-off of L − R); internal forces with random
  deformation and muscle tension: |ΣF|, |ΣX×F| ≤ 1e-12 relative to Σ|F| (and Σ|X||F|).
- the default (thin) body: greatest width 0.2906 cm and perimeter 25.3203 cm (the authors'
  analysis code) within 1 % each.
- bending test of the default body (active body, outside the stiffness floor): median |EI
  error| ≤ 2 %, 90th percentile ≤ 10 %, worst over 0.15–0.93 L ≤ 20 % (the measured EI
  carries the truss's short-scale end effects; the largest errors sit near the width
  profile's kink at s = 0.95 L); bending towards +y and −y agree to 1e-6 (mirror symmetry);
  calibrate() reproduces each named profile's constants to 1 %.
- activation: duty 0.36 to 1e-3 (time step 1e-4 s over 10 periods); the sides half a period
  apart exactly (to the sampling step); wave speed from a fit of onset time vs arclength to
  1e-3 relative; the active fraction of each side within [0.28, 0.34] at every instant.
"""
import math

import numpy as np
import pytest

from lampreyib import activation as A
from lampreyib import body as B
from lampreyib.errors import LampreyError


@pytest.fixture(scope="module")
def body():
    return B.build_body()


@pytest.fixture(scope="module")
def bent(body):
    return B.bending_test(body)


#: the two named profiles' (wh = sb, wt = wh/4) in cm, from MODEL.md §2 (the thin one: a greatest
#: width of 0.2906 cm, the authors' analysis code) and Kern & Koumoutsakos (the wide one, 0.04 L)
WH = {"thin": 0.1453, "wide": 0.04 * 4 * math.pi}


def kk_half_width(s, L, wh=WH["thin"]):
    sb, st, wt = wh, 0.95 * L, wh / 4
    if s < sb:
        return math.sqrt(max(2 * wh * s - s * s, 0.0))
    if s < st:
        return wh - (wh - wt) * ((s - sb) / (st - sb)) ** 2
    return wt * (L - s) / (L - st)


# ----------------------------------------------------------------------------- geometry
def test_counts(body):
    st = body.structure
    assert body.midline.shape == (641,) and body.left.shape == (321,) and body.right.shape == (321,)
    assert st.n_nodes == 641 + 2 * 321
    assert len(np.unique(np.concatenate([body.midline, body.left, body.right]))) == st.n_nodes
    n_links = {k: len(range(*sl.indices(st.n_links))) for k, sl in body.links.items()}
    assert n_links["midline"] == 640 and n_links["left"] == 320 and n_links["right"] == 320
    assert n_links["cross_left"] == n_links["cross_right"] == 321
    assert st.link_kind[body.links["left"]].tolist() == [1] * 320  # tension-only collagen
    assert st.link_kind[body.links["midline"]].tolist() == [0] * 640
    assert body.n_segments == 320 and body.n_passive == 38  # s_mid < 0.12 L
    assert np.array_equal(st.link_a[body.muscle_left], body.left[:-1])
    assert np.array_equal(st.link_b[body.muscle_right], body.right[1:])
    assert np.all(st.link_K > 0)


@pytest.mark.parametrize("profile", ["thin", "wide"])
def test_widths(profile):
    body = B.build_body(B.BodyConfig(width_profile=profile))
    L = body.length
    assert L == pytest.approx(4 * math.pi)
    w = np.array([2 * kk_half_width(s, L, WH[profile]) for s in body.s_lat])
    assert np.max(np.abs(body.w_lat - w)) < 1e-12
    assert np.all(body.w_lat[1:-1] > 0) and body.w_lat[0] == 0 and body.w_lat[-1] == pytest.approx(0, abs=1e-15)
    X = body.X0
    assert np.allclose(X[body.left, 1] - X[body.midline[::2], 1], w / 2, atol=1e-12)
    assert np.allclose(X[body.right, 1] - X[body.midline[::2], 1], -w / 2, atol=1e-12)
    assert np.allclose(X[body.left, 0], X[body.midline[::2], 0])
    assert np.allclose(np.diff(X[body.left, 0]), L / 320)
    assert body.w_max == pytest.approx(2 * WH[profile], rel=1e-9)
    assert np.allclose(body.taper, body.config.width_of(body.s_muscle) / body.w_max)
    assert np.allclose(body.L0, np.hypot(np.diff(X[body.left, 0]), np.diff(X[body.left, 1])))


def test_thin_body_is_the_authors(body):
    """The default body is the one of the authors' analysis code (tytell/neuromech,
    CFD/makeforcecoefs.m): greatest width ('height') 0.2906 cm and perimeter 25.3203 cm, each
    within 1 %; the perimeter measured their way, through the nodes (tip, one side, tail tip,
    the other side), and along the smooth outline; each lateral pair opposite a midline node."""
    assert body.config.width_profile == "thin"
    assert body.w_max == pytest.approx(0.2906, rel=0.01)
    assert B.node_outline_perimeter(body) == pytest.approx(25.3203, rel=0.01)
    assert body.perimeter == pytest.approx(25.3203, rel=0.01)
    # the wide profile's perimeter is 1.7 % longer: the 1 % test tells the two apart
    wide = B.build_body(B.BodyConfig(width_profile="wide"))
    assert B.node_outline_perimeter(wide) > 1.015 * 25.3203
    X = body.X0
    assert np.array_equal(X[body.left, 0], X[body.midline[::2], 0])
    assert np.array_equal(X[body.right, 0], X[body.midline[::2], 0])


def test_area_mass_perimeter(body):
    L = body.length
    wh = WH["thin"]
    sb, st, wt = wh, 0.95 * L, wh / 4
    half = math.pi * wh ** 2 / 4 + (st - sb) * (wh - (wh - wt) / 3) + wt * (L - st) / 2
    assert body.area == pytest.approx(2 * half, rel=1e-6)
    assert body.mass == pytest.approx(body.area)  # rho = 1
    assert body.mass_weights.sum() == pytest.approx(body.mass, rel=1e-12)
    assert np.all(body.mass_weights[body.left] == 0)
    # the perimeter is a little more than twice the length
    assert 2 * L < body.perimeter < 2 * L + 4 * wh
    c = body.centre_of_mass(body.X0)
    assert c[1] == pytest.approx(0.0, abs=1e-12)
    assert 0.3 * L < c[0] < 0.5 * L


def test_custom_width_and_placement():
    cfg = B.BodyConfig(width=lambda s: 0.5 + 0 * s, x_head=3.0, y_mid=-1.0, n_segments=40)
    b = B.build_body(cfg)
    assert b.structure.n_nodes == 81 + 2 * 41
    assert np.allclose(b.X0[b.left, 1], -0.75) and b.X0[b.midline[0], 0] == 3.0
    assert b.area == pytest.approx(0.5 * cfg.length, rel=1e-9)


# ----------------------------------------------------------------------------- forces
def test_rest_body_has_zero_force(body):
    st = body.structure
    F = st.forces(body.X0)
    assert np.abs(F).max() <= 1e-12 * np.sum(st.link_K * st.link_R)


@pytest.mark.parametrize("seed", range(3))
def test_internal_forces_balance(body, seed):
    rng = np.random.default_rng(seed)
    st = body.structure
    X = body.X0 + 0.01 * rng.standard_normal(body.X0.shape)
    # and a rigid rotation plus translation, so the torque is not about the origin by accident
    th = rng.uniform(0, 2 * np.pi)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    X = X @ R.T + rng.uniform(-5, 5, 2)
    T = np.zeros(st.n_links)
    T[body.muscle_left] = rng.uniform(0, 1e5, 320)
    T[body.muscle_right] = rng.uniform(0, 1e5, 320)
    for tension in (None, T):
        F = st.forces(X, link_tension=tension)
        scale = np.abs(F).sum()
        assert np.abs(F.sum(axis=0)).max() <= 1e-12 * scale
        torque = np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0])
        assert abs(torque) <= 1e-12 * np.sum(np.hypot(*X.T) * np.hypot(*F.T))


def test_muscle_drive_tension(body):
    d = A.MuscleDrive(body, "VLWσ")
    assert d.n_active == 2 * (320 - 38)
    Lr, Vr = d.inputs(body.X0, np.zeros_like(body.X0))
    assert np.allclose(Lr, 1.0, atol=1e-14) and np.all(Vr == 0)
    Pc = np.linspace(0, 1, d.n_active)
    T = d.link_tension(Pc)
    muscle = np.zeros(body.structure.n_links, dtype=bool)
    muscle[d.links[d.active_index]] = True
    assert np.all(T[~muscle] == 0)
    assert np.allclose(T[d.links[d.active_index]], d.Fmax * d.taper[d.active_index] * Pc)
    assert d.Fmax == pytest.approx(0.35 * A.P0_CGS * body.w_max / 6)   # the thin body's calibrated default (activation.FMAX_FACTOR)
    # a contracting left side bends the body towards the left (+y): positive curvature
    st = body.structure
    Tl = np.zeros(st.n_links)
    Tl[d.links[d.active_index[d.side[d.active_index] == A.LEFT]]] = 1e3
    X, _ = B.solve_static(body, st.forces(body.X0, link_tension=Tl))  # small load: dead-load approximation
    kap = B.section_curvature(body, X)
    mid = (body.s_muscle > 0.2 * body.length) & (body.s_muscle < 0.9 * body.length)
    assert np.all(kap[mid] > 0)


# ----------------------------------------------------------------------------- bending test
def test_bending_test_matches_target(body, bent):
    e = B.ei_errors(body, bent)
    # round-off floor: positions ~12 cm carry 2.7e-15 cm of error, times K ~4e8 dyn/cm²
    assert bent["residual"] < 1e-6
    assert e["median"] <= 0.02
    assert e["p90"] <= 0.10
    s, rel = bent["s"], np.abs(bent["rel_error"])
    mid = (s > 0.15 * body.length) & (s < 0.93 * body.length)
    assert np.nanmax(rel[mid]) <= 0.20
    # the moment carried across each cut is the moment of the applied loads (statics)
    assert np.allclose(bent["moment"], 1e-3 * bent["EI_target"], rtol=2e-3, atol=1e-6 * bent["moment"].max())


def test_bending_symmetric(body, bent):
    other = B.bending_test(body, sign=-1)
    m = B.active_mask(body, bent["s"])
    assert np.allclose(other["EI_measured"][m], bent["EI_measured"][m], rtol=1e-6)


@pytest.mark.parametrize("profile", ["thin", "wide"])
def test_calibrate_reproduces_defaults(profile):
    cfg = B.calibrate(B.BodyConfig(width_profile=profile, c_lat=0.6, lat_exponent=0.2))
    c_lat, lat_exponent = B.BodyConfig(width_profile=profile).lateral_constants()
    assert cfg.c_lat == pytest.approx(c_lat, rel=0.01)
    assert cfg.lat_exponent == pytest.approx(lat_exponent, abs=0.01)


# ----------------------------------------------------------------------------- activation
def test_duty_and_side_lag(body):
    w = A.ActivationWave(length=body.length)
    dt = 1e-4
    t = np.arange(2, 12, dt)  # after the start of the wave
    s = body.s_muscle[[40, 150, 300]]
    uL = np.array([w.stimulus(tt, s, "left") for tt in t])
    uR = np.array([w.stimulus(tt, s, "right") for tt in t])
    assert np.allclose(uL.mean(axis=0), 0.36, atol=1e-3)
    assert np.allclose(uR.mean(axis=0), 0.36, atol=1e-3)
    k = int(round(0.5 / dt))
    # u_right(t) = u_left(t − T/2), up to switching instants that fall between samples
    assert np.mean(uR[k:] != uL[:-k]) < 1e-3
    # the passive head is never stimulated
    assert np.all(np.array([w.stimulus(tt, body.s_muscle[:38], 0) for tt in t[::100]]) == 0)
    # the two sides are never on together at the same place (silence between them)
    assert not np.any((uL == 1) & (uR == 1))


def test_wave_speed(body):
    w = A.ActivationWave(length=body.length, vact=0.93)
    dt = 1e-4
    t = np.arange(0.0, 2.0, dt)
    s = body.s_muscle[body.active]
    u = np.array([w.stimulus(tt, s, 0) for tt in t])
    assert np.all(u[0] == 0)  # nothing before the first wave
    on = np.argmax(np.diff(u, axis=0) > 0, axis=0) + 1  # first switch-on
    onset = t[on]
    slope = np.polyfit(s, onset, 1)[0]
    assert 1.0 / slope == pytest.approx(0.93 * body.length, rel=1e-3)
    assert np.allclose(onset, w.onset(s, 0, cycle=0), atol=1.5 * dt)


def test_one_third_active(body):
    w = A.ActivationWave(length=body.length)
    t = np.linspace(0, 2, 2001)
    for side in (0, 1):
        f = A.active_fraction(w, body.s_muscle, t, side)
        late = t >= 1.0  # after the first wave has reached the tail
        assert f[late].min() >= 0.28 and f[late].max() <= 0.34
        assert f[late].mean() == pytest.approx(0.36 * (320 - 38) / 320, abs=0.01)


def test_drive_steps(body):
    d = A.MuscleDrive(body, "000S")
    X, V = body.X0, np.zeros_like(body.X0)
    for k in range(500):
        T = d.step(X, V, 0.15 + k * 1e-4, 1e-4)  # the wave reaches s = 0.12 L at t = 0.129 s
    assert np.all(T >= 0) and T.max() > 0
    on = d.stimulus_all(0.2 + 0.05)
    assert on.sum() > 0 and np.all(on[:38] == 0)


def test_drive_stimulus_matches_wave(body):
    """The drive's precomputed stimulus is ActivationWave.stimulus of each muscle, to the bit,
    over two periods (onset included) and with a shifted wave start."""
    for wave in (A.DEFAULT_WAVE, A.ActivationWave(t0=0.3, vact=0.87, duty=0.4)):
        d = A.MuscleDrive(body, "VLWσ", wave=wave)
        s, side = d.s[d.active_index], d.side[d.active_index]
        left = side == A.LEFT
        for t in np.linspace(0.0, 2.0, 801):
            ref = np.zeros(d.n_active)
            ref[left] = wave.stimulus(float(t), s[left], A.LEFT)
            ref[~left] = wave.stimulus(float(t), s[~left], A.RIGHT)
            assert np.array_equal(d.stimulus(float(t)), ref)
        assert d.stimulus(1.3).sum() > 0
    with pytest.raises(LampreyError, match="finite"):
        d.stimulus(float("nan"))


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kw, word", [
    ({"E": -1.0}, "E"),
    ({"E": float("nan")}, "E"),
    ({"length": 0.0}, "length"),
    ({"n_segments": 1}, "n_segments"),
    ({"head_passive": 1.5}, "head_passive"),
    ({"width_floor": -0.1}, "width_floor"),
    ({"width": 3.0}, "width"),
    ({"width_profile": "round"}, "width_profile"),
    ({"c_lat": 0.0}, "c_lat"),
])
def test_bad_config(kw, word):
    with pytest.raises(LampreyError, match=word):
        B.BodyConfig(**kw)


@pytest.mark.parametrize("fn, word", [
    (lambda s: np.where(s > 5, np.nan, 1.0), "not finite"),
    (lambda s: np.where(s > 5, -0.1, 1.0), "negative"),
    (lambda s: np.where((s > 5) & (s < 6), 0.0, 1.0), "zero"),
    (lambda s: 1 / 0, "width function failed"),
])
def test_bad_width(fn, word):
    with pytest.raises(LampreyError, match=word):
        B.build_body(B.BodyConfig(width=fn))


@pytest.mark.parametrize("kw", [{"vact": 0.0}, {"vact": -0.5}, {"vact": float("inf")}, {"period": 0.0},
                                {"duty": 1.5}])
def test_bad_wave(kw):
    with pytest.raises(LampreyError, match="activation parameter"):
        A.ActivationWave(**kw)


def test_bad_stimulus_input():
    w = A.ActivationWave()
    with pytest.raises(LampreyError, match="side"):
        w.stimulus(0.0, [1.0], "up")
    with pytest.raises(LampreyError, match="finite"):
        w.stimulus(float("nan"), [1.0], 0)
    with pytest.raises(LampreyError, match="kappa0"):
        B.bending_test(B.build_body(B.BodyConfig(n_segments=20)), kappa0=-1.0)


# ----------------------------------------------------------------------------- spacing regulariser


def test_spacing_regulariser_is_the_gradient_of_its_energy(body):
    """T_i = ∂E/∂ℓ_i: the node forces it gives equal −∂E/∂X by central differences (step 1e-7 cm,
    to 1e-6 relative of the largest force), sum to zero force and torque (1e-12 of Σ|F|), and
    vanish for a uniform strain (1e-9 of the alternating-mode tension below)."""
    st = body.structure
    reg = B.SpacingRegulariser(body, 1.0)
    rng = np.random.default_rng(3)
    X = st.X + rng.normal(0.0, 5e-4, st.X.shape)
    F = st.forces(X, link_tension=reg.tension(X)) - st.forces(X)
    lateral = np.concatenate([body.left, body.right])
    e = 1e-7
    fmax = np.abs(F).max()
    for k in rng.choice(lateral, 12, replace=False):
        for d in range(2):
            Xp, Xm = X.copy(), X.copy()
            Xp[k, d] += e
            Xm[k, d] -= e
            g = -(reg.energy(Xp) - reg.energy(Xm)) / (2 * e)
            assert abs(g - F[k, d]) <= 1e-6 * fmax
    assert np.all(np.abs(F[body.midline]) == 0.0)   # lateral links only
    scale = np.abs(F).sum()
    assert np.all(np.abs(F.sum(axis=0)) <= 1e-12 * scale)
    assert abs(np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0])) <= 1e-12 * scale * np.abs(X).max()
    # a uniform strain (the body scaled about its head) gives no tension
    T_uniform = reg.tension(st.X[0] + 1.02 * (st.X - st.X[0])).copy()
    assert np.abs(T_uniform).max() <= 1e-9 * np.abs(F).max()
    assert reg.energy(st.X) <= 1e-20   # round-off of ℓ/L0 − 1 at rest


def test_spacing_regulariser_resists_alternation_like_the_collagen(body):
    """An alternating strain ±δ of the lateral links of one side (nodes displaced along the side)
    gets, away from the ends, the tension c·K_i·L0_i·ε_i, what the collagen puts up against a
    stretch ε_i (to 2 %: K L0² varies slowly between neighbours); the tension is linear in c."""
    st = body.structure
    left = body.left
    X = st.X.copy()
    dlt = 1e-3
    # node i of the left side moved along x so that link i has strain ≈ (−1)^i δ
    L0 = st.link_R[body.links["left"]]
    shift = np.concatenate([[0.0], np.cumsum(L0 * dlt * (-1.0) ** np.arange(L0.size))])
    X[left, 0] += shift
    r1 = B.SpacingRegulariser(body, 1.0)
    r3 = B.SpacingRegulariser(body, 3.0)
    T1 = r1.tension(X)[body.links["left"]].copy()
    T3 = r3.tension(X)[body.links["left"]].copy()
    np.testing.assert_allclose(T3, 3.0 * T1, rtol=1e-12, atol=0)
    K = st.link_K[body.links["left"]]
    eps = st.link_lengths(X)[body.links["left"]] / L0 - 1.0
    inner = slice(10, L0.size - 10)
    expect = K * L0 * eps
    np.testing.assert_allclose(T1[inner], expect[inner], rtol=0.02)
    assert np.all(np.sign(T1[inner]) == np.sign(eps[inner]))   # longer links pulled shorter
    with pytest.raises(LampreyError, match="spacing"):
        B.SpacingRegulariser(body, -1.0)


# ----------------------------------------------------------------------------- spine bending


def test_spine_bending_is_a_discrete_beam_on_the_spine(body):
    """SpineBending: its force is −∂E/∂X (central differences, exact for a quadratic energy
    but for round-off: step 1e-4 cm, to 1e-6 of the largest force), acts on spine nodes only, sums to zero force and torque (1e-12 of Σ|F|), is
    zero on the straight body, and on a circular arc of radius R its energy is the beam's
    Σ B κ²/2 ℓ with κ = 1/R (to 1e-4; the chord of an arc of ℓ/R = 1e-3 rad)."""
    st = body.structure
    sb = B.SpineBending(body, 0.01)
    rng = np.random.default_rng(5)
    X = st.X + rng.normal(0.0, 5e-4, st.X.shape)
    F = sb.add_forces(X, np.zeros_like(X))
    e = 1e-4
    fmax = np.abs(F).max()
    for k in rng.choice(body.midline, 12, replace=False):
        for d in range(2):
            Xp, Xm = X.copy(), X.copy()
            Xp[k, d] += e
            Xm[k, d] -= e
            g = -(sb.energy(Xp) - sb.energy(Xm)) / (2 * e)
            assert abs(g - F[k, d]) <= 1e-6 * fmax
    off = np.setdiff1d(np.arange(st.n_nodes), body.midline)
    assert np.all(F[off] == 0.0)
    scale = np.abs(F).sum()
    assert np.all(np.abs(F.sum(axis=0)) <= 1e-12 * scale)
    assert abs(np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0])) <= 1e-12 * scale * np.abs(X).max()
    assert np.abs(sb.add_forces(st.X, np.zeros_like(X))).max() <= 1e-9 * fmax
    R = 20.0
    th = body.s_node / R
    arc = np.column_stack([R * np.sin(th), R * (1.0 - np.cos(th))])
    assert sb.energy(arc) == pytest.approx(np.sum(0.5 * sb.B[1:-1] / R ** 2 * sb.ell), rel=1e-4)
    # B is c times the target E w_eff³/12 of build_body, and linear in c
    assert sb.B[len(sb.B) // 2] == pytest.approx(0.01 * body.config.E * body.w_mid[len(sb.B) // 2] ** 3 / 12, rel=1e-12)
    assert B.SpineBending(body, 0.03).energy(arc) == pytest.approx(3 * sb.energy(arc), rel=1e-12)
    assert B.SpineBending(body, 0.0).energy(arc) == 0.0
    with pytest.raises(LampreyError, match="spine bending"):
        B.SpineBending(body, -1.0)


def _prestressed(body, tension):
    """The passive body in static equilibrium with a muscle tension ``tension``·Fmax·taper on
    every active lateral link of both sides, and the link tensions."""
    st = body.structure
    T = np.zeros(st.n_links)
    for side in ("left", "right"):
        T[body.links[side]] = tension * 1.53e5 * body.taper * body.active
    X, info = B.solve_static(body, st.forces(body.X0, link_tension=T) - st.forces(body.X0))
    assert info["residual"] < 1e-8
    return X, T


def test_the_compressed_spine_buckles_without_node_scale_bending():
    """Why SpineBending exists, on the wide body (width_profile 'wide'), for which it was made.
    The muscles' tension on the sides (here 0.5·Fmax·taper on every active link of both sides,
    dyn/cm; Fmax ≈ 1.53e5, the wide body's) compresses the spine by about 2 %; the tangent stiffness of the body in that equilibrium (links and tensions,
    Structure.stiffness_matrix) then has hundreds of negative modes, mostly spine motion normal to
    the body: the spine buckles. SpineBending with c = 0.01 leaves none (eigenvalues above −1e-9
    of the largest: the three rigid modes' round-off)."""
    import scipy.linalg as sl

    body = B.build_body(B.BodyConfig(width_profile="wide"))
    X, T = _prestressed(body, 0.5)
    st = body.structure
    strain = st.link_lengths(X)[body.links["midline"]] / st.link_R[body.links["midline"]] - 1.0
    assert -0.03 < strain.min() < -0.01
    K = st.stiffness_matrix(X, link_tension=T).toarray()
    w, V = sl.eigh(K)
    tol = 1e-9 * np.abs(w).max()
    neg = w < -tol
    assert neg.sum() > 100
    # the most negative mode lives on the spine
    v = V[:, 0].reshape(-1, 2)
    assert np.sum(v[body.midline] ** 2) > 0.5
    Kb = K + B.SpineBending(body, 0.01).stiffness_matrix().toarray()
    assert sl.eigh(Kb, eigvals_only=True)[0] > -tol


def test_spine_bending_force_is_its_stiffness_matrix_times_x(body):
    """add_forces (differences of neighbours) equals −𝒦 X with 𝒦 = stiffness_matrix() (the
    matrix the time-step check adds to the links'), to 1e-9 of the largest force, on positions
    of the size of the domain's (the body shifted by 50 cm)."""
    sb = B.SpineBending(body, 0.01)
    rng = np.random.default_rng(7)
    X = body.structure.X + 50.0 + rng.normal(0.0, 5e-4, body.structure.X.shape)
    F = sb.add_forces(X, np.zeros_like(X))
    FK = -(sb.stiffness_matrix() @ X.ravel()).reshape(-1, 2)
    np.testing.assert_allclose(F, FK, rtol=0, atol=1e-9 * np.abs(F).max())


def test_filament_filter_is_a_gaussian_along_each_filament(body):
    """body.filament_filter(σ): every column sums to one (the net force is kept), and on the
    interior of each filament (beyond 8σ of its ends, where no column is cut) a sinusoid along the arclength of wavelength λ comes out scaled by
    the Gaussian's transfer function exp(−2π²σ²/λ²), within 1e-3 of its amplitude: the body's
    wave (0.8 L) passes with 0.99, two grid spacings of the study's grid are cut to 0.7 %."""
    h = 7.5 * body.length / 512          # the study's grid, L/68
    W = B.filament_filter(body, h)
    assert B.filament_filter(body, 0.0) is None
    assert np.abs(np.asarray(W.sum(axis=0)).ravel() - 1.0).max() < 1e-12
    X = body.structure.X
    for idx in (body.midline, body.left, body.right):
        s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(X[idx], axis=0), axis=1))]
        inner = (s > 9 * h) & (s < s[-1] - 9 * h)   # columns cut by an end reach 8σ in
        for lam in (0.8 * body.length, 0.1 * body.length, 2 * h, 4 * h):
            f = np.zeros((X.shape[0], 2))
            f[idx, 0] = np.cos(2 * np.pi * s / lam)
            f[idx, 1] = np.sin(2 * np.pi * s / lam)
            g = W @ f
            want = np.exp(-2 * np.pi ** 2 * h ** 2 / lam ** 2)
            assert np.abs(g[idx][inner] - want * f[idx][inner]).max() < 1e-3, (lam, want)
    # each column is symmetric about its node on the evenly spaced spine, ends included (the
    # smoothing narrows there): its first moment vanishes
    sm = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(X[body.midline], axis=0), axis=1))]
    Wm = W[body.midline][:, body.midline].toarray()
    assert np.abs((Wm * (sm[:, None] - sm[None, :])).sum(axis=0)).max() < 1e-12
    assert Wm[0, 0] == 1.0 and Wm[-1, -1] == 1.0
    # nodes of one filament are not mixed with another's
    Wc = W.tocoo()
    fil = np.full(X.shape[0], -1)
    for k, idx in enumerate((body.midline, body.left, body.right)):
        fil[idx] = k
    assert np.all(fil[Wc.row] == fil[Wc.col])
    with pytest.raises(LampreyError, match="filament smoothing"):
        B.filament_filter(body, -1.0)
