# cython: language_level=3
"""Compiled spreading / interpolation kernels of the immersed boundary method (module lampreyib._ib).

Peskin (2002), "The immersed boundary method", Acta Numerica 11:479-517, §6.

These kernels assume valid input: the Python wrappers in :mod:`lampreyib.ib` check shapes,
dtypes, contiguity and finiteness. Each Lagrangian point touches W×W grid cells (W = 4 for
the 4-point kernels, 3 for the 3-point kernel), so the cost is O(W²·N), independent of the
grid size. The grid is periodic in both directions.

Kind codes: 0 = 'peskin4', 1 = 'cosine4', 2 = 'peskin3'.
"""
from libc.math cimport sqrt, sin, cos, M_PI


cdef inline int _support(int kind) noexcept nogil:
    if kind == 2:
        return 3
    return 4


cdef inline long _ifloor(double s) noexcept nogil:
    """floor(s) as an integer without a libm call (truncation, corrected for negative s)."""
    cdef long i = <long>s
    if s < <double>i:
        i -= 1
    return i


cdef inline long _weights(double s, int kind, double* w) noexcept nogil:
    """Fill w[0..W-1] with φ(s − (i0 + k)) and return the first cell index i0 (not wrapped).

    s is the point's position in grid units relative to the field origin.
    """
    cdef long i0
    cdef double r, q, a, c, sn
    if kind == 2:
        # 3-point kernel: cells i0, i0+1, i0+2 at distances r, r-1, r-2 with r in [0.5, 1.5)
        i0 = _ifloor(s - 0.5)
        r = s - <double>i0
        q = r - 1.0
        w[1] = (1.0 + sqrt(1.0 - 3.0 * q * q)) / 3.0
        w[0] = (5.0 - 3.0 * r - sqrt(-2.0 + 6.0 * r - 3.0 * r * r)) / 6.0
        a = 2.0 - r
        w[2] = (5.0 - 3.0 * a - sqrt(-2.0 + 6.0 * a - 3.0 * a * a)) / 6.0
        return i0
    i0 = _ifloor(s)
    r = s - <double>i0          # in [0, 1): distances to cells i0-1..i0+2 are 1+r, r, 1-r, 2-r
    if kind == 0:
        # Peskin 4-point: all four weights share the same square root (Peskin 2002, Eq. 6.27)
        q = sqrt(1.0 + 4.0 * r - 4.0 * r * r)
        w[0] = (3.0 - 2.0 * r - q) * 0.125
        w[1] = (3.0 - 2.0 * r + q) * 0.125
        w[2] = (1.0 + 2.0 * r + q) * 0.125
        w[3] = (1.0 + 2.0 * r - q) * 0.125
    else:
        # cosine 4-point: φ(r) = (1 + cos(πr/2))/4
        c = cos(0.5 * M_PI * r)
        sn = sin(0.5 * M_PI * r)
        w[0] = (1.0 - sn) * 0.25
        w[1] = (1.0 + c) * 0.25
        w[2] = (1.0 + sn) * 0.25
        w[3] = (1.0 - c) * 0.25
    return i0 - 1


cdef inline long _wrap(long i, long n) noexcept nogil:
    # the common case (point inside the periodic box) avoids the costly integer division
    if 0 <= i < n:
        return i
    i = i % n
    if i < 0:
        i += n
    return i


cdef inline void _columns(long* ii, long i0, long nx, int W) noexcept nogil:
    """The W column indices i0, i0+1, … wrapped into [0, nx) (i0 is already in range)."""
    cdef long a
    for a in range(W):
        ii[a] = i0 + a
        if ii[a] >= nx:
            ii[a] -= nx


cdef inline void _spread_point(double* base, long nx, long i0, long j0, long ny,
                               const double* wx, const double* wy, double f, int W) noexcept nogil:
    """Add f·wx[a]·wy[b] to the W×W cells starting at (j0, i0) (already wrapped into the grid)."""
    cdef long ii[4]
    cdef long a, b, jj
    cdef double fb
    cdef double* rowp
    if i0 + W <= nx:
        # the stencil's columns do not wrap (the common case): contiguous, no index table
        for b in range(W):
            jj = j0 + b
            if jj >= ny:
                jj -= ny
            rowp = base + jj * nx + i0
            fb = f * wy[b]
            for a in range(W):
                rowp[a] += fb * wx[a]
        return
    _columns(ii, i0, nx, W)
    for b in range(W):
        jj = j0 + b
        if jj >= ny:
            jj -= ny
        rowp = base + jj * nx
        fb = f * wy[b]
        for a in range(W):
            rowp[ii[a]] += fb * wx[a]


cdef inline double _interp_point(const double* base, long nx, long i0, long j0, long ny,
                                 const double* wx, const double* wy, int W) noexcept nogil:
    """Σ_{a,b} field[j0+b, i0+a] wx[a] wy[b] over the W×W cells starting at (j0, i0) (wrapped)."""
    cdef long ii[4]
    cdef long a, b, jj
    cdef double acc = 0.0, row
    cdef const double* rowp
    if i0 + W <= nx:
        # the stencil's columns do not wrap (the common case): contiguous, no index table
        for b in range(W):
            jj = j0 + b
            if jj >= ny:
                jj -= ny
            rowp = base + jj * nx + i0
            row = 0.0
            for a in range(W):
                row = row + rowp[a] * wx[a]
            acc = acc + row * wy[b]
        return acc
    _columns(ii, i0, nx, W)
    for b in range(W):
        jj = j0 + b
        if jj >= ny:
            jj -= ny
        rowp = base + jj * nx
        row = 0.0
        for a in range(W):
            row = row + rowp[ii[a]] * wx[a]
        acc = acc + row * wy[b]
    return acc


cdef void _spread_c(const double[:, ::1] X, const double[:] F, double[:, ::1] out,
                    double h, double x0, double y0, int kind) noexcept nogil:
    cdef Py_ssize_t n, N = X.shape[0]
    cdef long ny = out.shape[0], nx = out.shape[1]
    cdef double wx[4]
    cdef double wy[4]
    cdef long i0, j0
    cdef double inv_h = 1.0 / h, scale = 1.0 / (h * h)
    cdef double* base = &out[0, 0]
    for n in range(N):
        i0 = _wrap(_weights((X[n, 0] - x0) * inv_h, kind, wx), nx)
        j0 = _wrap(_weights((X[n, 1] - y0) * inv_h, kind, wy), ny)
        # constant loop bounds let the compiler unroll the W×W stencil
        if kind == 2:
            _spread_point(base, nx, i0, j0, ny, wx, wy, F[n] * scale, 3)
        else:
            _spread_point(base, nx, i0, j0, ny, wx, wy, F[n] * scale, 4)


cdef void _interp_c(const double[:, ::1] field, const double[:, ::1] X, double[:] U,
                    double h, double x0, double y0, int kind) noexcept nogil:
    cdef Py_ssize_t n, N = X.shape[0]
    cdef long ny = field.shape[0], nx = field.shape[1]
    cdef double wx[4]
    cdef double wy[4]
    cdef long i0, j0
    cdef double inv_h = 1.0 / h
    cdef const double* base = &field[0, 0]
    for n in range(N):
        i0 = _wrap(_weights((X[n, 0] - x0) * inv_h, kind, wx), nx)
        j0 = _wrap(_weights((X[n, 1] - y0) * inv_h, kind, wy), ny)
        if kind == 2:
            U[n] = _interp_point(base, nx, i0, j0, ny, wx, wy, 3)
        else:
            U[n] = _interp_point(base, nx, i0, j0, ny, wx, wy, 4)


def spread(const double[:, ::1] X, const double[::1] F, double[:, ::1] out,
           double h, double x0, double y0, int kind):
    """out[j, i] += Σ_n F[n] φ((x_i − X_n)/h) φ((y_j − Y_n)/h) / h², x_i = x0 + i h, y_j = y0 + j h."""
    with nogil:
        _spread_c(X, F, out, h, x0, y0, kind)


def interp(const double[:, ::1] field, const double[:, ::1] X, double[::1] U,
           double h, double x0, double y0, int kind):
    """U[n] = Σ_{i,j} field[j, i] φ((x_i − X_n)/h) φ((y_j − Y_n)/h)."""
    with nogil:
        _interp_c(field, X, U, h, x0, y0, kind)


def spread_mac(const double[:, ::1] X, const double[:, ::1] F, double[:, ::1] out_u,
               double[:, ::1] out_v, double h, int kind):
    """Both MAC components: F[:,0] onto u at (i h, (j+½)h), F[:,1] onto v at ((i+½)h, j h)."""
    cdef const double[:] Fu = F[:, 0]
    cdef const double[:] Fv = F[:, 1]
    with nogil:
        _spread_c(X, Fu, out_u, h, 0.0, 0.5 * h, kind)
        _spread_c(X, Fv, out_v, h, 0.5 * h, 0.0, kind)


def interp_mac(const double[:, ::1] u, const double[:, ::1] v, const double[:, ::1] X,
               double[:, ::1] U, double h, int kind):
    """Both MAC components into U (N, 2)."""
    cdef double[:] Uu = U[:, 0]
    cdef double[:] Uv = U[:, 1]
    with nogil:
        _interp_c(u, X, Uu, h, 0.0, 0.5 * h, kind)
        _interp_c(v, X, Uv, h, 0.5 * h, 0.0, kind)


cdef void _interp_avg_c(const double[:, ::1] f0, const double[:, ::1] f1, const double[:, ::1] X,
                        double[:] U, double h, double x0, double y0, int kind) noexcept nogil:
    """U[n] = ½ (J f0 + J f1)(X_n): the weights of each point computed once for both fields."""
    cdef Py_ssize_t n, N = X.shape[0]
    cdef long ny = f0.shape[0], nx = f0.shape[1]
    cdef double wx[4]
    cdef double wy[4]
    cdef long i0, j0
    cdef double inv_h = 1.0 / h, a, b
    cdef const double* base0 = &f0[0, 0]
    cdef const double* base1 = &f1[0, 0]
    for n in range(N):
        i0 = _wrap(_weights((X[n, 0] - x0) * inv_h, kind, wx), nx)
        j0 = _wrap(_weights((X[n, 1] - y0) * inv_h, kind, wy), ny)
        if kind == 2:
            a = _interp_point(base0, nx, i0, j0, ny, wx, wy, 3)
            b = _interp_point(base1, nx, i0, j0, ny, wx, wy, 3)
        else:
            a = _interp_point(base0, nx, i0, j0, ny, wx, wy, 4)
            b = _interp_point(base1, nx, i0, j0, ny, wx, wy, 4)
        U[n] = (a + b) * 0.5


def interp_mac_avg(const double[:, ::1] u0, const double[:, ::1] v0, const double[:, ::1] u1,
                   const double[:, ::1] v1, const double[:, ::1] X, double[:, ::1] U, double h, int kind):
    """U = ½ [J(X)(u0, v0) + J(X)(u1, v1)] (N, 2), both MAC components; the same numbers as two
    interp_mac calls summed and halved, with the weights computed once."""
    cdef double[:] Uu = U[:, 0]
    cdef double[:] Uv = U[:, 1]
    with nogil:
        _interp_avg_c(u0, u1, X, Uu, h, 0.0, 0.5 * h, kind)
        _interp_avg_c(v0, v1, X, Uv, h, 0.5 * h, 0.0, kind)
