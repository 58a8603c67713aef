"""Tests of lampreyib.structure: link and target forces, their Jacobian, lengths/rates, guards, checkpoints.

Tolerances: force sums and torques to 1e-12 relative to Σ|F| (round-off); the stiffness
matrix against central finite differences of forces() with step 1e-6: relative error < 1e-6
(truncation O(ε²) plus round-off O(1e-16/ε)); link rates against central differences of
link lengths with step 1e-6: < 1e-7 absolute for O(1) velocities.
"""
import numpy as np
import pytest
import scipy.sparse as sp

from lampreyib import structure
from lampreyib.errors import LampreyError
from lampreyib.structure import Structure


def random_structure(rng, n=40, m=120, targets=6, tension_only_frac=0.3):
    X0 = rng.uniform(0, 5, (n, 2))
    s = Structure(X0)
    ia = rng.integers(0, n, m)
    ib = (ia + rng.integers(1, n, m)) % n
    s.add_links(ia, ib, rng.uniform(0.5, 3.0, m), R=None, tension_only=rng.random(m) < tension_only_frac)
    s.add_links([0, 1], [2, 3], 2.0, R=[0.7, 0.0])  # one zero-rest-length spring
    s.add_targets(rng.choice(n, targets, replace=False), rng.uniform(1, 4, targets),
                  positions=rng.uniform(0, 5, (targets, 2)))
    X = X0 + 0.3 * rng.standard_normal(X0.shape)
    return s, X


def _internal_only(s):
    t = Structure.from_state(s.state())
    t.target_node = t.target_node[:0]
    t.target_pos = t.target_pos[:0]
    t.target_K = t.target_K[:0]
    return t


@pytest.mark.parametrize("seed", range(5))
def test_internal_forces_balance(seed):
    """Σ F = 0 and Σ X × F = 0 for link forces (with random extra tension), to round-off."""
    rng = np.random.default_rng(seed)
    s, X = random_structure(rng)
    s = _internal_only(s)
    T = rng.standard_normal(s.n_links)
    for tension in (None, T):
        F = s.forces(X, link_tension=tension)
        scale = np.abs(F).sum()
        assert scale > 0
        assert np.max(np.abs(F.sum(axis=0))) < 1e-12 * scale
        torque = np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0])
        assert abs(torque) < 1e-12 * scale * np.abs(X).max()


@pytest.mark.parametrize("seed", range(3))
def test_cython_matches_numpy(seed):
    rng = np.random.default_rng(10 + seed)
    s, X = random_structure(rng)
    T = rng.standard_normal(s.n_links)
    V = rng.standard_normal(X.shape)
    np.testing.assert_allclose(s.forces(X, T), s.forces_numpy(X, T), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.forces(X), s.forces_numpy(X), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.link_lengths(X), s.link_lengths_numpy(X), rtol=0, atol=1e-14)
    np.testing.assert_allclose(s.link_rates(X, V), s.link_rates_numpy(X, V), rtol=0, atol=1e-13)


def test_single_spring_and_tension():
    s = Structure([[0.0, 0.0], [2.0, 0.0]])
    s.add_links([0], [1], K=3.0, R=1.5)
    F = s.forces(s.X)
    np.testing.assert_allclose(F, [[1.5, 0.0], [-1.5, 0.0]], atol=1e-15)  # stretched: pulls together
    F = s.forces(s.X, link_tension=[0.5])
    np.testing.assert_allclose(F, [[2.0, 0.0], [-2.0, 0.0]], atol=1e-15)
    assert s.elastic_energy(s.X) == pytest.approx(0.5 * 3.0 * 0.25, rel=1e-15)
    # compression of a linear spring pushes apart
    F = s.forces([[0.0, 0.0], [0.0, 1.0]])
    np.testing.assert_allclose(F, [[0.0, -1.5], [0.0, 1.5]], atol=1e-15)


def test_tension_only_zero_in_compression():
    s = Structure([[0.0, 0.0], [1.0, 0.0]])
    s.add_links([0], [1], K=5.0, tension_only=True)
    assert s.link_kind[0] == structure.TENSION_ONLY
    Xc = np.array([[0.0, 0.0], [0.6, 0.3]])  # shorter than R = 1
    assert np.all(s.forces(Xc) == 0.0)
    assert np.all(s.forces_numpy(Xc) == 0.0)
    assert s.elastic_energy(Xc) == 0.0
    assert s.stiffness_matrix(Xc).nnz == 0 or abs(s.stiffness_matrix(Xc)).max() == 0
    Xs = np.array([[0.0, 0.0], [1.5, 0.0]])
    np.testing.assert_allclose(s.forces(Xs), [[2.5, 0.0], [-2.5, 0.0]], atol=1e-15)
    # the extra (muscle) tension still acts in compression
    np.testing.assert_allclose(s.forces(Xc, link_tension=[1.0])[0], [0.6, 0.3] / np.hypot(0.6, 0.3), atol=1e-15)


def test_targets():
    s = Structure([[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]])
    sl = s.add_targets([0, 2], K=[2.0, 4.0])
    assert sl == slice(0, 2)
    assert np.all(s.forces(s.X) == 0.0)
    s.set_target_positions([[1.0, 2.0]], which=slice(1, 2))
    F = s.forces(s.X)
    np.testing.assert_allclose(F, [[0, 0], [0, 0], [-8.0, 4.0]], atol=1e-15)
    assert s.elastic_energy(s.X) == pytest.approx(0.5 * 4.0 * 5.0)


@pytest.mark.parametrize("seed", range(3))
def test_stiffness_matrix_finite_difference(seed):
    rng = np.random.default_rng(20 + seed)
    s, X = random_structure(rng, n=15, m=40)
    T = rng.uniform(0, 2, s.n_links)
    for tension in (None, T):
        Kmat = s.stiffness_matrix(X, link_tension=tension)
        assert sp.issparse(Kmat) and Kmat.shape == (2 * s.n_nodes, 2 * s.n_nodes)
        dense = Kmat.toarray()
        np.testing.assert_allclose(dense, dense.T, atol=1e-12)
        eps = 1e-6
        fd = np.empty_like(dense)
        x = X.ravel()
        for c in range(x.size):
            xp, xm = x.copy(), x.copy()
            xp[c] += eps
            xm[c] -= eps
            fd[:, c] = -(s.forces(xp.reshape(-1, 2), tension) - s.forces(xm.reshape(-1, 2), tension)).ravel() / (2 * eps)
        assert np.max(np.abs(dense - fd)) < 1e-6 * np.max(np.abs(dense))


def test_energy_gradient():
    """F = −∂E/∂X for the spring and target parts (central differences, step 1e-6)."""
    rng = np.random.default_rng(30)
    s, X = random_structure(rng, n=12, m=30)
    F = s.forces(X)
    eps = 1e-6
    g = np.empty(X.size)
    for c in range(X.size):
        xp, xm = X.ravel().copy(), X.ravel().copy()
        xp[c] += eps
        xm[c] -= eps
        g[c] = (s.elastic_energy(xp.reshape(-1, 2)) - s.elastic_energy(xm.reshape(-1, 2))) / (2 * eps)
    assert np.max(np.abs(-g - F.ravel())) < 1e-6 * np.max(np.abs(F))


def test_link_rates_finite_difference():
    rng = np.random.default_rng(40)
    s, X = random_structure(rng)
    V = rng.standard_normal(X.shape)
    eps = 1e-6
    fd = (s.link_lengths(X + eps * V) - s.link_lengths(X - eps * V)) / (2 * eps)
    assert np.max(np.abs(s.link_rates(X, V) - fd)) < 1e-7


def test_default_rest_length_and_forces_out():
    rng = np.random.default_rng(50)
    s, _ = random_structure(rng, targets=0)
    lin = s.link_R > 0
    assert np.allclose(s.link_lengths(s.X)[:-2], s.link_R[:-2], atol=1e-14)
    out = np.full((s.n_nodes, 2), 7.0)
    res = s.forces(s.X, out=out)  # out is overwritten, not added to
    assert res is out
    np.testing.assert_allclose(out, s.forces_numpy(s.X), atol=1e-13)
    assert lin.sum() == s.n_links - 1


def test_state_roundtrip(tmp_path):
    rng = np.random.default_rng(60)
    s, X = random_structure(rng)
    T = rng.standard_normal(s.n_links)
    path = tmp_path / "s.npz"
    np.savez(path, **s.state())
    with np.load(path) as z:
        t = Structure.from_state(z)
    for k, v in s.state().items():
        np.testing.assert_array_equal(v, t.state()[k])
        assert v.dtype == t.state()[k].dtype
    assert np.array_equal(s.forces(X, T), t.forces(X, T))
    with pytest.raises(LampreyError, match="lacks link_K"):
        Structure.from_state({k: v for k, v in s.state().items() if k != "link_K"})


def test_check_strain_and_positions():
    s = Structure([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    s.add_links([0, 1], [1, 2], 1.0)
    X = np.array([[0.0, 0.0], [1.05, 0.0], [2.5, 0.0]])
    assert s.check_strain(X, 0.5) is None
    msg = s.check_strain(X, 0.3)
    assert "link 1" in msg and "nodes 1-2" in msg and "+0.45" in msg
    Xn = X.copy()
    Xn[2, 0] = np.inf
    assert "node 2" in s.check_strain(Xn, 0.3)
    assert "node 2" in s.check_positions(Xn)
    with pytest.raises(LampreyError, match="node 2 has a non-finite position"):
        s.forces(Xn)
    with pytest.raises(LampreyError, match="node 2"):
        s.link_lengths(Xn)


def test_compiled_strain_check_matches_the_reference():
    # the compiled one-pass check (lampreyib._links.max_strain) against link_strains: the same
    # worst link and strain, links of zero rest length skipped, compressed links included
    pytest.importorskip("lampreyib._links")
    from lampreyib import _links

    rng = np.random.default_rng(3)
    X0 = rng.uniform(0.0, 5.0, (60, 2))
    s = Structure(X0)
    a = rng.integers(0, 60, 300)
    b = (a + rng.integers(1, 59, 300)) % 60
    s.add_links(a, b, 2.0)
    s.link_R[::7] = 0.0   # zero rest length: not checked
    X = X0 + rng.normal(0.0, 0.3, X0.shape)
    ref = s.link_strains(X)
    k, v = _links.max_strain(X, s.link_a, s.link_b, s.link_R)
    kr = int(np.nanargmax(np.abs(ref)))
    assert k == kr and abs(v - ref[kr]) < 1e-14 * abs(ref[kr])
    X[:, :] = X0
    X[s.link_b[5]] = X[s.link_a[5]]   # a link squeezed to zero length: strain −1
    k, v = _links.max_strain(X, s.link_a, s.link_b, s.link_R)
    assert v <= -1.0 + 1e-12 or abs(v) >= 1.0
    assert "has strain" in s.check_strain(X, 0.99)


def test_bad_input():
    s = Structure(np.zeros((4, 2)) + np.arange(4)[:, None])
    with pytest.raises(LampreyError, match=r"X has shape \(4, 3\); expected \(N, 2\)"):
        Structure(np.zeros((4, 3)))
    with pytest.raises(LampreyError, match=r"ib\[1\] = 7 is not a node index"):
        s.add_links([0, 1], [1, 7], 1.0)
    with pytest.raises(LampreyError, match="joins node 2 to itself"):
        s.add_links([2], [2], 1.0)
    with pytest.raises(LampreyError, match=r"K\[0\] = -1.0 is negative"):
        s.add_links([0], [1], -1.0)
    with pytest.raises(LampreyError, match=r"K has shape \(3,\)"):
        s.add_links([0, 1], [1, 2], [1.0, 2.0, 3.0])
    with pytest.raises(LampreyError, match="ia has 2 entries but ib has 1"):
        s.add_links([0, 1], [2], 1.0)
    s.add_links([0, 1], [1, 2], 1.0)
    with pytest.raises(LampreyError, match=r"X has shape \(3, 2\); expected \(4, 2\)"):
        s.forces(np.zeros((3, 2)))
    with pytest.raises(LampreyError, match=r"link_tension has shape \(3,\); expected \(2,\)"):
        s.forces(s.X, link_tension=np.zeros(3))
    with pytest.raises(LampreyError, match=r"link_tension\[1\]"):
        s.forces(s.X, link_tension=[0.0, np.nan])
    with pytest.raises(LampreyError, match="out must be"):
        s.forces(s.X, out=np.zeros((4, 2), np.float32))
    with pytest.raises(LampreyError, match=r"positions has shape \(1, 2\); expected \(2, 2\)"):
        s.add_targets([0, 1], 1.0, positions=[[0.0, 0.0]])
    with pytest.raises(LampreyError, match=r"V has shape"):
        s.link_rates(s.X, np.zeros(4))


def test_link_forces_across_kernel_blocks_match_numpy():
    """The compiled link forces go in blocks of 128 links (ext/links_c.c): 300 links with
    tension-only, zero-length and zero-rest-length links among them, against the NumPy
    reference, and the integrator's unchecked path (_forces_into) against the checked one."""
    rng = np.random.default_rng(21)
    s, X = random_structure(rng, n=60, m=300)
    X[5] = X[6]   # a link 5-6, if any, has zero length
    s.add_links([5], [6], 1.0)
    T = rng.standard_normal(s.n_links)
    np.testing.assert_allclose(s.forces(X, T), s.forces_numpy(X, T), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s.forces(X), s.forces_numpy(X), rtol=0, atol=1e-12)
    out = np.full_like(X, 7.0)
    assert np.array_equal(s._forces_into(X, out), s.forces(X))
