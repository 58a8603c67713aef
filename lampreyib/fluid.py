"""Incompressible Navier-Stokes on a periodic, uniform MAC grid (the Eulerian half of the IB solver).

Equations (ρ, μ constant, ν = μ/ρ, f a body force density)::

    ρ (∂u/∂t + ∇·(u u)) = −∇p + μ Δu + f,      ∇·u = 0,

on the periodic rectangle [0, Lx) × [0, Ly) (outer boundary conditions: periodic in x and y;
a non-periodic inflow is imitated with a fringe/sponge body force, see
:func:`fringe_force`).

Discretisation
--------------
* MAC staggered grid, square cells of side h, arrays of shape (ny, nx) indexed [j, i]:
  u[j, i] at (i h, (j+½) h), v[j, i] at ((i+½) h, j h), pressure at ((i+½) h, (j+½) h).
* Advection in conservative flux form ∇·(u u) with the face value of the transported
  component from an upwind-biased κ-scheme (van Leer's κ family):
  q_face = ½(q0 + q1) − ck · (upwind second difference), ck = (1 − κ)/4.
  The default κ = 1/3 (ck = 1/6) is the third-order upwind-biased scheme: its leading error
  is a fourth-derivative dissipation ∝ |a| h³, which damps the grid-scale (2h) modes that a
  centred scheme (κ = 1, ck = 0) leaves undamped at cell Reynolds numbers ≫ 2.
  κ = 0 is Fromm's scheme, κ = −1 second-order upwind.
* Time: Adams–Bashforth 2 for advection (variable-step coefficients; forward Euler on the
  first step), Crank–Nicolson for viscosity, pressure by exact projection. The Helmholtz
  solve and the projection are done together in Fourier space with the symbols of the MAC
  operators, so the new velocity is discretely divergence-free (D u = 0 with the MAC
  divergence) to round-off. Second order in space and time.
* The solve in streamfunction form. On the periodic MAC grid every discretely
  divergence-free field is the discrete curl of a streamfunction ψ at the cell corners plus a
  uniform flow, and the Helmholtz factor commutes with the projection. So the compiled step
  takes the curl of the right-hand side r at the corners, solves
  ψ̂ = S(k) (curl r)^ / l(k) (S the Crank–Nicolson factor, l the symbol of −Δ), and sets
  u = D_y ψ + dt⟨r_u⟩, v = −D_x ψ + dt⟨r_v⟩. That is the same new velocity as the solve and
  projection of both components (the NumPy reference, :func:`spectral_solve_numpy`), to
  round-off (tested), with half the FFTs.
* Cost: one forward and one inverse real 2-D FFT per step (the reference: two of each), with
  FFTW (pyFFTW, one thread) or scipy.fft (one worker); see :class:`FFTWTransforms`.

The hot loops are Cython (``lampreyib._fluid``); :func:`explicit_rhs_numpy` and
:func:`spectral_solve_numpy` are the NumPy reference of the same step
(``FluidSolver(..., backend="numpy")``).
"""
import math
import os
import sys
from pathlib import Path

import numpy as np
import scipy.fft as sfft

from .errors import LampreyError

try:
    from . import _fluid
except ImportError:  # pragma: no cover - kernels not built
    _fluid = None

__all__ = [
    "Grid",
    "FluidSolver",
    "explicit_rhs_numpy",
    "spectral_solve_numpy",
    "divergence",
    "vorticity",
    "taylor_green",
    "fringe_force",
    "fft_floor",
    "FFT_BACKENDS",
    "default_fft",
    "fftw_available",
    "make_fft",
]


class Grid:
    """A periodic uniform MAC grid: nx × ny square cells of side h, domain [0, nx h) × [0, ny h)
    shifted by `origin`. Arrays are (ny, nx), indexed [j, i]."""

    def __init__(self, nx, ny, h, origin=(0.0, 0.0)):
        nx, ny = int(nx), int(ny)
        if nx < 4 or ny < 4:
            raise LampreyError(f"grid too small: nx = {nx}, ny = {ny} (need at least 4 × 4 cells)")
        if not (h > 0 and np.isfinite(h)):
            raise LampreyError(f"grid spacing h must be positive and finite, got {h!r}")
        self.nx, self.ny, self.h = nx, ny, float(h)
        self.origin = (float(origin[0]), float(origin[1]))
        kx = 2 * np.pi * np.arange(nx // 2 + 1) / nx
        ky = 2 * np.pi * np.fft.fftfreq(ny)
        # symbols of the forward differences (q[i+1] - q[i]) / h in the rfft2 layout
        self.ax = np.ascontiguousarray((np.exp(1j * kx) - 1.0) / self.h)
        self.ay = np.ascontiguousarray((np.exp(1j * ky) - 1.0) / self.h)

    @property
    def shape(self):
        return (self.ny, self.nx)

    @property
    def Lx(self):
        return self.nx * self.h

    @property
    def Ly(self):
        return self.ny * self.h

    def coords(self, where):
        """Coordinates (X, Y) of shape (ny, nx) of the 'u', 'v', 'p' (cell centre) or 'c'
        (corner, where the vorticity lives) points."""
        off = {"u": (0.0, 0.5), "v": (0.5, 0.0), "p": (0.5, 0.5), "c": (0.0, 0.0)}[where]
        x = self.origin[0] + (np.arange(self.nx) + off[0]) * self.h
        y = self.origin[1] + (np.arange(self.ny) + off[1]) * self.h
        return np.meshgrid(x, y)

    def config(self):
        return {"nx": self.nx, "ny": self.ny, "h": self.h, "origin": list(self.origin)}

    def __repr__(self):
        return f"Grid(nx={self.nx}, ny={self.ny}, h={self.h:.6g}, Lx={self.Lx:.6g}, Ly={self.Ly:.6g})"


# ----------------------------------------------------------------------------------------
# NumPy reference of the step
# ----------------------------------------------------------------------------------------


def _sh(q, di=0, dj=0):
    """q[j + dj, i + di] with periodic wrap."""
    return np.roll(q, (-dj, -di), axis=(0, 1))


def _face_np(a, qm, q0, q1, q2, ck):
    c = 0.5 * (q0 + q1)
    cl = qm - 2.0 * q0 + q1
    cr = q0 - 2.0 * q1 + q2
    ap = 0.5 * (a + np.abs(a))
    am = 0.5 * (a - np.abs(a))
    return a * c - ck * (ap * cl + am * cr)


def advection_numpy(u, v, h, ck=1.0 / 6.0):
    """N = ∇·(u u) at the u and v points (conservative flux form, κ-scheme face values)."""
    fx = _face_np(0.5 * (u + _sh(u, 1)), _sh(u, -1), u, _sh(u, 1), _sh(u, 2), ck)
    vc = _sh(v, 0, 1)
    fy = _face_np(0.5 * (_sh(vc, -1) + vc), _sh(u, 0, -1), u, _sh(u, 0, 1), _sh(u, 0, 2), ck)
    nu = (fx - _sh(fx, -1) + fy - _sh(fy, 0, -1)) / h
    gx = _face_np(0.5 * (_sh(u, 0, -1) + u), _sh(v, -2), _sh(v, -1), v, _sh(v, 1), ck)
    gy = _face_np(0.5 * (v + _sh(v, 0, 1)), _sh(v, 0, -1), v, _sh(v, 0, 1), _sh(v, 0, 2), ck)
    nv = (_sh(gx, 1) - gx + gy - _sh(gy, 0, -1)) / h
    return nu, nv


def laplacian(q, h):
    """Five-point Laplacian (periodic)."""
    return (_sh(q, -1) + _sh(q, 1) + _sh(q, 0, -1) + _sh(q, 0, 1) - 4.0 * q) / (h * h)


def explicit_rhs_numpy(u, v, nu_old, nv_old, fu, fv, h, dt, nu, inv_rho, c_new, c_old, ck):
    """NumPy reference of ``_fluid.explicit_rhs``: returns (ru, rv, N_u, N_v, umax, vmax, finite)
    with r = u/dt + (ν/2) L u − (c_new N + c_old N_old) + f/ρ."""
    n_u, n_v = advection_numpy(u, v, h, ck)
    ru = u / dt + 0.5 * nu * laplacian(u, h) - (c_new * n_u + c_old * nu_old)
    rv = v / dt + 0.5 * nu * laplacian(v, h) - (c_new * n_v + c_old * nv_old)
    if fu is not None:
        ru += fu * inv_rho
        rv += fv * inv_rho
    finite = bool(np.isfinite(u).all() and np.isfinite(v).all())
    return ru, rv, n_u, n_v, float(np.abs(u).max()), float(np.abs(v).max()), finite


def spectral_solve_numpy(uh, vh, ax, ay, idt, hnu):
    """NumPy reference of ``_fluid.spectral_solve`` (returns new arrays)."""
    a = ax[None, :]
    b = ay[:, None]
    lsym = -(np.abs(a) ** 2 + np.abs(b) ** 2)
    s = 1.0 / (idt - hnu * lsym)
    uh = uh * s
    vh = vh * s
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(lsym != 0.0, (a * uh + b * vh) / lsym, 0.0)
    return uh + np.conj(a) * phi, vh + np.conj(b) * phi


# ----------------------------------------------------------------------------------------
# diagnostics
# ----------------------------------------------------------------------------------------


def divergence(u, v, h):
    """MAC divergence at the cell centres: (u[j,i+1] − u[j,i] + v[j+1,i] − v[j,i]) / h."""
    return (_sh(u, 1) - u + _sh(v, 0, 1) - v) / h


def vorticity(u, v, h):
    """ω = ∂v/∂x − ∂u/∂y at the cell corners (i h, j h)."""
    return (v - _sh(v, -1)) / h - (u - _sh(u, 0, -1)) / h


def taylor_green(grid, t, nu, U=1.0, U0=0.0, V0=0.0, m=1):
    """Exact translating Taylor-Green vortex on the MAC grid: with k = 2π m / Lx (Lx = Ly
    required), u = U0 − U cos k(x−U0 t) sin k(y−V0 t) e^{−2νk²t},
    v = V0 + U sin k(x−U0 t) cos k(y−V0 t) e^{−2νk²t}."""
    if abs(grid.Lx - grid.Ly) > 1e-12 * grid.Lx:
        raise LampreyError("taylor_green needs a square domain (Lx = Ly)")
    k = 2 * np.pi * m / grid.Lx
    F = U * np.exp(-2.0 * nu * k * k * t)
    xu, yu = grid.coords("u")
    xv, yv = grid.coords("v")
    u = U0 - F * np.cos(k * (xu - U0 * t)) * np.sin(k * (yu - V0 * t))
    v = V0 + F * np.sin(k * (xv - U0 * t)) * np.cos(k * (yv - V0 * t))
    return u, v


def fringe_force(grid, rho, x0, x1, sigma, U=1.0, V=0.0, ramp=None):
    """A fringe (sponge) that restores the inflow (U, V) in the strip x0 ≤ x < x1 of a
    periodic channel: returns a function ``add(u, v, fu, fv)`` adding
    −ρ σ(x) (u − U), −ρ σ(x) (v − V) to the force arrays in place. σ(x) rises smoothly
    (sin²) from 0 to `sigma` over `ramp` (default a quarter of the strip) at both ends.
    Explicit: stable for σ dt < 1."""
    if ramp is None:
        ramp = 0.25 * (x1 - x0)

    def prof(x):
        s = np.zeros_like(x)
        inside = (x >= x0) & (x < x1)
        d = np.minimum(x - x0, x1 - x)
        s[inside] = np.where(d[inside] >= ramp, 1.0, np.sin(0.5 * np.pi * d[inside] / ramp) ** 2)
        return sigma * s

    xu, _ = grid.coords("u")
    xv, _ = grid.coords("v")
    cols_u = np.nonzero(prof(xu[0]) > 0)[0]
    cols_v = np.nonzero(prof(xv[0]) > 0)[0]
    su = rho * prof(xu[0])[cols_u][None, :]
    sv = rho * prof(xv[0])[cols_v][None, :]

    def add(u, v, fu, fv):
        fu[:, cols_u] -= su * (u[:, cols_u] - U)
        fv[:, cols_v] -= sv * (v[:, cols_v] - V)

    add.sigma_max = float(sigma)
    add.config = {"x0": float(x0), "x1": float(x1), "sigma": float(sigma), "U": float(U), "V": float(V),
                  "ramp": float(ramp)}
    return add


# ----------------------------------------------------------------------------------------
# the solver
# ----------------------------------------------------------------------------------------


# ----------------------------------------------------------------------------------------
# where the step's arrays lie in memory
# ----------------------------------------------------------------------------------------

#: Offset (bytes) within a 4096-byte page at which each of the step's arrays starts. On the
#: paper's grid a row is 512 doubles, exactly a page, so every row of an array has the same low
#: address bits; a load that agrees in those bits with a store still in flight waits as if it
#: depended on it ("4K aliasing"). With every array at the same offset (as large allocations
#: come) the compiled explicit pass took 0.84–0.98 ms instead of 0.34 on that grid. With these
#: offsets, and the pass's flux rows at theirs (ext/fluid_c.c, ROW_OFFSET_*), no array the pass
#: reads runs less than 576 bytes (mod 4096) ahead of one it writes: the layout
#: ``dev/fluid/page_offsets.py`` found by a search, and times.
PAGE_OFFSETS = {"u": 0, "v": 1728, "nu_old": 896, "nv_old": 2368, "ru": 2624, "rv": 64,
                # the streamfunction pass's scratch (the curl of r, then ψ): at least 576 bytes
                # from every array the two passes around it read and write, by the same rule
                "w": 3456}


def placed_empty(shape, offset):
    """An uninitialised float64 C-ordered array of `shape` whose data starts `offset` bytes into
    a 4096-byte page (`offset` a multiple of 64, so also aligned for SIMD and FFTW)."""
    # math.prod and __array_interface__ rather than np.prod and .ctypes: this runs twice a step,
    # and they take about a third of the time
    n = math.prod(shape)
    raw = np.empty(n + 4096 // 8, dtype=np.float64)
    k = ((int(offset) - raw.__array_interface__["data"][0]) % 4096) // 8
    return raw[k:k + n].reshape(shape)


class ReusePool:
    """Output arrays of one shape and page offset for a step that makes a new array each time
    (the step's new u and v): :meth:`take` hands back an array that this pool made earlier if
    nothing outside the pool still refers to it or to its memory, else a new one. A caller that
    keeps the solver's old u (a recorder, a user's script, the integrator's u^n within a step)
    keeps it intact; with nobody keeping them, the step writes into the arrays of two steps
    before, which are still mapped and in cache (1–3 % of a paper-grid step on a 2-core Intel
    Xeon, interleaved A/B of the bench's integrator against a new array every step)."""

    def __init__(self, shape, offset, keep=3):
        self.shape = tuple(shape)
        self.offset = int(offset)
        self.keep = int(keep)
        self._arrays = []

    def take(self):
        arrays = self._arrays   # the least recently handed out first
        for k in range(len(arrays)):
            a = arrays[k]   # (not enumerate, whose cached result tuple holds one more reference)
            # references: the pool's list, the loop variable, getrefcount's argument; and the
            # memory's owner (placed_empty's raw array) held by `a` alone (views of `a` refer
            # to the owner, not to `a`)
            if sys.getrefcount(a) == 3 and sys.getrefcount(a.base) == 2:
                arrays.append(arrays.pop(k))
                return a
        a = placed_empty(self.shape, self.offset)
        if self.keep > 0:
            arrays.append(a)
            if len(arrays) > self.keep:   # forget the array held longest (its holder keeps it)
                del arrays[0]
        return a


def placed(shape, offset, fill=None):
    """:func:`placed_empty`, zeroed if `fill` is None, else a copy of `fill`."""
    a = placed_empty(shape, offset)
    a[...] = 0.0 if fill is None else fill
    return a


# ----------------------------------------------------------------------------------------
# FFT backends: the transforms of a step
# ----------------------------------------------------------------------------------------

try:  # optional: FFTW through pyFFTW (environment.txt installs it)
    import pyfftw as _pyfftw
except ImportError:  # pragma: no cover - depends on the environment
    _pyfftw = None

FFT_BACKENDS = ("fftw", "scipy")


def fftw_available():
    """Whether the FFTW backend (pyFFTW) can be used."""
    return _pyfftw is not None


def default_fft():
    """'fftw' where pyFFTW is installed, else 'scipy'."""
    return "fftw" if _pyfftw is not None else "scipy"


class SciPyFFT:
    """The step's transforms with scipy.fft (pocketfft), one worker: ``rfft2`` forward,
    :func:`_irfft2` inverse. Normalised (scale 1)."""

    name = "scipy"
    scale = 1.0

    def __init__(self, grid):
        self.nx = grid.nx

    def empty(self, shape, offset=0):
        return placed(shape, offset)

    def forward(self, ru, rv):
        return self.forward1(ru), self.forward1(rv)

    def inverse(self, uh, vh):
        """Inverse transforms of uh, vh (consumed) as new arrays."""
        return self.inverse1(uh, None), self.inverse1(vh, None)

    def forward1(self, r):
        """Transform of one array (the streamfunction form's single forward FFT)."""
        return sfft.rfft2(r, workers=1)

    def inverse1(self, h, out):
        """Inverse transform of h (consumed); a new array (`out` is not used)."""
        return _irfft2(h, self.nx)


def fftw_wisdom_path():
    """The file where this machine's FFTW wisdom (the plans FFTW chose by timing) is kept:
    $LAMPREYIB_FFTW_WISDOM, else ~/.cache/lampreyib/fftw-wisdom."""
    p = os.environ.get("LAMPREYIB_FFTW_WISDOM")
    return Path(p) if p else Path.home() / ".cache" / "lampreyib" / "fftw-wisdom"


def _import_wisdom_only(w):
    """Replace the process's FFTW wisdom (double precision) by `w` (bytes)."""
    _pyfftw.forget_wisdom()
    if w:
        _pyfftw.import_wisdom((bytes(w), b"", b""))


class FFTWTransforms:
    """The step's transforms with FFTW (pyFFTW), one thread, as batched 1-D transforms: a
    real-to-complex transform of every row (along x), then an in-place complex transform of
    every column (along y); the inverse in the opposite order, the last one writing an
    array of :class:`ReusePool`. FFTW leaves the inverse unnormalised: :attr:`scale` = 1/(nx ny) is folded into the
    spectral factors by the solver.

    Reproducibility. FFTW_MEASURE picks its algorithms by timing them, so two processes could
    pick differently and then differ in round-off. The choice is therefore made once per
    machine and kept as FFTW *wisdom* in :func:`fftw_wisdom_path` (under a file lock, so that
    concurrent runs agree): every later plan of the same sizes on this machine is the same.
    The wisdom used is part of the solver's saved state (:attr:`wisdom`), and a restored
    state is planned from its own wisdom, so a resumed run computes exactly what the
    interrupted one would have, whatever the machine's file says (:meth:`plan`)."""

    name = "fftw"

    def __init__(self, grid):
        if _pyfftw is None:
            raise LampreyError("the FFTW backend needs pyFFTW (pip install pyfftw), or use fft='scipy'")
        ny, nx = grid.shape
        nk = nx // 2 + 1
        self.nx, self.ny, self.nk = nx, ny, nk
        self.scale = 1.0 / (nx * ny)
        self._uh = _pyfftw.empty_aligned((ny, nk), dtype="complex128")
        self._vh = _pyfftw.empty_aligned((ny, nk), dtype="complex128")
        self._pool_u = ReusePool((ny, nx), PAGE_OFFSETS["u"])
        self._pool_v = ReusePool((ny, nx), PAGE_OFFSETS["v"])
        self.plan()

    def _make_plans(self):
        E = _pyfftw.empty_aligned
        ny, nx, nk = self.ny, self.nx, self.nk
        a = E((ny, nx), dtype="float64")   # scratch: FFTW_MEASURE overwrites what it plans on
        c = E((ny, nk), dtype="complex128")
        fl = ("FFTW_MEASURE",)
        F = _pyfftw.FFTW
        self._fx = F(a, c, axes=(1,), direction="FFTW_FORWARD", flags=fl, threads=1)
        self._fy = F(c, c, axes=(0,), direction="FFTW_FORWARD", flags=fl, threads=1)
        self._iy = F(c, c, axes=(0,), direction="FFTW_BACKWARD", flags=fl, threads=1)
        self._ix = F(c, a, axes=(1,), direction="FFTW_BACKWARD", flags=fl + ("FFTW_DESTROY_INPUT",), threads=1)

    def _plan_from(self, wisdom):
        """Make the plans with `wisdom` (bytes, or None) as the process's only wisdom, and keep
        the wisdom they leave (:attr:`wisdom`)."""
        _import_wisdom_only(wisdom)
        self._make_plans()
        self.wisdom = _pyfftw.export_wisdom()[0]

    def plan(self, wisdom=None):
        """(Re)make the plans: from `wisdom` (bytes) if given, else from this machine's wisdom
        file, which is extended with what was measured."""
        if wisdom is not None:
            self._plan_from(wisdom)
            return
        path = fftw_wisdom_path()
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            lock = open(str(path) + ".lock", "a")
        except OSError as exc:
            import warnings

            warnings.warn(f"cannot use the FFTW wisdom file {path} ({exc}): the FFT plans of this process "
                          "are measured afresh and may differ in round-off from another process's")
            self._plan_from(None)
            return
        import fcntl

        with lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                old = path.read_bytes()
            except OSError:
                old = b""
            self._plan_from(old)
            if self.wisdom != old:
                tmp = path.with_name(path.name + f".tmp{os.getpid()}")
                tmp.write_bytes(self.wisdom)
                os.replace(tmp, path)

    def empty(self, shape, offset=0):
        """A zeroed real array aligned for the plans (the right-hand-side buffers), starting
        `offset` bytes into a page (:data:`PAGE_OFFSETS`)."""
        return placed(shape, offset)

    def forward(self, ru, rv):
        """Transforms of ru, rv (aligned (ny, nx) arrays, left intact) into the two internal
        coefficient arrays, which stay valid until the next call."""
        return self.forward1(ru, self._uh), self.forward1(rv, self._vh)

    def inverse(self, uh, vh):
        """Unnormalised inverse transforms of uh, vh (consumed) as aligned arrays that nothing
        else refers to (:class:`ReusePool`)."""
        return self.inverse1(uh, self._pool_u.take()), self.inverse1(vh, self._pool_v.take())

    def forward1(self, r, h=None):
        """Transform of one aligned (ny, nx) array (left intact) into `h`, by default the first
        internal coefficient array; valid until the next call."""
        h = self._uh if h is None else h
        self._fx.update_arrays(r, h)
        self._fx.execute()
        self._fy.update_arrays(h, h)
        self._fy.execute()
        return h

    def inverse1(self, h, out):
        """Unnormalised inverse transform of h (consumed) into the aligned array `out`."""
        self._iy.update_arrays(h, h)
        self._iy.execute()
        self._ix.update_arrays(h, out)
        self._ix.execute()
        return out


def make_fft(grid, fft="auto"):
    """The FFT backend object for `grid`: 'fftw', 'scipy' or 'auto' (:func:`default_fft`)."""
    if fft == "auto":
        fft = default_fft()
    if fft == "fftw":
        return FFTWTransforms(grid)
    if fft == "scipy":
        return SciPyFFT(grid)
    raise LampreyError(f"unknown FFT backend {fft!r}: use 'fftw', 'scipy' or 'auto'")


def _irfft2(a, nx):
    """scipy.fft.irfft2(a, s=(ny, nx)) computed as ifft along y then irfft along x, both
    allowed to overwrite their input (a is consumed): the same transform, ~25% faster here
    than scipy's irfft2, which copies its input."""
    return sfft.irfft(sfft.ifft(a, axis=0, overwrite_x=True, workers=1), n=nx, axis=1, overwrite_x=True,
                      workers=1)


class FluidSolver:
    """The fluid state (u, v and the previous advection term for AB2) on a periodic MAC grid,
    advanced by :meth:`step`.

    Parameters
    ----------
    grid : Grid
    rho, mu : density and dynamic viscosity (defaults: water in CGS, ρ = 1 g/cm³, μ = 0.01 P)
    kappa : the κ of the advection scheme (1/3: third-order upwind-biased; 0: Fromm;
        −1: second-order upwind; 1: centred, not wiggle-free at high cell Re)
    backend : 'cython' (default) or 'numpy' (the reference)
    fft : the FFT library of the step: 'fftw' (FFTW through pyFFTW), 'scipy' (scipy.fft), or
        'auto' (FFTW where pyFFTW is installed). The NumPy reference always uses scipy.fft.
        The two agree to round-off (≈1e-15 relative).
    """

    def __init__(self, grid, rho=1.0, mu=0.01, kappa=1.0 / 3.0, backend="cython", fft="auto"):
        if backend not in ("cython", "numpy"):
            raise LampreyError(f"backend must be 'cython' or 'numpy', got {backend!r}")
        if backend == "cython" and _fluid is None:
            raise LampreyError("the compiled fluid kernel lampreyib._fluid is not built "
                               "(run: pip install --no-build-isolation -e .)")
        if not (rho > 0) or not (mu >= 0):
            raise LampreyError(f"need rho > 0 and mu >= 0, got rho = {rho!r}, mu = {mu!r}")
        self.grid = grid
        self.rho = float(rho)
        self.mu = float(mu)
        self.nu = self.mu / self.rho
        self.kappa = float(kappa)
        self.ck = (1.0 - self.kappa) / 4.0
        self.backend = backend
        shp = grid.shape
        self.u = placed(shp, PAGE_OFFSETS["u"])
        self.v = placed(shp, PAGE_OFFSETS["v"])
        self.nu_old = placed(shp, PAGE_OFFSETS["nu_old"])
        self.nv_old = placed(shp, PAGE_OFFSETS["nv_old"])
        self.fft = make_fft(grid, "scipy" if backend == "numpy" else fft)
        self._ru = self.fft.empty(shp, PAGE_OFFSETS["ru"])
        self._rv = self.fft.empty(shp, PAGE_OFFSETS["rv"])
        self._rowbuf = np.zeros(_fluid.rowbuf_size(grid.nx) if _fluid is not None else 0)  # the compiled pass's scratch
        self._w = placed(shp, PAGE_OFFSETS["w"])   # the streamfunction solve's scratch (curl of r, then ψ)
        self._pool_u = ReusePool(shp, PAGE_OFFSETS["u"])   # the new velocity (see ReusePool)
        self._pool_v = ReusePool(shp, PAGE_OFFSETS["v"])
        self._factors_dt = None  # dt of the cached spectral factors
        self.dt_old = 0.0  # 0: no previous advection term (first step is forward Euler)
        self.t = 0.0
        self.nstep = 0
        self.last_umax = 0.0
        self.last_vmax = 0.0
        self._dt_pending = None

    # -- state ------------------------------------------------------------------------
    def set_velocity(self, u, v):
        """Set the velocity (copied). It is not projected; pass a divergence-free field (see
        :meth:`project`). Resets the AB2 history."""
        self.u = placed(self.grid.shape, PAGE_OFFSETS["u"], np.asarray(u, dtype=float).reshape(self.grid.shape))
        self.v = placed(self.grid.shape, PAGE_OFFSETS["v"], np.asarray(v, dtype=float).reshape(self.grid.shape))
        self.dt_old = 0.0

    def project(self):
        """Project the current velocity onto discretely divergence-free fields (4 FFTs)."""
        uh = sfft.rfft2(self.u, workers=1)
        vh = sfft.rfft2(self.v, workers=1)
        uh, vh = spectral_solve_numpy(uh, vh, self.grid.ax, self.grid.ay, 1.0, 0.0)
        self.u = sfft.irfft2(uh, s=self.grid.shape, workers=1)
        self.v = sfft.irfft2(vh, s=self.grid.shape, workers=1)

    def state_dict(self):
        """The full state as a dict of arrays (copies); :meth:`load_state` restores it exactly."""
        return {
            "u": self.u.copy(),
            "v": self.v.copy(),
            "nu_old": self.nu_old.copy(),
            "nv_old": self.nv_old.copy(),
            "dt_old": np.float64(self.dt_old),
            "t": np.float64(self.t),
            "nstep": np.int64(self.nstep),
            "grid": np.array([self.grid.nx, self.grid.ny, self.grid.h]),
            "fluid_params": np.array([self.rho, self.mu, self.kappa]),
            "fft": np.array(self.fft.name),
            # the FFTW plans used (bytes), so that a restored state is planned the same way
            "fft_wisdom": np.frombuffer(getattr(self.fft, "wisdom", b""), dtype=np.uint8).copy(),
        }

    def load_state(self, d):
        g = np.asarray(d["grid"])
        if int(g[0]) != self.grid.nx or int(g[1]) != self.grid.ny or float(g[2]) != self.grid.h:
            raise LampreyError(f"saved fluid state is for a {int(g[0])} × {int(g[1])} grid with h = {float(g[2])}, "
                               f"this solver has {self.grid.nx} × {self.grid.ny}, h = {self.grid.h}")
        p = np.asarray(d["fluid_params"])
        if tuple(float(x) for x in p) != (self.rho, self.mu, self.kappa):
            raise LampreyError(f"saved fluid state has (rho, mu, kappa) = {tuple(p)}, this solver "
                               f"{(self.rho, self.mu, self.kappa)}")
        for k in ("u", "v", "nu_old", "nv_old"):
            setattr(self, k, placed(self.grid.shape, PAGE_OFFSETS[k], np.asarray(d[k], dtype=float).reshape(self.grid.shape)))
        if self.fft.name == "fftw" and "fft_wisdom" in d and str(np.asarray(d.get("fft", ""))) == "fftw":
            w = np.asarray(d["fft_wisdom"], dtype=np.uint8).tobytes()
            if w and w != self.fft.wisdom:
                self.fft.plan(w)
        self.dt_old = float(d["dt_old"])
        self.t = float(d["t"])
        self.nstep = int(d["nstep"])

    # -- diagnostics ------------------------------------------------------------------
    def divergence(self):
        return divergence(self.u, self.v, self.grid.h)

    def vorticity(self):
        return vorticity(self.u, self.v, self.grid.h)

    def kinetic_energy(self):
        """½ ρ ∫ |u|² dA (per unit depth)."""
        return 0.5 * self.rho * float(np.sum(self.u ** 2) + np.sum(self.v ** 2)) * self.grid.h ** 2

    def cfl(self, dt):
        """Advective CFL number (max|u| + max|v|) dt / h of the current velocity."""
        return (float(np.abs(self.u).max()) + float(np.abs(self.v).max())) * dt / self.grid.h

    # -- the step ---------------------------------------------------------------------
    def step(self, dt, fu=None, fv=None):
        """Advance the velocity by dt with the body force density (fu, fv) (on the u and v
        points, held constant over the step; None for none). Returns (max|u|, max|v|) of the
        velocity at the *start* of the step (by-products of the advection pass) and whether
        the *new* velocity is finite."""
        ru, rv, umax, vmax = self.begin_step(dt)
        if fu is not None:
            inv = 1.0 / self.rho
            ru += inv * fu
            rv += inv * fv
        finite = self.end_step()
        return umax, vmax, finite

    def begin_step(self, dt):
        """First half of :meth:`step`: the explicit right-hand side
        r = u/dt + (ν/2) L u − AB2(N) on the u and v points, returned as (ru, rv, max|u|,
        max|v|). The caller may add a force density divided by ρ to ru, rv in place (the IB
        integrator spreads F/ρ straight into them) before calling :meth:`end_step`."""
        dt = float(dt)
        if not (dt > 0.0):
            raise LampreyError(f"dt must be positive, got {dt!r}")
        if self.dt_old > 0.0:
            r = dt / self.dt_old
            c_new, c_old = 1.0 + 0.5 * r, -0.5 * r
        else:
            c_new, c_old = 1.0, 0.0
        g = self.grid
        if self.backend == "cython":
            umax, vmax, _ = _fluid.explicit_rhs(
                self.u, self.v, self.nu_old, self.nv_old, self._ru, self._rv, self._ru, self._rv,
                self._rowbuf, g.h, dt, self.nu, 1.0 / self.rho, c_new, c_old, self.ck, False, False)
        else:
            ru, rv, n_u, n_v, umax, vmax, _ = explicit_rhs_numpy(
                self.u, self.v, self.nu_old, self.nv_old, None, None, g.h, dt, self.nu, 1.0 / self.rho,
                c_new, c_old, self.ck)
            self._ru[...] = ru
            self._rv[...] = rv
            self.nu_old, self.nv_old = n_u, n_v
        self._dt_pending = dt
        self.last_umax, self.last_vmax = umax, vmax
        return self._ru, self._rv, umax, vmax

    def end_step(self):
        """Second half of :meth:`step`: the Helmholtz solve and projection (compiled: in
        streamfunction form, one forward and one inverse FFT; NumPy reference: both components,
        two of each); advances t. Returns whether the new velocity is finite."""
        dt = self._dt_pending
        if dt is None:
            raise LampreyError("end_step called without begin_step")
        g = self.grid
        if self.backend == "cython":
            if self._factors_dt != dt:
                nk = g.nx // 2 + 1
                S = np.empty((g.ny, nk))
                Q = np.empty((g.ny, nk))
                _fluid.spectral_factors(g.ax, g.ay, 1.0 / dt, 0.5 * self.nu, S, Q)
                # ψ/h from h·curl(r): Q = S/l, times 1/h² and the FFT's normalisation
                self._P = Q * (self.fft.scale / (g.h * g.h))
                # the uniform flow: S at k = 0 (1/(1/dt)) times the mean of r
                self._mean_factor = float(S[0, 0]) / (g.nx * g.ny)
                self._factors_dt = dt
            w = self._w
            su, sv = _fluid.curl_rhs(self._ru, self._rv, w)
            wh = self.fft.forward1(w)
            _fluid.spectral_scale(wh, self._P)
            psi = self.fft.inverse1(wh, w)
            u = self._pool_u.take()
            v = self._pool_v.take()
            _fluid.velocity_from_psi(psi, u, v, su * self._mean_factor, sv * self._mean_factor)
            self.u, self.v = u, v
        else:
            uh, vh = self.fft.forward(self._ru, self._rv)
            uh, vh = spectral_solve_numpy(uh, vh, g.ax, g.ay, 1.0 / dt, 0.5 * self.nu)
            self.u, self.v = self.fft.inverse(uh, vh)
        # a non-finite value anywhere reaches every point through the FFTs: one row suffices
        finite = math.isfinite(self.u[0].sum() + self.v[0].sum())
        self.dt_old = dt
        self._dt_pending = None
        self.t += dt
        self.nstep += 1
        return finite


def fft_floor(grid, rounds=10, array=None, per_round=20, fft="scipy"):
    """Time (ms) of the FFTs one compiled fluid step performs: one forward and one inverse
    transform of an (ny, nx) array, the same calls as :meth:`FluidSolver.end_step` (``fft``: a
    backend name or a solver's backend object, e.g. ``solver.fft``): the mean over a round of
    `per_round` repetitions, best of `rounds` rounds. `array`: the (ny, nx) array to transform
    (e.g. a solver's scratch ``_w``, so that the floor is measured on the step's own arrays);
    default random."""
    import time

    tr = make_fft(grid, fft) if isinstance(fft, str) else fft
    if array is None:
        a = tr.empty(grid.shape, PAGE_OFFSETS["w"])
        a[...] = np.random.default_rng(0).standard_normal(grid.shape)
    else:
        a = array
    out = placed_empty(grid.shape, PAGE_OFFSETS["u"])
    best = np.inf
    for _ in range(max(1, rounds)):
        t0 = time.perf_counter()
        for _ in range(per_round):
            ah = tr.forward1(a)
            tr.inverse1(ah, out)
        best = min(best, (time.perf_counter() - t0) / per_round)
    return best * 1e3
