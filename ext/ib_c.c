/* The weights of the regularised delta for many points at once (wrapped by ext/ib.pyx).
 *
 * ib_stencil(n, X, stride, x0, inv_h, kind, m, i0, w): for each point k, its position in grid
 * units relative to the field origin is s = (X[k * stride] - x0) * inv_h; writes the first cell
 * of its stencil, wrapped into [0, m), to i0[k], and the W weights phi(s - (i0 + a)) to
 * w[4 k + a] (W = 4, or 3 for kind 2; w[4 k + 3] = 0 then). Peskin's 4-point kernel (2002,
 * Eq. 6.27) shares one square root among its four weights. Written as one branch-free loop per
 * kernel, the loop vectorises (the square roots four at a time); the weights can differ from a
 * scalar evaluation in the last bit (fused multiply-adds).
 *
 * Non-finite positions give an index of 0 and meaningless weights (never an index outside
 * the grid): the callers detect non-finite input or results themselves.
 *
 * Kind codes: 0 = 'peskin4', 1 = 'cosine4', 2 = 'peskin3'.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "simd_dispatch.h"

/* floor(x) - shift wrapped into [0, m) as an index: the wrap in floating point (exact for
 * |x| < 2^52; beyond, r is still a whole number), then anything outside [0, m), NaN included,
 * becomes 0, so that no value can index outside. The conversion goes through the bits of
 * r + 2^52 (whose low bits are r for 0 <= r < 2^52): AVX2 has no double-to-int64 conversion,
 * and this keeps the loop vectorised. */
static inline __attribute__((always_inline)) int64_t wrap_index(double f, double m)
{
    double r = f - m * floor(f / m);
    r = (r >= 0.0 && r < m) ? r : 0.0;
    const double t = r + 0x1p52;
    int64_t b;
    memcpy(&b, &t, sizeof b);
    return b - INT64_C(0x4330000000000000);
}

static inline __attribute__((always_inline)) void stencil_body(ptrdiff_t n, const double *restrict X, ptrdiff_t stride,
                                                               double x0, double inv_h, int kind, int64_t m,
                                                               int64_t *restrict i0, double *restrict w)
{
    const double md = (double)m;
    if (kind == 0) {
        for (ptrdiff_t k = 0; k < n; k++) {
            const double x = (X[k * stride] - x0) * inv_h;
            const double f = floor(x);
            const double r = x - f; /* in [0, 1): distances to cells f-1..f+2 are 1+r, r, 1-r, 2-r */
            const double q = sqrt(1.0 + 4.0 * r - 4.0 * r * r);
            w[4 * k + 0] = (3.0 - 2.0 * r - q) * 0.125;
            w[4 * k + 1] = (3.0 - 2.0 * r + q) * 0.125;
            w[4 * k + 2] = (1.0 + 2.0 * r + q) * 0.125;
            w[4 * k + 3] = (1.0 + 2.0 * r - q) * 0.125;
            i0[k] = wrap_index(f - 1.0, md);
        }
    } else if (kind == 1) {
        for (ptrdiff_t k = 0; k < n; k++) {
            const double x = (X[k * stride] - x0) * inv_h;
            const double f = floor(x);
            const double r = x - f;
            const double c = cos(0.5 * M_PI * r), sn = sin(0.5 * M_PI * r);
            w[4 * k + 0] = (1.0 - sn) * 0.25;
            w[4 * k + 1] = (1.0 + c) * 0.25;
            w[4 * k + 2] = (1.0 + sn) * 0.25;
            w[4 * k + 3] = (1.0 - c) * 0.25;
            i0[k] = wrap_index(f - 1.0, md);
        }
    } else {
        for (ptrdiff_t k = 0; k < n; k++) {
            const double x = (X[k * stride] - x0) * inv_h;
            const double f = floor(x - 0.5);
            const double r = x - f; /* in [0.5, 1.5): distances to cells f, f+1, f+2 are r, r-1, r-2 */
            const double q = r - 1.0;
            const double a = 2.0 - r;
            w[4 * k + 1] = (1.0 + sqrt(1.0 - 3.0 * q * q)) / 3.0;
            w[4 * k + 0] = (5.0 - 3.0 * r - sqrt(-2.0 + 6.0 * r - 3.0 * r * r)) / 6.0;
            w[4 * k + 2] = (5.0 - 3.0 * a - sqrt(-2.0 + 6.0 * a - 3.0 * a * a)) / 6.0;
            w[4 * k + 3] = 0.0;
            i0[k] = wrap_index(f, md);
        }
    }
}

#define ST_ARGS ptrdiff_t n, const double *restrict X, ptrdiff_t stride, double x0, double inv_h, int kind, \
    int64_t m, int64_t *restrict i0, double *restrict w
#define ST_CALL n, X, stride, x0, inv_h, kind, m, i0, w

__attribute__((noinline)) static void stencil_default(ST_ARGS) { stencil_body(ST_CALL); }
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static void stencil_avx2(ST_ARGS) { stencil_body(ST_CALL); }
#endif

void ib_stencil(ST_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx2_fma()) {
        stencil_avx2(ST_CALL);
        return;
    }
#endif
    stencil_default(ST_CALL);
}

/* Interpolation and spreading from the stencils of ib_stencil (ext/ib.pyx documents the
 * layout): per point n, first cells ix[n], iy[n] (wrapped into the grid) and W weights
 * wx[4 n + a], wy[4 n + b].
 *
 * ib_interp: out[n * os] = Σ_b wy[b] Σ_a f[iy + b, ix + a] wx[a] (indices wrapped), and with
 * f1 ≠ NULL the mean of that and the same sum over f1, (a + b)/2.
 * ib_spread: f[iy + b, ix + a] += F[n * fs] · scale · wy[b] · wx[a].
 *
 * With AVX2 and the 4-point kernels, a point whose four columns do not wrap reads (adds to)
 * each of its four rows as one vector: interpolation as Σ_a wx[a] (Σ_b wy[b] f[b, a]),
 * spreading with the contributions of consecutive points with the same first cells summed in
 * registers before they are added to the grid (neighbouring nodes of a body usually share
 * their cells). Both round differently from the scalar loops, which the other points (and the
 * 3-point kernel) use; each point's value does not depend on the others', so interpolating two
 * fields and averaging gives the same numbers as ib_interp with f1. */
static inline __attribute__((always_inline)) const double *grid_row(const double *f, ptrdiff_t nx, ptrdiff_t ny,
                                                                   int64_t j0, int b)
{
    ptrdiff_t j = (ptrdiff_t)j0 + b;
    if (j >= ny)
        j -= ny;
    return f + j * nx;
}

static inline __attribute__((always_inline)) double interp_point_scalar(const double *f, ptrdiff_t nx, ptrdiff_t ny,
                                                                       int64_t i0, int64_t j0, const double *wx,
                                                                       const double *wy, int W)
{
    ptrdiff_t ii[4];
    for (int a = 0; a < W; a++) {
        ii[a] = (ptrdiff_t)i0 + a;
        if (ii[a] >= nx)
            ii[a] -= nx;
    }
    double acc = 0.0;
    for (int b = 0; b < W; b++) {
        const double *r = grid_row(f, nx, ny, j0, b);
        double row = 0.0;
        for (int a = 0; a < W; a++)
            row = row + r[ii[a]] * wx[a];
        acc = acc + row * wy[b];
    }
    return acc;
}

static inline __attribute__((always_inline)) void spread_point_scalar(double *f, ptrdiff_t nx, ptrdiff_t ny, int64_t i0,
                                                                     int64_t j0, const double *wx, const double *wy,
                                                                     double F, int W)
{
    ptrdiff_t ii[4];
    for (int a = 0; a < W; a++) {
        ii[a] = (ptrdiff_t)i0 + a;
        if (ii[a] >= nx)
            ii[a] -= nx;
    }
    for (int b = 0; b < W; b++) {
        double *r = (double *)grid_row(f, nx, ny, j0, b);
        const double fb = F * wy[b];
        for (int a = 0; a < W; a++)
            r[ii[a]] += fb * wx[a];
    }
}

#define INTERP_ARGS ptrdiff_t N, const int64_t *restrict ix, const int64_t *restrict iy, \
    const double *restrict wx, const double *restrict wy, const double *f0, const double *f1, ptrdiff_t ny, \
    ptrdiff_t nx, int W, double *restrict out, ptrdiff_t os
#define INTERP_CALL N, ix, iy, wx, wy, f0, f1, ny, nx, W, out, os
#define SPREAD_ARGS ptrdiff_t N, const int64_t *restrict ix, const int64_t *restrict iy, \
    const double *restrict wx, const double *restrict wy, const double *restrict F, ptrdiff_t fs, double scale, \
    double *f, ptrdiff_t ny, ptrdiff_t nx, int W
#define SPREAD_CALL N, ix, iy, wx, wy, F, fs, scale, f, ny, nx, W

__attribute__((noinline)) static void interp_default(INTERP_ARGS)
{
    for (ptrdiff_t n = 0; n < N; n++) {
        double a = interp_point_scalar(f0, nx, ny, ix[n], iy[n], wx + 4 * n, wy + 4 * n, W);
        if (f1)
            a = (a + interp_point_scalar(f1, nx, ny, ix[n], iy[n], wx + 4 * n, wy + 4 * n, W)) * 0.5;
        out[n * os] = a;
    }
}

__attribute__((noinline)) static void spread_default(SPREAD_ARGS)
{
    for (ptrdiff_t n = 0; n < N; n++)
        spread_point_scalar(f, nx, ny, ix[n], iy[n], wx + 4 * n, wy + 4 * n, F[n * fs] * scale, W);
}

#if DISPATCH_AVX2
#include <immintrin.h>

static inline __attribute__((always_inline, AVX2_TARGET)) double interp_point_avx2(const double *f, ptrdiff_t nx,
                                                                                  ptrdiff_t ny, int64_t i0, int64_t j0,
                                                                                  const double *wx, const double *wy)
{
    const double *r0 = grid_row(f, nx, ny, j0, 0) + i0, *r1 = grid_row(f, nx, ny, j0, 1) + i0;
    const double *r2 = grid_row(f, nx, ny, j0, 2) + i0, *r3 = grid_row(f, nx, ny, j0, 3) + i0;
    __m256d acc = _mm256_mul_pd(_mm256_loadu_pd(r0), _mm256_broadcast_sd(wy));
    acc = _mm256_fmadd_pd(_mm256_loadu_pd(r1), _mm256_broadcast_sd(wy + 1), acc);
    acc = _mm256_fmadd_pd(_mm256_loadu_pd(r2), _mm256_broadcast_sd(wy + 2), acc);
    acc = _mm256_fmadd_pd(_mm256_loadu_pd(r3), _mm256_broadcast_sd(wy + 3), acc);
    acc = _mm256_mul_pd(acc, _mm256_loadu_pd(wx));
    __m128d s = _mm_add_pd(_mm256_castpd256_pd128(acc), _mm256_extractf128_pd(acc, 1));
    s = _mm_add_sd(s, _mm_unpackhi_pd(s, s));
    return _mm_cvtsd_f64(s);
}

__attribute__((AVX2_TARGET, noinline)) static void interp_avx2(INTERP_ARGS)
{
    for (ptrdiff_t n = 0; n < N; n++) {
        const int64_t i0 = ix[n], j0 = iy[n];
        const double *px = wx + 4 * n, *py = wy + 4 * n;
        double a;
        if (i0 + 4 <= nx) {
            a = interp_point_avx2(f0, nx, ny, i0, j0, px, py);
            if (f1)
                a = (a + interp_point_avx2(f1, nx, ny, i0, j0, px, py)) * 0.5;
        } else {
            a = interp_point_scalar(f0, nx, ny, i0, j0, px, py, 4);
            if (f1)
                a = (a + interp_point_scalar(f1, nx, ny, i0, j0, px, py, 4)) * 0.5;
        }
        out[n * os] = a;
    }
}

__attribute__((AVX2_TARGET, noinline)) static void spread_avx2(SPREAD_ARGS)
{
    ptrdiff_t n = 0;
    while (n < N) {
        const int64_t i0 = ix[n], j0 = iy[n];
        if (i0 + 4 > nx) {
            spread_point_scalar(f, nx, ny, i0, j0, wx + 4 * n, wy + 4 * n, F[n * fs] * scale, 4);
            n++;
            continue;
        }
        /* the run of points n..m-1 with these first cells: their 4 × 4 contributions summed */
        __m256d t0 = _mm256_setzero_pd(), t1 = t0, t2 = t0, t3 = t0;
        ptrdiff_t m = n;
        do {
            const __m256d x = _mm256_mul_pd(_mm256_set1_pd(F[m * fs] * scale), _mm256_loadu_pd(wx + 4 * m));
            const double *py = wy + 4 * m;
            t0 = _mm256_fmadd_pd(x, _mm256_broadcast_sd(py), t0);
            t1 = _mm256_fmadd_pd(x, _mm256_broadcast_sd(py + 1), t1);
            t2 = _mm256_fmadd_pd(x, _mm256_broadcast_sd(py + 2), t2);
            t3 = _mm256_fmadd_pd(x, _mm256_broadcast_sd(py + 3), t3);
            m++;
        } while (m < N && ix[m] == i0 && iy[m] == j0);
        double *r0 = (double *)grid_row(f, nx, ny, j0, 0) + i0, *r1 = (double *)grid_row(f, nx, ny, j0, 1) + i0;
        double *r2 = (double *)grid_row(f, nx, ny, j0, 2) + i0, *r3 = (double *)grid_row(f, nx, ny, j0, 3) + i0;
        _mm256_storeu_pd(r0, _mm256_add_pd(_mm256_loadu_pd(r0), t0));
        _mm256_storeu_pd(r1, _mm256_add_pd(_mm256_loadu_pd(r1), t1));
        _mm256_storeu_pd(r2, _mm256_add_pd(_mm256_loadu_pd(r2), t2));
        _mm256_storeu_pd(r3, _mm256_add_pd(_mm256_loadu_pd(r3), t3));
        n = m;
    }
}
#endif

void ib_interp(INTERP_ARGS)
{
#if DISPATCH_AVX2
    if (W == 4 && have_avx2_fma()) {
        interp_avx2(INTERP_CALL);
        return;
    }
#endif
    interp_default(INTERP_CALL);
}

void ib_spread(SPREAD_ARGS)
{
#if DISPATCH_AVX2
    if (W == 4 && have_avx2_fma()) {
        spread_avx2(SPREAD_CALL);
        return;
    }
#endif
    spread_default(SPREAD_CALL);
}

/* o[k] = x[k] + c u[k] for k < n (o may be x or u); returns 1 if every o[k] is finite. The
 * test is on the exponent bits (all ones for inf and NaN), an integer OR that vectorises. */
static inline __attribute__((always_inline)) int axpy_finite_body(ptrdiff_t n, const double *x, const double *u,
                                                                 double c, double *o)
{
    const uint64_t E = UINT64_C(0x7ff0000000000000);
    uint64_t bad = 0;
    for (ptrdiff_t k = 0; k < n; k++) {
        const double y = x[k] + c * u[k];
        o[k] = y;
        uint64_t b;
        memcpy(&b, &y, sizeof b);
        bad |= (uint64_t)((b & E) == E);
    }
    return bad == 0;
}

__attribute__((noinline)) static int axpy_default(ptrdiff_t n, const double *x, const double *u, double c, double *o)
{
    return axpy_finite_body(n, x, u, c, o);
}
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static int axpy_avx2(ptrdiff_t n, const double *x, const double *u, double c,
                                                            double *o)
{
    return axpy_finite_body(n, x, u, c, o);
}
#endif

int ib_axpy_finite(ptrdiff_t n, const double *x, const double *u, double c, double *o)
{
#if DISPATCH_AVX2
    if (have_avx2_fma())
        return axpy_avx2(n, x, u, c, o);
#endif
    return axpy_default(n, x, u, c, o);
}

/* 1 if every x[k], k < n, is finite (the exponent test of ib_axpy_finite) */
static inline __attribute__((always_inline)) int all_finite_body(ptrdiff_t n, const double *x)
{
    const uint64_t E = UINT64_C(0x7ff0000000000000);
    uint64_t bad = 0;
    for (ptrdiff_t k = 0; k < n; k++) {
        uint64_t b;
        memcpy(&b, x + k, sizeof b);
        bad |= (uint64_t)((b & E) == E);
    }
    return bad == 0;
}

__attribute__((noinline)) static int all_finite_default(ptrdiff_t n, const double *x) { return all_finite_body(n, x); }
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static int all_finite_avx2(ptrdiff_t n, const double *x)
{
    return all_finite_body(n, x);
}
#endif

int ib_all_finite(ptrdiff_t n, const double *x)
{
#if DISPATCH_AVX2
    if (have_avx2_fma())
        return all_finite_avx2(n, x);
#endif
    return all_finite_default(n, x);
}
