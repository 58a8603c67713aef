# cython: language_level=3
"""Compiled kernel of the single-segment muscle model (Hamlet, Fauci & Tytell 2015, §2.1).

Each segment carries the state (ls, vs, Ca, Caf, m); the kernels advance N independent
segments by forward Euler, the scheme the authors used. The arithmetic of one step (Eqs. 1-13)
is in ``muscle_c.c``; this module wraps it and runs the time loop of prescribed inputs. The Python wrappers in
``lampreyib.muscle`` validate input; these functions assume C-contiguous float64 arrays of
consistent shapes. The NumPy twin of :func:`step` is ``lampreyib.muscle.step_numpy``.

Parameter vector ``p`` (index: name), the order of ``lampreyib.muscle.PARAM_NAMES``:
 0 alpha_m  1 alpha_p  2 alpha_min  3 alpha_max  4 lambda2  5 lambda_min  6 lambda_max
 7 mu0  8 mu1  9 ds  10 ms  11 k1  12 k2  13 k30  14 k40  15 km1  16 km2  17 lc0  18 C  19 S

``flags``: bit 0 velocity dependence (V), bit 1 length dependence (L), bit 2 work-dependent
deactivation (W). ``spring``: 0 soft (mu = mu0), 1 calcium-dependent (mu = mu0 + mu1 Caf),
2 stiff (mu = mu0 + mu1).

Recorded variables (second axis of ``rec``), the order of ``lampreyib.muscle.TRACE_VARS``:
 0 Pc  1 lc  2 vc  3 lam  4 alpha  5 ls  6 vs  7 Ca  8 Caf  9 m  10 mu
"""
cimport cython
cimport cython.view

cdef extern from "muscle_c.h":
    void muscle_step_c(long n, double *ls, double *vs, double *Ca, double *Caf, double *m,
                       const double *L, const double *V, const double *u, double dt,
                       const double *p, int flags, int spring, double *Pc_out,
                       double *rec) noexcept nogil


def step(double[:, ::1] state, const double[::1] L, const double[::1] V,
         const double[::1] u, double dt, const double[::1] p, int flags, int spring,
         double[::1] Pc_out):
    """Advance N segments by one forward-Euler step, in place.

    state: (5, N) rows ls, vs, Ca, Caf, m. L, V, u: (N,). Pc_out: (N,) receives Pc at the
    state before the step (the force the segment exerts during the step)."""
    cdef Py_ssize_t n = state.shape[1]
    if n == 0:
        return
    with nogil:
        muscle_step_c(n, &state[0, 0], &state[1, 0], &state[2, 0], &state[3, 0], &state[4, 0],
                      &L[0], &V[0], &u[0], dt, &p[0], flags, spring, &Pc_out[0], NULL)


def integrate(double[:, ::1] state, const double[:, ::1] L, const double[:, ::1] V,
              const double[:, ::1] u, double dt, const double[::1] p, int flags, int spring,
              double[:, :, ::1] rec, Py_ssize_t stride):
    """Integrate N segments over nt prescribed steps; the time loop runs here, without the GIL.

    L, V, u: (nt, N), the inputs at t_k = k dt. The state at t_k is recorded into
    rec[k // stride] (shape (nrec, 11, N)) when k % stride == 0, then advanced to t_{k+1}
    unless k is the last entry. On return ``state`` holds the state at t_{nt-1}."""
    cdef Py_ssize_t k, nt = L.shape[0], n = state.shape[1], nrec = rec.shape[0]
    cdef double[::1] Pc = cython.view.array(shape=(max(n, 1),), itemsize=sizeof(double), format="d")
    cdef double* out
    if n == 0:
        return
    with nogil:
        for k in range(nt):
            out = NULL
            if k % stride == 0 and k // stride < nrec:
                out = &rec[k // stride, 0, 0]
            muscle_step_c(n, &state[0, 0], &state[1, 0], &state[2, 0], &state[3, 0], &state[4, 0],
                          &L[k, 0], &V[k, 0], &u[k, 0], dt if k < nt - 1 else 0.0, &p[0], flags,
                          spring, &Pc[0], out)
