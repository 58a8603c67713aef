/* C kernels of the fluid step (wrapped by ext/fluid.pyx; the NumPy reference is
 * lampreyib/fluid.py). Periodic MAC grid, arrays (ny, nx) row-major, indexed [j, i]:
 * u[j, i] at (i h, (j+1/2) h), v[j, i] at ((i+1/2) h, j h).
 *
 * fluid_explicit_rhs: advection N = div(u u) in conservative flux form with kappa-scheme face
 * values, r = u/dt + (nu/2) L u - (c_new N + c_old N_old) + f/rho, in one pass. Each row's
 * needed neighbours are copied into padded row buffers so that the inner loops have no
 * branches (and vectorise).
 */
#include <math.h>
#include <string.h>
#include "fluid_c.h"

static inline double face(double a, double qm, double q0, double q1, double q2, double ck)
{
    double c = 0.5 * (q0 + q1);
    double cl = qm - 2.0 * q0 + q1;
    double cr = q0 - 2.0 * q1 + q2;
    double aa = fabs(a);
    double ap = 0.5 * (a + aa);
    double am = 0.5 * (a - aa);
    return a * c - ck * (ap * cl + am * cr);
}

/* dst[0..nx+3] = src[nx-2], src[nx-1], src[0..nx-1], src[0], src[1] : index i -> dst[i+2] */
static inline void pad_row(double *restrict dst, const double *restrict src, int nx)
{
    dst[0] = src[nx - 2];
    dst[1] = src[nx - 1];
    memcpy(dst + 2, src, (size_t)nx * sizeof(double));
    dst[nx + 2] = src[0];
    dst[nx + 3] = src[1];
}

void fluid_explicit_rhs(int ny, int nx,
                        const double *restrict u, const double *restrict v,
                        const double *restrict nuo, const double *restrict nvo,
                        double *restrict fu, double *restrict fv,
                        double *restrict ru, double *restrict rv,
                        double *restrict nun, double *restrict nvn,
                        double *restrict buf,
                        double h, double dt, double nu, double inv_rho,
                        double c_new, double c_old, double ck, int has_force, int zero_force,
                        double *umax_out, double *vmax_out, int *finite_out)
{
    const int P = nx + 4;
    double *uj = buf;              /* padded rows */
    double *vj = buf + P;
    double *vjp = buf + 2 * P;
    double *fx = buf + 3 * P;      /* fx[i+1] = flux at (i+1/2); fx[0] = fx[-1] */
    double *gx = buf + 4 * P;      /* gx[i] at corner (i, j), gx[nx] = gx[0] */
    double *fylo = buf + 5 * P, *fyhi = buf + 6 * P;
    double *gylo = buf + 7 * P, *gyhi = buf + 8 * P;
    const double ih = 1.0 / h, idt = 1.0 / dt, hnu = 0.5 * nu / (h * h);
    double umax = 0.0, vmax = 0.0, bad = 0.0;
    int i, j;

    /* prologue: u-flux in y at corner row 0, v-flux in y at centre row -1 */
    {
        const double *um2 = u + (size_t)((ny - 2 + ny) % ny) * nx, *um1 = u + (size_t)(ny - 1) * nx;
        const double *u0 = u, *u1 = u + (size_t)(1 % ny) * nx;
        const double *vm2 = v + (size_t)((ny - 2 + ny) % ny) * nx, *vm1 = v + (size_t)(ny - 1) * nx;
        const double *v0 = v, *v1 = v + (size_t)(1 % ny) * nx;
        pad_row(vj, v0, nx);
        for (i = 0; i < nx; i++) {
            double b = 0.5 * (vj[i + 1] + vj[i + 2]);
            fylo[i] = face(b, um2[i], um1[i], u0[i], u1[i], ck);
            b = 0.5 * (vm1[i] + v0[i]);
            gylo[i] = face(b, vm2[i], vm1[i], v0[i], v1[i], ck);
        }
    }
    for (j = 0; j < ny; j++) {
        const int jm = j > 0 ? j - 1 : ny - 1;
        const int jp = j < ny - 1 ? j + 1 : 0;
        const int jp2 = jp < ny - 1 ? jp + 1 : 0;
        const double *ur = u + (size_t)j * nx, *urm = u + (size_t)jm * nx;
        const double *urp = u + (size_t)jp * nx, *urp2 = u + (size_t)jp2 * nx;
        const double *vr = v + (size_t)j * nx, *vrm = v + (size_t)jm * nx;
        const double *vrp = v + (size_t)jp * nx, *vrp2 = v + (size_t)jp2 * nx;
        pad_row(uj, ur, nx);
        pad_row(vj, vr, nx);
        pad_row(vjp, vrp, nx);
        for (i = 0; i < nx; i++) {
            const int k = i + 2; /* padded index of i */
            /* u-flux in x at cell centre (i+1/2, j+1/2) */
            double a = 0.5 * (uj[k] + uj[k + 1]);
            fx[i + 1] = face(a, uj[k - 1], uj[k], uj[k + 1], uj[k + 2], ck);
            /* u-flux in y at corner (i, j+1) */
            double b = 0.5 * (vjp[k - 1] + vjp[k]);
            fyhi[i] = face(b, urm[i], ur[i], urp[i], urp2[i], ck);
            /* v-flux in x at corner (i, j) */
            a = 0.5 * (urm[i] + ur[i]);
            gx[i] = face(a, vj[k - 2], vj[k - 1], vj[k], vj[k + 1], ck);
            /* v-flux in y at cell centre (i+1/2, j+1/2) */
            b = 0.5 * (vr[i] + vrp[i]);
            gyhi[i] = face(b, vrm[i], vr[i], vrp[i], vrp2[i], ck);
        }
        fx[0] = fx[nx];
        gx[nx] = gx[0];
        double *rur = ru + (size_t)j * nx, *rvr = rv + (size_t)j * nx;
        double *nur = nun + (size_t)j * nx, *nvr = nvn + (size_t)j * nx;
        const double *nuor = nuo + (size_t)j * nx, *nvor = nvo + (size_t)j * nx;
        for (i = 0; i < nx; i++) {
            const int k = i + 2;
            double nlu = (fx[i + 1] - fx[i] + fyhi[i] - fylo[i]) * ih;
            double nlv = (gx[i + 1] - gx[i] + gyhi[i] - gylo[i]) * ih;
            double x = uj[k];
            double lap = uj[k - 1] + uj[k + 1] + urm[i] + urp[i] - 4.0 * x;
            rur[i] = x * idt + hnu * lap - (c_new * nlu + c_old * nuor[i]);
            nur[i] = nlu;
            umax = fmax(umax, fabs(x));
            bad += 0.0 * x;
            x = vj[k];
            lap = vj[k - 1] + vj[k + 1] + vrm[i] + vrp[i] - 4.0 * x;
            rvr[i] = x * idt + hnu * lap - (c_new * nlv + c_old * nvor[i]);
            nvr[i] = nlv;
            vmax = fmax(vmax, fabs(x));
            bad += 0.0 * x;
        }
        if (has_force) {
            double *fur = fu + (size_t)j * nx, *fvr = fv + (size_t)j * nx;
            for (i = 0; i < nx; i++) {
                rur[i] += fur[i] * inv_rho;
                rvr[i] += fvr[i] * inv_rho;
            }
            if (zero_force) {
                memset(fur, 0, (size_t)nx * sizeof(double));
                memset(fvr, 0, (size_t)nx * sizeof(double));
            }
        }
        double *t = fylo; fylo = fyhi; fyhi = t;
        t = gylo; gylo = gyhi; gyhi = t;
    }
    *umax_out = umax;
    *vmax_out = vmax;
    *finite_out = (bad == 0.0);
}

/* In place on the rfft2 coefficients (interleaved re, im; shape (ny, nk)):
 * u_hat <- P[R_hat / (1/dt - (nu/2) L)], the Crank-Nicolson Helmholtz solve followed by the
 * exact MAC projection. ax (nk complex), ay (ny complex): symbols (exp(i k h) - 1)/h. */
void fluid_spectral_solve(int ny, int nk, double *restrict uh, double *restrict vh,
                          const double *restrict ax, const double *restrict ay,
                          double idt, double hnu)
{
    int j, k;
    for (j = 0; j < ny; j++) {
        const double br = ay[2 * j], bi = ay[2 * j + 1];
        const double ly = br * br + bi * bi;
        double *ur = uh + (size_t)2 * j * nk, *vr = vh + (size_t)2 * j * nk;
        for (k = 0; k < nk; k++) {
            const double ar = ax[2 * k], ai = ax[2 * k + 1];
            const double l = ar * ar + ai * ai + ly; /* -L >= 0 */
            const double s = 1.0 / (idt + hnu * l);
            const double il = l > 0.0 ? 1.0 / l : 0.0;
            const double xr = ur[2 * k], xi = ur[2 * k + 1];
            const double yr = vr[2 * k], yi = vr[2 * k + 1];
            /* d = a x + b y ; phi = -d s / l ; new = s x + conj(a) phi */
            const double dr = ar * xr - ai * xi + br * yr - bi * yi;
            const double di = ar * xi + ai * xr + br * yi + bi * yr;
            const double pr = -dr * s * il, pi = -di * s * il;
            ur[2 * k] = s * xr + ar * pr + ai * pi;
            ur[2 * k + 1] = s * xi + ar * pi - ai * pr;
            vr[2 * k] = s * yr + br * pr + bi * pi;
            vr[2 * k + 1] = s * yi + br * pi - bi * pr;
        }
    }
}
