#ifndef LAMPREYIB_FLUID_C_H
#define LAMPREYIB_FLUID_C_H
#include <stddef.h>
void fluid_explicit_rhs(int ny, int nx, const double *u, const double *v, double *nuh,
                        double *nvh, double *fu, double *fv, double *ru, double *rv, double *buf, double h, double dt, double nu,
                        double inv_rho, double c_new, double c_old, double ck, int has_force,
                        int zero_force, double *umax_out, double *vmax_out, int *finite_out);
void fluid_spectral_solve(int ny, int nk, double *uh, double *vh, const double *ax,
                          const double *ay, double idt, double hnu);
void fluid_spectral_factors(int ny, int nk, const double *ax, const double *ay, double idt,
                            double hnu, double *S, double *Q);
void fluid_spectral_solve_cached(int ny, int nk, double *uh, double *vh, const double *ax,
                                 const double *ay, const double *S, const double *Q);
void fluid_curl_rhs(int ny, int nx, const double *ru, const double *rv, double *w, double *sums);
void fluid_velocity_from_psi(int ny, int nx, const double *psi, double *u, double *v, double um, double vm);
void fluid_spectral_scale(int ny, int nk, double *wh, const double *P);
size_t fluid_rowbuf_size(int nx);
#endif
