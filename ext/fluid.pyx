# cython: language_level=3
"""Compiled kernels of the Eulerian fluid step (lampreyib.fluid holds the NumPy reference).

The loops are C (ext/fluid_c.c); this module checks shapes and passes pointers.

Grid convention (periodic, MAC staggered, arrays (ny, nx) indexed [j, i]):
u[j, i] at (i h, (j+1/2) h), v[j, i] at ((i+1/2) h, j h), pressure at cell centres.

explicit_rhs   advection (conservative flux form, upwind-biased kappa scheme), explicit half
               of the Crank-Nicolson viscosity, Adams-Bashforth-2 extrapolation and the body
               force, in one pass over the grid; returns max|u|, max|v| and a finite flag.
spectral_solve the Helmholtz (CN) solve and the exact discrete (MAC) projection in Fourier
               space, in place on the rfft2 coefficients.
curl_rhs, velocity_from_psi
               the two grid passes of the streamfunction form of that solve (the step's):
               the curl of the right-hand side at the corners, and the new velocity from
               the solved streamfunction.
"""

cdef extern from "fluid_c.h":
    size_t fluid_rowbuf_size(int nx) nogil
    void fluid_explicit_rhs(int ny, int nx, const double *u, const double *v, double *nuh,
                            double *nvh, double *fu, double *fv, double *ru, double *rv, double *buf, double h, double dt, double nu,
                            double inv_rho, double c_new, double c_old, double ck, int has_force,
                            int zero_force, double *umax_out, double *vmax_out, int *finite_out) nogil
    void fluid_spectral_solve(int ny, int nk, double *uh, double *vh, const double *ax,
                              const double *ay, double idt, double hnu) nogil
    void fluid_spectral_factors(int ny, int nk, const double *ax, const double *ay, double idt,
                                double hnu, double *S, double *Q) nogil
    void fluid_spectral_solve_cached(int ny, int nk, double *uh, double *vh, const double *ax,
                                     const double *ay, const double *S, const double *Q) nogil
    void fluid_curl_rhs(int ny, int nx, const double *ru, const double *rv, double *w, double *sums) nogil
    void fluid_spectral_scale(int ny, int nk, double *wh, const double *P) nogil
    void fluid_velocity_from_psi(int ny, int nx, const double *psi, double *u, double *v, double um,
                                 double vm) nogil


def rowbuf_size(Py_ssize_t nx):
    """Length of the scratch buffer explicit_rhs needs."""
    return fluid_rowbuf_size(nx)


def explicit_rhs(double[:, ::1] u, double[:, ::1] v,
                 double[:, ::1] nu_hist, double[:, ::1] nv_hist,
                 double[:, ::1] fu, double[:, ::1] fv,
                 double[:, ::1] ru, double[:, ::1] rv,
                 double[::1] rowbuf,
                 double h, double dt, double nu, double inv_rho,
                 double c_new, double c_old, double ck, bint has_force, bint zero_force=False):
    """One pass: r = u/dt + (nu/2) L u - (c_new N + c_old N_old) + f/rho into ru, rv, with
    N = div(u u) at the u and v points; nu_hist, nv_hist hold N_old on entry and N on exit.
    rowbuf: scratch of length >= rowbuf_size(nx). zero_force: set fu, fv to 0 after reading
    them (ready for the next spreading). Returns (max|u|, max|v|, True): non-finite values
    are not detected here (they reach every point through the step's FFTs; the caller
    checks the new velocity)."""
    cdef int ny = u.shape[0], nx = u.shape[1]
    cdef double umax = 0.0, vmax = 0.0
    cdef int finite = 1
    cdef double[:, ::1] a
    for a in (v, nu_hist, nv_hist, fu, fv, ru, rv):
        if a.shape[0] != ny or a.shape[1] != nx:
            raise ValueError("explicit_rhs: all arrays must have the shape of u")
    if <size_t>rowbuf.shape[0] < fluid_rowbuf_size(nx):
        raise ValueError("explicit_rhs: rowbuf too short")
    if ny < 2 or nx < 4:
        raise ValueError("explicit_rhs: grid too small")
    with nogil:
        fluid_explicit_rhs(ny, nx, &u[0, 0], &v[0, 0], &nu_hist[0, 0], &nv_hist[0, 0], &fu[0, 0], &fv[0, 0],
                           &ru[0, 0], &rv[0, 0], &rowbuf[0], h, dt, nu,
                           inv_rho, c_new, c_old, ck, has_force, zero_force, &umax, &vmax, &finite)
    return umax, vmax, bool(finite)


def spectral_solve(double complex[:, ::1] uh, double complex[:, ::1] vh,
                   double complex[::1] ax, double complex[::1] ay,
                   double idt, double hnu):
    """In place: u_hat <- P[(R_hat) / (1/dt - (nu/2) L)], the Crank-Nicolson Helmholtz solve
    followed by the exact MAC projection. ax, ay: symbols of the forward difference
    (exp(i k h) - 1)/h along x (length nx//2+1) and y (length ny); hnu = nu/2."""
    cdef int ny = uh.shape[0], nk = uh.shape[1]
    if vh.shape[0] != ny or vh.shape[1] != nk or ax.shape[0] != nk or ay.shape[0] != ny:
        raise ValueError("spectral_solve: shapes disagree")
    with nogil:
        fluid_spectral_solve(ny, nk, <double *> &uh[0, 0], <double *> &vh[0, 0], <const double *> &ax[0],
                             <const double *> &ay[0], idt, hnu)


def spectral_factors(double complex[::1] ax, double complex[::1] ay, double idt, double hnu,
                     double[:, ::1] S, double[:, ::1] Q):
    """Fill S = 1/(1/dt + (nu/2) l) and Q = S/l (0 at l = 0), l = |ax|^2 + |ay|^2, shape (ny, nk)."""
    cdef int ny = ay.shape[0], nk = ax.shape[0]
    if S.shape[0] != ny or S.shape[1] != nk or Q.shape[0] != ny or Q.shape[1] != nk:
        raise ValueError("spectral_factors: S and Q must have shape (len(ay), len(ax))")
    with nogil:
        fluid_spectral_factors(ny, nk, <const double *> &ax[0], <const double *> &ay[0], idt, hnu, &S[0, 0],
                               &Q[0, 0])


def spectral_solve_cached(double complex[:, ::1] uh, double complex[:, ::1] vh,
                          double complex[::1] ax, double complex[::1] ay,
                          double[:, ::1] S, double[:, ::1] Q):
    """spectral_solve with the factors of spectral_factors (no divisions; same result to round-off)."""
    cdef int ny = uh.shape[0], nk = uh.shape[1]
    if (vh.shape[0] != ny or vh.shape[1] != nk or ax.shape[0] != nk or ay.shape[0] != ny
            or S.shape[0] != ny or S.shape[1] != nk or Q.shape[0] != ny or Q.shape[1] != nk):
        raise ValueError("spectral_solve_cached: shapes disagree")
    with nogil:
        fluid_spectral_solve_cached(ny, nk, <double *> &uh[0, 0], <double *> &vh[0, 0], <const double *> &ax[0],
                                    <const double *> &ay[0], &S[0, 0], &Q[0, 0])


def curl_rhs(double[:, ::1] ru, double[:, ::1] rv, double[:, ::1] w):
    """w[j, i] = (rv[j, i] - rv[j, i-1]) - (ru[j, i] - ru[j-1, i]) (periodic; h times the MAC
    curl at the corner (i h, j h)); returns (sum of ru, sum of rv)."""
    cdef int ny = ru.shape[0], nx = ru.shape[1]
    cdef double sums[2]
    if rv.shape[0] != ny or rv.shape[1] != nx or w.shape[0] != ny or w.shape[1] != nx:
        raise ValueError("curl_rhs: shapes disagree")
    if ny < 2 or nx < 4:
        raise ValueError("curl_rhs: grid too small")
    with nogil:
        fluid_curl_rhs(ny, nx, &ru[0, 0], &rv[0, 0], &w[0, 0], sums)
    return sums[0], sums[1]


def velocity_from_psi(double[:, ::1] psi, double[:, ::1] u, double[:, ::1] v, double um, double vm):
    """u[j, i] = psi[j+1, i] - psi[j, i] + um, v[j, i] = psi[j, i] - psi[j, i+1] + vm (periodic;
    psi is the streamfunction divided by h)."""
    cdef int ny = psi.shape[0], nx = psi.shape[1]
    if u.shape[0] != ny or u.shape[1] != nx or v.shape[0] != ny or v.shape[1] != nx:
        raise ValueError("velocity_from_psi: shapes disagree")
    if ny < 2 or nx < 4:
        raise ValueError("velocity_from_psi: grid too small")
    with nogil:
        fluid_velocity_from_psi(ny, nx, &psi[0, 0], &u[0, 0], &v[0, 0], um, vm)


def spectral_scale(double complex[:, ::1] wh, double[:, ::1] P):
    """wh *= P in place (complex coefficients by real factors of the same shape)."""
    cdef int ny = wh.shape[0], nk = wh.shape[1]
    if P.shape[0] != ny or P.shape[1] != nk:
        raise ValueError("spectral_scale: shapes disagree")
    with nogil:
        fluid_spectral_scale(ny, nk, <double *> &wh[0, 0], &P[0, 0])
