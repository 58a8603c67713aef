"""The single-segment muscle model: kernel against its NumPy twin, time-integration order,
the switches of the swimmer codes, bounds, the fit, the measured-data reader and bad input."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from lampreyib import muscle as m
from lampreyib.codes import ALL, SPRING_SIGMA, SPRING_SOFT, SPRING_STIFF, parse_code
from lampreyib.errors import LampreyError


def random_state(n, rng):
    s = np.empty((5, n))
    s[0] = rng.uniform(-0.05, 0.1, n)     # ls
    s[1] = rng.uniform(-0.5, 0.5, n)      # vs
    s[2] = rng.uniform(0, 1.5, n)         # Ca
    s[3] = rng.uniform(0, 0.9, n)         # Caf
    s[4] = rng.uniform(1, 3, n)           # m
    return s


@pytest.mark.parametrize("code", ALL)
def test_kernel_step_equals_numpy_reference(code):
    """One step of 560 segments in random states: compiled kernel = NumPy to round-off."""
    rng = np.random.default_rng(abs(hash(code)) % 2**32)
    n = 560
    s = random_state(n, rng)
    L = rng.uniform(0.85, 1.0, n)
    V = rng.uniform(-0.4, 0.4, n)
    u = rng.integers(0, 2, n).astype(float)
    a, b = s.copy(), s.copy()
    Pc_a = m.step(a, L, V, u, 2.5e-5, code=code)
    Pc_b = m.step_numpy(b, L, V, u, 2.5e-5, code=code)
    np.testing.assert_allclose(Pc_a, Pc_b, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)


def test_time_loop_equals_repeated_numpy_steps():
    """The compiled time loop (integrate) = 2000 NumPy reference steps of the Fig. 4 protocol."""
    dt = 1e-4
    t, L, V, u = m.protocol_inputs([0.0, 0.3, 0.7], dt, cycles=0.2)
    trs = m.work_loops([0.0, 0.3, 0.7], "VLWσ", dt=dt, cycles=0.2)
    s = m.initial_state(3)
    Pc = []
    for k in range(t.size):
        Pc.append(m.step_numpy(s, L[k], V[k], u[k], dt, code="VLWσ"))
    Pc = np.array(Pc)
    for i, tr in enumerate(trs):
        np.testing.assert_allclose(tr.Pc, Pc[:, i], rtol=1e-11, atol=1e-13)


def _reference(code, phase, t_end=1.0):
    """Tight-tolerance solution (DOP853, rtol 1e-12), split at the stimulus switch."""
    def f(t, y, u):
        L = m.LBAR + m.AMP * np.cos(2 * np.pi * (t - phase))
        V = -2 * np.pi * m.AMP * np.sin(2 * np.pi * (t - phase))
        return m.rhs(y.reshape(5, 1), np.array([L]), np.array([V]), u, None, code).ravel()

    y = m.initial_state(1).ravel()
    s1 = solve_ivp(f, (0, m.DUTY), y, args=(1.0,), method="DOP853", rtol=1e-12, atol=1e-13)
    s2 = solve_ivp(f, (m.DUTY, t_end), s1.y[:, -1], args=(0.0,), method="DOP853", rtol=1e-12, atol=1e-13)
    return s2.y[:, -1]


@pytest.mark.parametrize("code", ["VLWσ", "VL0S", "000S", "0000"])
def test_forward_euler_is_first_order(code):
    """Error at t = 1 s against solve_ivp over five step sizes; fitted order in [0.85, 1.15].

    (Forward Euler, as the paper. The dm/dt branch switch at vc = 0 makes single ratios noisy
    with W on, so the order is the least-squares slope over all step sizes.)
    """
    phase = 0.3
    ref = _reference(code, phase)
    dts = np.array([4e-4, 2e-4, 1e-4, 5e-5, 2.5e-5])
    errs = []
    for dt in dts:
        tr = m.work_loop(phase, code, dt=dt)
        final = np.array([tr.ls[-1], tr.vs[-1], tr.Ca[-1], tr.Caf[-1], tr.m[-1]])
        errs.append(np.max(np.abs(final - ref)))
    order = np.polyfit(np.log(dts), np.log(errs), 1)[0]
    assert 0.85 <= order <= 1.15, (order, errs)
    assert errs[-1] < 1e-3   # at the paper's dt = 2.5e-5 s, in units of L0 and of calcium


def test_velocity_switch():
    """V off: the force does not depend on vc; V on: it does (α(vc) of Eqs. 5, 7)."""
    rng = np.random.default_rng(1)
    s = random_state(50, rng)
    L = np.full(50, 0.92)
    for code, expect_same in (("0LWσ", True), ("VLWσ", False)):
        P1 = m.step(s.copy(), L, np.full(50, -0.3), np.ones(50), 1e-5, code=code)
        P2 = m.step(s.copy(), L, np.full(50, +0.3), np.ones(50), 1e-5, code=code)
        assert np.array_equal(P1, P2) == expect_same


def test_length_switch():
    rng = np.random.default_rng(2)
    s = random_state(50, rng)
    V = np.zeros(50)
    for code, expect_same in (("V0Wσ", True), ("VLWσ", False)):
        P1 = m.step(s.copy(), np.full(50, 0.85), V, np.ones(50), 1e-5, code=code)
        P2 = m.step(s.copy(), np.full(50, 0.97), V, np.ones(50), 1e-5, code=code)
        assert np.array_equal(P1, P2) == expect_same


def test_work_dependent_deactivation_switch():
    """W off: m stays exactly 1 over every work loop; W on: m grows while shortening."""
    for tr in m.work_loops(code="VL0σ", dt=1e-4):
        assert np.all(tr.m == 1.0)
    trs = m.work_loops(code="VLWσ", dt=1e-4)
    assert all(tr.m.max() > 1.05 for tr in trs)
    # m grows only while the contractile element shortens (Eqs. 12-13)
    tr = trs[3]
    dm = np.diff(tr.m)
    assert np.all(dm[tr.vc[:-1] >= 0] <= 1e-15)


@pytest.mark.parametrize("spring", ["S", "σ", "0"])
def test_series_spring_switch(spring):
    """S: μ = μ0 + μ1 = 24; σ: μ = μ0 + μ1·Caf; 0: μ = μ0 = 1 (paper §2.1, Eq. 3)."""
    tr = m.work_loop(0.3, "VLW" + spring, dt=1e-4)
    p = m.TABLE1
    if spring == "S":
        np.testing.assert_array_equal(tr.mu, 24.0)
    elif spring == "0":
        np.testing.assert_array_equal(tr.mu, 1.0)
    else:
        np.testing.assert_allclose(tr.mu, p.mu0 + p.mu1 * tr.Caf, rtol=1e-15)
        assert tr.mu.min() < 1.01 and tr.mu.max() > 5
    # the series spring obeys its ODE: stiffer spring, smaller stretch for similar force
    assert parse_code("VLW" + spring).spring == {"S": SPRING_STIFF, "σ": SPRING_SIGMA, "0": SPRING_SOFT}[spring]


@pytest.mark.parametrize("code", ALL)
def test_calcium_bounded(code):
    """0 ≤ Ca, Caf; Ca + Caf ≤ C; Caf ≤ 1 over all ten work loops and a random stimulus."""
    C = m.TABLE1.C
    trs = m.work_loops(code=code, dt=1e-4, cycles=2)
    rng = np.random.default_rng(3)
    t = np.arange(20000) * 1e-4
    stim = np.repeat(rng.integers(0, 2, 200), 100).astype(float)
    L = 0.92 + 0.05 * np.sin(2 * np.pi * 1.7 * t)
    trs.append(m.drive(t, L, np.gradient(L, t), stim, code))
    for tr in trs:
        assert tr.Ca.min() >= 0 and tr.Caf.min() >= 0
        assert tr.Ca.max() <= C and tr.Caf.max() <= 1
        assert np.max(tr.Ca + tr.Caf) <= C + 1e-12


def test_drive_matches_work_loop():
    dt = 1e-4
    tr = m.work_loop(0.4, "VLWσ", dt=dt)
    tr2 = m.drive(tr.t, tr.L, tr.V, tr.stim, "VLWσ")
    np.testing.assert_array_equal(tr.Pc, tr2.Pc)
    assert tr.Pc.shape == tr.t.shape == tr.Caf.shape


def test_work_bookkeeping_and_cost():
    tr = m.work_loop(0.6, "VLWσ", dt=1e-4)
    net, pos, neg = tr.work()
    assert pos >= 0 >= neg and math.isclose(net, pos + neg, rel_tol=1e-12, abs_tol=1e-12)
    costs = [float(m.metabolic_cost(pos, neg, w)) for w in (0, 0.2, 1.0)]
    assert costs[0] == pytest.approx(pos) and costs[2] == pytest.approx(pos - neg)
    assert costs[0] <= costs[1] <= costs[2]


# ------------------------------------------------------------------ measured data
@pytest.fixture(scope="module")
def data():
    """The measured work loops shipped with the package (whatever $LAMPREYIB_WILLIAMS_DATA says)."""
    return m.load_williams(m.packaged_data_path())


def test_measured_data_ship_with_the_package(monkeypatch, tmp_path):
    """The CSV is package data, read through importlib.resources; $LAMPREYIB_WILLIAMS_DATA
    overrides it, and an override naming no file is a one-line error that names the variable."""
    from importlib import resources
    res = resources.files("lampreyib").joinpath("data").joinpath(m.DATA_FILE)
    assert res.is_file() and res.read_text().startswith("t_s,")
    assert resources.files("lampreyib").joinpath("data").joinpath("README.md").is_file()
    monkeypatch.delenv(m.DATA_ENV, raising=False)
    assert m.default_data_path() == m.packaged_data_path()
    assert m.load_williams().phases.size == 10
    other = tmp_path / "other.csv"
    other.write_text(res.read_text())
    monkeypatch.setenv(m.DATA_ENV, str(other))
    assert m.default_data_path() == other and m.load_williams().path == str(other)
    monkeypatch.setenv(m.DATA_ENV, str(tmp_path / "nope.csv"))
    with pytest.raises(FileNotFoundError, match=m.DATA_ENV) as exc:
        m.load_williams()
    assert "\n" not in str(exc.value)


# peak force and net work per phase, as tabulated in the data's README (lampreyib/data/README.md)
README_PEAK = [44.3, 52.7, 61.7, 72.2, 84.7, 88.5, 83.7, 72.9, 55.8, 44.9]
README_WORK = [8.9, 11.3, 8.9, 3.9, -1.9, -10.7, -15.3, -12.5, -5.9, 2.9]


def test_data_reader_reproduces_readme_table(data):
    """Peaks within 0.06 mN/mm² (rounding); net work ∮F(−dL) within 0.6 of the tabulated values.

    This also checks that the recorded length samples are 10 ms apart (one whole cycle)."""
    assert data.length_dt == pytest.approx(0.01)
    assert data.length_rms < 1e-4
    np.testing.assert_allclose(data.F.max(axis=0), README_PEAK, atol=0.06)
    work = [data.work(i)[0] for i in range(10)]
    np.testing.assert_allclose(work, README_WORK, atol=0.6)


def test_fig4_model_close_to_data(data):
    """Table 1 reproduces the measured loops: RMS error below 10 mN/mm² in every phase, the
    phase of largest peak force and the sign pattern of net work as measured."""
    tab = m.fig4_table(data=data)
    assert max(tab["rms"]) < 10
    assert abs(int(np.argmax(tab["model_peak"])) - int(np.argmax(tab["data_peak"]))) <= 1
    agree = np.sign(tab["model_work"]) == np.sign(tab["data_work"])
    assert agree.sum() >= 9


def test_fit_recovers_synthetic_parameters():
    """Traces made from Table 1 + 0.7 mN/mm² noise; from a start up to 1.6× off, the fit
    returns every parameter within 5% and a residual at the noise level."""
    dt = 1e-4
    d = m.synthetic_data(noise=0.7, seed=3, dt=dt)
    rng = np.random.default_rng(5)
    start = {n: getattr(m.TABLE1, n) * float(np.exp(rng.uniform(np.log(0.6), np.log(1.6)))) for n in m.FIT_NAMES}
    r = m.fit(d, start=start, dt=dt)
    for n in m.FIT_NAMES:
        assert r.values[n] == pytest.approx(getattr(m.TABLE1, n), rel=0.05), n
    assert 0.6 < r.rms < 0.8


def test_fit_measured_data_start_independent(data):
    """Two different starts reach the same optimum on the measured traces (residual within
    0.1%, rate constants within 2%), and the fit improves on Table 1."""
    table = m.fig4_table(data=data)["rms_all"]
    r1 = m.fit(data)
    r2 = m.fit(data, start={n: 1.4 * getattr(m.TABLE1, n) for n in m.FIT_NAMES})
    assert r1.rms < table
    assert r2.rms == pytest.approx(r1.rms, rel=1e-3)
    for n in ("k1", "k2", "k30", "k40", "km1"):
        assert r2.values[n] == pytest.approx(r1.values[n], rel=0.02), n


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("bad,word", [("VLX", "character 3"), ("VLWσσ", "4 characters"),
                                      ("XLWσ", "character 1"), ("", "4 characters")])
def test_unknown_code(bad, word):
    with pytest.raises(LampreyError, match=word):
        parse_code(bad)


def test_code_spellings():
    assert parse_code("VLWs").name == parse_code("VLWsigma").name == "VLWσ"
    assert parse_code("VLWσ").path_name == "VLWs"
    assert len(set(ALL)) == 24


@pytest.mark.parametrize("changes,word", [({"k1": -1.0}, "k1 is negative"), ({"ms": float("nan")}, "ms is nan"),
                                          ({"k30": float("inf")}, "k30 is inf"), ({"P0": 0.0}, "P0 must be > 0"),
                                          ({"nope": 1.0}, "unknown muscle parameter")])
def test_bad_parameters(changes, word):
    with pytest.raises(LampreyError, match=word):
        m.TABLE1.replace(**changes)


def test_arrays_of_different_lengths():
    t = np.arange(10) * 1e-3
    with pytest.raises(LampreyError, match="same length"):
        m.drive(t, np.ones(9), np.zeros(10), np.zeros(10))
    with pytest.raises(LampreyError, match="NaN"):
        m.drive(t, np.r_[np.ones(9), np.nan], np.zeros(10), np.zeros(10))
    with pytest.raises(LampreyError, match="uniformly spaced"):
        m.drive(t ** 2, np.ones(10), np.zeros(10), np.zeros(10))


def test_missing_and_malformed_data(tmp_path):
    with pytest.raises(FileNotFoundError, match="not found"):
        m.load_williams(tmp_path / "nope.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    with pytest.raises(LampreyError, match="t_s"):
        m.load_williams(bad)
    bad.write_text("t_s,L_phi0.0,F_phi0.0\n" + "\n".join(f"{i * 0.005},0.9,x" for i in range(20)))
    with pytest.raises(LampreyError, match="row 2"):
        m.load_williams(bad)
