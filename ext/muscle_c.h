#ifndef LAMPREYIB_MUSCLE_C_H
#define LAMPREYIB_MUSCLE_C_H
/* One forward-Euler step of n segments; rec (11 × n) receives the recorded variables, or NULL. */
void muscle_step_c(long n, double *ls, double *vs, double *Ca, double *Caf, double *m,
                   const double *L, const double *V, const double *u, double dt, const double *p,
                   int flags, int spring, double *Pc_out, double *rec);
#endif
