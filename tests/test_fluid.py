"""The periodic MAC Navier-Stokes solver (lampreyib.fluid): divergence, convergence, the
advection scheme at high cell Reynolds number, Cython = NumPy reference, exact restore."""
import os

import numpy as np
import pytest
import scipy.fft as sfft

from lampreyib import fluid
from lampreyib.errors import LampreyError
from lampreyib.fluid import FluidSolver, Grid, taylor_green

_fluid = pytest.importorskip("lampreyib._fluid")


def random_state(g, seed=0, amp=1.0):
    rng = np.random.default_rng(seed)
    s = FluidSolver(g, rho=1.3, mu=0.02)
    # smooth random field: low-pass filtered noise
    u = rng.standard_normal(g.shape)
    v = rng.standard_normal(g.shape)
    for q in (u, v):
        Q = np.fft.fft2(q)
        ky = np.fft.fftfreq(g.ny)[:, None]
        kx = np.fft.fftfreq(g.nx)[None, :]
        Q *= np.exp(-((kx * 8) ** 2 + (ky * 8) ** 2))
        q[...] = np.real(np.fft.ifft2(Q))
    u *= amp / np.abs(u).max()
    v *= amp / np.abs(v).max()
    s.set_velocity(u, v)
    s.project()
    return s, rng


def test_divergence_free_to_roundoff_every_step():
    """Tolerance: max |D u| h / max|u| below 1e-13 after each of 20 forced steps."""
    g = Grid(48, 40, 0.1)
    s, rng = random_state(g)
    fu = rng.standard_normal(g.shape)
    fv = rng.standard_normal(g.shape)
    for _ in range(20):
        s.step(0.01, fu, fv)
        div = np.abs(s.divergence()).max() * g.h / np.abs(s.u).max()
        assert div < 1e-13


def test_project_removes_divergence():
    g = Grid(32, 24, 0.5)
    rng = np.random.default_rng(3)
    s = FluidSolver(g)
    s.set_velocity(rng.standard_normal(g.shape), rng.standard_normal(g.shape))
    assert np.abs(s.divergence()).max() > 1.0
    s.project()
    assert np.abs(s.divergence()).max() < 1e-12


def _tg(n, T, N, nu=0.05, U0=0.5, V0=0.25):
    g = Grid(n, n, 1.0 / n)
    s = FluidSolver(g, rho=1.0, mu=nu)
    s.set_velocity(*taylor_green(g, 0.0, nu, U0=U0, V0=V0))
    for _ in range(N):
        s.step(T / N)
    return s, g


def test_taylor_green_space_time_order():
    """Error against the exact translating Taylor-Green vortex, dt ∝ h (CFL 0.44), on 32, 64
    and 128 cells: observed order (least squares) within [1.7, 2.5] (measured 1.83)."""
    T, nu = 0.25, 0.05
    hs, errs = [], []
    for n in (32, 64, 128):
        s, g = _tg(n, T, N=n, nu=nu)
        ue, ve = taylor_green(g, T, nu, U0=0.5, V0=0.25)
        hs.append(g.h)
        errs.append(np.sqrt(np.mean((s.u - ue) ** 2 + (s.v - ve) ** 2)))
    order = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.7 < order < 2.5, (order, errs)


def test_taylor_green_time_order():
    """Temporal self-convergence at a fixed 32² grid (reference dt/16): order within [1.8, 2.3]."""
    T = 0.5
    ref, _ = _tg(32, T, 640)
    errs = []
    for N in (10, 20, 40):
        s, _ = _tg(32, T, N)
        errs.append(np.sqrt(np.mean((s.u - ref.u) ** 2 + (s.v - ref.v) ** 2)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.8) & (orders < 2.3)), orders


def _shear_layer(kappa, n=64, cell_re=100.0, T=1.0):
    g = Grid(n, n, 1.0 / n)
    s = FluidSolver(g, 1.0, g.h / cell_re, kappa=kappa)  # U = 1: cell Re = U h / nu
    _, yu = g.coords("u")
    xv, _ = g.coords("v")
    s.set_velocity(np.where(yu <= 0.5, np.tanh(80 * (yu - 0.25)), np.tanh(80 * (0.75 - yu))),
                   0.05 * np.sin(2 * np.pi * xv))
    s.project()
    dt = 0.25 * g.h
    for _ in range(int(T / dt)):
        s.step(dt)
    w = s.vorticity()
    W = np.fft.fft2(w)
    k = np.fft.fftfreq(n) * n
    K = np.hypot(*np.meshgrid(k, k))
    return np.sum(np.abs(W[K > n / 4]) ** 2) / np.sum(np.abs(W) ** 2), s


def test_no_grid_scale_wiggles_at_cell_reynolds_100():
    """Double shear layer at cell Re = 100: the vorticity energy above half the grid's
    wavenumber range stays below 1% with the default κ = 1/3 scheme (measured 0.2%), while
    the centred scheme (κ = 1) puts more than 10× as much there (measured 15%)."""
    frac, s = _shear_layer(1.0 / 3.0)
    assert np.isfinite(s.u).all()
    assert frac < 0.01
    frac_c, _ = _shear_layer(1.0)
    assert frac_c > 10 * frac


def test_cython_equals_numpy_reference():
    g = Grid(40, 28, 0.07)
    s1, rng = random_state(g, seed=5)
    s2 = FluidSolver(g, rho=1.3, mu=0.02, backend="numpy")
    s2.set_velocity(s1.u, s1.v)
    fu = rng.standard_normal(g.shape)
    fv = rng.standard_normal(g.shape)
    for k in range(6):
        dt = 0.004 * (1 + 0.2 * k)  # variable dt exercises the AB2 coefficients
        r1 = s1.step(dt, fu, fv)
        r2 = s2.step(dt, fu, fv)
        assert r1[2] and r2[2]
        assert abs(r1[0] - r2[0]) < 1e-15 and abs(r1[1] - r2[1]) < 1e-15
    scale = np.abs(s2.u).max()
    assert np.abs(s1.u - s2.u).max() < 1e-12 * scale
    assert np.abs(s1.v - s2.v).max() < 1e-12 * scale
    assert np.abs(s1.nu_old - s2.nu_old).max() < 1e-12 * np.abs(s2.nu_old).max()


@pytest.mark.parametrize("nx,ny", [(24, 20), (4, 4), (5, 4), (7, 6), (9, 5), (37, 9), (64, 8), (131, 6)])
def test_kernels_individually_match_reference(nx, ny):
    # (4, 4) .. (9, 5): the compiled pass treats columns 0, 1, nx−2, nx−1 apart from the rest;
    # grids this narrow make those edge ranges meet or overlap. (37, 9) .. (131, 6): the AVX2
    # interior loop (four columns at a time, each x-face flux moved over from the vector before)
    # with 0 to 3 columns left over for the scalar loop
    g = Grid(nx, ny, 0.3)
    rng = np.random.default_rng(7)
    u, v, nuo, nvo, fu, fv = (rng.standard_normal(g.shape) for _ in range(6))
    ru, rv = np.zeros(g.shape), np.zeros(g.shape)
    buf = np.zeros(_fluid.rowbuf_size(g.nx))
    fu0, fv0, nun, nvn = fu.copy(), fv.copy(), nuo.copy(), nvo.copy()
    umax, vmax, fin = _fluid.explicit_rhs(u, v, nun, nvn, fu, fv, ru, rv, buf, g.h, 0.01, 0.1, 0.5,
                                          1.5, -0.5, 1.0 / 6.0, True, True)
    ref = fluid.explicit_rhs_numpy(u, v, nuo, nvo, fu0, fv0, g.h, 0.01, 0.1, 0.5, 1.5, -0.5, 1.0 / 6.0)
    assert np.allclose(ru, ref[0], rtol=0, atol=1e-11 * np.abs(ref[0]).max())
    assert np.allclose(rv, ref[1], rtol=0, atol=1e-11 * np.abs(ref[1]).max())
    assert np.allclose(nun, ref[2], rtol=0, atol=1e-12 * np.abs(ref[2]).max())
    assert np.allclose(nvn, ref[3], rtol=0, atol=1e-12 * np.abs(ref[3]).max())
    assert umax == ref[4] and vmax == ref[5] and fin
    assert not fu.any() and not fv.any()  # zero_force consumed the force
    uh = sfft.rfft2(ru)
    vh = sfft.rfft2(rv)
    a, b = fluid.spectral_solve_numpy(uh, vh, g.ax, g.ay, 100.0, 0.05)
    uc, vc = uh.copy(), vh.copy()
    _fluid.spectral_solve(uh, vh, g.ax, g.ay, 100.0, 0.05)
    assert np.abs(uh - a).max() < 1e-13 * np.abs(a).max()
    assert np.abs(vh - b).max() < 1e-13 * np.abs(b).max()
    S = np.empty(uc.shape)
    Q = np.empty(uc.shape)
    _fluid.spectral_factors(g.ax, g.ay, 100.0, 0.05, S, Q)
    _fluid.spectral_solve_cached(uc, vc, g.ax, g.ay, S, Q)
    assert np.abs(uc - a).max() < 1e-13 * np.abs(a).max()
    assert np.abs(vc - b).max() < 1e-13 * np.abs(b).max()
    # the streamfunction form's passes: h × the corner curl and the sums of r, the real factor,
    # and the velocity from ψ, against their NumPy definitions (element by element: exact)
    w = np.empty(g.shape)
    su, sv = _fluid.curl_rhs(ru, rv, w)
    assert np.array_equal(w, (rv - np.roll(rv, 1, axis=1)) - (ru - np.roll(ru, 1, axis=0)))
    assert abs(su - ru.sum()) < 1e-12 * np.abs(ru).sum() and abs(sv - rv.sum()) < 1e-12 * np.abs(rv).sum()
    wh = sfft.rfft2(w)
    P = rng.standard_normal(wh.shape)
    ref_wh = wh * P
    _fluid.spectral_scale(wh, P)
    assert np.array_equal(wh, ref_wh)
    psi = rng.standard_normal(g.shape)
    uo, vo = np.empty(g.shape), np.empty(g.shape)
    _fluid.velocity_from_psi(psi, uo, vo, 0.25, -0.5)
    assert np.array_equal(uo, (np.roll(psi, -1, axis=0) - psi) + 0.25)
    assert np.array_equal(vo, (psi - np.roll(psi, -1, axis=1)) + (-0.5))


@pytest.mark.parametrize("fft", ["scipy", "fftw"])
@pytest.mark.parametrize("nx,ny", [(48, 30), (33, 17)])
def test_streamfunction_solve_equals_projecting_both_components(fft, nx, ny):
    """The compiled step solves in streamfunction form (the curl of r, one FFT each way, a
    uniform flow from the means of r); the reference solves and projects u and v (two FFTs each
    way). One step from a divergence-free state with a force that has a large uniform part and
    grid-scale content (every wavenumber, the Nyquist ones of the even sizes included): the same
    new velocity to 1e-13 of its size, divergence-free to round-off, and the mean velocity
    advanced by exactly dt ⟨f⟩/ρ."""
    if fft == "fftw" and not fluid.fftw_available():
        pytest.skip("pyFFTW not installed")
    g = Grid(nx, ny, 0.21)
    r, rng = random_state(g, seed=11)
    a = FluidSolver(g, rho=1.3, mu=0.02, fft=fft)
    b = FluidSolver(g, rho=1.3, mu=0.02, backend="numpy")
    for s in (a, b):
        s.set_velocity(r.u, r.v)
    fu = 40.0 + rng.standard_normal(g.shape)
    fv = -25.0 + rng.standard_normal(g.shape)
    u0m, v0m = a.u.mean(), a.v.mean()
    a.step(0.003, fu, fv)
    b.step(0.003, fu, fv)
    scale = max(np.abs(b.u).max(), np.abs(b.v).max())
    assert np.abs(a.u - b.u).max() < 1e-13 * scale and np.abs(a.v - b.v).max() < 1e-13 * scale
    assert np.abs(a.divergence()).max() < 1e-12 * scale / g.h
    assert abs(a.u.mean() - (u0m + 0.003 * fu.mean() / 1.3)) < 1e-13 * scale
    assert abs(a.v.mean() - (v0m + 0.003 * fv.mean() / 1.3)) < 1e-13 * scale


def test_nonfinite_velocity_flagged():
    g = Grid(16, 16, 0.1)
    s, _ = random_state(g)
    s.u[3, 4] = np.nan
    assert s.step(0.01)[2] is False
    s, _ = random_state(g)
    s.v[5, 1] = np.inf
    assert s.step(0.01)[2] is False


def test_state_restore_is_exact():
    g = Grid(32, 32, 1 / 32)
    s, rng = random_state(g, seed=2)
    fu = rng.standard_normal(g.shape)
    fv = rng.standard_normal(g.shape)
    for _ in range(3):
        s.step(0.01, fu, fv)
    saved = s.state_dict()
    for _ in range(4):
        s.step(0.01, fu, fv)
    s2 = FluidSolver(g, rho=1.3, mu=0.02)
    s2.load_state(saved)
    for _ in range(4):
        s2.step(0.01, fu, fv)
    assert np.array_equal(s.u, s2.u) and np.array_equal(s.v, s2.v) and s.t == s2.t
    with pytest.raises(LampreyError, match="grid"):
        FluidSolver(Grid(16, 32, 1 / 32)).load_state(saved)


@pytest.mark.parametrize("fft", ["scipy", "fftw"])
def test_step_arrays_stay_at_their_page_offsets(fft):
    # the arrays the explicit pass reads and writes are placed apart within a page
    # (fluid.PAGE_OFFSETS, against 4K aliasing): after steps and after a restore, with the
    # values unchanged by the placement
    if fft == "fftw" and not fluid.fftw_available():
        pytest.skip("pyFFTW not installed")
    g = Grid(64, 16, 0.1)
    r, _ = random_state(g, seed=4)
    s = FluidSolver(g, fft=fft)
    s.set_velocity(r.u, r.v)
    names = ("u", "v", "nu_old", "nv_old")
    checked = names + ("ru", "rv", "w")
    offset = lambda k: getattr(s, "_" + k if k in ("ru", "rv", "w") else k).ctypes.data % 4096  # noqa: E731
    for _ in range(3):
        s.step(0.01)
    assert {k: offset(k) for k in checked} == {k: fluid.PAGE_OFFSETS[k] for k in checked}
    saved = s.state_dict()
    s.load_state(saved)
    assert all(np.array_equal(getattr(s, k), saved[k]) for k in names)
    assert {k: offset(k) for k in names} == {k: fluid.PAGE_OFFSETS[k] for k in names}
    a = fluid.placed((5, 7), 1728, np.arange(35.0).reshape(5, 7))
    assert a.ctypes.data % 4096 == 1728 and a.flags.c_contiguous and np.array_equal(a, np.arange(35.0).reshape(5, 7))


def test_mean_momentum_follows_the_net_force():
    """The k = 0 mode: a uniform force changes the mean velocity by dt F/ρ exactly."""
    g = Grid(16, 16, 0.25)
    s = FluidSolver(g, rho=2.0, mu=0.1)
    f = np.full(g.shape, 3.0)
    for _ in range(5):
        s.step(0.1, f, 0 * f)
    assert abs(s.u.mean() - 5 * 0.1 * 3.0 / 2.0) < 1e-13
    assert abs(s.v.mean()) < 1e-15


def test_fringe_restores_inflow():
    g = Grid(64, 16, 0.25)
    s = FluidSolver(g, rho=1.0, mu=0.01)
    add = fluid.fringe_force(g, 1.0, 12.0, 16.0, sigma=5.0, U=1.0)
    fu = np.zeros(g.shape)
    fv = np.zeros(g.shape)
    for _ in range(400):
        fu[...] = 0.0
        fv[...] = 0.0
        add(s.u, s.v, fu, fv)
        s.step(0.05, fu, fv)
    assert abs(s.u.mean() - 1.0) < 0.02 and np.abs(s.v).max() < 1e-10


def test_bad_input():
    with pytest.raises(LampreyError):
        Grid(2, 8, 0.1)
    with pytest.raises(LampreyError):
        Grid(8, 8, -1.0)
    with pytest.raises(LampreyError):
        FluidSolver(Grid(8, 8, 0.1), backend="fortran")
    with pytest.raises(LampreyError):
        taylor_green(Grid(8, 16, 0.1), 0.0, 0.01)


# -- the FFT backends ---------------------------------------------------------------------

needs_fftw = pytest.mark.skipif(not fluid.fftw_available(), reason="pyFFTW not installed")

_FFTW_SCRIPT = r"""
import sys, numpy as np
from lampreyib.fluid import FluidSolver, Grid
g = Grid(96, 40, 0.05)
rng = np.random.default_rng(7)
s = FluidSolver(g, rho=1.0, mu=0.01, fft="fftw")
fu, fv = rng.standard_normal(g.shape), rng.standard_normal(g.shape)
if sys.argv[2] == "restore":
    with np.load(sys.argv[3]) as z:
        s.load_state(dict(z))
else:
    s.set_velocity(rng.standard_normal(g.shape), rng.standard_normal(g.shape))
    s.project()
for k in range(int(sys.argv[4])):
    s.step(0.002, fu, fv)
np.savez(sys.argv[1], **s.state_dict())
"""


@needs_fftw
@pytest.mark.parametrize("fft", ["fftw", "scipy"])
def test_inverse_reuses_only_arrays_nobody_keeps(fft):
    """The compiled step writes each step's new u, v into arrays of its pool (fluid.ReusePool):
    an old velocity that anybody still holds, as an array or through a view, keeps its values;
    with nothing held, the step cycles through a bounded set of arrays; and the result is the
    same as with a new array every step."""
    g = Grid(64, 16, 0.1)
    r, _ = random_state(g, seed=5)
    if fft == "fftw" and not fluid.fftw_available():
        pytest.skip("pyFFTW not installed")
    a = FluidSolver(g, rho=1.3, mu=0.02, fft=fft)
    b = FluidSolver(g, rho=1.3, mu=0.02, fft=fft)
    for s in (a, b):
        s.set_velocity(r.u, r.v)
    b._pool_u.keep = b._pool_v.keep = 0   # the pool makes a new array every time
    kept, views = [], []
    addresses = set()
    for n in range(12):
        for s in (a, b):
            s.step(0.01)
        assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v)
        if n in (2, 5):
            kept.append((a.u, a.u.copy()))
        if n == 3:
            views.append((a.v[1:], a.v[1:].copy()))   # a view refers to the memory's owner only
        if n > 7:
            addresses.add(a.u.ctypes.data)
    for held, values in kept + views:
        assert np.array_equal(held, values)
    assert not any(np.shares_memory(held, a.u) or np.shares_memory(held, a.v) for held, _ in kept + views)
    assert len(addresses) <= 3 and len(a._pool_u._arrays) <= 3
    assert {x.ctypes.data % 4096 for x in (a.u, a.v)} == {fluid.PAGE_OFFSETS["u"], fluid.PAGE_OFFSETS["v"]}


@needs_fftw
def test_fftw_and_scipy_backends_agree():
    """The same 30 forced steps with FFTW and with scipy.fft: the velocities agree to 1e-12
    relative (round-off growing through the steps), and both are divergence-free to 1e-13."""
    g = Grid(64, 48, 0.1)
    sols = []
    for fft in ("fftw", "scipy"):
        s, rng = random_state(g)
        s2 = FluidSolver(g, rho=1.3, mu=0.02, fft=fft)
        s2.load_state(s.state_dict())
        sols.append(s2)
        assert s2.fft.name == fft
    rng = np.random.default_rng(1)
    fu, fv = rng.standard_normal(g.shape), rng.standard_normal(g.shape)
    for _ in range(30):
        for s in sols:
            s.step(0.01, fu, fv)
            assert np.abs(s.divergence()).max() * g.h / np.abs(s.u).max() < 1e-13
    a, b = sols
    scale = np.abs(b.u).max()
    assert np.abs(a.u - b.u).max() < 1e-12 * scale and np.abs(a.v - b.v).max() < 1e-12 * scale
    assert np.abs(a.u - b.u).max() > 0.0   # two different FFT libraries, not one of them twice


@needs_fftw
def test_fftw_plans_reproduce_across_processes(tmp_path):
    """Three processes. A plans FFTW (measuring, and keeping the choice in a wisdom file),
    steps 6 times and saves its state at step 3 and 6. B plans from the same wisdom file and
    reproduces A's 6 steps bit for bit. C, with an empty wisdom file of its own, restores A's
    state at step 3 (planning from the wisdom stored in it) and reproduces A's step 6 bit for
    bit."""
    import subprocess
    import sys

    env = dict(os.environ, LAMPREYIB_FFTW_WISDOM=str(tmp_path / "w1"))
    script = tmp_path / "s.py"
    script.write_text(_FFTW_SCRIPT)

    def go(out, mode, src, n, env):
        r = subprocess.run([sys.executable, str(script), str(out), mode, str(src), str(n)], env=env,
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr

    go(tmp_path / "a3.npz", "new", "-", 3, env)
    go(tmp_path / "a6.npz", "restore", tmp_path / "a3.npz", 3, env)
    assert (tmp_path / "w1").stat().st_size > 0
    go(tmp_path / "b6.npz", "new", "-", 6, env)
    env2 = dict(os.environ, LAMPREYIB_FFTW_WISDOM=str(tmp_path / "w2"))
    go(tmp_path / "c6.npz", "restore", tmp_path / "a3.npz", 3, env2)
    with np.load(tmp_path / "a6.npz") as a, np.load(tmp_path / "b6.npz") as b, np.load(tmp_path / "c6.npz") as c:
        for k in ("u", "v", "nu_old", "nv_old"):
            assert np.array_equal(a[k], b[k]), k
            assert np.array_equal(a[k], c[k]), k
        assert str(a["fft"]) == "fftw"


_SIMD_SCRIPT = """
import sys
import numpy as np
from lampreyib import _fluid
from lampreyib.fluid import FluidSolver, Grid
out = {}
for nx, ny in ((512, 12), (103, 9), (64, 8)):
    g = Grid(nx, ny, 0.1)
    rng = np.random.default_rng(nx)
    s = FluidSolver(g, rho=1.3, mu=0.02, fft="scipy")
    s.set_velocity(rng.standard_normal(g.shape), rng.standard_normal(g.shape))
    s.project()
    s.nu_old[...] = rng.standard_normal(g.shape)
    s.nv_old[...] = rng.standard_normal(g.shape)
    ru, rv = np.zeros(g.shape), np.zeros(g.shape)
    nu, nv = s.nu_old.copy(), s.nv_old.copy()
    um, vm, _ = _fluid.explicit_rhs(s.u, s.v, nu, nv, ru, rv, ru, rv, s._rowbuf, g.h, 0.01, s.nu, 1 / 1.3,
                                    1.5, -0.5, s.ck, False, False)
    for _ in range(3):
        s.step(0.01)
    out.update({f"{nx}_{k}": a for k, a in dict(ru=ru, rv=rv, nu=nu, nv=nv, u=s.u, v=s.v,
                                                 m=np.array([um, vm])).items()})
np.savez(sys.argv[1], **out)
"""


def test_simd_versions_agree(tmp_path):
    """The explicit pass and three steps, in processes limited by LAMPREYIB_SIMD to the baseline
    x86-64 code, to AVX2 and to the CPU's best (AVX-512 where it has it), on grids whose rows
    are a multiple of eight points, of four, and neither: AVX2 and AVX-512 agree bit for bit;
    the baseline code sums the Laplacian in another order, within 1e-13 of the others."""
    import subprocess
    import sys

    script = tmp_path / "s.py"
    script.write_text(_SIMD_SCRIPT)
    res = {}
    for level in ("baseline", "avx2", "best"):
        out = tmp_path / f"{level}.npz"
        r = subprocess.run([sys.executable, str(script), str(out)], capture_output=True, text=True,
                           env=dict(os.environ, LAMPREYIB_SIMD=level))
        assert r.returncode == 0, r.stderr
        with np.load(out) as f:
            res[level] = dict(f)
    for k, a in res["best"].items():
        assert np.array_equal(a, res["avx2"][k]), k
        b = res["baseline"][k]
        assert np.abs(a - b).max() <= 1e-13 * max(1.0, np.abs(a).max()), k


def test_fft_backend_choice_and_errors(monkeypatch):
    from lampreyib.config import profile

    g = Grid(16, 16, 0.1)
    cfg = profile("quick")
    assert FluidSolver(g, fft="scipy").fft.name == "scipy"
    assert FluidSolver(g, backend="numpy", fft="auto").fft.name == "scipy"   # the reference: scipy.fft
    with pytest.raises(LampreyError, match="unknown FFT backend"):
        FluidSolver(g, fft="fftpack")
    monkeypatch.setattr(fluid, "_pyfftw", None)
    assert FluidSolver(g, fft="auto").fft.name == "scipy"
    with pytest.raises(LampreyError, match="pyFFTW"):
        FluidSolver(g, fft="fftw")
    cfg.fluid.fft = "fftw"
    with pytest.raises(LampreyError, match="pyFFTW"):
        cfg.validate()
    cfg.fluid.fft = "mkl"
    with pytest.raises(LampreyError, match="fluid.fft"):
        cfg.validate()
