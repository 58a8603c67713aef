/* Forward-Euler step of n independent muscle segments (Eqs. 1-13 of Hamlet, Fauci & Tytell
 * 2015). Parameter order and recorded variables as documented in muscle.pyx.
 *
 * The loop is branch-free (selects only) over restrict-qualified rows, and specialised by
 * inlining for each switch setting and for recording on/off, so that the compiler vectorises
 * it (built with -fno-trapping-math, which lets it evaluate both sides of a select). */
#include <math.h>
#include "muscle_c.h"

static inline void step_body(long n, double *restrict ls, double *restrict vs, double *restrict Ca,
                             double *restrict Caf, double *restrict m, const double *restrict L,
                             const double *restrict V, const double *restrict u, double dt,
                             const double *restrict p, const int von, const int lon, const int won,
                             const int spring, double *restrict Pc_out, double *restrict rec)
{
    const double am = p[0], ap = p[1], amin = p[2], amax = p[3], l2 = p[4], lmin = p[5];
    const double lmax = p[6], mu0 = p[7], mu1 = p[8], ds = p[9], ms = p[10], k1 = p[11];
    const double k2 = p[12], k30 = p[13], k40 = p[14], km1 = p[15], km2 = p[16], lc0 = p[17];
    const double C = p[18], S = p[19];
    for (long i = 0; i < n; i++) {
        const double lc = L[i] - ls[i];                                   /* Eq. 8 */
        const double vc = V[i] - vs[i];
        double lam = 1.0, alp = 1.0, mu, k3, k4, dm;
        if (lon) {                                                        /* Eqs. 4, 6 */
            lam = 1.0 + l2 * (lc - lc0) * (lc - lc0);
            lam = lam < lmin ? lmin : lam;
            lam = lam > lmax ? lmax : lam;
        }
        if (von) {                                                        /* Eqs. 5, 7 */
            const double slope = vc <= 0.0 ? am : ap;
            alp = 1.0 + slope * vc;
            alp = alp < amin ? amin : alp;
            alp = alp > amax ? amax : alp;
        }
        const double Pc = lam * alp * Caf[i];                             /* Eq. 1 */
        if (spring == 1)                                                  /* Eq. 3 */
            mu = mu0 + mu1 * Caf[i];
        else if (spring == 2)
            mu = mu0 + mu1;
        else
            mu = mu0;
        if (won) {                                                        /* Eqs. 11-13 */
            const double sm = sqrt(m[i]);
            k3 = k30 / sm;
            k4 = k40 * sm;
            const double dm_short = -km1 * Pc * vc, dm_relax = -km2 * (m[i] - 1.0);
            dm = vc < 0.0 ? dm_short : dm_relax;
        } else {
            k3 = k30;
            k4 = k40;
            dm = 0.0;
        }
        const double flux = (k4 * Caf[i] - k3 * Ca[i]) * (1.0 - Caf[i]);  /* Eqs. 9-10 */
        const double dCa = flux + u[i] * k1 * (C - Ca[i] - Caf[i])
                         + (1.0 - u[i]) * k2 * Ca[i] * (C - S - Ca[i] - Caf[i]);
        const double dvs = (Pc - ds * vs[i] - mu * ls[i]) / ms;           /* Eq. 2 */
        Pc_out[i] = Pc;
        if (rec) {
            rec[i] = Pc;            rec[n + i] = lc;        rec[2 * n + i] = vc;
            rec[3 * n + i] = lam;   rec[4 * n + i] = alp;   rec[5 * n + i] = ls[i];
            rec[6 * n + i] = vs[i]; rec[7 * n + i] = Ca[i]; rec[8 * n + i] = Caf[i];
            rec[9 * n + i] = m[i];  rec[10 * n + i] = mu;
        }
        ls[i] = ls[i] + dt * vs[i];
        vs[i] = vs[i] + dt * dvs;
        Ca[i] = Ca[i] + dt * dCa;
        Caf[i] = Caf[i] - dt * flux;
        m[i] = m[i] + dt * dm;
    }
}

#define BODY(a, b, c, s, r) step_body(n, ls, vs, Ca, Caf, m, L, V, u, dt, p, a, b, c, s, Pc_out, r)

static void step_norec(long n, double *ls, double *vs, double *Ca, double *Caf, double *m,
                       const double *L, const double *V, const double *u, double dt,
                       const double *p, int von, int lon, int won, int spring, double *Pc_out)
{
    /* every switch setting as its own constant-folded loop */
    switch ((von << 4) | (lon << 3) | (won << 2) | spring) {
#define C4(v, l, w) \
    case ((v << 4) | (l << 3) | (w << 2) | 0): BODY(v, l, w, 0, (double *)0); break; \
    case ((v << 4) | (l << 3) | (w << 2) | 1): BODY(v, l, w, 1, (double *)0); break; \
    case ((v << 4) | (l << 3) | (w << 2) | 2): BODY(v, l, w, 2, (double *)0); break;
    C4(0, 0, 0) C4(0, 0, 1) C4(0, 1, 0) C4(0, 1, 1) C4(1, 0, 0) C4(1, 0, 1) C4(1, 1, 0) C4(1, 1, 1)
#undef C4
    default: BODY(von, lon, won, spring, (double *)0);
    }
}

void muscle_step_c(long n, double *ls, double *vs, double *Ca, double *Caf, double *m,
                   const double *L, const double *V, const double *u, double dt, const double *p,
                   int flags, int spring, double *Pc_out, double *rec)
{
    const int von = flags & 1, lon = (flags >> 1) & 1, won = (flags >> 2) & 1;
    if (rec)
        BODY(von, lon, won, spring, rec);
    else
        step_norec(n, ls, vs, Ca, Caf, m, L, V, u, dt, p, von, lon, won, spring, Pc_out);
}
#undef BODY
