# cython: language_level=3
"""Compiled kernels of the Eulerian fluid step (lampreyib.fluid holds the NumPy reference).

Grid convention (periodic, MAC staggered, arrays (ny, nx) indexed [j, i]):
u[j, i] at (i h, (j+1/2) h), v[j, i] at ((i+1/2) h, j h), pressure at cell centres.

explicit_rhs   advection (conservative flux form, upwind-biased kappa scheme), explicit half
               of the Crank-Nicolson viscosity, Adams-Bashforth-2 extrapolation and the body
               force, in one pass over the grid; returns max|u|, max|v| and a non-finite flag.
spectral_solve the Helmholtz (CN) solve and the exact discrete (MAC) projection in Fourier
               space, in place on the rfft2 coefficients.
"""
from libc.math cimport fabs

cdef inline double _face(double a, double qm, double q0, double q1, double q2, double ck) nogil:
    """Flux a*q through the face between q0 and q1 (q at the face from an upwind-biased
    kappa scheme: centred value minus ck times the upwind-side second difference)."""
    cdef double c = 0.5 * (q0 + q1)
    cdef double cl = qm - 2.0 * q0 + q1
    cdef double cr = q0 - 2.0 * q1 + q2
    cdef double ap = 0.5 * (a + fabs(a))
    cdef double am = 0.5 * (a - fabs(a))
    return a * c - ck * (ap * cl + am * cr)


def explicit_rhs(double[:, ::1] u, double[:, ::1] v,
                 double[:, ::1] nu_old, double[:, ::1] nv_old,
                 double[:, ::1] fu, double[:, ::1] fv,
                 double[:, ::1] ru, double[:, ::1] rv,
                 double[:, ::1] nu_new, double[:, ::1] nv_new,
                 double[::1] rowbuf,
                 double h, double dt, double nu, double inv_rho,
                 double c_new, double c_old, double ck, bint has_force):
    """One pass: N = div(u u) at u and v points into nu_new, nv_new, and
    r = u/dt + (nu/2) L u - (c_new N + c_old N_old) + f/rho into ru, rv.
    rowbuf: scratch of length >= 6*nx. Returns (max|u|, max|v|, finite)."""
    cdef Py_ssize_t ny = u.shape[0], nx = u.shape[1]
    cdef Py_ssize_t i, j, jm, jp, jm2, jp2, im, ip, im2, ip2
    cdef double ih = 1.0 / h, idt = 1.0 / dt, hnu = 0.5 * nu / (h * h)
    cdef double umax = 0.0, vmax = 0.0, a, b, nlu, nlv, lap, x
    cdef bint finite = True
    # row buffers: fx (u-flux in x at cell centres, row j), fylo/fyhi (u-flux in y at corners
    # rows j and j+1), gx (v-flux in x at corners, row j), gylo/gyhi (v-flux in y at cell
    # centres rows j-1 and j)
    cdef double[::1] fx = rowbuf[0:nx]
    cdef double[::1] fylo = rowbuf[nx:2 * nx]
    cdef double[::1] fyhi = rowbuf[2 * nx:3 * nx]
    cdef double[::1] gx = rowbuf[3 * nx:4 * nx]
    cdef double[::1] gylo = rowbuf[4 * nx:5 * nx]
    cdef double[::1] gyhi = rowbuf[5 * nx:6 * nx]
    cdef double[::1] tmp
    with nogil:
        # prologue: u-flux in y at corner row 0, v-flux in y at centre row ny-1
        jm = ny - 1
        jm2 = ny - 2 if ny > 1 else 0
        for i in range(nx):
            im = i - 1 if i > 0 else nx - 1
            b = 0.5 * (v[0, im] + v[0, i])
            fylo[i] = _face(b, u[jm2, i], u[jm, i], u[0, i], u[1 % ny, i], ck)
            b = 0.5 * (v[jm, i] + v[0, i])
            gylo[i] = _face(b, v[jm2, i], v[jm, i], v[0, i], v[1 % ny, i], ck)
        for j in range(ny):
            jm = j - 1 if j > 0 else ny - 1
            jp = j + 1 if j < ny - 1 else 0
            jp2 = jp + 1 if jp < ny - 1 else 0
            for i in range(nx):
                im = i - 1 if i > 0 else nx - 1
                ip = i + 1 if i < nx - 1 else 0
                ip2 = ip + 1 if ip < nx - 1 else 0
                im2 = im - 1 if im > 0 else nx - 1
                # u-flux in x at cell centre (i+1/2, j+1/2)
                a = 0.5 * (u[j, i] + u[j, ip])
                fx[i] = _face(a, u[j, im], u[j, i], u[j, ip], u[j, ip2], ck)
                # u-flux in y at corner (i, j+1)
                b = 0.5 * (v[jp, im] + v[jp, i])
                fyhi[i] = _face(b, u[jm, i], u[j, i], u[jp, i], u[jp2, i], ck)
                # v-flux in x at corner (i, j)
                a = 0.5 * (u[jm, i] + u[j, i])
                gx[i] = _face(a, v[j, im2], v[j, im], v[j, i], v[j, ip], ck)
                # v-flux in y at cell centre (i+1/2, j+1/2)
                b = 0.5 * (v[j, i] + v[jp, i])
                gyhi[i] = _face(b, v[jm, i], v[j, i], v[jp, i], v[jp2, i], ck)
            for i in range(nx):
                im = i - 1 if i > 0 else nx - 1
                ip = i + 1 if i < nx - 1 else 0
                nlu = (fx[i] - fx[im] + fyhi[i] - fylo[i]) * ih
                nlv = (gx[ip] - gx[i] + gyhi[i] - gylo[i]) * ih
                x = u[j, i]
                lap = u[j, im] + u[j, ip] + u[jm, i] + u[jp, i] - 4.0 * x
                ru[j, i] = x * idt + hnu * lap - (c_new * nlu + c_old * nu_old[j, i])
                nu_new[j, i] = nlu
                if fabs(x) > umax:
                    umax = fabs(x)
                elif not (x == x):
                    finite = False
                x = v[j, i]
                lap = v[j, im] + v[j, ip] + v[jm, i] + v[jp, i] - 4.0 * x
                rv[j, i] = x * idt + hnu * lap - (c_new * nlv + c_old * nv_old[j, i])
                nv_new[j, i] = nlv
                if fabs(x) > vmax:
                    vmax = fabs(x)
                elif not (x == x):
                    finite = False
                if has_force:
                    ru[j, i] += fu[j, i] * inv_rho
                    rv[j, i] += fv[j, i] * inv_rho
            tmp = fylo
            fylo = fyhi
            fyhi = tmp
            tmp = gylo
            gylo = gyhi
            gyhi = tmp
    if umax - umax != 0.0 or vmax - vmax != 0.0:
        finite = False
    return umax, vmax, finite


def spectral_solve(double complex[:, ::1] uh, double complex[:, ::1] vh,
                   double complex[::1] ax, double complex[::1] ay,
                   double idt, double hnu):
    """In place: u_hat <- P[(R_hat) / (1/dt - (nu/2) L)], the Crank-Nicolson Helmholtz solve
    followed by the exact MAC projection. ax, ay: symbols of the forward difference
    (exp(i k h) - 1)/h along x (length nx//2+1) and y (length ny); hnu = nu/2."""
    cdef Py_ssize_t ny = uh.shape[0], nk = uh.shape[1]
    cdef Py_ssize_t j, k
    cdef double complex a, b, d, phi
    cdef double lsym, s
    with nogil:
        for j in range(ny):
            b = ay[j]
            for k in range(nk):
                a = ax[k]
                lsym = -(a.real * a.real + a.imag * a.imag + b.real * b.real + b.imag * b.imag)
                s = 1.0 / (idt - hnu * lsym)
                if lsym != 0.0:
                    # divergence of the Helmholtz solution, then subtract G phi, G = -conj(a)
                    d = (a * uh[j, k] + b * vh[j, k]) * s
                    phi = d / lsym
                    uh[j, k] = uh[j, k] * s + a.conjugate() * phi
                    vh[j, k] = vh[j, k] * s + b.conjugate() * phi
                else:
                    uh[j, k] = uh[j, k] * s
                    vh[j, k] = vh[j, k] * s
