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
 * either way). face4 returns 4 × that flux with the factors of 2 folded in,
 * s (q0 + q1 − ck2 D) with s = 2a and ck2 = 2 ck: scalings by powers of two are exact, so it is
 * 4 × the flux to the bit, with two multiplications fewer; the passes keep their fluxes ×4
 * and scale the differences by 1/(4h). */
static inline __attribute__((always_inline)) double face4(double s, double qm, double q0, double q1, double q2, double ck2)
{
    double t = q0 + q1;
    double cl = qm - 2.0 * q0 + q1;
    double cr = q0 - 2.0 * q1 + q2;
    double d = s > 0.0 ? cl : cr;
    return s * (t - ck2 * d);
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
 * (index i -> w[i - i0 + 2]). The edge columns' windows are taken for every row, so the wrap
 * is a comparison, not a division (a remainder per element cost ~0.2 µs a row); the loop
 * reduces i0 − 2 + k into [0, n) for any n ≥ 1. */
static inline __attribute__((always_inline)) void window(double *restrict w, const double *restrict src, ptrdiff_t n,
                                                         ptrdiff_t i0)
{
    ptrdiff_t i = i0 - 2;
    while (i < 0)
        i += n;
    while (i >= n)
        i -= n;
    for (ptrdiff_t k = 0; k < 8; k++) {
        w[k] = src[i];
        if (++i == n)
            i = 0;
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
                    double ih4, double idt, double hnu, double c_new, double c_old, double ck2,
                    double *restrict rur, double *restrict rvr, int64_t *umax, int64_t *vmax)
{
    int64_t mu = *umax, mv = *vmax;
    for (ptrdiff_t i = 0; i < nx; i++) {
        const double um2 = U[i - 2], um1 = U[i - 1], u0 = U[i], u1 = U[i + 1], u2 = U[i + 2];
        const double vm2 = V[i - 2], vm1 = V[i - 1], v0 = V[i], v1 = V[i + 1], v2 = V[i + 2];
        const double w0 = URM[i], w1 = URM[i + 1];
        /* u: x-faces at cell centres i-1/2, i+1/2; y-face at the corner (i, j+1) */
        const double fxl = face4(um1 + u0, um2, um1, u0, u1, ck2);
        const double fxr = face4(u0 + u1, um1, u0, u1, u2, ck2);
        const double fyh = face4(VP[i - 1] + VP[i], w0, u0, urp[i], urp2[i], ck2);
        /* v: x-faces at the corners (i, j), (i+1, j); y-face at the cell centre (i, j+1/2) */
        const double gx0 = face4(w0 + u0, vm2, vm1, v0, v1, ck2);
        const double gx1 = face4(w1 + u1, vm1, v0, v1, v2, ck2);
        const double gyh = face4(v0 + vrp[i], vrm[i], v0, vrp[i], vrp2[i], ck2);
        FYH[i] = fyh;
        GYH[i] = gyh;
        const double nlu = (fxr - fxl + fyh - FYL[i]) * ih4;
        const double nlv = (gx1 - gx0 + gyh - GYL[i]) * ih4;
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

/* row_fused compiled once, for the baseline x86-64 (no FMA, so no contraction): the AVX2 and
 * AVX-512 passes do their edge columns and the points left after their vectors with this one
 * code, so that they agree bit for bit (inlined into each, the compiler contracted and
 * vectorised it differently per target: 1-ulp differences at those points). The baseline pass
 * inlines the same code (row_fused_base). */
#define ROW_FUSED_PARAMS ptrdiff_t nx, const double *restrict U, const double *restrict V, \
    const double *restrict VP, const double *restrict URM, const double *restrict urp, \
    const double *restrict urp2, const double *restrict vrm, const double *restrict vrp, \
    const double *restrict vrp2, const double *restrict FYL, const double *restrict GYL, \
    double *restrict FYH, double *restrict GYH, double *restrict nuhr, double *restrict nvhr, \
    double ih4, double idt, double hnu, double c_new, double c_old, double ck2, \
    double *restrict rur, double *restrict rvr, int64_t *umax, int64_t *vmax
#define ROW_FUSED_ARGS nx, U, V, VP, URM, urp, urp2, vrm, vrp, vrp2, FYL, GYL, FYH, GYH, nuhr, nvhr, \
    ih4, idt, hnu, c_new, c_old, ck2, rur, rvr, umax, vmax
__attribute__((noinline)) static void row_fused_tail(ROW_FUSED_PARAMS) { row_fused(ROW_FUSED_ARGS); }
static inline __attribute__((always_inline)) void row_fused_base(ROW_FUSED_PARAMS) { row_fused(ROW_FUSED_ARGS); }

#if DISPATCH_AVX2
#include <immintrin.h>

/* face4 on four consecutive points (AVX2 + FMA), given the upwind second differences
 * cl = qm − 2 q0 + q1 and cr = q0 − 2 q1 + q2 (computed by the caller, which reuses cl in the
 * Laplacian). */
static inline __attribute__((always_inline, AVX2_TARGET)) __m256d vface_4(__m256d s, __m256d t, __m256d cl, __m256d cr,
                                                                           __m256d ck2)
{
    /* the select reads the sign bit of s itself: cr where s < 0 (or −0), cl elsewhere. Only s = +0
     * differs from face4's s > 0 test, where the flux is s × (…) = 0 either way (a zero's sign
     * aside), so no comparison is needed */
    const __m256d d = _mm256_blendv_pd(cl, cr, s);
    return _mm256_mul_pd(s, _mm256_fnmadd_pd(ck2, d, t));
}

/* qm − 2 q0 + q1, as face4 computes it */
#define VCURV(W, VT, P, TARGET)                                                                                \
    static inline __attribute__((always_inline, TARGET)) VT vcurv_##W(VT qm, VT q0, VT q1)                     \
    {                                                                                                          \
        return P##_add_pd(P##_fnmadd_pd(P##_set1_pd(2.0), q0, qm), q1);                                         \
    }
VCURV(4, __m256d, _mm256, AVX2_TARGET)
VCURV(8, __m512d, _mm512, AVX512_TARGET)

/* [p3, c0, c1, c2]: the values of the four points to the left of c's, from the previous vector p */
static inline __attribute__((always_inline, AVX2_TARGET)) __m256d lane_shift_4(__m256d p, __m256d c)
{
    return _mm256_shuffle_pd(_mm256_permute2f128_pd(p, c, 0x21), c, 0x5);
}

/* max(m, bits of |q|) on four lanes (absmax_bits) */
static inline __attribute__((always_inline, AVX2_TARGET)) __m256i vabsmax_bits_4(__m256d q, __m256i m)
{
    const __m256i b = _mm256_and_si256(_mm256_castpd_si256(q), _mm256_set1_epi64x(INT64_MAX));
    return _mm256_blendv_epi8(m, b, _mm256_cmpgt_epi64(b, m));
}

static inline __attribute__((always_inline, AVX2_TARGET)) int64_t row_absmax_bits_4(const double *q, ptrdiff_t n, int64_t m)
{
    __m256i acc = _mm256_set1_epi64x(m);
    for (ptrdiff_t i = 0; i < n; i += 4)
        acc = vabsmax_bits_4(_mm256_loadu_pd(q + i), acc);
    int64_t l[4];
    memcpy(l, &acc, sizeof l);
    for (int k = 0; k < 4; k++)
        m = l[k] > m ? l[k] : m;
    return m;
}

/* The rest of one component at W points (vfinish_4: AVX2, vfinish_8: AVX-512), from its fluxes (×4: through the right and left
 * x-faces, the upper y-face; the lower y-face's from the row before at fyl), its value q0 and
 * Laplacian sum lap: N = (fr − fl + fyh − fyl)/(4h) into the history nh (whose old N it reads
 * first) and r = q0/dt + (ν/2) lap/h² − c_new N − c_old N_old into r. */
#define VFINISH(W, VT, P, TARGET)                                                                              \
    static inline __attribute__((always_inline, TARGET)) void vfinish_##W(                                     \
        VT fr, VT fl, VT fyh, const double *fyl, VT q0, VT lap, double *nh, double *r, VT ih4, VT idt, VT hnu,   \
        VT c_new, VT c_old)                                                                                      \
    {                                                                                                            \
        const VT nl = P##_mul_pd(P##_sub_pd(P##_add_pd(P##_sub_pd(fr, fl), fyh), P##_loadu_pd(fyl)), ih4);        \
        const VT e = P##_fmsub_pd(q0, idt, P##_mul_pd(c_old, P##_loadu_pd(nh)));                                 \
        P##_storeu_pd(r, P##_fnmadd_pd(c_new, nl, P##_fmadd_pd(hnu, lap, e)));                                   \
        P##_storeu_pd(nh, nl);                                                                                   \
    }
VFINISH(4, __m256d, _mm256, AVX2_TARGET)
VFINISH(8, __m512d, _mm512, AVX512_TARGET)

/* every lane = lane 0 */
static inline __attribute__((always_inline, AVX2_TARGET)) __m256d bcast0_4(__m256d a)
{
    return _mm256_permute4x64_pd(a, 0x00);
}

/* The AVX-512 versions of the helpers above, eight points at a time: the same operations in
 * the same order (so the same results, bit for bit); the select takes the sign bits as a mask. */
static inline __attribute__((always_inline, AVX512_TARGET)) __m512d vface_8(__m512d s, __m512d t, __m512d cl, __m512d cr,
                                                                             __m512d ck2)
{
    const __m512d d = _mm512_mask_blend_pd(_mm512_movepi64_mask(_mm512_castpd_si512(s)), cl, cr);
    return _mm512_mul_pd(s, _mm512_fnmadd_pd(ck2, d, t));
}

/* [p7, c0, …, c6] */
static inline __attribute__((always_inline, AVX512_TARGET)) __m512d lane_shift_8(__m512d p, __m512d c)
{
    return _mm512_castsi512_pd(_mm512_alignr_epi64(_mm512_castpd_si512(c), _mm512_castpd_si512(p), 7));
}

static inline __attribute__((always_inline, AVX512_TARGET)) int64_t row_absmax_bits_8(const double *q, ptrdiff_t n, int64_t m)
{
    __m512i acc = _mm512_set1_epi64(m);
    const __m512i mask = _mm512_set1_epi64(INT64_MAX);
    for (ptrdiff_t i = 0; i < n; i += 8)
        acc = _mm512_max_epi64(acc, _mm512_and_si512(_mm512_castpd_si512(_mm512_loadu_pd(q + i)), mask));
    const int64_t r = _mm512_reduce_max_epi64(acc);
    return r > m ? r : m;
}

/* every lane = lane 0 */
static inline __attribute__((always_inline, AVX512_TARGET)) __m512d bcast0_8(__m512d a)
{
    return _mm512_broadcastsd_pd(_mm512_castpd512_pd128(a));
}

/* row_fused on the first W⌊n/W⌋ points, W at a time (row_fused_4: AVX2, W = 4; row_fused_8:
 * AVX-512, W = 8; one body, ROW_FUSED_VEC, with the helpers of each width), with each x-face
 * flux computed once: the flux through the left face of a point is the one through the right
 * face of its left neighbour, moved over one lane from the vector before (the scalar loop
 * computes both, which vectorises without lane moves but costs two of its six fluxes again).
 * The upwind second differences of the u-flux through the right x-face and of both y-fluxes are
 * the Laplacian's second differences, so the Laplacian is their sum; max|u|, max|v| are taken
 * in a second loop over the row (in L1), which leaves the main loop registers enough for its
 * constants (AVX2 has 16). Both widths do the same operations in the same order, so they give
 * the same numbers bit for bit. Same arguments as row_fused but VP, which is vrp here (the rows
 * are read in place); returns the number of points done (the caller does the rest). */
#define ROW_FUSED_VEC(W, VT, P, TARGET)                                                                          \
    __attribute__((TARGET, noinline)) static ptrdiff_t row_fused_##W(                                            \
        ptrdiff_t n, const double *restrict U, const double *restrict V, const double *restrict URM,            \
        const double *restrict urp, const double *restrict urp2, const double *restrict vrm,                    \
        const double *restrict vrp, const double *restrict vrp2, const double *restrict FYL,                    \
        const double *restrict GYL, double *restrict FYH, double *restrict GYH, double *restrict nuhr,          \
        double *restrict nvhr, double ih4_, double idt_, double hnu_, double c_new_, double c_old_,             \
        double ck2_, double *restrict rur, double *restrict rvr, int64_t *umax, int64_t *vmax)                  \
    {                                                                                                            \
        const ptrdiff_t nv = n & ~(ptrdiff_t)(W - 1);                                                            \
        if (nv == 0)                                                                                             \
            return 0;                                                                                            \
        const VT ck2 = P##_set1_pd(ck2_), ih4 = P##_set1_pd(ih4_), idt = P##_set1_pd(idt_);                      \
        const VT hnu = P##_set1_pd(hnu_), c_new = P##_set1_pd(c_new_), c_old = P##_set1_pd(c_old_);              \
        /* pfx, pgx: the "vector before" point 0 as lane_shift reads it; only its last lane is used, */         \
        /* the flux through the left x-face of point 0 */                                                        \
        VT pfx, pgx;                                                                                             \
        {                                                                                                        \
            const VT um2 = P##_loadu_pd(U - 2), um1 = P##_loadu_pd(U - 1), u0 = P##_loadu_pd(U);                  \
            const VT u1 = P##_loadu_pd(U + 1);                                                                   \
            const VT vm2 = P##_loadu_pd(V - 2), vm1 = P##_loadu_pd(V - 1), v0 = P##_loadu_pd(V);                  \
            const VT v1 = P##_loadu_pd(V + 1), w0 = P##_loadu_pd(URM);                                           \
            const VT t = P##_add_pd(um1, u0);                                                                    \
            const VT fxl = vface_##W(t, t, vcurv_##W(um2, um1, u0), vcurv_##W(um1, u0, u1), ck2);                 \
            const VT gx0 = vface_##W(P##_add_pd(w0, u0), P##_add_pd(vm1, v0), vcurv_##W(vm2, vm1, v0),            \
                                     vcurv_##W(vm1, v0, v1), ck2);                                               \
            pfx = bcast0_##W(fxl);                                                                               \
            pgx = bcast0_##W(gx0);                                                                               \
        }                                                                                                        \
        for (ptrdiff_t i = 0; i < nv; i += W) {                                                                  \
            const VT um1 = P##_loadu_pd(U + i - 1), u0 = P##_loadu_pd(U + i);                                    \
            const VT u1 = P##_loadu_pd(U + i + 1), u2 = P##_loadu_pd(U + i + 2);                                 \
            const VT vm1 = P##_loadu_pd(V + i - 1), v0 = P##_loadu_pd(V + i);                                    \
            const VT v1 = P##_loadu_pd(V + i + 1), v2 = P##_loadu_pd(V + i + 2);                                 \
            const VT w0 = P##_loadu_pd(URM + i), up = P##_loadu_pd(urp + i);                                     \
            const VT vm = P##_loadu_pd(vrm + i), vp = P##_loadu_pd(vrp + i);                                     \
            /* u */                                                                                              \
            const VT dxu = vcurv_##W(um1, u0, u1), dyu = vcurv_##W(w0, u0, up);                                  \
            const VT tu = P##_add_pd(u0, u1);                                                                    \
            const VT fxr = vface_##W(tu, tu, dxu, vcurv_##W(u0, u1, u2), ck2);                                   \
            const VT fxl = lane_shift_##W(pfx, fxr);                                                             \
            const VT fyh = vface_##W(P##_add_pd(P##_loadu_pd(vrp + i - 1), vp), P##_add_pd(u0, up), dyu,          \
                                     vcurv_##W(u0, up, P##_loadu_pd(urp2 + i)), ck2);                            \
            pfx = fxr;                                                                                           \
            P##_storeu_pd(FYH + i, fyh);                                                                         \
            vfinish_##W(fxr, fxl, fyh, FYL + i, u0, P##_add_pd(dxu, dyu), nuhr + i, rur + i, ih4, idt, hnu,       \
                        c_new, c_old);                                                                           \
            /* v */                                                                                              \
            const VT dxv = vcurv_##W(vm1, v0, v1), dyv = vcurv_##W(vm, v0, vp);                                  \
            const VT gx1 = vface_##W(P##_add_pd(P##_loadu_pd(URM + i + 1), u1), P##_add_pd(v0, v1), dxv,          \
                                     vcurv_##W(v0, v1, v2), ck2);                                                \
            const VT gx0 = lane_shift_##W(pgx, gx1);                                                             \
            const VT tv = P##_add_pd(v0, vp);                                                                    \
            const VT gyh = vface_##W(tv, tv, dyv, vcurv_##W(v0, vp, P##_loadu_pd(vrp2 + i)), ck2);               \
            pgx = gx1;                                                                                           \
            P##_storeu_pd(GYH + i, gyh);                                                                         \
            vfinish_##W(gx1, gx0, gyh, GYL + i, v0, P##_add_pd(dxv, dyv), nvhr + i, rvr + i, ih4, idt, hnu,       \
                        c_new, c_old);                                                                           \
        }                                                                                                        \
        *umax = row_absmax_bits_##W(U, nv, *umax);                                                               \
        *vmax = row_absmax_bits_##W(V, nv, *vmax);                                                               \
        return nv;                                                                                               \
    }

ROW_FUSED_VEC(4, __m256d, _mm256, AVX2_TARGET)
ROW_FUSED_VEC(8, __m512d, _mm512, AVX512_TARGET)
#endif

/* Where the pass's arrays lie in memory. A load whose address agrees in its low 12 bits with
 * that of a store still in flight waits for it as if it were the same address ("4K
 * aliasing"); with rows of 512 doubles (4096 bytes, the paper's grid) every row of an array
 * has the same low bits, and arrays that start at the same offset in a page (as large
 * allocations do) put each store right beside loads of the other arrays: the pass ran at
 * 0.84–0.98 ms instead of 0.34 with all six arrays at one offset. So the flux rows lie at
 * fixed offsets within a page (placed_row), and lampreyib.fluid places the velocity, history
 * and right-hand-side arrays (fluid.PAGE_OFFSETS) so that no load stream runs less than 576
 * bytes ahead of a store stream (dev/fluid/page_offsets.py found the layout and times it). */
enum { ROW_OFFSET_FA = 3264, ROW_OFFSET_FB = 1792, ROW_OFFSET_GA = 3200, ROW_OFFSET_GB = 1792 };

static inline size_t row_region(int nx) { return ((size_t)nx + 4 + 511) / 512 * 512 + 512; }

/* the first point of region at or after it whose address is `off` bytes into a page */
static inline double *placed_row(double *region, unsigned off)
{
    return region + (((uintptr_t)off - (uintptr_t)region) & 4095u) / sizeof(double);
}

size_t fluid_rowbuf_size(int nx) { return 4 * row_region(nx) + 4 * ((size_t)nx + 4); }

static inline __attribute__((always_inline)) void explicit_rhs_body(int ny, int nx,
                        const double *restrict u, const double *restrict v,
                        double *nuh, double *nvh,
                        double *restrict fu, double *restrict fv,
                        double *restrict ru, double *restrict rv,
                        double *restrict buf,
                        double h, double dt, double nu, double inv_rho,
                        double c_new, double c_old, double ck, int has_force, int zero_force,
                        double *umax_out, double *vmax_out, int *finite_out, int vec)
{
    const int P = nx + 4;
    const size_t R = row_region(nx);
    double *fylo = placed_row(buf, ROW_OFFSET_FA), *fyhi = placed_row(buf + R, ROW_OFFSET_FB);
    double *gylo = placed_row(buf + 2 * R, ROW_OFFSET_GA), *gyhi = placed_row(buf + 3 * R, ROW_OFFSET_GB);
    double *uj = buf + 4 * R;      /* the prologue's padded row; the edge columns' windows */
    double *vj = uj + P;
    double *vjp = uj + 2 * P;
    double *umw = uj + 3 * P;      /* the periodic window of row j-1 of u */
    /* the fluxes are kept ×4 (face4): scaled back by ih4 = 1/(4h) */
    const double ih4 = 0.25 / h, idt = 1.0 / dt, hnu = 0.5 * nu / (h * h), ck2 = 2.0 * ck;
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
            fylo[i] = face4(vj[i + 1] + vj[i + 2], um2[i], um1[i], u0[i], u1[i], ck2);
            gylo[i] = face4(vm1[i] + v0[i], vm2[i], vm1[i], v0[i], v1[i], ck2);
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
            ptrdiff_t done = 0;
#if DISPATCH_AVX2
            if (vec == 2 && part == 0)
                done = row_fused_8(n, U, V, URM, urp + i0, urp2 + i0, vrm + i0, vrp + i0, vrp2 + i0,
                                        fylo + i0, gylo + i0, fyhi + i0, gyhi + i0, nuhr + i0, nvhr + i0, ih4, idt,
                                        hnu, c_new, c_old, ck2, rur + i0, rvr + i0, &umax, &vmax);
            if (vec && part == 0) {
                /* the points left (all of them for AVX2, fewer than eight after AVX-512) four at
                 * a time, so that every point but the edge columns' gets the vector arithmetic
                 * (the scalar loop's Laplacian sums in another order: round-off apart) */
                const ptrdiff_t a = i0 + done;
                done += row_fused_4(n - done, U + done, V + done, URM + done, urp + a, urp2 + a, vrm + a,
                                       vrp + a, vrp2 + a, fylo + a, gylo + a, fyhi + a, gyhi + a, nuhr + a,
                                       nvhr + a, ih4, idt, hnu, c_new, c_old, ck2, rur + a, rvr + a, &umax, &vmax);
            }
#else
            (void)vec;
#endif
            const ptrdiff_t a = i0 + done;
            (vec ? row_fused_tail : row_fused_base)(n - done, U + done, V + done, VP + done, URM + done, urp + a, urp2 + a, vrm + a, vrp + a,
                      vrp2 + a, fylo + a, gylo + a, fyhi + a, gyhi + a, nuhr + a, nvhr + a, ih4, idt, hnu, c_new,
                      c_old, ck2, rur + a, rvr + a, &umax, &vmax);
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


__attribute__((noinline)) static void explicit_rhs_default(RHS_ARGS) { explicit_rhs_body(RHS_CALL, 0); }

#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static void explicit_rhs_avx2(RHS_ARGS) { explicit_rhs_body(RHS_CALL, 1); }
__attribute__((AVX512_TARGET, noinline)) static void explicit_rhs_avx512(RHS_ARGS) { explicit_rhs_body(RHS_CALL, 2); }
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

/* The streamfunction form of the solve (FluidSolver.end_step). On the periodic MAC grid the
 * discretely divergence-free fields are the discrete curl of a corner streamfunction plus a
 * uniform flow, and the projection commutes with the Crank-Nicolson Helmholtz factor, so
 *   u' = D_y psi + mean(r_u)/(1/dt),  v' = -D_x psi + mean(r_v)/(1/dt),
 *   psi^ = S curl(r)^ / l          (l the symbol of minus the 5-point Laplacian)
 * is the same new velocity as the solve-and-project of the two components (to round-off), with
 * one forward and one inverse FFT instead of two of each.
 *
 * The three passes below are written with the 4-wide vector type v4d (defined above for the
 * spectral solve). Their arithmetic is element by element, and the sums run in four lanes that
 * are added in a fixed order, so the baseline, AVX2 and AVX-512 builds give the same bits. They
 * need nx >= 4 (the wrappers check it).
 *
 * fluid_curl_rhs: w[j, i] = (rv[j, i] - rv[j, i-1]) - (ru[j, i] - ru[j-1, i]) (h times the
 * discrete curl at the corner (i h, j h)), and the sums of ru and rv, in one pass. */
static inline __attribute__((always_inline)) void curl_rhs_body(int ny, int nx, const double *restrict ru,
                                                                 const double *restrict rv, double *restrict w,
                                                                 double *restrict sums)
{
    v4d A = {0.0, 0.0, 0.0, 0.0}, B = {0.0, 0.0, 0.0, 0.0};
    double ta = 0.0, tb = 0.0;
    const int n4 = nx & ~3;
    for (int j = 0; j < ny; j++) {
        const double *restrict ur = ru + (size_t)j * nx;
        const double *restrict um = ru + (size_t)(j == 0 ? ny - 1 : j - 1) * nx;
        const double *restrict vr = rv + (size_t)j * nx;
        double *restrict wr = w + (size_t)j * nx;
        wr[0] = (vr[0] - vr[nx - 1]) - (ur[0] - um[0]);
        for (int i = 1; i < 4; i++)
            wr[i] = (vr[i] - vr[i - 1]) - (ur[i] - um[i]);
        A += ld4(ur);
        B += ld4(vr);
        for (int i = 4; i < n4; i += 4) {
            const v4d x = ld4(ur + i), y = ld4(vr + i);
            st4(wr + i, (y - ld4(vr + i - 1)) - (x - ld4(um + i)));
            A += x;
            B += y;
        }
        for (int i = n4; i < nx; i++) {
            wr[i] = (vr[i] - vr[i - 1]) - (ur[i] - um[i]);
            ta += ur[i];
            tb += vr[i];
        }
    }
    sums[0] = ((A[0] + A[1]) + (A[2] + A[3])) + ta;
    sums[1] = ((B[0] + B[1]) + (B[2] + B[3])) + tb;
}

/* fluid_velocity_from_psi: u[j, i] = (psi[j+1, i] - psi[j, i]) + um,
 * v[j, i] = (psi[j, i] - psi[j, i+1]) + vm (psi already scaled by 1/h). */
static inline __attribute__((always_inline)) void velocity_from_psi_body(int ny, int nx, const double *restrict psi,
                                                                          double *restrict u, double *restrict v,
                                                                          double um, double vm)
{
    const v4d U = {um, um, um, um}, V = {vm, vm, vm, vm};
    const int n4 = nx & ~3, m4 = (nx - 1) & ~3;
    for (int j = 0; j < ny; j++) {
        const double *restrict p = psi + (size_t)j * nx;
        const double *restrict pn = psi + (size_t)(j == ny - 1 ? 0 : j + 1) * nx;
        double *restrict ur = u + (size_t)j * nx, *restrict vr = v + (size_t)j * nx;
        for (int i = 0; i < n4; i += 4)
            st4(ur + i, (ld4(pn + i) - ld4(p + i)) + U);
        for (int i = n4; i < nx; i++)
            ur[i] = (pn[i] - p[i]) + um;
        for (int i = 0; i < m4; i += 4)
            st4(vr + i, (ld4(p + i) - ld4(p + i + 1)) + V);
        for (int i = m4; i < nx - 1; i++)
            vr[i] = (p[i] - p[i + 1]) + vm;
        vr[nx - 1] = (p[nx - 1] - p[0]) + vm;
    }
}

/* fluid_spectral_scale: wh[j, k] *= P[j, k] (complex by real, interleaved (re, im)). */
static inline __attribute__((always_inline)) void spectral_scale_body(int ny, int nk, double *restrict wh,
                                                                       const double *restrict P)
{
    const size_t n = (size_t)ny * nk, n2 = n & ~(size_t)1;
    for (size_t m = 0; m < n2; m += 2)
        st4(wh + 2 * m, ld4(wh + 2 * m) * dup2(P + m));
    for (size_t m = n2; m < n; m++) {
        wh[2 * m] *= P[m];
        wh[2 * m + 1] *= P[m];
    }
}

#define CURL_ARGS int ny, int nx, const double *restrict ru, const double *restrict rv, double *restrict w, \
    double *restrict sums
#define CURL_CALL ny, nx, ru, rv, w, sums
#define PSI_ARGS int ny, int nx, const double *restrict psi, double *restrict u, double *restrict v, double um, \
    double vm
#define PSI_CALL ny, nx, psi, u, v, um, vm
#define SCALE_ARGS int ny, int nk, double *restrict wh, const double *restrict P
#define SCALE_CALL ny, nk, wh, P

__attribute__((noinline)) static void curl_rhs_default(CURL_ARGS) { curl_rhs_body(CURL_CALL); }
__attribute__((noinline)) static void velocity_from_psi_default(PSI_ARGS) { velocity_from_psi_body(PSI_CALL); }
__attribute__((noinline)) static void spectral_scale_default(SCALE_ARGS) { spectral_scale_body(SCALE_CALL); }
#if DISPATCH_AVX2
__attribute__((AVX2_TARGET, noinline)) static void curl_rhs_avx2(CURL_ARGS) { curl_rhs_body(CURL_CALL); }
__attribute__((AVX2_TARGET, noinline)) static void velocity_from_psi_avx2(PSI_ARGS)
{
    velocity_from_psi_body(PSI_CALL);
}
__attribute__((AVX2_TARGET, noinline)) static void spectral_scale_avx2(SCALE_ARGS) { spectral_scale_body(SCALE_CALL); }
#endif

/* (The passes are memory-bound and 4 wide: the AVX2 build serves AVX-512 CPUs too.) */
void fluid_curl_rhs(CURL_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx2_fma()) {
        curl_rhs_avx2(CURL_CALL);
        return;
    }
#endif
    curl_rhs_default(CURL_CALL);
}

void fluid_velocity_from_psi(PSI_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx2_fma()) {
        velocity_from_psi_avx2(PSI_CALL);
        return;
    }
#endif
    velocity_from_psi_default(PSI_CALL);
}

void fluid_spectral_scale(SCALE_ARGS)
{
#if DISPATCH_AVX2
    if (have_avx2_fma()) {
        spectral_scale_avx2(SCALE_CALL);
        return;
    }
#endif
    spectral_scale_default(SCALE_CALL);
}
