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
from libc.math cimport sqrt

DEF NREC = 11


cdef inline double _clip(double x, double lo, double hi) noexcept nogil:
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


cdef inline void _segment(double L, double V, double u, double dt,
                          double* ls, double* vs, double* Ca, double* Caf, double* m,
                          const double* p, int flags, int spring,
                          double* out) noexcept nogil:
    """Evaluate Eqs. 1-13 at the current state, write the diagnostics to out (if not NULL)
    and advance the state by one forward-Euler step of size dt."""
    cdef double lc = L - ls[0]                      # Eq. 1: contractile length
    cdef double vc = V - vs[0]                      # Eq. 1: contractile velocity (<0 shortening)
    cdef double lam = 1.0, alp = 1.0, Pc, mu, k3, k4, sm, flux, dm, dCa, dCaf, dvs
    if flags & 2:                                   # Eq. 4: force-length, inverted parabola
        lam = _clip(1.0 + p[4] * (lc - p[17]) * (lc - p[17]), p[5], p[6])
    if flags & 1:                                   # Eq. 5: force-velocity
        if vc <= 0.0:
            alp = _clip(1.0 + p[0] * vc, p[2], p[3])
        else:
            alp = _clip(1.0 + p[1] * vc, p[2], p[3])
    Pc = lam * alp * Caf[0]                         # Eq. 3: contractile force / P0
    if spring == 1:                                 # Eq. 6: series stiffness
        mu = p[7] + p[8] * Caf[0]
    elif spring == 2:
        mu = p[7] + p[8]
    else:
        mu = p[7]
    if flags & 4:                                   # Eqs. 11-13: work-dependent deactivation
        sm = sqrt(m[0])
        k3 = p[13] / sm
        k4 = p[14] * sm
        if vc < 0.0:
            dm = -p[15] * Pc * vc
        else:
            dm = -p[16] * (m[0] - 1.0)
    else:
        k3 = p[13]
        k4 = p[14]
        dm = 0.0
    flux = (k4 * Caf[0] - k3 * Ca[0]) * (1.0 - Caf[0])           # Eqs. 9-10: calcium binding
    dCa = flux + u * p[11] * (p[18] - Ca[0] - Caf[0]) \
        + (1.0 - u) * p[12] * Ca[0] * (p[18] - p[19] - Ca[0] - Caf[0])
    dCaf = -flux
    dvs = (Pc - p[9] * vs[0] - mu * ls[0]) / p[10]                # Eq. 2: series element
    if out != NULL:
        out[0] = Pc
        out[1] = lc
        out[2] = vc
        out[3] = lam
        out[4] = alp
        out[5] = ls[0]
        out[6] = vs[0]
        out[7] = Ca[0]
        out[8] = Caf[0]
        out[9] = m[0]
        out[10] = mu
    ls[0] = ls[0] + dt * vs[0]
    vs[0] = vs[0] + dt * dvs
    Ca[0] = Ca[0] + dt * dCa
    Caf[0] = Caf[0] + dt * dCaf
    m[0] = m[0] + dt * dm


def step(double[:, ::1] state, const double[::1] L, const double[::1] V,
         const double[::1] u, double dt, const double[::1] p, int flags, int spring,
         double[::1] Pc_out):
    """Advance N segments by one forward-Euler step, in place.

    state: (5, N) rows ls, vs, Ca, Caf, m. L, V, u: (N,). Pc_out: (N,) receives Pc at the
    state before the step (the force the segment exerts during the step)."""
    cdef Py_ssize_t i, n = state.shape[1]
    cdef double buf[NREC]
    with nogil:
        for i in range(n):
            _segment(L[i], V[i], u[i], dt, &state[0, i], &state[1, i], &state[2, i],
                     &state[3, i], &state[4, i], &p[0], flags, spring, buf)
            Pc_out[i] = buf[0]


def integrate(double[:, ::1] state, const double[:, ::1] L, const double[:, ::1] V,
              const double[:, ::1] u, double dt, const double[::1] p, int flags, int spring,
              double[:, :, ::1] rec, Py_ssize_t stride):
    """Integrate N segments over nt prescribed steps; the time loop runs here, without the GIL.

    L, V, u: (nt, N), the inputs at t_k = k dt. The state at t_k is recorded into
    rec[k // stride] (shape (nrec, 11, N)) when k % stride == 0, then advanced to t_{k+1}
    unless k is the last entry. On return ``state`` holds the state at t_{nt-1}."""
    cdef Py_ssize_t k, i, r, nt = L.shape[0], n = state.shape[1], nrec = rec.shape[0]
    cdef double buf[NREC]
    cdef double adv
    with nogil:
        for k in range(nt):
            adv = dt if k < nt - 1 else 0.0
            if k % stride == 0 and k // stride < nrec:
                for i in range(n):
                    _segment(L[k, i], V[k, i], u[k, i], adv, &state[0, i], &state[1, i],
                             &state[2, i], &state[3, i], &state[4, i], &p[0], flags,
                             spring, buf)
                    for r in range(NREC):
                        rec[k // stride, r, i] = buf[r]
            else:
                for i in range(n):
                    _segment(L[k, i], V[k, i], u[k, i], adv, &state[0, i], &state[1, i],
                             &state[2, i], &state[3, i], &state[4, i], &p[0], flags,
                             spring, NULL)
