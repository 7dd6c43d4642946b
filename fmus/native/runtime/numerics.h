/*
 * Numerical primitives of the native runtime that also exist in Python, each held
 * equal to its Python twin by a test (tests/subpilot/test_native_plant.py):
 *   substeps      subpilot.integrate.substeps
 *   rk4_advance   subpilot.sixdof_compiled.advance (the same operations in the same order)
 *   invert        numpy.linalg.inv (Gauss-Jordan with partial pivoting here, LAPACK's LU there:
 *                 equal to rounding, not bit for bit)
 */
#ifndef SUBPILOT_NUMERICS_H
#define SUBPILOT_NUMERICS_H

#define RK4_MAX_STATES 64

/* number of equal sub-steps of at most max_step in dt (0 for dt <= 0) */
int substeps(double dt, double max_step);

/* dx = f(ctx, x) */
typedef void (*Rhs)(const void *ctx, const double *x, double *dx);

/* n classical RK4 steps of h on the n_states-vector x, in place */
void rk4_advance(Rhs f, const void *ctx, int n_states, double *x, int n, double h);

/* inv = a^-1 for the n x n row-major a (n <= 16); 0 if a is singular */
int invert(int n, const double *a, double *inv);

#endif
