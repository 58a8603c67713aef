/* The link forces in blocks (wrapped by ext/links.pyx, link_forces).
 *
 * links_forces ADDs to out (N, 2) the force of every link m: with d = X_b − X_a, L = |d|,
 * t = K (L − R)⁺ + T (the ⁺ only for tension-only links, kind 1; T optional), +t d/L on node a
 * and −t d/L on node b (0 for a link of zero length). Links go in blocks: the differences
 * gathered first, then the lengths and factors t/L in one loop that vectorises (the square
 * roots and divisions four at a time, which is where a link-by-link loop spends its time), then
 * the forces added to the nodes in link order. */
#include <math.h>
#include <stddef.h>

#include "simd_dispatch.h"

enum { LINK_BLOCK = 128 };

/* The differences d = X_b − X_a of a block's n links (ia, ib: the block's node indices). */
static inline __attribute__((always_inline)) void gather_block(ptrdiff_t n, const double *restrict X,
                                                               const ptrdiff_t *restrict ia,
                                                               const ptrdiff_t *restrict ib, double *restrict dx,
                                                               double *restrict dy)
{
    for (ptrdiff_t k = 0; k < n; k++) {
        const ptrdiff_t a = ia[k], b = ib[k];
        dx[k] = X[2 * b] - X[2 * a];
        dy[k] = X[2 * b + 1] - X[2 * a + 1];
    }
}

static inline __attribute__((always_inline)) void links_body(ptrdiff_t M, const double *restrict X,
                                                             const ptrdiff_t *restrict ia, const ptrdiff_t *restrict ib,
                                                             const double *restrict K, const double *restrict R,
                                                             const int *restrict kind, const double *restrict T,
                                                             double *restrict out)
{
    double dx[LINK_BLOCK], dy[LINK_BLOCK], c[LINK_BLOCK];
    for (ptrdiff_t m0 = 0; m0 < M; m0 += LINK_BLOCK) {
        const ptrdiff_t n = M - m0 < LINK_BLOCK ? M - m0 : LINK_BLOCK;
        gather_block(n, X, ia + m0, ib + m0, dx, dy);
        const double *Kb = K + m0, *Rb = R + m0;
        const int *kb = kind + m0;
        if (T) {
            const double *Tb = T + m0;
            for (ptrdiff_t k = 0; k < n; k++) {
                const double L = sqrt(dx[k] * dx[k] + dy[k] * dy[k]);
                double ext = L - Rb[k];
                ext = (kb[k] == 1 && ext < 0.0) ? 0.0 : ext;
                const double t = Kb[k] * ext + Tb[k];
                c[k] = L > 0.0 ? t / L : 0.0;
            }
        } else {
            for (ptrdiff_t k = 0; k < n; k++) {
                const double L = sqrt(dx[k] * dx[k] + dy[k] * dy[k]);
                double ext = L - Rb[k];
                ext = (kb[k] == 1 && ext < 0.0) ? 0.0 : ext;
                const double t = Kb[k] * ext;
                c[k] = L > 0.0 ? t / L : 0.0;
            }
        }
        for (ptrdiff_t k = 0; k < n; k++) {
            const ptrdiff_t a = ia[m0 + k], b = ib[m0 + k];
            const double fx = c[k] * dx[k], fy = c[k] * dy[k];
            out[2 * a] += fx;
            out[2 * a + 1] += fy;
            out[2 * b] -= fx;
            out[2 * b + 1] -= fy;
        }
    }
}

#define LINKS_ARGS ptrdiff_t M, const double *restrict X, const ptrdiff_t *restrict ia, const ptrdiff_t *restrict ib, \
    const double *restrict K, const double *restrict R, const int *restrict kind, const double *restrict T, \
    double *restrict out
#define LINKS_CALL M, X, ia, ib, K, R, kind, T, out

__attribute__((noinline)) static void links_default(LINKS_ARGS) { links_body(LINKS_CALL); }
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static void links_avx2(LINKS_ARGS) { links_body(LINKS_CALL); }
#endif

void links_forces(LINKS_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx2_fma()) {
        links_avx2(LINKS_CALL);
        return;
    }
#endif
    links_default(LINKS_CALL);
}

/* links_max_strain: the link k of largest |strain| s = (|X_b − X_a| − R)/R among those with R > 0,
 * written to *s_out (k = −1, s = 0 if none); a NaN strain counts as the largest (the first one
 * found); on ties the first link. The strains of a block are computed in one loop that
 * vectorises, then scanned. */
static inline __attribute__((always_inline)) ptrdiff_t max_strain_body(ptrdiff_t M, const double *restrict X,
                                                                       const ptrdiff_t *restrict ia,
                                                                       const ptrdiff_t *restrict ib,
                                                                       const double *restrict R, double *s_out)
{
    double dx[LINK_BLOCK], dy[LINK_BLOCK], st[LINK_BLOCK];
    ptrdiff_t best = -1;
    double w = -1.0, sk = 0.0;
    for (ptrdiff_t m0 = 0; m0 < M; m0 += LINK_BLOCK) {
        const ptrdiff_t n = M - m0 < LINK_BLOCK ? M - m0 : LINK_BLOCK;
        gather_block(n, X, ia + m0, ib + m0, dx, dy);
        const double *Rb = R + m0;
        for (ptrdiff_t k = 0; k < n; k++) {
            const double r = Rb[k] > 0.0 ? Rb[k] : 1.0;
            st[k] = (sqrt(dx[k] * dx[k] + dy[k] * dy[k]) - r) / r;
        }
        for (ptrdiff_t k = 0; k < n; k++) {
            if (!(Rb[k] > 0.0))
                continue;
            const double s = st[k];
            if (s != s) {
                *s_out = s;
                return m0 + k;
            }
            if (fabs(s) > w) {
                w = fabs(s);
                best = m0 + k;
                sk = s;
            }
        }
    }
    *s_out = sk;
    return best;
}

#define MS_ARGS ptrdiff_t M, const double *restrict X, const ptrdiff_t *restrict ia, const ptrdiff_t *restrict ib, \
    const double *restrict R, double *s_out
#define MS_CALL M, X, ia, ib, R, s_out

__attribute__((noinline)) static ptrdiff_t max_strain_default(MS_ARGS) { return max_strain_body(MS_CALL); }
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static ptrdiff_t max_strain_avx2(MS_ARGS) { return max_strain_body(MS_CALL); }
#endif

ptrdiff_t links_max_strain(MS_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx2_fma())
        return max_strain_avx2(MS_CALL);
#endif
    return max_strain_default(MS_CALL);
}
