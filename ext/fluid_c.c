/* C kernels of the fluid step (wrapped by ext/fluid.pyx; the NumPy reference is
 * lampreyib/fluid.py). Periodic MAC grid, arrays (ny, nx) row-major, indexed [j, i]:
 * u[j, i] at (i h, (j+1/2) h), v[j, i] at ((i+1/2) h, j h).
 *
 * fluid_explicit_rhs: advection N = div(u u) in conservative flux form with kappa-scheme face
 * values (nuh, nvh: N of the previous step in, this step's N out),
 * r = u/dt + (nu/2) L u - (c_new N + c_old N_old) + f/rho, in one pass, one loop per row
 * (row_fused). The periodic edge columns read small copied windows, so that the inner loops
 * have no branches (and vectorise).
 *
 * fluid_spectral_solve_cached: the Crank-Nicolson Helmholtz solve and the exact projection in
 * Fourier space, with the real factors precomputed per dt.
 */
#include <math.h>
#include <string.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include "fluid_c.h"

#include "simd_dispatch.h"

/* The kappa-scheme flux a q_face through a face with velocity a, between q0 and q1 (qm, q2 the
 * next values upwind on either side): a (q0 + q1)/2 - ck a D, with D the upwind second
 * difference (qm - 2 q0 + q1 for a > 0, q0 - 2 q1 + q2 otherwise). Written with one select
 * instead of max(a, 0) and min(a, 0) (the same value, ~40% fewer operations; a = 0 gives 0
 * either way). */
static inline __attribute__((always_inline)) double face(double a, double qm, double q0, double q1, double q2, double ck)
{
    double c = 0.5 * (q0 + q1);
    double cl = qm - 2.0 * q0 + q1;
    double cr = q0 - 2.0 * q1 + q2;
    double d = a > 0.0 ? cl : cr;
    return a * (c - ck * d);
}

/* dst[0..nx+3] = src[nx-2], src[nx-1], src[0..nx-1], src[0], src[1] : index i -> dst[i+2] */
static inline __attribute__((always_inline)) void pad_row(double *restrict dst, const double *restrict src, int nx)
{
    dst[0] = src[nx - 2];
    dst[1] = src[nx - 1];
    memcpy(dst + 2, src, (size_t)nx * sizeof(double));
    dst[nx + 2] = src[0];
    dst[nx + 3] = src[1];
}

/* w[k] = src[(i0 − 2 + k) mod n], k = 0..7: the periodic neighbourhood of columns i0, i0+1
 * (index i -> w[i - i0 + 2]) */
static inline __attribute__((always_inline)) void window(double *restrict w, const double *restrict src, ptrdiff_t n,
                                                         ptrdiff_t i0)
{
    for (ptrdiff_t k = 0; k < 8; k++) {
        ptrdiff_t i = (i0 - 2 + k) % n;
        w[k] = src[i < 0 ? i + n : i];
    }
}

/* max(m, bits of |q|): the IEEE-754 bit patterns of non-negative doubles order like the
 * numbers, and NaN/inf patterns lie above every finite one, so one integer max (which
 * vectorises, unlike a floating max that must honour NaN) gives max|q| and the finite test. */
static inline __attribute__((always_inline)) int64_t absmax_bits(const double *q, int64_t m)
{
    int64_t b;
    memcpy(&b, q, sizeof b);
    b &= INT64_MAX;
    return b > m ? b : m;
}

/* Row j in one loop: the fluxes through both x-faces of each u and v point are computed
 * there (each x-face twice, by its two neighbours) rather than stored and read back, and the
 * y-fluxes through the upper faces are stored for the next row (FYH, GYH) while the lower
 * ones come from the previous row (FYL, GYL). The loop is limited by loads, not arithmetic:
 * this order needs ~24 loads and 6 stores per point against ~38 and 8 for fluxes first and
 * differences second, for ~20% more arithmetic. U, V, VP, URM: rows j (u, v), j+1 (v), j-1
 * (u), readable at columns i-2..i+2; the rest at column i. Also max|u|, max|v| of the row. */
static inline __attribute__((always_inline)) void row_fused(ptrdiff_t nx, const double *restrict U, const double *restrict V,
                    const double *restrict VP, const double *restrict URM, const double *restrict urp,
                    const double *restrict urp2, const double *restrict vrm, const double *restrict vrp,
                    const double *restrict vrp2, const double *restrict FYL, const double *restrict GYL,
                    double *restrict FYH, double *restrict GYH, double *restrict nuhr, double *restrict nvhr,
                    double ih, double idt, double hnu, double c_new, double c_old, double ck,
                    double *restrict rur, double *restrict rvr, int64_t *umax, int64_t *vmax)
{
    int64_t mu = *umax, mv = *vmax;
    for (ptrdiff_t i = 0; i < nx; i++) {
        const double um2 = U[i - 2], um1 = U[i - 1], u0 = U[i], u1 = U[i + 1], u2 = U[i + 2];
        const double vm2 = V[i - 2], vm1 = V[i - 1], v0 = V[i], v1 = V[i + 1], v2 = V[i + 2];
        const double w0 = URM[i], w1 = URM[i + 1];
        /* u: x-faces at cell centres i-1/2, i+1/2; y-face at the corner (i, j+1) */
        const double fxl = face(0.5 * (um1 + u0), um2, um1, u0, u1, ck);
        const double fxr = face(0.5 * (u0 + u1), um1, u0, u1, u2, ck);
        const double fyh = face(0.5 * (VP[i - 1] + VP[i]), w0, u0, urp[i], urp2[i], ck);
        /* v: x-faces at the corners (i, j), (i+1, j); y-face at the cell centre (i, j+1/2) */
        const double gx0 = face(0.5 * (w0 + u0), vm2, vm1, v0, v1, ck);
        const double gx1 = face(0.5 * (w1 + u1), vm1, v0, v1, v2, ck);
        const double gyh = face(0.5 * (v0 + vrp[i]), vrm[i], v0, vrp[i], vrp2[i], ck);
        FYH[i] = fyh;
        GYH[i] = gyh;
        const double nlu = (fxr - fxl + fyh - FYL[i]) * ih;
        const double nlv = (gx1 - gx0 + gyh - GYL[i]) * ih;
        double lap = um1 + u1 + w0 + urp[i] - 4.0 * u0;
        rur[i] = u0 * idt + hnu * lap - (c_new * nlu + c_old * nuhr[i]);
        nuhr[i] = nlu;
        lap = vm1 + v1 + vrm[i] + vrp[i] - 4.0 * v0;
        rvr[i] = v0 * idt + hnu * lap - (c_new * nlv + c_old * nvhr[i]);
        nvhr[i] = nlv;
        mu = absmax_bits(U + i, mu);
        mv = absmax_bits(V + i, mv);
    }
    *umax = mu;
    *vmax = mv;
}

static inline __attribute__((always_inline)) void explicit_rhs_body(int ny, int nx,
                        const double *restrict u, const double *restrict v,
                        double *nuh, double *nvh,
                        double *restrict fu, double *restrict fv,
                        double *restrict ru, double *restrict rv,
                        double *restrict buf,
                        double h, double dt, double nu, double inv_rho,
                        double c_new, double c_old, double ck, int has_force, int zero_force,
                        double *umax_out, double *vmax_out, int *finite_out)
{
    const int P = nx + 4;
    double *uj = buf;              /* the prologue's padded row; the edge columns' windows */
    double *vj = buf + P;
    double *vjp = buf + 2 * P;
    double *umw = buf + 3 * P;     /* the periodic window of row j-1 of u */
    double *fylo = buf + 5 * P, *fyhi = buf + 6 * P;
    double *gylo = buf + 7 * P, *gyhi = buf + 8 * P;
    const double ih = 1.0 / h, idt = 1.0 / dt, hnu = 0.5 * nu / (h * h);
    int64_t umax = 0, vmax = 0;
    ptrdiff_t i;
    int j;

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
        double *rur = ru + (size_t)j * nx, *rvr = rv + (size_t)j * nx;
        double *nuhr = nuh + (size_t)j * nx, *nvhr = nvh + (size_t)j * nx;
        /* three column ranges: [2, nx-2) straight from the rows (the stencils reach two columns
         * each way), and the two edge pairs from small periodic windows (copying whole padded
         * rows instead cost ~10% of the pass) */
        for (int part = 0; part < 3; part++) {
            const ptrdiff_t i0 = part == 0 ? 2 : (part == 1 ? 0 : nx - 2);
            const ptrdiff_t n = part == 0 ? nx - 4 : 2;
            if (n <= 0)
                continue;
            const double *U, *V, *VP, *URM;
            if (part == 0) {
                U = ur + i0;
                V = vr + i0;
                VP = vrp + i0;
                URM = urm + i0;
            } else {
                window(uj, ur, nx, i0);
                window(vj, vr, nx, i0);
                window(vjp, vrp, nx, i0);
                window(umw, urm, nx, i0);
                U = uj + 2;
                V = vj + 2;
                VP = vjp + 2;
                URM = umw + 2;
            }
            row_fused(n, U, V, VP, URM, urp + i0, urp2 + i0, vrm + i0, vrp + i0, vrp2 + i0, fylo + i0,
                      gylo + i0, fyhi + i0, gyhi + i0, nuhr + i0, nvhr + i0, ih, idt, hnu, c_new, c_old, ck,
                      rur + i0, rvr + i0, &umax, &vmax);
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
    {
        const int64_t inf_bits = INT64_C(0x7ff0000000000000);
        memcpy(umax_out, &umax, sizeof umax);
        memcpy(vmax_out, &vmax, sizeof vmax);
        *finite_out = umax < inf_bits && vmax < inf_bits;
    }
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
            const double il = 1.0 / (l + (l == 0.0 ? 1.0 : 0.0)); /* l = 0 only at k = 0, where d = 0 */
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

#define RHS_ARGS int ny, int nx, const double *restrict u, const double *restrict v, \
    double *nuh, double *nvh, double *restrict fu, double *restrict fv, double *restrict ru, \
    double *restrict rv, double *restrict buf, double h, double dt, double nu, double inv_rho, \
    double c_new, double c_old, double ck, int has_force, int zero_force, double *umax_out, \
    double *vmax_out, int *finite_out
#define RHS_CALL ny, nx, u, v, nuh, nvh, fu, fv, ru, rv, buf, h, dt, nu, inv_rho, c_new, c_old, ck, \
    has_force, zero_force, umax_out, vmax_out, finite_out


__attribute__((noinline)) static void explicit_rhs_default(RHS_ARGS) { explicit_rhs_body(RHS_CALL); }

#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static void explicit_rhs_avx2(RHS_ARGS) { explicit_rhs_body(RHS_CALL); }
__attribute__((AVX512_TARGET, noinline)) static void explicit_rhs_avx512(RHS_ARGS) { explicit_rhs_body(RHS_CALL); }
#endif

void fluid_explicit_rhs(RHS_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx512()) {
        explicit_rhs_avx512(RHS_CALL);
        return;
    }
    if (have_avx2_fma()) {
        explicit_rhs_avx2(RHS_CALL);
        return;
    }
#endif
    explicit_rhs_default(RHS_CALL);
}

/* The same solve with the real factors precomputed for one dt:
 * S[j, k] = 1 / (1/dt + (nu/2) l), Q[j, k] = S / l (0 at l = 0), l = |ax_k|^2 + |ay_j|^2. */
void fluid_spectral_factors(int ny, int nk, const double *restrict ax, const double *restrict ay,
                            double idt, double hnu, double *restrict S, double *restrict Q)
{
    for (int j = 0; j < ny; j++) {
        const double ly = ay[2 * j] * ay[2 * j] + ay[2 * j + 1] * ay[2 * j + 1];
        for (int k = 0; k < nk; k++) {
            const double l = ax[2 * k] * ax[2 * k] + ax[2 * k + 1] * ax[2 * k + 1] + ly;
            const double sv = 1.0 / (idt + hnu * l);
            S[(size_t)j * nk + k] = sv;
            Q[(size_t)j * nk + k] = l > 0.0 ? sv / l : 0.0;
        }
    }
}

/* The solve and projection as one Hermitian 2x2 matrix per wavenumber: with a = ax_k, b = ay_j,
 * s = S[j, k], q = Q[j, k], new = s x - q conj(a) (a x + b y) (and the same for y) is
 *   x' = (s - q|a|^2) x + m y,   y' = conj(m) x + (s - q|b|^2) y,   m = -q conj(a) b.
 * Two wavenumbers at a time on the interleaved (re, im) data, with GCC/Clang vector types: the
 * real factors are duplicated into both lanes of their number and the imaginary parts act
 * through a swap of re and im, so nothing is de-interleaved (measured ~2x faster than the
 * scalar loop, which the compiler vectorised with permutes). tab: 5 * 2nk scratch. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi" /* the helpers below are always inlined: no v4d crosses a call */
#endif
typedef double v4d __attribute__((vector_size(32)));
typedef double v2d __attribute__((vector_size(16)));

static inline __attribute__((always_inline)) v4d ld4(const double *p)
{
    v4d r;
    memcpy(&r, p, sizeof r);
    return r;
}

static inline __attribute__((always_inline)) void st4(double *p, v4d r) { memcpy(p, &r, sizeof r); }

static inline __attribute__((always_inline)) v4d dup2(const double *p)
{
    v2d r;
    memcpy(&r, p, sizeof r);
    return __builtin_shufflevector(r, r, 0, 0, 1, 1);
}

static inline __attribute__((always_inline)) void spectral_cached_body(
    int ny, int nk, double *restrict uh, double *restrict vh, const double *restrict ax,
    const double *restrict ay, const double *restrict S, const double *restrict Q, double *restrict tab)
{
    const int n2 = 2 * nk;
    /* tab = NULL (no memory for it): every wavenumber by the scalar loop */
    const int kv = tab ? nk & ~1 : 0;
    double *restrict tar = tab, *restrict tai = tab + n2, *restrict tars = tab + 2 * n2;
    double *restrict tais = tab + 3 * n2, *restrict tla = tab + 4 * n2;
    for (int k = 0; k < kv; k++) {
        const double ar = ax[2 * k], ai = ax[2 * k + 1];
        tar[2 * k] = tar[2 * k + 1] = ar;
        tai[2 * k] = tai[2 * k + 1] = ai;
        tars[2 * k] = -ar;
        tars[2 * k + 1] = ar;
        tais[2 * k] = -ai;
        tais[2 * k + 1] = ai;
        tla[2 * k] = tla[2 * k + 1] = ar * ar + ai * ai;
    }
    for (int j = 0; j < ny; j++) {
        const double br = ay[2 * j], bi = ay[2 * j + 1];
        const double lb = br * br + bi * bi;
        double *restrict ur = uh + (size_t)2 * j * nk, *restrict vr = vh + (size_t)2 * j * nk;
        const double *restrict Sr = S + (size_t)j * nk, *restrict Qr = Q + (size_t)j * nk;
        for (int k = 0; k < kv; k += 2) {
            const v4d s = dup2(Sr + k), q = dup2(Qr + k);
            const v4d X = ld4(ur + 2 * k), Y = ld4(vr + 2 * k);
            const v4d m11 = s - q * ld4(tla + 2 * k), m22 = s - q * lb;
            const v4d mr = -q * (ld4(tar + 2 * k) * br + ld4(tai + 2 * k) * bi);
            const v4d mis = -q * (ld4(tars + 2 * k) * bi - ld4(tais + 2 * k) * br);
            const v4d sX = __builtin_shufflevector(X, X, 1, 0, 3, 2);
            const v4d sY = __builtin_shufflevector(Y, Y, 1, 0, 3, 2);
            st4(ur + 2 * k, m11 * X + mr * Y + mis * sY);
            st4(vr + 2 * k, m22 * Y + mr * X - mis * sX);
        }
        for (int k = kv; k < nk; k++) {
            const double ar = ax[2 * k], ai = ax[2 * k + 1];
            const double s = Sr[k], q = Qr[k];
            const double m11 = s - q * (ar * ar + ai * ai), m22 = s - q * lb;
            const double mr = -q * (ar * br + ai * bi), mi = -q * (ar * bi - ai * br);
            const double xr = ur[2 * k], xi = ur[2 * k + 1];
            const double yr = vr[2 * k], yi = vr[2 * k + 1];
            ur[2 * k] = m11 * xr + mr * yr - mi * yi;
            ur[2 * k + 1] = m11 * xi + mr * yi + mi * yr;
            vr[2 * k] = m22 * yr + mr * xr + mi * xi;
            vr[2 * k + 1] = m22 * yi + mr * xi - mi * xr;
        }
    }
}

#define SP_ARGS int ny, int nk, double *restrict uh, double *restrict vh, const double *restrict ax, \
    const double *restrict ay, const double *restrict S, const double *restrict Q, double *restrict tab
#define SP_CALL ny, nk, uh, vh, ax, ay, S, Q, tab

__attribute__((noinline)) static void spectral_cached_default(SP_ARGS) { spectral_cached_body(SP_CALL); }
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static void spectral_cached_avx2(SP_ARGS)
{
    spectral_cached_body(SP_CALL);
}
__attribute__((AVX512_TARGET, noinline)) static void spectral_cached_avx512(SP_ARGS)
{
    spectral_cached_body(SP_CALL);
}
#endif

void fluid_spectral_solve_cached(int ny, int nk, double *restrict uh, double *restrict vh,
                                 const double *restrict ax, const double *restrict ay,
                                 const double *restrict S, const double *restrict Q)
{
    double *tab = malloc((size_t)10 * nk * sizeof(double));
#if DISPATCH_AVX2
    if (have_avx512())
        spectral_cached_avx512(SP_CALL);
    else if (have_avx2_fma())
        spectral_cached_avx2(SP_CALL);
    else
#endif
        spectral_cached_default(SP_CALL);
    free(tab);
}
