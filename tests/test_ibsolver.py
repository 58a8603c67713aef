"""The coupled IB integrator (lampreyib.ibsolver): exact restore, blow-up detection, the
stiff-link dt limit and its estimate, momentum of a free structure, reference backends."""
import numpy as np
import pytest

from lampreyib.errors import LampreyError
from lampreyib.fluid import FluidSolver, Grid
from lampreyib.ibsolver import BlowUp, IBIntegrator, safe_dt, stiffness_dt_limit
from lampreyib.structure import Structure
from lampreyib.validate import _stable, membrane_structure, polygon_area

pytest.importorskip("lampreyib._fluid")


def membrane(n=32, sigma=1.0, mu=0.02, **kw):
    g = Grid(n, n, 1.0 / n)
    s = membrane_structure(n, sigma=sigma)
    fl = FluidSolver(g, rho=1.0, mu=mu)
    return g, s, IBIntegrator(fl, s, **kw)


def test_restore_gives_identical_continued_run():
    g, s, it = membrane(max_strain=None)
    dt = 0.5 * stiffness_dt_limit(g, s)[0]
    for _ in range(7):
        it.step(dt)
    saved = it.state_dict()
    for _ in range(9):
        it.step(dt)
    _, s2, it2 = membrane()
    it2.load_state(saved)
    for _ in range(9):
        it2.step(dt)
    assert np.array_equal(it.X, it2.X)
    assert np.array_equal(it.fluid.u, it2.fluid.u) and np.array_equal(it.fluid.v, it2.fluid.v)
    assert it.t == it2.t and it.nstep == it2.nstep


def test_restore_through_npz_file(tmp_path):
    g, s, it = membrane()
    dt = 0.5 * stiffness_dt_limit(g, s)[0]
    for _ in range(3):
        it.step(dt)
    it.save(tmp_path / "ck.npz")
    for _ in range(4):
        it.step(dt)
    _, _, it2 = membrane()
    it2.restore(tmp_path / "ck.npz")
    for _ in range(4):
        it2.step(dt)
    assert np.array_equal(it.X, it2.X) and np.array_equal(it.fluid.u, it2.fluid.u)


def test_blowup_names_time_and_quantity():
    g, s, it = membrane(sigma=10.0)
    dtc, _ = stiffness_dt_limit(g, s)
    with pytest.raises(BlowUp) as e:
        for _ in range(500):
            it.step(2.0 * dtc)
    msg = str(e.value)
    assert "t = " in msg and "likely cause" in msg
    assert any(q in msg for q in ("CFL", "non-finite", "strain"))
    assert isinstance(e.value, LampreyError)
    assert e.value.t is not None and 0 < e.value.t < 500 * 2.0 * dtc


def test_strain_limit_raises():
    g = Grid(32, 32, 1 / 32)
    X = np.array([[0.4, 0.5], [0.6, 0.5]])
    s = Structure(X)
    s.add_links([0], [1], 1.0, R=0.1)  # stretched 100 % at the start
    it = IBIntegrator(FluidSolver(g), s, max_strain=0.5, strain_every=1)
    with pytest.raises(BlowUp, match="strain"):
        it.step(1e-3)


def test_cfl_limit_raises():
    g = Grid(16, 16, 1 / 16)
    fl = FluidSolver(g)
    fl.set_velocity(np.full(g.shape, 100.0), np.zeros(g.shape))
    it = IBIntegrator(fl, max_cfl=1.0)
    with pytest.raises(BlowUp, match=r"CFL number .* t = |t = .*CFL"):
        it.step(0.01)


def test_measured_limit_matches_estimate():
    """The stiff membrane is stable at 0.9 Δt_c and blows up at 1.3 Δt_c (Δt_c from ARPACK);
    safe_dt (0.8 Δt_c) is stable."""
    g, s, _ = membrane(sigma=10.0, mu=0.01)
    dtc, lam = stiffness_dt_limit(g, s)
    assert lam > 0 and np.isfinite(dtc)
    sd = safe_dt(g, s)
    assert abs(sd - 0.8 * dtc) < 1e-3 * dtc

    def stable(dt, steps=300):
        return _stable(lambda: IBIntegrator(FluidSolver(g, rho=1.0, mu=0.01), s), dt, steps)

    assert stable(sd)
    assert stable(0.9 * dtc)
    assert not stable(1.3 * dtc)


def test_membrane_area_conserved_short():
    g, s, it = membrane()
    A0 = polygon_area(it.X)
    dt = 0.5 * stiffness_dt_limit(g, s)[0]
    for _ in range(200):
        it.step(dt)
    assert abs(polygon_area(it.X) / A0 - 1) < 0.01
    assert np.abs(it.fluid.divergence()).max() < 1e-10


def test_free_structure_conserves_fluid_momentum():
    """Internal forces sum to zero, so the mean fluid velocity (total momentum) stays zero."""
    g, s, it = membrane(n=24)
    dt = 0.5 * stiffness_dt_limit(g, s)[0]
    for _ in range(50):
        it.step(dt)
    assert abs(it.fluid.u.mean()) < 1e-14 and abs(it.fluid.v.mean()) < 1e-14
    assert np.abs(it.F.sum(axis=0)).max() < 1e-10 * np.abs(it.F).max()


def test_numpy_reference_backend_matches():
    g, s, it = membrane(n=24)
    fl2 = FluidSolver(g, rho=1.0, mu=0.02, backend="numpy")
    it2 = IBIntegrator(fl2, s, backend="numpy")
    dt = 0.5 * stiffness_dt_limit(g, s)[0]
    for _ in range(10):
        it.step(dt)
        it2.step(dt)
    assert np.abs(it.X - it2.X).max() < 1e-12
    assert np.abs(it.fluid.u - it2.fluid.u).max() < 1e-11 * np.abs(it2.fluid.u).max()


def test_force_hook_and_body_force():
    g = Grid(16, 16, 1 / 16)
    X = np.array([[0.5, 0.5]])
    calls = []

    def force_fn(t, X, V):
        calls.append(t)
        return np.array([[1e-3, 0.0]])

    def body(u, v, fu, fv):
        fu += 0.0

    it = IBIntegrator(FluidSolver(g), X=X, force_fn=force_fn, body_force=body)
    it.step(0.01)
    it.step(0.01)
    assert calls == [0.005, 0.015]
    assert it.fluid.u.mean() > 0 and it.X[0, 0] > 0.5


def test_bad_arguments():
    g = Grid(16, 16, 1 / 16)
    with pytest.raises(LampreyError):
        IBIntegrator("fluid")
    it = IBIntegrator(FluidSolver(g))
    with pytest.raises(LampreyError):
        it.step(-1.0)
    with pytest.raises(LampreyError):
        safe_dt(g, None)


def test_damped_dt_limit_is_the_modes_stability_limit():
    """damped_dt_limit(dt_c, β) against the scheme's per-mode step matrix with the explicit link
    damping (force −K(x + β·v), v the predictor's velocity): for modes at the largest eigenvalue
    λ = 4ρ/dt_c², the spectral radius is ≤ 1 just below the limit and > 1 just above it, for
    damping from none to far beyond dt_c; β = 0 gives dt_c."""
    from lampreyib.ibsolver import damped_dt_limit

    rho = 1.0
    for dt_c in (7.55e-5, 2.71e-5, 1e-3):
        lam = 4 * rho / dt_c ** 2
        assert damped_dt_limit(dt_c, 0.0) == dt_c
        for beta in (1e-7, 2e-5, 1e-4, 1e-2):
            lim = damped_dt_limit(dt_c, beta)
            assert 0 < lim < dt_c

            def radius(dt):
                a = dt * lam / rho
                M = np.array([[1 - a * dt / 2, dt * (1 - a * dt / 4 - a * beta / 2)],
                              [-a, 1 - a * dt / 2 - a * beta]])
                return np.abs(np.linalg.eigvals(M)).max()

            assert radius(0.999 * lim) <= 1 + 1e-9, (dt_c, beta)
            assert radius(1.001 * lim) > 1 + 1e-6, (dt_c, beta)


def test_safe_dt_takes_the_link_damping():
    """safe_dt with link_damping = β is safety × damped_dt_limit of the undamped limit."""
    from lampreyib.ibsolver import damped_dt_limit

    g = Grid(32, 32, 1.0 / 32)
    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    X = np.c_[0.5 + 0.2 * np.cos(th), 0.5 + 0.2 * np.sin(th)]
    st = Structure(X)
    st.add_links(np.arange(40), (np.arange(40) + 1) % 40, 1e3, 0.9 * 2 * np.pi * 0.2 / 40)
    dtc, _ = stiffness_dt_limit(g, st, X)
    assert safe_dt(g, st, X, safety=0.5) == pytest.approx(0.5 * dtc, rel=1e-3)
    assert safe_dt(g, st, X, safety=0.5, link_damping=dtc) == pytest.approx(0.5 * damped_dt_limit(dtc, dtc), rel=1e-3)
    assert damped_dt_limit(dtc, dtc) == pytest.approx((np.sqrt(2) - 1) * dtc, rel=1e-12)


def _curved_body():
    """(body, grid, X): the reference body on a 2 L × 1 L grid, bent into a wave of 0.1 L."""
    from lampreyib.body import build_body

    body = build_body()
    L = body.length
    g = Grid(128, 64, 2.0 * L / 128)
    X = body.structure.X.copy()
    X[:, 0] += 0.5 * L
    X[:, 1] += 0.5 * g.Ly
    X[:, 1] += 0.1 * L * np.sin(2 * np.pi * (X[:, 0] - X[:, 0].min()) / (0.8 * L))
    return body, g, X


@pytest.mark.parametrize("backend", [None, "numpy"])
def test_node_filter_keeps_rigid_motions_net_force_torque_and_power(backend):
    """With the body's filament filter (a W whose columns sum to one but whose rows near the
    filaments' ends do not) in a NodeFilter M:
    (1) a uniform flow and a rigid rotation of the fluid carry every node with them exactly
        (the nodes move with Mᵀ J u; with W J u the end nodes would lag or lead by up to 13 %,
        and with Wᵀ J u alone a rotation would bend the curved filaments);
    (2) M F has the nodes' net force and torque, to round-off;
    (3) the power the nodes' forces put into the fluid over a step, Σ F · U, equals the grid's
        h² Σ f · ½(uⁿ + uⁿ⁺¹) with f = S(M F), to round-off;
    (4) the fluid's momentum grows by Σ F per unit time."""
    from lampreyib import ib
    from lampreyib.body import filament_filter
    from lampreyib.ibsolver import NodeFilter

    body, g, X = _curved_body()   # curved, so that Wᵀ X ≠ X
    W = filament_filter(body, 2 * g.h)
    rows = np.asarray(W.sum(axis=1)).ravel()
    assert rows.min() < 0.95 and rows.max() > 1.1
    M = NodeFilter(W)
    zero = np.zeros_like(X)
    cyt = "numpy" if backend == "numpy" else "cython"
    dt = 1e-4
    x0 = np.array([0.5 * g.Lx, 0.5 * g.Ly])
    xu, yu = g.coords("u")
    xv, yv = g.coords("v")
    motions = (("uniform", (np.full(g.shape, 1.5), np.full(g.shape, -0.5)),
                lambda P: np.broadcast_to([1.5, -0.5], P.shape)),
               ("rotation", (-0.3 * (yu - x0[1]), 0.3 * (xv - x0[0])),
                lambda P: 0.3 * np.column_stack((-(P[:, 1] - x0[1]), P[:, 0] - x0[0]))))
    for name, (u, v), vel in motions:
        U_j = ib.interp_mac(u, v, X, g.h)
        assert np.abs(U_j - vel(X)).max() < 1e-12            # J reproduces the motion
        assert np.abs(M.velocities(U_j, X) - vel(X)).max() < 1e-12, name
        assert np.abs(W.T @ U_j - vel(X)).max() > 1e-4 or name == "uniform"
        assert np.abs(W @ U_j - vel(X)).max() > 0.1
        fl = FluidSolver(g, rho=1.0, mu=0.0, backend=cyt)
        fl.set_velocity(u, v)
        it = IBIntegrator(fl, X=X, force_fn=lambda t, X, V: zero, node_filter=M, backend=backend)
        it.step(dt)
        if name == "uniform":   # the fluid stays uniform: the step moves the nodes exactly
            assert np.abs(it.X - (X + dt * np.array([1.5, -0.5]))).max() < 1e-12
    F = np.random.default_rng(3).standard_normal(X.shape) * 10.0
    G = M.forces(F, X)

    def torque(P, F):
        return np.sum(P[:, 0] * F[:, 1] - P[:, 1] * F[:, 0])

    assert np.abs(G.sum(axis=0) - F.sum(axis=0)).max() < 1e-12 * np.abs(F).sum()
    assert abs(torque(X, G) - torque(X, F)) < 1e-12 * np.abs(F).sum() * np.abs(X).max()
    assert abs(torque(X, W @ F) - torque(X, F)) > 1e-6 * np.abs(F).sum() * np.abs(X).max()
    fl = FluidSolver(g, rho=1.0, mu=0.01, backend=cyt)
    it = IBIntegrator(fl, X=X, force_fn=lambda t, X, V: F, node_filter=W, backend=backend)
    it.step(dt)
    u0, v0 = fl.u.copy(), fl.v.copy()
    it.step(dt)
    fu, fv = ib.spread_mac(it.X_half, it.node_filter.forces(F, it.X_half), g.shape, g.h, kind="peskin4")
    grid_power = g.h ** 2 * (np.sum(fu * 0.5 * (u0 + fl.u)) + np.sum(fv * 0.5 * (v0 + fl.v)))
    node_power = float(np.sum(F * it.U))
    assert abs(node_power - grid_power) < 1e-10 * np.abs(F).sum() * np.abs(it.U).max()
    mom = g.h ** 2 * np.array([fl.u.sum(), fl.v.sum()])
    assert np.abs(mom - 2 * dt * F.sum(axis=0)).max() < 1e-9 * np.abs(F).sum() * dt
    with pytest.raises(LampreyError, match="columns must sum to one"):
        NodeFilter(W.T)


def _coupling_carries_rigid_motions_and_keeps_power(M, g, X, F, scale, backend):
    """For a coupling M between the nodes and the delta function (WidthCoupling,
    SectionCoupling) at positions X: a uniform flow and a rigid rotation of the fluid, interpolated
    where M says, move every node with them exactly; over two coupled steps with node forces F the
    power Σ F · U equals the grid's h² Σ f · ½(uⁿ + uⁿ⁺¹) and the fluid's momentum grows by Σ F per
    unit time, to round-off (relative to ``scale``, the size of the grid's forces)."""
    from lampreyib import ib

    P = M.positions(X)
    x0 = np.array([0.5 * g.Lx, 0.5 * g.Ly])
    xu, yu = g.coords("u")
    xv, yv = g.coords("v")
    for u, v, vel in ((np.full(g.shape, 1.5), np.full(g.shape, -0.5), lambda Q: np.broadcast_to([1.5, -0.5], Q.shape)),
                      (-0.3 * (yu - x0[1]), 0.3 * (xv - x0[0]),
                       lambda Q: 0.3 * np.column_stack((-(Q[:, 1] - x0[1]), Q[:, 0] - x0[0])))):
        U_j = ib.interp_mac(u, v, P, g.h)
        assert np.abs(M.velocities(U_j, X) - vel(X)).max() < 1e-12
    cyt = "numpy" if backend == "numpy" else "cython"
    dt = 1e-4
    fl = FluidSolver(g, rho=1.0, mu=0.01, backend=cyt)
    it = IBIntegrator(fl, X=X, force_fn=lambda t, X, V: F, node_filter=M, backend=backend)
    it.step(dt)
    u0, v0 = fl.u.copy(), fl.v.copy()
    it.step(dt)
    fu, fv = ib.spread_mac(M.positions(it.X_half), M.forces(F, it.X_half), g.shape, g.h, kind="peskin4")
    grid_power = g.h ** 2 * (np.sum(fu * 0.5 * (u0 + fl.u)) + np.sum(fv * 0.5 * (v0 + fl.v)))
    node_power = float(np.sum(F * it.U))
    assert abs(node_power - grid_power) < 1e-10 * scale * np.abs(it.U).max()
    mom = g.h ** 2 * np.array([fl.u.sum(), fl.v.sum()])
    assert np.abs(mom - 2 * dt * F.sum(axis=0)).max() < 1e-9 * scale * dt


@pytest.mark.parametrize("backend", [None, "numpy"])
def test_width_coupling_is_an_exact_adjoint_pair_that_keeps_force_torque_power_and_rigid_motions(backend):
    """numerics.coupling_width = c: the fluid sees each side node at X̃_k = X_m + c (X_k − X_m)
    (lampreyib.ibsolver.WidthCoupling on lampreyib.body.cross_section_pairs). With c = 0.3 on a
    curved body:
    (1) the grid's forces F̃ = A⁻ᵀ F have the nodes' net force and torque about the origin and
        the nodes' power Σ F · A⁻¹ Ũ = Σ F̃ · Ũ for any Ũ, to round-off;
    (2) a uniform flow and a rigid rotation of the fluid carry every node with them exactly;
    (3) over a coupled step, the fluid's momentum grows by Σ F per unit time and the power
        Σ F · U the nodes' forces do equals the grid's h² Σ f · ½(uⁿ + uⁿ⁺¹), to round-off;
    (4) the side nodes are seen at c of their distance from the spine; c = 1 changes nothing;
        c outside (0, 1] is refused."""
    from lampreyib.body import cross_section_pairs
    from lampreyib.ibsolver import WidthCoupling

    body, g, X = _curved_body()
    side, spine = cross_section_pairs(body)
    assert side.size == 2 * (body.midline.size // 2 + 1)
    assert np.abs(body.structure.X[side, 0] - body.structure.X[spine, 0]).max() < 1e-12   # the same cross-section
    c = 0.3
    A = WidthCoupling(side, spine, c)
    P = A.positions(X)
    assert np.array_equal(P[body.midline], X[body.midline])
    assert np.abs((P[side] - X[spine]) - c * (X[side] - X[spine])).max() < 1e-12
    rng = np.random.default_rng(5)
    F = rng.standard_normal(X.shape) * 10.0
    Ut = rng.standard_normal(X.shape)
    G = A.forces(F)

    def torque(P, F):
        return np.sum(P[:, 0] * F[:, 1] - P[:, 1] * F[:, 0])

    scale = np.abs(F).sum() / c
    assert np.abs(G.sum(axis=0) - F.sum(axis=0)).max() < 1e-12 * scale
    assert abs(torque(P, G) - torque(X, F)) < 1e-12 * scale * np.abs(X).max()
    assert abs(np.sum(G * Ut) - np.sum(F * A.velocities(Ut))) < 1e-12 * scale * np.abs(Ut).max()
    assert np.abs(G - F).max() > 1.0   # the map acts
    _coupling_carries_rigid_motions_and_keeps_power(A, g, X, F, scale, backend)
    one = WidthCoupling(side, spine, 1.0)
    assert one.positions(X) is X and one.forces(F) is F and one.velocities(Ut) is Ut
    for bad in (0.0, -0.5, 1.5, float("nan")):
        with pytest.raises(LampreyError, match="coupling width"):
            WidthCoupling(side, spine, bad)


def _taylor_sheet_speed(nx, mu=10.0, b=0.05, T=2.0, Kt=1e4):
    """Speed (cm/s, along x) of Taylor's swimming sheet on this solver: a periodic filament
    y = b sin(k x − ω t) across a λ × λ box (λ = 2 cm, ω = 2π/s, 2 nodes a cell), each node
    tethered to its point of the sheet, whose frame translates freely (the tethers' net force is
    zero); measured over the second half of T."""
    from lampreyib.structure import Structure

    lam = 2.0
    h = lam / nx
    g = Grid(nx, nx, h)
    k, w = 2 * np.pi / lam, 2 * np.pi
    n = 2 * nx
    s0 = (np.arange(n) + 0.5) * lam / n

    def shape(t):
        return np.stack([s0, 0.5 * lam + b * np.sin(k * s0 - w * t)], 1)

    P0 = shape(0.0)
    st = Structure(P0.copy())
    st.add_targets(np.arange(n), Kt, P0.copy())
    dt = min(0.5 * stiffness_dt_limit(g, st, P0)[0], 0.2 * h / (w / k))

    def tethers(t, Xh, U):
        P = shape(t)
        P[:, 0] += Xh[:, 0].mean() - P[:, 0].mean()   # the frame follows the nodes along x
        F = Kt * (P - Xh)
        F[:, 1] -= F[:, 1].mean()
        return F

    it = IBIntegrator(FluidSolver(g, mu=mu), None, X=P0, force_fn=tethers)
    ts, xs = [], []
    while it.t < T:
        it.step(dt)
        ts.append(it.t)
        xs.append(it.X[:, 0].mean())
    ts, xs = np.array(ts), np.array(xs)
    late = ts > 0.5 * T
    return float(np.polyfit(ts[late], xs[late], 1)[0]), 0.5 * w * k * b * b


def test_taylor_swimming_sheet_swims_against_its_wave_at_taylors_speed():
    """Taylor (1951): an inextensible sheet whose points move only across it, y = b sin(kx − ωt),
    swims in Stokes flow against its wave at U = ½ ω k b² (1 − (19/16)(kb)² + …). Here kb = 0.157
    and Re = ωλ²/(2π ν) = 0.4. On 32, 64 and 128 cells a wavelength the IB sheet swims against its
    wave (−x) at 0.71, 0.81 and 0.87 of ½ωkb² (0.90 on 256; the (kb)² correction makes the limit
    0.97): the error falls by a factor 0.6–0.75 a halving, about first order, as the regularised
    delta function's. Asserted: the direction, the ratio rising monotonically within (0.6, 1), and
    the error shrinking with each halving of h. This is the check that the coupling propels, and in
    the right direction: the lamprey's prescribed wave on the study's coarser grids swims tail
    first, and that is the body's width as the grid sees it (dev/swimming/README.md, round 23)."""
    r = []
    for nx in (32, 64, 128):
        U, ut = _taylor_sheet_speed(nx)
        assert U < 0, (nx, U)
        r.append(-U / ut)
    assert 0.6 < r[0] < r[1] < r[2] < 1.0, r
    err = [0.97 - x for x in r]
    assert err[1] < 0.8 * err[0] and err[2] < 0.8 * err[1], r


@pytest.mark.parametrize("backend", [None, "numpy"])
def test_section_coupling_keeps_force_torque_power_and_rigid_motions(backend):
    """numerics.coupling_width = 0: the fluid sees the spine alone (lampreyib.ibsolver.
    SectionCoupling). On a curved body: (1) the grid's forces have the nodes' net force and
    torque, and Σ F̃ · Ũ = Σ F · U for any Ũ, to round-off; the sides spread nothing;
    (2) a uniform flow and a rigid rotation carry every node, sides included, exactly;
    (3) the sides only turn about their spine node: d|X_k − X_m|/dt = 0 for any Ũ;
    (4) over a coupled step the fluid's momentum grows by Σ F per unit time and the power matches
    the grid's, to round-off."""
    from lampreyib.body import cross_section_pairs
    from lampreyib.ibsolver import SectionCoupling

    body, g, X = _curved_body()
    side, spine = cross_section_pairs(body)
    S = SectionCoupling(side, spine, body.midline.size)
    rng = np.random.default_rng(7)
    F = rng.standard_normal(X.shape) * 10.0
    Ut = rng.standard_normal(X.shape)
    G = S.forces(F, X)
    P = S.positions(X)

    def torque(P, F):
        return np.sum(P[:, 0] * F[:, 1] - P[:, 1] * F[:, 0])

    scale = np.abs(G).sum()
    assert np.all(G[side] == 0.0)
    assert np.abs(G.sum(axis=0) - F.sum(axis=0)).max() < 1e-12 * scale
    assert abs(torque(P, G) - torque(X, F)) < 1e-12 * scale * np.abs(X).max()
    V = S.velocities(Ut, X)
    assert abs(np.sum(G * Ut) - np.sum(F * V)) < 1e-12 * scale * np.abs(V).max()
    r = X[side] - X[spine]
    assert np.abs(np.sum(r * (V[side] - V[spine]), axis=1)).max() < 1e-12 * np.abs(V).max() * np.abs(r).max()
    _coupling_carries_rigid_motions_and_keeps_power(S, g, X, F, scale, backend)
