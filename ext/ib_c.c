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

#include "simd_dispatch.h"

/* floor(x) - shift wrapped into [0, m) as an index: the wrap in floating point (exact for
 * |x| < 2^52), then a clamp so that a NaN or an out-of-range value can never index outside. */
static inline __attribute__((always_inline)) int64_t wrap_index(double f, double m)
{
    double r = f - m * floor(f / m);
    int64_t i = (int64_t)r;
    return (i >= 0 && (double)i < m) ? i : 0;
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
