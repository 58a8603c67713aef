# cython: language_level=3
"""Compiled spreading / interpolation kernels of the immersed boundary method (module lampreyib._ib).

Peskin (2002), "The immersed boundary method", Acta Numerica 11:479-517, §6.

These kernels assume valid input: the Python wrappers in :mod:`lampreyib.ib` check shapes,
dtypes, contiguity and finiteness. Each Lagrangian point touches W×W grid cells (W = 4 for
the 4-point kernels, 3 for the 3-point kernel), so the cost is O(W²·N), independent of the
grid size. The grid is periodic in both directions.

Every kernel works from a stencil: per point and direction the first cell of its support,
wrapped into the grid, and the W weights of the delta function (ext/ib_c.c computes them for
all points in one vectorised pass). The IB step computes the stencil of X^{n+½} once and uses
it for the spreading and for the corrector's interpolation (mac_stencil and the *_stencil
kernels); spread_mac, interp_mac, interp_mac_avg, spread and interp build their own.

Kind codes: 0 = 'peskin4', 1 = 'cosine4', 2 = 'peskin3'.
"""
from libc.stdint cimport int64_t

cdef extern from *:
    """
    #include <stddef.h>
    #include <stdint.h>
    void ib_stencil(ptrdiff_t n, const double *X, ptrdiff_t stride, double x0, double inv_h, int kind,
                    int64_t m, int64_t *i0, double *w);
    void ib_interp(ptrdiff_t N, const int64_t *ix, const int64_t *iy, const double *wx, const double *wy,
                   const double *f0, const double *f1, ptrdiff_t ny, ptrdiff_t nx, int W, double *out,
                   ptrdiff_t os);
    void ib_spread(ptrdiff_t N, const int64_t *ix, const int64_t *iy, const double *wx, const double *wy,
                   const double *F, ptrdiff_t fs, double scale, double *f, ptrdiff_t ny, ptrdiff_t nx, int W);
    int ib_axpy_finite(ptrdiff_t n, const double *x, const double *u, double c, double *o);
    int ib_all_finite(ptrdiff_t n, const double *x);
    """
    void ib_stencil(Py_ssize_t n, const double *X, Py_ssize_t stride, double x0, double inv_h, int kind,
                    int64_t m, int64_t *i0, double *w) nogil
    void ib_interp(Py_ssize_t N, const int64_t *ix, const int64_t *iy, const double *wx, const double *wy,
                   const double *f0, const double *f1, Py_ssize_t ny, Py_ssize_t nx, int W, double *out,
                   Py_ssize_t os) nogil
    void ib_spread(Py_ssize_t N, const int64_t *ix, const int64_t *iy, const double *wx, const double *wy,
                   const double *F, Py_ssize_t fs, double scale, double *f, Py_ssize_t ny, Py_ssize_t nx,
                   int W) nogil
    int ib_axpy_finite(Py_ssize_t n, const double *x, const double *u, double c, double *o) nogil
    int ib_all_finite(Py_ssize_t n, const double *x) nogil


cdef inline int _support(int kind) noexcept nogil:
    if kind == 2:
        return 3
    return 4


cdef void _stencil_xy(const double[:, ::1] X, double h, double x0, double y0, int kind, long ny, long nx,
                      int64_t[:, ::1] idx, double[:, :, ::1] w, int row) noexcept nogil:
    """Rows `row` (x, wrapped into nx) and `row` + 1 (y, into ny) of a stencil, field origin (x0, y0)."""
    cdef Py_ssize_t N = X.shape[0]
    if N == 0:
        return
    ib_stencil(N, &X[0, 0], 2, x0, 1.0 / h, kind, nx, &idx[row, 0], &w[row, 0, 0])
    ib_stencil(N, &X[0, 1], 2, y0, 1.0 / h, kind, ny, &idx[row + 1, 0], &w[row + 1, 0, 0])


def mac_stencil(const double[:, ::1] X, double h, int kind, long ny, long nx,
                int64_t[:, ::1] idx, double[:, :, ::1] w):
    """The MAC stencils of the points X (N, 2): idx (4, N) first cells, wrapped into the grid,
    and w (4, N, 4) weights (the 4th is 0 for the 3-point kernel), for u in x, u in y, v in x,
    v in y (u at (i h, (j+½) h), v at ((i+½) h, j h))."""
    cdef Py_ssize_t N = X.shape[0]
    if idx.shape[0] != 4 or idx.shape[1] != N or w.shape[0] != 4 or w.shape[1] != N or w.shape[2] != 4:
        raise ValueError("mac_stencil: idx must be (4, N) and w (4, N, 4)")
    with nogil:
        _stencil_xy(X, h, 0.0, 0.5 * h, kind, ny, nx, idx, w, 0)
        _stencil_xy(X, h, 0.5 * h, 0.0, kind, ny, nx, idx, w, 2)


cdef void _spread_st(const int64_t[:, ::1] idx, const double[:, :, ::1] w, int cx, const double[:] F,
                     double[:, ::1] out, double scale, int W) noexcept nogil:
    cdef Py_ssize_t N = idx.shape[1]
    if N == 0:
        return
    ib_spread(N, &idx[cx, 0], &idx[cx + 1, 0], &w[cx, 0, 0], &w[cx + 1, 0, 0], &F[0],
              F.strides[0] // sizeof(double), scale, &out[0, 0], out.shape[0], out.shape[1], W)


def spread_mac_stencil(const int64_t[:, ::1] idx, const double[:, :, ::1] w, const double[:, ::1] F,
                       double[:, ::1] out_u, double[:, ::1] out_v, double h, int kind):
    """spread_mac with the stencils of mac_stencil (the same numbers)."""
    cdef int W = _support(kind)
    cdef const double[:] Fu = F[:, 0]
    cdef const double[:] Fv = F[:, 1]
    cdef double scale = 1.0 / (h * h)
    with nogil:
        _spread_st(idx, w, 0, Fu, out_u, scale, W)
        _spread_st(idx, w, 2, Fv, out_v, scale, W)


cdef void _interp_st(const int64_t[:, ::1] idx, const double[:, :, ::1] w, int cx,
                     const double[:, ::1] f0, const double[:, ::1] f1, double[:] U, int W,
                     bint two) noexcept nogil:
    cdef Py_ssize_t N = idx.shape[1]
    if N == 0:
        return
    ib_interp(N, &idx[cx, 0], &idx[cx + 1, 0], &w[cx, 0, 0], &w[cx + 1, 0, 0], &f0[0, 0],
              &f1[0, 0] if two else NULL, f0.shape[0], f0.shape[1], W, &U[0], U.strides[0] // sizeof(double))


def interp_mac_stencil(const int64_t[:, ::1] idx, const double[:, :, ::1] w, const double[:, ::1] u,
                       const double[:, ::1] v, double[:, ::1] U, int kind):
    """interp_mac with the stencils of mac_stencil (the same numbers)."""
    cdef int W = _support(kind)
    cdef double[:] Uu = U[:, 0]
    cdef double[:] Uv = U[:, 1]
    with nogil:
        _interp_st(idx, w, 0, u, u, Uu, W, False)
        _interp_st(idx, w, 2, v, v, Uv, W, False)


def interp_mac_avg_stencil(const int64_t[:, ::1] idx, const double[:, :, ::1] w, const double[:, ::1] u0,
                           const double[:, ::1] v0, const double[:, ::1] u1, const double[:, ::1] v1,
                           double[:, ::1] U, int kind):
    """interp_mac_avg with the stencils of mac_stencil (the same numbers)."""
    cdef int W = _support(kind)
    cdef double[:] Uu = U[:, 0]
    cdef double[:] Uv = U[:, 1]
    with nogil:
        _interp_st(idx, w, 0, u0, u1, Uu, W, True)
        _interp_st(idx, w, 2, v0, v1, Uv, W, True)


def _new_stencil(Py_ssize_t n):
    import numpy as np

    return np.empty((4, n), np.int64), np.empty((4, n, 4))


def spread_mac(const double[:, ::1] X, const double[:, ::1] F, double[:, ::1] out_u,
               double[:, ::1] out_v, double h, int kind):
    """Both MAC components: F[:,0] onto u at (i h, (j+½)h), F[:,1] onto v at ((i+½)h, j h)."""
    idx, w = _new_stencil(X.shape[0])
    mac_stencil(X, h, kind, out_u.shape[0], out_u.shape[1], idx, w)
    spread_mac_stencil(idx, w, F, out_u, out_v, h, kind)


def interp_mac(const double[:, ::1] u, const double[:, ::1] v, const double[:, ::1] X,
               double[:, ::1] U, double h, int kind):
    """Both MAC components into U (N, 2)."""
    idx, w = _new_stencil(X.shape[0])
    mac_stencil(X, h, kind, u.shape[0], u.shape[1], idx, w)
    interp_mac_stencil(idx, w, u, v, U, kind)


def interp_mac_avg(const double[:, ::1] u0, const double[:, ::1] v0, const double[:, ::1] u1,
                   const double[:, ::1] v1, const double[:, ::1] X, double[:, ::1] U, double h, int kind):
    """U = ½ [J(X)(u0, v0) + J(X)(u1, v1)] (N, 2), both MAC components; the same numbers as two
    interp_mac calls summed and halved, with the weights computed once."""
    idx, w = _new_stencil(X.shape[0])
    mac_stencil(X, h, kind, u0.shape[0], u0.shape[1], idx, w)
    interp_mac_avg_stencil(idx, w, u0, v0, u1, v1, U, kind)


def spread(const double[:, ::1] X, const double[::1] F, double[:, ::1] out,
           double h, double x0, double y0, int kind):
    """out[j, i] += Σ_n F[n] φ((x_i − X_n)/h) φ((y_j − Y_n)/h) / h², x_i = x0 + i h, y_j = y0 + j h."""
    import numpy as np

    cdef int64_t[:, ::1] idx = np.empty((2, X.shape[0]), np.int64)
    cdef double[:, :, ::1] w = np.empty((2, X.shape[0], 4))
    with nogil:
        _stencil_xy(X, h, x0, y0, kind, out.shape[0], out.shape[1], idx, w, 0)
        _spread_st(idx, w, 0, F, out, 1.0 / (h * h), _support(kind))


def interp(const double[:, ::1] field, const double[:, ::1] X, double[::1] U,
           double h, double x0, double y0, int kind):
    """U[n] = Σ_{i,j} field[j, i] φ((x_i − X_n)/h) φ((y_j − Y_n)/h)."""
    import numpy as np

    cdef int64_t[:, ::1] idx = np.empty((2, X.shape[0]), np.int64)
    cdef double[:, :, ::1] w = np.empty((2, X.shape[0], 4))
    with nogil:
        _stencil_xy(X, h, x0, y0, kind, field.shape[0], field.shape[1], idx, w, 0)
        _interp_st(idx, w, 0, field, field, U, _support(kind), False)



def axpy_finite(const double[:, ::1] X, const double[:, ::1] U, double c, double[:, ::1] out):
    """out = X + c U (arrays of one shape; out may be X or U); returns whether every entry of
    out is finite (one pass: the integrator's node updates and their checks)."""
    cdef Py_ssize_t n = X.shape[0] * X.shape[1]
    if U.shape[0] != X.shape[0] or U.shape[1] != X.shape[1] or out.shape[0] != X.shape[0] \
            or out.shape[1] != X.shape[1]:
        raise ValueError("axpy_finite: X, U and out must have one shape")
    if n == 0:
        return True
    cdef int ok
    with nogil:
        ok = ib_axpy_finite(n, &X[0, 0], &U[0, 0], c, &out[0, 0])
    return ok != 0


def all_finite(const double[:, ::1] A):
    """Whether every entry of A is finite."""
    cdef Py_ssize_t n = A.shape[0] * A.shape[1]
    if n == 0:
        return True
    cdef int ok
    with nogil:
        ok = ib_all_finite(n, &A[0, 0])
    return ok != 0
