# cython: language_level=3
"""Compiled link and target-point force kernels (module lampreyib._links).

Kernels assume valid input (checked by :class:`lampreyib.structure.Structure`): node indices
in range, C-contiguous float64 positions, lengths of all per-link arrays equal.

Link m joins nodes a = ia[m] and b = ib[m]; d = X_b − X_a, L = |d|, n = d / L.
Force on a:  (K (L − R)⁺ + T) n  (the ⁺ only for tension-only links, kind 1); force on b: the
opposite. A link of zero length exerts no force (its direction is undefined).
Target point: force on its node K_t (P − X_node).
"""
from libc.math cimport sqrt, fabs


cdef extern from *:
    """
    #include <stddef.h>
    void links_forces(ptrdiff_t M, const double *X, const ptrdiff_t *ia, const ptrdiff_t *ib, const double *K,
                      const double *R, const int *kind, const double *T, double *out);
    ptrdiff_t links_max_strain(ptrdiff_t M, const double *X, const ptrdiff_t *ia, const ptrdiff_t *ib,
                               const double *R, double *s_out);
    """
    void links_forces(Py_ssize_t M, const double *X, const Py_ssize_t *ia, const Py_ssize_t *ib, const double *K,
                      const double *R, const int *kind, const double *T, double *out) nogil
    Py_ssize_t links_max_strain(Py_ssize_t M, const double *X, const Py_ssize_t *ia, const Py_ssize_t *ib,
                                const double *R, double *s_out) nogil


def link_forces(const double[:, ::1] X, const Py_ssize_t[::1] ia, const Py_ssize_t[::1] ib,
                const double[::1] K, const double[::1] R, const int[::1] kind,
                const double[::1] T, bint has_T, double[:, ::1] out):
    """ADD the link forces (springs plus optional extra tension T) into out (N, 2) (ext/links_c.c)."""
    cdef Py_ssize_t M = ia.shape[0]
    if M == 0:
        return
    with nogil:
        links_forces(M, &X[0, 0], &ia[0], &ib[0], &K[0], &R[0], &kind[0], &T[0] if has_T else NULL, &out[0, 0])


def target_forces(const double[:, ::1] X, const Py_ssize_t[::1] nodes, const double[:, ::1] P,
                  const double[::1] K, double[:, ::1] out):
    """ADD the target-point forces K (P − X_node) into out (N, 2)."""
    cdef Py_ssize_t m, a, M = nodes.shape[0]
    with nogil:
        for m in range(M):
            a = nodes[m]
            out[a, 0] += K[m] * (P[m, 0] - X[a, 0])
            out[a, 1] += K[m] * (P[m, 1] - X[a, 1])


def link_lengths(const double[:, ::1] X, const Py_ssize_t[::1] ia, const Py_ssize_t[::1] ib,
                 double[::1] out):
    """out[m] = |X_b − X_a|."""
    cdef Py_ssize_t m, a, b, M = ia.shape[0]
    cdef double dx, dy
    with nogil:
        for m in range(M):
            a = ia[m]
            b = ib[m]
            dx = X[b, 0] - X[a, 0]
            dy = X[b, 1] - X[a, 1]
            out[m] = sqrt(dx * dx + dy * dy)


def link_rates(const double[:, ::1] X, const double[:, ::1] V, const Py_ssize_t[::1] ia,
               const Py_ssize_t[::1] ib, double[::1] out):
    """out[m] = dL/dt = d·(V_b − V_a) / L (0 for a link of zero length)."""
    cdef Py_ssize_t m, a, b, M = ia.shape[0]
    cdef double dx, dy, L
    with nogil:
        for m in range(M):
            a = ia[m]
            b = ib[m]
            dx = X[b, 0] - X[a, 0]
            dy = X[b, 1] - X[a, 1]
            L = sqrt(dx * dx + dy * dy)
            if L > 0.0:
                out[m] = (dx * (V[b, 0] - V[a, 0]) + dy * (V[b, 1] - V[a, 1])) / L
            else:
                out[m] = 0.0


def max_strain(const double[:, ::1] X, const Py_ssize_t[::1] ia, const Py_ssize_t[::1] ib,
               const double[::1] R):
    """(k, s): the link k of largest |strain| s = (|X_b − X_a| − R)/R among those with R > 0
    (k = −1, s = 0 if none). A NaN strain counts as the largest (the first one found); on ties
    the first link (ext/links_c.c)."""
    cdef Py_ssize_t k, M = ia.shape[0]
    cdef double sk = 0.0
    if M == 0:
        return -1, 0.0
    with nogil:
        k = links_max_strain(M, &X[0, 0], &ia[0], &ib[0], &R[0], &sk)
    return k, sk
