"""The linearly implicit coupled step (lampreyib.implicit, numerics.scheme = 'implicit'): its
parts (GMRES, the link-block assembly, the interpolation matrix, the muscles' slopes), stability
far above the explicit stiff-link limit, agreement with the explicit step and its order in Δt,
the free swimmer's zero net force and torque, exact resume, and clear errors."""
import numpy as np
import pytest
import scipy.sparse as sp

from lampreyib import ib
from lampreyib.config import profile
from lampreyib.errors import LampreyError
from lampreyib.fluid import FluidSolver, Grid
from lampreyib.ibsolver import BlowUp, IBIntegrator, stiffness_dt_limit
from lampreyib.implicit import LinkBlocks, StructureLinearization, fgmres, interp_matrix
from lampreyib.structure import Structure

pytest.importorskip("lampreyib._fluid")

# ---------------------------------------------------------------------------------------------
# a stiff filament relaxing in fluid: stiff links (rest lengths those of the initial arc) and a
# linear bending force that straightens it


def filament(n=32, m=33, K=50.0, kb=10.0):
    g = Grid(n, n, 1.0 / n)
    s = np.linspace(0.0, 1.0, m)
    X = np.column_stack([0.25 + 0.5 * s, 0.5 + 0.08 * np.sin(np.pi * s)])
    st = Structure(X)
    st.add_links(np.arange(m - 1), np.arange(1, m), K=K)
    D2 = sp.diags([np.ones(m - 2), -2.0 * np.ones(m - 2), np.ones(m - 2)], [0, 1, 2], shape=(m - 2, m))
    A = ((D2.T @ D2) * kb).tocsr()
    KA = sp.kron(A, sp.identity(2), format="csr")

    def bend(X, F):
        F -= A @ X
        return F

    dtc, _ = stiffness_dt_limit(g, st, extra_K=KA)
    return g, st, X, bend, KA, dtc


def make(case, scheme, **opts):
    g, st, X, bend, KA, _ = case
    fl = FluidSolver(g, rho=1.0, mu=0.05)
    if scheme == "explicit":
        return IBIntegrator(fl, st, X=X, force_fn=lambda t, X, V: bend(X, st.forces(X)), max_strain=None)
    return IBIntegrator(fl, st, X=X, max_strain=None, scheme="implicit",
                        linearization=StructureLinearization(st, extra_force=bend, extra_K=KA), implicit_options=opts)


def run(it, dt, T):
    for _ in range(int(round(T / dt))):
        it.step(dt)
    return it


@pytest.fixture(scope="module")
def case():
    return filament()


def sag(X):
    m = X.shape[0]
    return X[m // 2, 1] - 0.5 * (X[0, 1] + X[-1, 1])


def test_stable_far_above_the_explicit_limit_and_relaxes_as_the_explicit_step(case):
    """Explicit: a blow-up within 0.5 s at 2 Δt_c. Implicit at 10 Δt_c: stable, the filament
    straightens (its sag falls from 0.08 to under half) and every node is within 1e-3 h of the
    explicit run at Δt_c/2 at t = 400 Δt_c (measured: 1e-4 h; sag 0.035)."""
    g, st, X, _, _, dtc = case
    with pytest.raises(BlowUp):
        run(make(case, "explicit"), 2.0 * dtc, 200 * dtc)
    T = 400 * dtc
    ref = run(make(case, "explicit"), 0.5 * dtc, T)
    imp = run(make(case, "implicit"), 10.0 * dtc, T)
    assert sag(imp.X) < 0.5 * sag(X)
    assert np.abs(imp.X - ref.X).max() < 1e-3 * g.h
    # the preconditioner is exact where it is built: rebuilt every step, 1–2 iterations a step
    fresh = run(make(case, "implicit", precond_every=1), 10.0 * dtc, T)
    assert fresh.implicit.iterations / fresh.implicit.solves <= 2.0
    assert np.abs(fresh.X - imp.X).max() < 1e-5 * g.h   # the tolerance's effect only


def test_order_in_dt_and_agreement_with_the_explicit_step(case):
    """Time refinement of the implicit step (Δt = 16, 8, 4 Δt_c): the differences between
    successive runs fall by ≥ 2^1.8 per halving (second order; measured 3.8–4 per halving,
    i.e. faster than second order on this smooth relaxation); at Δt = 2 Δt_c it agrees with the
    explicit step at Δt_c/2 to 1e-5 h (measured 1.4e-6 h)."""
    g = case[0]
    dtc = case[5]
    T = 160 * dtc
    X = {k: run(make(case, "implicit"), k * dtc, T).X for k in (16, 8, 4, 2)}
    d1 = np.abs(X[16] - X[8]).max()
    d2 = np.abs(X[8] - X[4]).max()
    d3 = np.abs(X[4] - X[2]).max()
    assert d1 / d2 >= 2 ** 1.8 and d2 / d3 >= 2 ** 1.8, (d1, d2, d3)
    ref = run(make(case, "explicit"), 0.5 * dtc, T)
    assert np.abs(X[2] - ref.X).max() < 1e-5 * g.h


def test_restore_gives_identical_continued_run(case, tmp_path):
    """state_dict/load_state and save/restore through a file: the continued run is identical
    bit for bit, with the preconditioner kept over several steps (its inputs are in the state)."""
    dtc = case[5]
    dt = 10 * dtc
    a = make(case, "implicit", precond_every=3)
    run(a, dt, 4 * dt)
    saved = a.state_dict()
    assert "implicit_pc_X" in saved
    a.save(tmp_path / "ck.npz")
    run(a, dt, 7 * dt)
    b = make(case, "implicit", precond_every=3)
    b.load_state(saved)
    run(b, dt, 7 * dt)
    c = make(case, "implicit", precond_every=3)
    c.restore(tmp_path / "ck.npz")
    run(c, dt, 7 * dt)
    for o in (b, c):
        assert np.array_equal(a.X, o.X)
        assert np.array_equal(a.fluid.u, o.fluid.u) and np.array_equal(a.fluid.v, o.fluid.v)
        assert a.t == o.t and a.nstep == o.nstep
    with pytest.raises(LampreyError, match="explicit run"):
        make(case, "implicit").load_state(make(case, "explicit").state_dict())


def test_gmres_not_converging_is_a_one_line_error(case):
    dtc = case[5]
    it = make(case, "implicit", maxiter=1, tol=1e-14, precond="none")
    with pytest.raises(LampreyError) as e:
        it.step(10 * dtc)
    msg = str(e.value)
    assert "GMRES did not converge" in msg and "\n" not in msg and "likely cause" in msg
    assert isinstance(e.value, BlowUp) and e.value.quantity == "implicit solve"


def test_bad_scheme_and_options_refused(case):
    g, st = case[0], case[1]
    with pytest.raises(LampreyError, match="'explicit', 'implicit'"):
        IBIntegrator(FluidSolver(g), st, scheme="semi")
    with pytest.raises(LampreyError, match="linearization"):
        IBIntegrator(FluidSolver(g), st, scheme="implicit", force_fn=lambda t, X, V: st.forces(X))
    with pytest.raises(LampreyError, match="precond"):
        IBIntegrator(FluidSolver(g), st, scheme="implicit", implicit_options={"precond": "ilu"})
    cfg = profile("quick")
    cfg.numerics.scheme = "Implicit"
    with pytest.raises(LampreyError, match="numerics.scheme .* 'explicit', 'implicit'"):
        cfg.validate()


def test_scheme_written_to_configurations_only_when_implicit():
    cfg = profile("paper")
    assert "scheme" not in cfg.to_dict()["numerics"]      # stored configurations (and hashes) unchanged
    cfg.numerics.scheme = "implicit"
    assert cfg.to_dict()["numerics"]["scheme"] == "implicit"


# ---------------------------------------------------------------------------------------------
# the parts


def test_fgmres_solves_a_nonsymmetric_system_and_a_preconditioner_helps():
    rng = np.random.default_rng(0)
    n = 60
    A = np.eye(n) + 0.3 * rng.standard_normal((n, n)) / np.sqrt(n) + np.diag(np.linspace(0, 20, n))
    b = rng.standard_normal(n)
    x, k, res, ok = fgmres(lambda v: A @ v, b, None, 1e-10, 200)
    assert ok and res <= 1e-10
    assert np.abs(A @ x - b).max() <= 1e-8 * np.abs(b).max()
    P = np.diag(1.0 / np.diag(A))
    x2, k2, _, ok2 = fgmres(lambda v: A @ v, b, lambda v: P @ v, 1e-10, 200)
    assert ok2 and k2 < k and np.abs(x2 - x).max() < 1e-7
    x3, k3, res3, ok3 = fgmres(lambda v: A @ v, b, None, 1e-12, 3)
    assert not ok3 and k3 == 3 and res3 > 1e-12


def test_interp_matrix_is_the_interpolation_and_its_transpose_the_spreading():
    """J as a matrix equals interp_mac, and Jᵀ/h² spread_mac: the pair stays an exact adjoint
    pair, ⟨S F, u⟩ h² = ⟨F, J u⟩ (to 1e-13 relative)."""
    g = Grid(24, 20, 0.1)
    rng = np.random.default_rng(3)
    X = rng.uniform(0, 2.0, (37, 2))
    u, v = rng.standard_normal(g.shape), rng.standard_normal(g.shape)
    F = rng.standard_normal(X.shape)
    idx, w = np.empty((4, 37), np.int64), np.empty((4, 37, 4))
    ib._ib.mac_stencil(X, g.h, 0, g.ny, g.nx, idx, w)
    r, c, val = interp_matrix(idx, w, g.ny, g.nx)
    J = sp.csr_matrix((val, (r, c)), shape=(74, 2 * g.ny * g.nx))
    U = ib.interp_mac(u, v, X, g.h)
    assert np.abs(J @ np.concatenate([u.ravel(), v.ravel()]) - U.ravel()).max() < 1e-13
    fu, fv = ib.spread_mac(X, F, g.shape, g.h)
    assert np.abs(J.T @ F.ravel() / g.h ** 2 - np.concatenate([fu.ravel(), fv.ravel()])).max() < 1e-12 * np.abs(fu).max()
    lhs = (np.sum(fu * u) + np.sum(fv * v)) * g.h ** 2
    assert abs(lhs - np.sum(F * U)) < 1e-13 * np.abs(F).sum() * np.abs(U).max()


def test_link_blocks_equal_the_tangent_stiffness():
    rng = np.random.default_rng(1)
    X = rng.uniform(0, 1, (12, 2))
    st = Structure(X)
    a = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 0, 3])
    b = np.array([1, 2, 3, 4, 5, 6, 7, 8, 9, 5, 11])
    st.add_links(a, b, K=rng.uniform(1, 5, a.size), tension_only=rng.uniform(size=a.size) < 0.5)
    Y = X + 0.05 * rng.standard_normal(X.shape)
    T = rng.uniform(0, 3, a.size)
    extra = sp.random(24, 24, density=0.1, random_state=2).tocsr()
    extra = extra + extra.T
    K = st.stiffness_matrix(Y, link_tension=T) + 0.5 * extra
    lb = LinkBlocks(st.link_a, st.link_b, st.n_nodes, extra=extra)
    n, L = lb.directions(Y)
    Ke = np.where((st.link_kind == 1) & (L < st.link_R), 0.0, st.link_K)
    K2 = lb.matrix(n, Ke, Ke * (1 - st.link_R / L) + T / L, extra_scale=0.5)
    assert np.abs((K - K2).toarray()).max() < 1e-13 * np.abs(K.toarray()).max()


# ---------------------------------------------------------------------------------------------
# the swimmer


def implicit_swimmer(code="VLWσ", mult=10.0, filt=0.0, t_end=0.3):
    from lampreyib.swimmer import Swimmer

    cfg = profile("quick", code)
    dt_c = Swimmer(cfg).dt_limit
    cfg.numerics.scheme = "implicit"
    cfg.numerics.muscle_rate_filter_s = filt
    cfg.numerics.dt = mult * dt_c
    cfg.t_end = t_end
    cfg.output.checkpoint_s = 0.05
    return cfg, dt_c


def test_muscle_slopes_are_the_kernels():
    """The analytic ∂Pc/∂L and ∂Pc/∂V of the swimmer's muscles equal central differences of
    the compiled kernel (1e-6 relative of Fmax-scale), away from the kinks."""
    from lampreyib import _muscle
    from lampreyib.swimmer import Swimmer

    cfg, _ = implicit_swimmer()
    sw = Swimmer(cfg, check_dt=False)
    b = sw.bank
    rng = np.random.default_rng(5)
    b.state[0] = rng.uniform(-0.02, 0.02, b.n)
    b.state[1] = rng.uniform(-0.1, 0.1, b.n)
    b.state[3] = rng.uniform(0.1, 0.6, b.n)
    L = rng.uniform(0.85, 1.0, b.n)
    V = rng.uniform(-0.5, 0.5, b.n)
    dL, dV = sw._muscle_slopes(L, V)

    def pc(L, V):
        out = np.empty(b.n)
        _muscle.step(b.state.copy(), np.ascontiguousarray(L), np.ascontiguousarray(V), np.ones(b.n), 1e-4,
                     b._p, b._flags, b._spring, out)
        return out

    e = 1e-6
    fdL = (pc(L + e, V) - pc(L - e, V)) / (2 * e)
    fdV = (pc(L, V + e) - pc(L, V - e)) / (2 * e)
    vc = V - b.state[1]
    smooth = np.abs(vc) > 1e-3
    assert np.abs(fdL - dL)[smooth].max() < 1e-6
    assert np.abs(fdV - dV)[smooth].max() < 1e-6
    assert np.abs(dV).max() > 0.1 and np.abs(dL).max() > 0.1   # both dependences are on in VLWσ


def test_free_swimmer_has_zero_net_force_and_torque_and_works_at_the_final_rate():
    """VLWσ on the quick grid at 10× the explicit stiff-link limit with no rate filter: at every
    step the force the fluid receives (spread at X^{n+½}) has zero net force and torque (1e-12
    of Σ|F|), the muscles pull, the rate in the work is the links' rate of the nodes' final
    velocity (to round-off), and the muscle tension applied is the kernel's at that rate."""
    from lampreyib.swimmer import Swimmer

    cfg, dt_c = implicit_swimmer(t_end=0.3)
    sw = Swimmer(cfg)
    assert sw.dt > 9 * dt_c and sw.tau_v == 0
    st = sw.ib.structure
    links = sw.muscle_links
    for _ in range(int(round(0.3 / sw.dt))):
        sw.step()
        F, Xh = sw.ib.F, sw.ib.X_half
        scale = np.abs(F).sum()
        assert np.all(np.abs(F.sum(axis=0)) <= 1e-12 * scale)
        torque = np.sum(Xh[:, 0] * F[:, 1] - Xh[:, 1] * F[:, 0])
        assert abs(torque) <= 1e-12 * scale * np.abs(Xh).max()
        rate = st.link_rates(Xh, sw.ib.U)[links]
        assert np.abs(rate - sw.dLdt).max() <= 1e-12 * max(1.0, np.abs(rate).max())
    assert sw.force.max() > 0
    assert sw.ib.implicit.iterations / sw.ib.implicit.solves < 15   # measured 5–11 (a rebuild every 25 steps)
    # the tension applied is the kernel's at the final length and rate to 1e-3 Fmax (linearised
    # again where a muscle passed a kink; 2e-3: the solve's own tolerance on top). Without the
    # re-linearisation it is off by up to 0.06 Fmax (quick grid, 2.5 s).
    assert sw.muscle_linearization_error <= 2e-3


def test_swimmer_resume_is_bit_identical(tmp_path):
    from lampreyib import store
    from lampreyib.simulation import FINAL_STATE_FILE, Runner, is_state_key
    from lampreyib.swimmer import Swimmer

    cfg, _ = implicit_swimmer(t_end=0.25)

    def final(d):
        with np.load(d / FINAL_STATE_FILE) as z:
            return {k: z[k] for k in z.files if is_state_key(k)}

    a = Swimmer(cfg)
    Runner(a, cfg.to_dict(), tmp_path / "a", cfg.t_end, 80, progress=False).run()
    b = Swimmer(cfg)
    Runner(b, cfg.to_dict(), tmp_path / "b", cfg.t_end, 80, progress=False, stop_after_steps=17).run()
    b2 = Swimmer(cfg)
    Runner(b2, cfg.to_dict(), tmp_path / "b", cfg.t_end, 80, resume=True, progress=False).run()
    fa, fb = final(tmp_path / "a"), final(tmp_path / "b")
    assert set(fa) == set(fb)
    for k in fa:
        assert np.array_equal(fa[k], fb[k]), k
    ra, rb = store.Run(tmp_path / "a"), store.Run(tmp_path / "b")
    for g in ("nodes", "muscle", "energy"):
        for k in ra[g]:
            assert np.array_equal(ra[g][k], rb[g][k]), (g, k)


def test_explicit_swimmer_refuses_the_implicit_dt():
    from lampreyib.swimmer import Swimmer

    cfg, _ = implicit_swimmer()
    cfg.numerics.scheme = "explicit"
    with pytest.raises(LampreyError, match="stiff-link stability limit"):
        Swimmer(cfg)


def test_swimmer_at_rest_keeps_round_off_from_growing_on_a_fine_grid():
    """The passive swimmer (before its first stimulus) on a small domain at the L/137 spacing,
    at dt = 9.2e-4 s (10× its explicit limit): the flow stays at round-off (its largest speed
    over steps 30–50 within 3× of that over steps 15–20; measured 1.2×), and the kept
    preconditioner stays good (measured 1 iteration a step). With the tension-only links'
    slopes switching between 0 and K at round-off (the slope at the exact rest length), the
    solves took 11 iterations a step, and round-off grew fivefold in 50 steps of a longer
    run of the same case."""
    from lampreyib.swimmer import Swimmer

    cfg = profile("paper")
    cfg.fluid.Lx_L, cfg.fluid.Ly_L, cfg.fluid.head_x_L, cfg.fluid.nx = 2.0, 1.0, 1.5, 274
    cfg.numerics.scheme = "implicit"
    cfg.numerics.muscle_rate_filter_s = 0.0
    cfg.numerics.dt = 9.24e-4
    sw = Swimmer(cfg, check_dt=False)
    speeds = []
    for _ in range(50):
        sw.step()
        speeds.append(sw.ib.fluid.last_umax + sw.ib.fluid.last_vmax)
    assert sw.t < 0.1 and sw.force.max() == 0.0   # no muscle has been stimulated
    early = max(speeds[15:20])
    assert 0 < early < 1e-6
    assert max(speeds[30:]) < 3 * early, (early, max(speeds[30:]))
    assert sw.ib.implicit.iterations / sw.ib.implicit.solves < 3
