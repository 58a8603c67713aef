# cython: language_level=3
"""Compiled kernel of the single-segment muscle model (Hamlet, Fauci & Tytell 2015, §2.1).

Each segment carries the state (ls, vs, Ca, Caf, m); the kernels advance N independent
segments by forward Euler, the scheme the authors used. The Python wrappers in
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
from libc.math cimport sqrt

cdef void _step_rows(Py_ssize_t n, double* ls, double* vs, double* Ca, double* Caf,
                     double* m, const double* L, const double* V, const double* u, double dt,
                     const double* p, int flags, int spring, double* Pc_out,
                     double* rec) noexcept nogil:
    """Evaluate Eqs. 1-13 for n segments (state rows ls, vs, Ca, Caf, m), write Pc to Pc_out
    and, if rec is not NULL, the 11 recorded variables to rec[r*n + i]; then advance the state
    by one forward-Euler step of size dt."""
    cdef Py_ssize_t i
    cdef double lc, vc, lam, alp, Pc, mu, sm, k3, k4, dm, flux, dCa, dvs, a, slope
    cdef double am = p[0], ap = p[1], amin = p[2], amax = p[3], l2 = p[4], lmin = p[5]
    cdef double lmax = p[6], mu0 = p[7], mu1 = p[8], ds = p[9], ms = p[10], k1 = p[11]
    cdef double k2 = p[12], k30 = p[13], k40 = p[14], km1 = p[15], km2 = p[16], lc0 = p[17]
    cdef double C = p[18], S = p[19]
    cdef bint von = flags & 1, lon = flags & 2, won = flags & 4
    for i in range(n):
        lc = L[i] - ls[i]                                   # Eq. 8
        vc = V[i] - vs[i]
        lam = 1.0
        if lon:
            lam = 1.0 + l2 * (lc - lc0) * (lc - lc0)        # Eqs. 4, 6
            lam = lmin if lam < lmin else (lmax if lam > lmax else lam)
        alp = 1.0
        if von:
            slope = am if vc <= 0.0 else ap
            alp = 1.0 + slope * vc                          # Eqs. 5, 7
            alp = amin if alp < amin else (amax if alp > amax else alp)
        Pc = lam * alp * Caf[i]                             # Eq. 1
        if spring == 1:                                     # Eq. 3
            mu = mu0 + mu1 * Caf[i]
        elif spring == 2:
            mu = mu0 + mu1
        else:
            mu = mu0
        if won:
            sm = sqrt(m[i])                                 # Eq. 11
            k3 = k30 / sm
            k4 = k40 * sm
            dm = (-km1 * Pc * vc) if vc < 0.0 else (-km2 * (m[i] - 1.0))   # Eqs. 12-13
        else:
            k3 = k30
            k4 = k40
            dm = 0.0
        flux = (k4 * Caf[i] - k3 * Ca[i]) * (1.0 - Caf[i])  # Eqs. 9-10
        dCa = flux + u[i] * k1 * (C - Ca[i] - Caf[i]) \
            + (1.0 - u[i]) * k2 * Ca[i] * (C - S - Ca[i] - Caf[i])
        dvs = (Pc - ds * vs[i] - mu * ls[i]) / ms           # Eq. 2
        Pc_out[i] = Pc
        if rec != NULL:
            rec[i] = Pc
            rec[n + i] = lc
            rec[2 * n + i] = vc
            rec[3 * n + i] = lam
            rec[4 * n + i] = alp
            rec[5 * n + i] = ls[i]
            rec[6 * n + i] = vs[i]
            rec[7 * n + i] = Ca[i]
            rec[8 * n + i] = Caf[i]
            rec[9 * n + i] = m[i]
            rec[10 * n + i] = mu
        ls[i] = ls[i] + dt * vs[i]
        vs[i] = vs[i] + dt * dvs
        Ca[i] = Ca[i] + dt * dCa
        Caf[i] = Caf[i] - dt * flux
        m[i] = m[i] + dt * dm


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
        _step_rows(n, &state[0, 0], &state[1, 0], &state[2, 0], &state[3, 0], &state[4, 0],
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
            _step_rows(n, &state[0, 0], &state[1, 0], &state[2, 0], &state[3, 0], &state[4, 0],
                       &L[k, 0], &V[k, 0], &u[k, 0], dt if k < nt - 1 else 0.0, &p[0], flags,
                       spring, &Pc[0], out)
