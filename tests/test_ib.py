"""Tests of lampreyib.ib: the regularized deltas (Peskin 2002 §6) and the spreading/interpolation operators.

Tolerances: identities of the kernels hold to 1e-14 (sums of O(1) terms); grid sums and inner
products are compared with a relative tolerance of 1e-12 (sums of ~10^4 terms of mixed sign).
"""
import numpy as np
import pytest

from lampreyib import ib
from lampreyib.errors import LampreyError

KINDS = list(ib.KINDS)
BACKENDS = ["cython", "numpy"] if ib._ib is not None else ["numpy"]
SHIFTS = np.linspace(-3.0, 3.0, 601)


def _sums(kind, power=1, moment=0):
    j = np.arange(-6, 7)
    r = SHIFTS[:, None] - j[None, :]
    return ((r ** moment) * ib.delta1d(r, kind) ** power).sum(axis=1)


@pytest.mark.parametrize("kind", KINDS)
def test_partition_of_unity(kind):
    assert np.max(np.abs(_sums(kind) - 1.0)) < 1e-14


def test_peskin4_moment_and_square_sum():
    # first moment Σ (r − j) φ(r − j) = 0 and Σ φ(r − j)² = 3/8 for every shift r
    assert np.max(np.abs(_sums("peskin4", moment=1))) < 1e-14
    assert np.max(np.abs(_sums("peskin4", power=2) - 3.0 / 8.0)) < 1e-14
    # even/odd sum condition Σ_{j even} φ(r − j) = Σ_{j odd} φ(r − j) = 1/2
    j = np.arange(-6, 7, 2)
    assert np.max(np.abs(ib.delta1d(SHIFTS[:, None] - j, "peskin4").sum(axis=1) - 0.5)) < 1e-14


def test_peskin3_moment():
    assert np.max(np.abs(_sums("peskin3", moment=1))) < 1e-14
    assert np.max(np.abs(_sums("peskin3", power=2) - 0.5)) < 1e-14


@pytest.mark.parametrize("kind,W", [("peskin4", 2.0), ("cosine4", 2.0), ("peskin3", 1.5)])
def test_kernel_shape(kind, W):
    r = np.linspace(-3, 3, 1201)
    phi = ib.delta1d(r, kind)
    assert np.all(phi >= 0)
    assert np.all(phi[np.abs(r) >= W] == 0)
    np.testing.assert_allclose(phi, phi[::-1], atol=1e-15)  # even
    # continuity: no jumps larger than the slope allows on this mesh
    assert np.max(np.abs(np.diff(phi))) < 0.01
    assert ib.support(kind) == int(2 * W)


def test_peskin4_values():
    np.testing.assert_allclose(ib.delta1d([0.0, 1.0, 2.0, 0.5], "peskin4"),
                               [0.5, 0.25, 0.0, (2.0 + np.sqrt(2.0)) / 8.0], atol=1e-15)


def _random_case(rng, n=200, shape=(24, 40), h=0.37):
    ny, nx = shape
    X = np.column_stack([rng.uniform(-1.0, nx * h + 1.0, n), rng.uniform(-1.0, ny * h + 1.0, n)])
    return X, rng.standard_normal(n), h


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", KINDS)
def test_spread_conserves_force(kind, backend):
    rng = np.random.default_rng(1)
    X, F, h = _random_case(rng)
    f = ib.spread(X, F, (24, 40), h, (0.1, -0.2), kind=kind, backend=backend)
    assert f.shape == (24, 40)
    assert abs(f.sum() * h * h - F.sum()) < 1e-12 * np.abs(F).sum()


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", KINDS)
def test_adjointness(kind, backend):
    """⟨S F, u⟩_grid = ⟨F, S* u⟩_Lag with ⟨f, u⟩ = Σ f u h² and ⟨F, U⟩ = Σ F U."""
    rng = np.random.default_rng(2)
    X, F, h = _random_case(rng)
    u = rng.standard_normal((24, 40))
    origin = (0.3 * h, 0.7 * h)
    lhs = (ib.spread(X, F, u.shape, h, origin, kind=kind, backend=backend) * u).sum() * h * h
    rhs = F @ ib.interp(u, X, h, origin, kind=kind, backend=backend)
    assert abs(lhs - rhs) < 1e-12 * np.sqrt(len(F)) * 4


@pytest.mark.skipif(ib._ib is None, reason="compiled kernels not built")
@pytest.mark.parametrize("kind", KINDS)
def test_cython_matches_numpy(kind):
    rng = np.random.default_rng(3)
    X, F, h = _random_case(rng, n=500)
    u = rng.standard_normal((24, 40))
    a = ib.spread(X, F, u.shape, h, (0.05, 0.1), kind=kind, backend="cython")
    b = ib.spread_numpy(X, F, u.shape, h, (0.05, 0.1), kind=kind)
    assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b))
    c = ib.interp(u, X, h, (0.05, 0.1), kind=kind, backend="cython")
    d = ib.interp_numpy(u, X, h, (0.05, 0.1), kind=kind)
    assert np.max(np.abs(c - d)) < 1e-13
    F2 = rng.standard_normal((len(X), 2))
    for x, y in zip(ib.spread_mac(X, F2, u.shape, h, kind=kind), ib.spread_mac(X, F2, u.shape, h, kind=kind,
                                                                                 backend="numpy")):
        assert np.max(np.abs(x - y)) < 1e-12 * np.max(np.abs(y))
    v = rng.standard_normal(u.shape)
    np.testing.assert_allclose(ib.interp_mac(u, v, X, h, kind=kind),
                               ib.interp_mac(u, v, X, h, kind=kind, backend="numpy"), rtol=0, atol=1e-13)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", KINDS)
def test_interp_mac_avg_is_mean_of_two(kind, backend):
    """The corrector's fused kernel gives the same numbers as two interpolations summed and
    halved (to the bit), for points inside the grid and on its periodic seams."""
    rng = np.random.default_rng(11)
    ny, nx, h = 18, 22, 0.4
    fields = [rng.standard_normal((ny, nx)) for _ in range(4)]
    X = np.column_stack([rng.uniform(-0.5, nx * h + 0.5, 40), rng.uniform(-0.5, ny * h + 0.5, 40)])
    X[:4] = [[0.05 * h, 0.05 * h], [nx * h - 0.1 * h, ny * h - 0.2 * h], [-0.3 * h, 3.0], [2.0, -0.4 * h]]
    ref = ib.interp_mac(*fields[:2], X, h, kind=kind, backend=backend)
    ref += ib.interp_mac(*fields[2:], X, h, kind=kind, backend=backend)
    ref *= 0.5
    got = ib.interp_mac_avg(*fields, X, h, kind=kind, backend=backend)
    assert np.array_equal(got, ref)
    with pytest.raises(LampreyError, match="shape"):
        ib.interp_mac_avg(fields[0], fields[1], fields[2][:, :-1], fields[3], X, h, kind=kind, backend=backend)
    bad = fields[2].copy()
    bad[3, 4] = np.nan
    with pytest.raises(LampreyError, match="non-finite"):
        ib.interp_mac_avg(fields[0], fields[1], bad, fields[3], np.array([[4.2 * h, 3.3 * h]]), h, kind=kind,
                          backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("kind", KINDS)
def test_periodic_wrap(kind, backend):
    """A point at x = Lx − 0.3h and at x = −0.3h (and shifted by ±Ly in y) spreads identically."""
    ny, nx, h = 16, 20, 0.5
    Lx, Ly = nx * h, ny * h
    X1 = np.array([[Lx - 0.3 * h, Ly - 0.2 * h]])
    X2 = np.array([[-0.3 * h, -0.2 * h]])
    X3 = X2 + [[3 * Lx, -2 * Ly]]
    F = np.array([1.7])
    f1 = ib.spread(X1, F, (ny, nx), h, (0, 0), kind=kind, backend=backend)
    f2 = ib.spread(X2, F, (ny, nx), h, (0, 0), kind=kind, backend=backend)
    f3 = ib.spread(X3, F, (ny, nx), h, (0, 0), kind=kind, backend=backend)
    np.testing.assert_allclose(f1, f2, rtol=0, atol=1e-13)
    np.testing.assert_allclose(f1, f3, rtol=0, atol=1e-12)
    # the stencil straddles the corner: the four corners of the grid all get force
    assert f1[0, 0] > 0 and f1[-1, -1] > 0 and f1[0, -1] > 0 and f1[-1, 0] > 0
    assert abs(f1.sum() * h * h - 1.7) < 1e-14
    u = np.random.default_rng(4).standard_normal((ny, nx))
    U = [ib.interp(u, X, h, (0, 0), kind=kind, backend=backend)[0] for X in (X1, X2, X3)]
    np.testing.assert_allclose(U, U[0], rtol=0, atol=1e-13)


@pytest.mark.parametrize("backend", BACKENDS)
def test_interp_linear_exact_interior(backend):
    """peskin4 (and peskin3) interpolate a linear field exactly away from the periodic seam."""
    ny, nx, h = 30, 40, 0.25
    origin = (0.5 * h, 0.0)
    x = origin[0] + h * np.arange(nx)
    y = origin[1] + h * np.arange(ny)
    field = 0.3 + 1.1 * x[None, :] - 2.3 * y[:, None]
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(x[3], x[-4], 300), rng.uniform(y[3], y[-4], 300)])
    exact = 0.3 + 1.1 * X[:, 0] - 2.3 * X[:, 1]
    for kind in ("peskin4", "peskin3"):
        U = ib.interp(field, X, h, origin, kind=kind, backend=backend)
        assert np.max(np.abs(U - exact)) < 1e-12
    # and a constant everywhere, for every kernel (partition of unity), also across the seam
    Xall = np.column_stack([rng.uniform(-5, 15, 300), rng.uniform(-5, 15, 300)])
    for kind in KINDS:
        U = ib.interp(np.full((ny, nx), 2.5), Xall, h, origin, kind=kind, backend=backend)
        assert np.max(np.abs(U - 2.5)) < 1e-13


@pytest.mark.parametrize("backend", BACKENDS)
def test_spread_adds_into_out(backend):
    rng = np.random.default_rng(6)
    X, F, h = _random_case(rng, n=50)
    base = rng.standard_normal((24, 40))
    out = base.copy()
    res = ib.spread(X, F, (24, 40), h, (0, 0), out=out, backend=backend)
    assert res is out
    np.testing.assert_allclose(out - base, ib.spread(X, F, (24, 40), h, (0, 0), backend=backend), atol=1e-12)


@pytest.mark.parametrize("backend", BACKENDS)
def test_mac_locations(backend):
    """spread_mac puts F_x on u-points (i h, (j+½)h) and F_y on v-points ((i+½)h, j h)."""
    ny, nx, h = 12, 16, 0.5
    X = np.array([[3 * h, 4.5 * h]])  # exactly on the u-point [4, 3] and between v-points
    fu, fv = ib.spread_mac(X, [[2.0, 3.0]], (ny, nx), h, backend=backend)
    assert fu[4, 3] == pytest.approx(2.0 * 0.25 / h ** 2, abs=1e-13)  # φ(0)² = 1/4
    assert fv.sum() * h * h == pytest.approx(3.0, abs=1e-13)
    np.testing.assert_allclose(fv, ib.spread(X, [3.0], (ny, nx), h, (0.5 * h, 0.0), backend=backend), atol=1e-14)
    u = np.zeros((ny, nx))
    u[4, 3] = 1.0
    U = ib.interp_mac(u, np.ones((ny, nx)), X, h, backend=backend)
    np.testing.assert_allclose(U, [[0.25, 1.0]], atol=1e-14)
    buf = np.zeros((1, 2))
    assert ib.interp_mac(u, np.ones((ny, nx)), X, h, backend=backend, out=buf) is buf
    np.testing.assert_allclose(buf, [[0.25, 1.0]], atol=1e-14)
    with pytest.raises(LampreyError, match="out must be"):
        ib.interp_mac(u, u, X, h, backend=backend, out=np.zeros((2, 2)))
    ou = np.zeros((ny, nx))
    ov = np.ones((ny, nx))
    ru, rv = ib.spread_mac(X, [[2.0, 3.0]], (ny, nx), h, out_u=ou, out_v=ov, backend=backend)
    assert ru is ou and rv is ov and ov.sum() == pytest.approx(ny * nx + 3.0 / h ** 2)


def test_bad_input():
    h = 0.5
    X = np.zeros((5, 2))
    with pytest.raises(LampreyError, match=r"X has shape \(5, 3\); expected \(N, 2\)"):
        ib.spread(np.zeros((5, 3)), np.zeros(5), (8, 8), h, (0, 0))
    with pytest.raises(LampreyError, match=r"F has shape \(4,\)"):
        ib.spread(X, np.zeros(4), (8, 8), h, (0, 0))
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(LampreyError, match=r"X\[3\].*not finite"):
        ib.spread(Xn, np.zeros(5), (8, 8), h, (0, 0))
    Fn = np.zeros(5)
    Fn[2] = np.inf
    with pytest.raises(LampreyError, match=r"F at point 2 is not finite"):
        ib.spread(X, Fn, (8, 8), h, (0, 0))
    with pytest.raises(LampreyError, match="grid spacing"):
        ib.spread(X, np.zeros(5), (8, 8), -1.0, (0, 0))
    with pytest.raises(LampreyError, match="unknown delta kind"):
        ib.spread(X, np.zeros(5), (8, 8), h, (0, 0), kind="gauss")
    with pytest.raises(LampreyError, match="at least 4 cells"):
        ib.spread(X, np.zeros(5), (3, 8), h, (0, 0))
    with pytest.raises(LampreyError, match=r"out has shape \(8, 9\)"):
        ib.spread(X, np.zeros(5), (8, 8), h, (0, 0), out=np.zeros((8, 9)))
    with pytest.raises(LampreyError, match="dtype float32"):
        ib.spread(X, np.zeros(5), (8, 8), h, (0, 0), out=np.zeros((8, 8), np.float32))
    with pytest.raises(LampreyError, match="not C-contiguous"):
        ib.spread(X, np.zeros(5), (8, 8), h, (0, 0), out=np.zeros((8, 8)).T)
    with pytest.raises(LampreyError, match=r"F has shape \(5,\); expected \(N, 2\)"):
        ib.spread_mac(X, np.zeros(5), (8, 8), h)
    u = np.zeros((8, 8))
    u[0, 0] = np.nan
    with pytest.raises(LampreyError, match="non-finite values near point 0"):
        ib.interp(u, X, h, (0, 0))
    with pytest.raises(LampreyError, match="u has shape"):
        ib.interp_mac(np.zeros((8, 8)), np.zeros((8, 9)), X, h)
    with pytest.raises(LampreyError, match="field has shape"):
        ib.interp(np.zeros(8), X, h, (0, 0))
    with pytest.raises(LampreyError, match="backend"):
        ib.interp(np.zeros((8, 8)), X, h, (0, 0), backend="fortran")
    # a NaN far from every point's stencil does not matter
    u = np.zeros((8, 8))
    u[4, 4] = np.nan
    assert np.all(ib.interp(u, np.full((1, 2), 0.0), 0.5, (0, 0)) == 0)


def test_stencil_indices_stay_in_the_grid():
    """The compiled stencil wraps every first cell into the grid, also for positions far outside
    it, and never indexes outside for non-finite ones (the callers detect those themselves)."""
    from lampreyib import _ib

    ny, nx, h = 12, 20, 0.5
    X = np.array([[0.0, 0.0], [-0.01, -0.01], [nx * h, ny * h], [-7.3 * nx * h, 5.1 * ny * h],
                  [1e12, -1e12], [np.nan, 1.0], [np.inf, -np.inf]])
    for kind in ib.KINDS.values():
        idx = np.empty((4, len(X)), np.int64)
        w = np.empty((4, len(X), 4))
        _ib.mac_stencil(X, h, kind, ny, nx, idx, w)
        assert np.all(idx[[0, 2]] >= 0) and np.all(idx[[0, 2]] < nx)
        assert np.all(idx[[1, 3]] >= 0) and np.all(idx[[1, 3]] < ny)
        # finite positions: weights sum to one in each direction
        np.testing.assert_allclose(w[:, :4].sum(axis=2), 1.0, atol=1e-14)


@pytest.mark.skipif(ib._ib is None, reason="compiled kernels not built")
@pytest.mark.parametrize("kind", KINDS)
def test_clustered_and_seam_points_match_numpy(kind):
    """A body's consecutive nodes often share their cells: the compiled spreading sums such
    runs of points before adding them to the grid, and the interpolation reads a point's rows
    as vectors unless its columns wrap. Runs of up to 40 points in one cell, points whose
    columns or rows wrap, and single points, in one order, against the NumPy reference
    (1e-12 relative: different summation orders), and the total force conserved."""
    rng = np.random.default_rng(5)
    ny, nx, h = 20, 24, 0.3
    Lx, Ly = nx * h, ny * h
    runs = []
    for c in [(3.2, 2.1), (Lx - 0.2 * h, 4.0), (2.0, Ly - 0.1 * h), (Lx - 0.5 * h, Ly - 0.5 * h), (0.01, 0.02)]:
        m = rng.integers(1, 41)
        runs.append(np.array(c) + rng.uniform(-0.04, 0.04, (m, 2)) * h)
    runs.append(np.column_stack([rng.uniform(0, Lx, 30), rng.uniform(0, Ly, 30)]))
    X = np.concatenate(runs)
    F = rng.standard_normal(X.shape)
    got = ib.spread_mac(X, F, (ny, nx), h, kind=kind)
    ref = ib.spread_mac(X, F, (ny, nx), h, kind=kind, backend="numpy")
    for g, r, c in zip(got, ref, range(2)):
        assert np.max(np.abs(g - r)) < 1e-12 * np.max(np.abs(r))
        assert abs(g.sum() * h * h - F[:, c].sum()) < 1e-12 * np.abs(F[:, c]).sum()
    u, v = rng.standard_normal((ny, nx)), rng.standard_normal((ny, nx))
    np.testing.assert_allclose(ib.interp_mac(u, v, X, h, kind=kind),
                               ib.interp_mac(u, v, X, h, kind=kind, backend="numpy"), rtol=0, atol=1e-13)


@pytest.mark.skipif(ib._ib is None, reason="compiled kernels not built")
def test_node_update_kernels_flag_every_non_finite_value():
    """axpy_finite (out = X + c U) and all_finite, the integrator's node updates and checks:
    exact against NumPy's X + c U up to one rounding (a fused multiply-add), and every inf,
    -inf or NaN at any position reported."""
    rng = np.random.default_rng(2)
    X, U = rng.standard_normal((37, 2)), rng.standard_normal((37, 2))
    out = np.empty_like(X)
    assert ib._ib.axpy_finite(X, U, 0.25, out) and ib._ib.all_finite(out)
    np.testing.assert_allclose(out, X + 0.25 * U, rtol=2e-16, atol=1e-300)
    for k in (0, 17, 73):
        for bad in (np.inf, -np.inf, np.nan):
            V = U.copy()
            V.flat[k] = bad
            assert not ib._ib.axpy_finite(X, V, 0.25, out)
            assert not ib._ib.all_finite(V)
    assert not ib._ib.axpy_finite(X, np.full_like(U, 1e308), 1e10, out)   # overflow is not finite either
