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
    """
    void ib_stencil(Py_ssize_t n, const double *X, Py_ssize_t stride, double x0, double inv_h, int kind,
                    int64_t m, int64_t *i0, double *w) nogil


cdef inline int _support(int kind) noexcept nogil:
    if kind == 2:
        return 3
    return 4


cdef inline void _columns(long* ii, long i0, long nx, int W) noexcept nogil:
    """The W column indices i0, i0+1, … wrapped into [0, nx) (i0 is already in range)."""
    cdef long a
    for a in range(W):
        ii[a] = i0 + a
        if ii[a] >= nx:
            ii[a] -= nx


cdef inline double* _row(double* base, long nx, long j0, long b, long ny) noexcept nogil:
    """Start of grid row j0 + b, wrapped into [0, ny) (j0 is already in range)."""
    cdef long jj = j0 + b
    if jj >= ny:
        jj -= ny
    return base + jj * nx


cdef inline void _spread_point(double* base, long nx, long i0, long j0, long ny,
                               const double* wx, const double* wy, double f, int W) noexcept nogil:
    """Add f·wx[a]·wy[b] to the W×W cells starting at (j0, i0) (already wrapped into the grid)."""
    cdef long ii[4]
    cdef long a, b
    cdef double fb
    cdef double* rowp
    # the common case: the stencil's columns do not wrap, so they are contiguous (no index table)
    cdef bint contiguous = i0 + W <= nx
    _columns(ii, i0, nx, W)
    for b in range(W):
        rowp = _row(base, nx, j0, b, ny)
        fb = f * wy[b]
        if contiguous:
            for a in range(W):
                rowp[i0 + a] += fb * wx[a]
        else:
            for a in range(W):
                rowp[ii[a]] += fb * wx[a]


cdef inline double _interp_point(const double* base, long nx, long i0, long j0, long ny,
                                 const double* wx, const double* wy, int W) noexcept nogil:
    """Σ_{a,b} field[j0+b, i0+a] wx[a] wy[b] over the W×W cells starting at (j0, i0) (wrapped)."""
    cdef long ii[4]
    cdef long a, b
    cdef double acc = 0.0, row
    cdef const double* rowp
    cdef bint contiguous = i0 + W <= nx
    _columns(ii, i0, nx, W)
    for b in range(W):
        rowp = _row(<double*> base, nx, j0, b, ny)
        row = 0.0
        if contiguous:
            for a in range(W):
                row = row + rowp[i0 + a] * wx[a]
        else:
            for a in range(W):
                row = row + rowp[ii[a]] * wx[a]
        acc = acc + row * wy[b]
    return acc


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
    cdef Py_ssize_t n, N = idx.shape[1]
    cdef long ny = out.shape[0], nx = out.shape[1]
    cdef double* base = &out[0, 0]
    for n in range(N):
        if W == 3:
            _spread_point(base, nx, idx[cx, n], idx[cx + 1, n], ny, &w[cx, n, 0], &w[cx + 1, n, 0],
                          F[n] * scale, 3)
        else:
            _spread_point(base, nx, idx[cx, n], idx[cx + 1, n], ny, &w[cx, n, 0], &w[cx + 1, n, 0],
                          F[n] * scale, 4)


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
    cdef Py_ssize_t n, N = idx.shape[1]
    cdef long ny = f0.shape[0], nx = f0.shape[1]
    cdef const double* b0 = &f0[0, 0]
    cdef const double* b1 = &f1[0, 0]
    cdef double a, b
    for n in range(N):
        if W == 3:
            a = _interp_point(b0, nx, idx[cx, n], idx[cx + 1, n], ny, &w[cx, n, 0], &w[cx + 1, n, 0], 3)
        else:
            a = _interp_point(b0, nx, idx[cx, n], idx[cx + 1, n], ny, &w[cx, n, 0], &w[cx + 1, n, 0], 4)
        if two:
            if W == 3:
                b = _interp_point(b1, nx, idx[cx, n], idx[cx + 1, n], ny, &w[cx, n, 0], &w[cx + 1, n, 0], 3)
            else:
                b = _interp_point(b1, nx, idx[cx, n], idx[cx + 1, n], ny, &w[cx, n, 0], &w[cx + 1, n, 0], 4)
            U[n] = (a + b) * 0.5
        else:
            U[n] = a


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
