/* Shared by the C kernels (ext/NAME_c.c): the compiler settings they rely on and the run-time
 * choice between the baseline x86-64 code and versions compiled for AVX2+FMA and AVX-512.
 *
 * No kernel relies on floating-point traps; letting the compiler assume so allows it to
 * if-convert and vectorise the inner loops (measured ~25% faster on the fluid's explicit pass).
 * NaN and inf are still propagated and detected.
 *
 * A kernel is compiled once per target (GCC/Clang on x86-64; elsewhere only the baseline) and
 * the CPU's features pick one at the first call (LAMPREYIB_SIMD can hold it lower). */
#ifndef LAMPREYIB_SIMD_DISPATCH_H
#define LAMPREYIB_SIMD_DISPATCH_H

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math")
#endif

#if defined(__GNUC__) && defined(__x86_64__)
#define DISPATCH_AVX2 1
#else
#define DISPATCH_AVX2 0
#endif

#if DISPATCH_AVX2
#include <stdlib.h>
#include <string.h>

#define AVX2_TARGET target("avx2,fma")
#define AVX512_TARGET target("avx512f,avx512dq,avx512vl,avx2,fma,prefer-vector-width=512")

/* The most the environment variable LAMPREYIB_SIMD allows (read once): "baseline" (0),
 * "avx2" (1), anything else or unset (2, the CPU's best). For checking that the versions agree
 * and for runs that must do the same arithmetic as on an older CPU. */
static inline int simd_allowed(void)
{
    static int level = -1;
    if (level < 0) {
        const char *e = getenv("LAMPREYIB_SIMD");
        level = 2;
        if (e && strcmp(e, "baseline") == 0)
            level = 0;
        else if (e && strcmp(e, "avx2") == 0)
            level = 1;
    }
    return level;
}

/* Whether this CPU runs the AVX2+FMA versions (checked once), and LAMPREYIB_SIMD allows them. */
static inline int have_avx2_fma(void)
{
    static int have = -1;
    if (have < 0) {
        __builtin_cpu_init();
        have = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && simd_allowed() >= 1;
    }
    return have;
}

/* Whether this CPU runs the AVX-512 versions (checked once), and LAMPREYIB_SIMD allows them. */
static inline int have_avx512(void)
{
    static int have = -1;
    if (have < 0) {
        __builtin_cpu_init();
        have = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
               __builtin_cpu_supports("avx512vl") && have_avx2_fma() && simd_allowed() >= 2;
    }
    return have;
}
#endif

#endif
