r"""Regularized delta functions, force spreading and velocity interpolation (immersed boundary method).

Reference: C. S. Peskin (2002), "The immersed boundary method", Acta Numerica 11:479-517, §6.

The coupling operators of the IB method between a Lagrangian point set X_k (k = 0..N-1) and
a periodic Eulerian grid of square cells of side h are

    spreading      f(x) = Σ_k F_k δ_h(x − X_k)                    [force density, dyn/cm³ in 2D]
    interpolation  U(X_k) = Σ_x u(x) δ_h(x − X_k) h²              [same units as u]

with the tensor-product regularized delta δ_h(x, y) = φ(x/h) φ(y/h) / h² (units 1/cm²).
In 2D everything is per unit depth: F_k is a point force [dyn/cm] and ``spread`` returns the
force density f [dyn/cm³], so that Σ_x f(x) h² = Σ_k F_k exactly (partition of unity). With
the discrete inner products ⟨f, u⟩_grid = Σ_x f u h² and ⟨F, U⟩_Lag = Σ_k F_k U_k, interpolation is the
adjoint of spreading: ⟨S F, u⟩_grid = ⟨F, S* u⟩_Lag.

One-dimensional kernels φ(r) (r in units of h):

``'peskin4'`` (default; Peskin 2002, §6), support |r| < 2 (4×4 cells per point)::

    φ(r) = (3 − 2|r| + sqrt(1 + 4|r| − 4r²)) / 8     |r| ≤ 1
           (5 − 2|r| − sqrt(−7 + 12|r| − 4r²)) / 8    1 ≤ |r| ≤ 2
           0                                          otherwise

  satisfies Σ_j φ(r − j) = 1, Σ_j (r − j) φ(r − j) = 0 (exact interpolation of linear
  fields) and Σ_j φ(r − j)² = 3/8 for every shift r.

``'cosine4'``: φ(r) = (1 + cos(π r / 2)) / 4 for |r| ≤ 2 (Peskin 2002, §6): partition
  of unity, but no exact first moment.

``'peskin3'``: the 3-point kernel (Roma, Peskin & Berger 1999, J. Comput. Phys. 153:509), support |r| < 1.5::

    φ(r) = (1 + sqrt(1 − 3r²)) / 3                     |r| ≤ 1/2
           (5 − 3|r| − sqrt(−2 + 6|r| − 3r²)) / 6      1/2 ≤ |r| ≤ 3/2

Grid convention (shared with :mod:`lampreyib.fluid`): periodic domain [0, Lx) × [0, Ly) with
Lx = nx h, Ly = ny h; arrays of shape (ny, nx) indexed [j, i]; a field's location is given by
its origin (x0, y0), the physical position of element [0, 0], so that element [j, i] sits at
(x0 + i h, y0 + j h). MAC staggering: u at (i h, (j+½) h) → origin (0, h/2); v at
((i+½) h, j h) → origin (h/2, 0).

The default backend is the compiled module :mod:`lampreyib._ib` (O(W²·N) work, W = 4 or 3,
no work proportional to the grid size except zeroing a new output array). ``spread_numpy``
and ``interp_numpy`` are pure NumPy reference implementations of the same operators.
"""
import numpy as np

from .errors import LampreyError

try:  # the compiled kernels; the NumPy references are used if the extension is not built
    from . import _ib
except ImportError:  # pragma: no cover - exercised only in an unbuilt checkout
    _ib = None

KINDS = {"peskin4": 0, "cosine4": 1, "peskin3": 2}
"""Names of the available kernels and their codes in :mod:`lampreyib._ib`."""

_SUPPORT = {"peskin4": 4, "cosine4": 4, "peskin3": 3}

BACKEND = "cython" if _ib is not None else "numpy"
"""The backend used when ``backend=None``: 'cython' if :mod:`lampreyib._ib` is built."""


def support(kind="peskin4"):
    """Number of grid cells W touched per direction by one point (4 for 4-point kernels, 3 for 'peskin3')."""
    return _SUPPORT[_kind(kind)]


# ---------------------------------------------------------------------------------------------
# the 1-D kernels
# ---------------------------------------------------------------------------------------------
def delta1d(r, kind="peskin4"):
    """The 1-D kernel φ(r) of the regularized delta, r in units of the grid spacing h.

    Vectorised over r (any shape); returns a float64 array of the same shape (dimensionless).
    δ_h(x, y) = φ(x/h) φ(y/h) / h². See the module docstring for the formulas.
    """
    kind = _kind(kind)
    a = np.abs(np.asarray(r, dtype=np.float64))
    out = np.zeros_like(a)
    if kind == "peskin4":
        m1 = a < 1.0
        m2 = (a >= 1.0) & (a < 2.0)
        b = a[m1]
        out[m1] = (3.0 - 2.0 * b + np.sqrt(np.maximum(1.0 + 4.0 * b - 4.0 * b * b, 0.0))) / 8.0
        b = a[m2]
        out[m2] = (5.0 - 2.0 * b - np.sqrt(np.maximum(-7.0 + 12.0 * b - 4.0 * b * b, 0.0))) / 8.0
    elif kind == "cosine4":
        m = a < 2.0
        out[m] = 0.25 * (1.0 + np.cos(0.5 * np.pi * a[m]))
    else:  # peskin3
        m1 = a < 0.5
        m2 = (a >= 0.5) & (a < 1.5)
        b = a[m1]
        out[m1] = (1.0 + np.sqrt(np.maximum(1.0 - 3.0 * b * b, 0.0))) / 3.0
        b = a[m2]
        out[m2] = (5.0 - 3.0 * b - np.sqrt(np.maximum(-2.0 + 6.0 * b - 3.0 * b * b, 0.0))) / 6.0
    return out


# ---------------------------------------------------------------------------------------------
# input validation (the kernels assume valid input)
# ---------------------------------------------------------------------------------------------
def _kind(kind):
    if kind not in _SUPPORT:
        raise LampreyError(f"unknown delta kind {kind!r}; expected one of {', '.join(_SUPPORT)}")
    return kind


def _backend(backend):
    if backend is None:
        return BACKEND
    if backend == "cython":
        if _ib is None:
            raise LampreyError("backend 'cython' requested but lampreyib._ib is not built (pip install -e .)")
        return backend
    if backend == "numpy":
        return backend
    raise LampreyError(f"unknown backend {backend!r}; expected 'cython', 'numpy' or None")


def _first_nonfinite(a):
    bad = np.argwhere(~np.isfinite(a))
    return tuple(int(i) for i in bad[0]) if len(bad) else None


def _points(X, name="X"):
    """X as a C-contiguous float64 (N, 2) array with finite entries."""
    try:
        X = np.ascontiguousarray(X, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LampreyError(f"{name} cannot be read as a float64 array: {exc}") from None
    if X.ndim != 2 or X.shape[1] != 2:
        raise LampreyError(f"{name} has shape {X.shape}; expected (N, 2)")
    # a finite sum implies every entry is finite (NaN and inf propagate); cheap on the fast path
    if not np.isfinite(X.sum()):
        bad = _first_nonfinite(X)
        if bad is not None:
            raise LampreyError(f"{name}[{bad[0]}] = {X[bad[0]].tolist()} is not finite (point {bad[0]})")
    return X


def _values(F, n, name="F", ncomp=None):
    """F as a C-contiguous float64 array of shape (n,) (ncomp None) or (n, ncomp), finite."""
    try:
        F = np.ascontiguousarray(F, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LampreyError(f"{name} cannot be read as a float64 array: {exc}") from None
    want = (n,) if ncomp is None else (n, ncomp)
    if F.shape != want:
        w = "(N,)" if ncomp is None else f"(N, {ncomp})"
        raise LampreyError(f"{name} has shape {F.shape}; expected {w} with N = {n} (one per point)")
    if not np.isfinite(F.sum()):
        bad = _first_nonfinite(F)
        if bad is not None:
            raise LampreyError(f"{name} at point {bad[0]} is not finite ({F[bad[0]].tolist()})")
    return F


def _grid_shape(shape, W, name="shape"):
    try:
        ny, nx = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise LampreyError(f"{name} = {shape!r}; expected (ny, nx)") from None
    if ny < W or nx < W:
        raise LampreyError(f"{name} = {(ny, nx)}: the grid must have at least {W} cells in each direction")
    return ny, nx


def _spacing(h):
    try:
        h = float(h)
    except (TypeError, ValueError):
        raise LampreyError(f"grid spacing h = {h!r} is not a number") from None
    if not (np.isfinite(h) and h > 0.0):
        raise LampreyError(f"grid spacing h = {h!r} must be finite and > 0")
    return h


def _origin(origin):
    try:
        x0, y0 = (float(o) for o in origin)
    except (TypeError, ValueError):
        raise LampreyError(f"origin = {origin!r}; expected (x0, y0)") from None
    if not (np.isfinite(x0) and np.isfinite(y0)):
        raise LampreyError(f"origin = {origin!r} is not finite")
    return x0, y0


def _out_array(out, shape, name="out"):
    """A new zero grid array, or check that `out` is a writeable C-contiguous float64 (ny, nx) array."""
    if out is None:
        return np.zeros(shape, dtype=np.float64)
    if not isinstance(out, np.ndarray):
        raise LampreyError(f"{name} must be a NumPy array of shape {shape}, got {type(out).__name__}")
    if out.shape != tuple(shape):
        raise LampreyError(f"{name} has shape {out.shape}; expected {tuple(shape)}")
    if out.dtype != np.float64:
        raise LampreyError(f"{name} has dtype {out.dtype}; expected float64")
    if not out.flags.c_contiguous:
        raise LampreyError(f"{name} is not C-contiguous; pass a contiguous float64 array")
    if not out.flags.writeable:
        raise LampreyError(f"{name} is read-only")
    return out


def _lag_out(out, n):
    if out is None:
        return np.empty((n, 2))
    if not (isinstance(out, np.ndarray) and out.shape == (n, 2) and out.dtype == np.float64
            and out.flags.c_contiguous and out.flags.writeable):
        desc = f"shape {out.shape}, dtype {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
        raise LampreyError(f"out must be a writeable C-contiguous float64 ({n}, 2) array, got {desc}")
    return out


def _field(field, name="field"):
    try:
        field = np.ascontiguousarray(field, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LampreyError(f"{name} cannot be read as a float64 array: {exc}") from None
    if field.ndim != 2:
        raise LampreyError(f"{name} has shape {field.shape}; expected (ny, nx)")
    return field


def _check_result(U, X, name="field"):
    """Non-finite grid values are detected where they matter: in the interpolated result."""
    if not np.isfinite(U.sum()):
        bad = _first_nonfinite(U)
        if bad is not None:
            k = bad[0]
            raise LampreyError(
                f"{name} has non-finite values near point {k} at {X[k].tolist()}: interpolated value is {U[bad]}"
            )


# ---------------------------------------------------------------------------------------------
# NumPy reference implementations
# ---------------------------------------------------------------------------------------------
def _stencil(s, kind):
    """First cells and weights: indices (N, W) (not wrapped) and φ(s − index) (N, W)."""
    W = _SUPPORT[kind]
    i0 = np.floor(s) - 1.0 if W == 4 else np.floor(s - 0.5)
    idx = i0[:, None] + np.arange(W)
    return idx.astype(np.int64), delta1d(s[:, None] - idx, kind)


def spread_numpy(X, F, shape, h, origin, kind="peskin4", out=None):
    """NumPy reference of :func:`spread` (same arguments and result), using ``np.bincount``."""
    kind = _kind(kind)
    X = _points(X)
    F = _values(F, X.shape[0])
    ny, nx = _grid_shape(shape, _SUPPORT[kind])
    h = _spacing(h)
    x0, y0 = _origin(origin)
    out = _out_array(out, (ny, nx))
    ix, wx = _stencil((X[:, 0] - x0) / h, kind)
    iy, wy = _stencil((X[:, 1] - y0) / h, kind)
    flat = ((iy % ny)[:, :, None] * nx + (ix % nx)[:, None, :]).ravel()
    vals = (F[:, None, None] * wy[:, :, None] * wx[:, None, :]).ravel() / (h * h)
    out += np.bincount(flat, weights=vals, minlength=ny * nx).reshape(ny, nx)
    return out


def interp_numpy(field, X, h, origin, kind="peskin4"):
    """NumPy reference of :func:`interp` (same arguments and result), by fancy indexing."""
    kind = _kind(kind)
    field = _field(field)
    X = _points(X)
    ny, nx = _grid_shape(field.shape, _SUPPORT[kind], "field shape")
    h = _spacing(h)
    x0, y0 = _origin(origin)
    ix, wx = _stencil((X[:, 0] - x0) / h, kind)
    iy, wy = _stencil((X[:, 1] - y0) / h, kind)
    vals = field[(iy % ny)[:, :, None], (ix % nx)[:, None, :]]
    U = np.einsum("nba,nb,na->n", vals, wy, wx)
    _check_result(U, X)
    return U


# ---------------------------------------------------------------------------------------------
# public operators (compiled by default)
# ---------------------------------------------------------------------------------------------
def spread(X, F, shape, h, origin, kind="peskin4", out=None, backend=None):
    r"""Spread point forces onto a periodic grid: f(x) = Σ_k F_k δ_h(x − X_k).

    Parameters
    ----------
    X : (N, 2) array, positions of the Lagrangian points [cm] (any finite values with
        |X|/h < 2^62: wrapped periodically into [0, Lx) × [0, Ly)).
    F : (N,) array, one component of the point force at each point [dyn/cm in 2D].
    shape : (ny, nx), the grid shape.
    h : grid spacing [cm].
    origin : (x0, y0), physical position of element [0, 0] of the field [cm].
    kind : 'peskin4' (default), 'cosine4' or 'peskin3'.
    out : optional (ny, nx) C-contiguous float64 array; the spread density is ADDED to it
        (it is not zeroed). If None a new zero array is used.
    backend : None (compiled if built), 'cython' or 'numpy'.

    Returns
    -------
    (ny, nx) float64 array f [dyn/cm³ in 2D], with Σ f h² = Σ F (to round-off).
    """
    if _backend(backend) == "numpy":
        return spread_numpy(X, F, shape, h, origin, kind, out)
    kind = _kind(kind)
    X = _points(X)
    F = _values(F, X.shape[0])
    shape = _grid_shape(shape, _SUPPORT[kind])
    h = _spacing(h)
    x0, y0 = _origin(origin)
    out = _out_array(out, shape)
    _ib.spread(X, F, out, h, x0, y0, KINDS[kind])
    return out


def interp(field, X, h, origin, kind="peskin4", backend=None):
    r"""Interpolate a periodic grid field at points: U(X_k) = Σ_x field(x) δ_h(x − X_k) h².

    Parameters
    ----------
    field : (ny, nx) array of grid values (e.g. a velocity component [cm/s]).
    X : (N, 2) positions [cm].
    h : grid spacing [cm].
    origin : (x0, y0), physical position of field[0, 0] [cm].
    kind, backend : as for :func:`spread`.

    Returns
    -------
    (N,) float64 array, in the units of `field`. Interpolation is the adjoint of spreading
    under ⟨f, u⟩ = Σ f u h² and ⟨F, U⟩ = Σ F U. Raises LampreyError if a non-finite grid
    value falls inside a point's stencil.
    """
    if _backend(backend) == "numpy":
        return interp_numpy(field, X, h, origin, kind)
    kind = _kind(kind)
    field = _field(field)
    X = _points(X)
    _grid_shape(field.shape, _SUPPORT[kind], "field shape")
    h = _spacing(h)
    x0, y0 = _origin(origin)
    U = np.empty(X.shape[0])
    _ib.interp(field, X, U, h, x0, y0, KINDS[kind])
    _check_result(U, X)
    return U


def mac_origins(h):
    """Origins of the MAC components: u at (0, h/2), v at (h/2, 0)."""
    return (0.0, 0.5 * h), (0.5 * h, 0.0)


def spread_mac(X, F, grid_shape, h, out_u=None, out_v=None, kind="peskin4", backend=None):
    """Spread a vector point force onto the MAC grid.

    F : (N, 2) point forces [dyn/cm in 2D]; F[:, 0] goes to the u-locations
    (i h, (j+½) h), F[:, 1] to the v-locations ((i+½) h, j h). grid_shape = (ny, nx).
    out_u, out_v : optional (ny, nx) arrays that the densities are ADDED to.
    Returns (fu, fv), two (ny, nx) arrays [dyn/cm³ in 2D].
    """
    ou, ov = mac_origins(_spacing(h))
    if _backend(backend) == "numpy":
        X = _points(X)
        F = _values(F, X.shape[0], ncomp=2)
        fu = spread_numpy(X, F[:, 0], grid_shape, h, ou, kind, out_u)
        fv = spread_numpy(X, F[:, 1], grid_shape, h, ov, kind, out_v)
        return fu, fv
    kind = _kind(kind)
    X = _points(X)
    F = _values(F, X.shape[0], ncomp=2)
    shape = _grid_shape(grid_shape, _SUPPORT[kind], "grid_shape")
    h = _spacing(h)
    out_u = _out_array(out_u, shape, "out_u")
    out_v = _out_array(out_v, shape, "out_v")
    _ib.spread_mac(X, F, out_u, out_v, h, KINDS[kind])
    return out_u, out_v


def interp_mac(u, v, X, h, kind="peskin4", backend=None, out=None):
    """Interpolate the MAC velocity (u at (i h, (j+½) h), v at ((i+½) h, j h)) at points X.

    Returns an (N, 2) array [units of u, v], U[:, 0] from u and U[:, 1] from v; written into
    `out` (a C-contiguous float64 (N, 2) array, overwritten) if given.
    """
    ou, ov = mac_origins(_spacing(h))
    if _backend(backend) == "numpy":
        X = _points(X)
        U = _lag_out(out, X.shape[0])
        U[:, 0] = interp_numpy(u, X, h, ou, kind)
        U[:, 1] = interp_numpy(v, X, h, ov, kind)
        return U
    kind = _kind(kind)
    u = _field(u, "u")
    v = _field(v, "v")
    if u.shape != v.shape:
        raise LampreyError(f"u has shape {u.shape} but v has shape {v.shape}; expected the same (ny, nx)")
    _grid_shape(u.shape, _SUPPORT[kind], "u shape")
    X = _points(X)
    h = _spacing(h)
    U = _lag_out(out, X.shape[0])
    _ib.interp_mac(u, v, X, U, h, KINDS[kind])
    _check_result(U[:, 0], X, "u")
    _check_result(U[:, 1], X, "v")
    return U


def interp_mac_avg(u0, v0, u1, v1, X, h, kind="peskin4", backend=None, out=None):
    """½ [J(X)(u0, v0) + J(X)(u1, v1)], (N, 2): the mean of two MAC velocities at the same
    points (the corrector of the IB step), the same numbers as two :func:`interp_mac` calls
    summed and halved; the compiled kernel computes each point's weights once."""
    kind = _kind(kind)
    fields = [_field(f, name) for f, name in ((u0, "u0"), (v0, "v0"), (u1, "u1"), (v1, "v1"))]
    for f, name in zip(fields[1:], ("v0", "u1", "v1")):
        if f.shape != fields[0].shape:
            raise LampreyError(f"{name} has shape {f.shape} but u0 has shape {fields[0].shape}; expected the same")
    _grid_shape(fields[0].shape, _SUPPORT[kind], "u0 shape")
    if _backend(backend) == "numpy":
        U = interp_mac(*fields[:2], X, h, kind=kind, backend="numpy", out=out)
        U += interp_mac(*fields[2:], X, h, kind=kind, backend="numpy")
        U *= 0.5
        return U
    X = _points(X)
    h = _spacing(h)
    U = _lag_out(out, X.shape[0])
    _ib.interp_mac_avg(*fields, X, U, h, KINDS[kind])
    _check_result(U[:, 0], X, "u")
    _check_result(U[:, 1], X, "v")
    return U
