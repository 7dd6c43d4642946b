/*
 * Numerical primitives of the native runtime that also exist in Python, each held
 * equal to its Python twin by a test (tests/subpilot/test_native_plant.py):
 *   substeps      subpilot.integrate.substeps
 *   rk4_advance   subpilot.sixdof_compiled.advance (the same operations in the same order)
 *   invert        numpy.linalg.inv (Gauss-Jordan with partial pivoting here, LAPACK's LU there:
 *                 equal to rounding, not bit for bit)
 *   solve         numpy.linalg.solve (the same elimination as invert)
 *   clamp         the limiters' x < -lim ? -lim : (x > lim ? lim : x) (subpilot.actuator, compensators)
 *   expm          scipy.linalg.expm (Pade scaling and squaring of Higham 2005 here, the refined
 *                 choice of degree and scaling of Al-Mohy and Higham 2009 there: equal to rounding,
 *                 held by tests/subpilot/test_native_compensators.py over many random matrices)
 */
#ifndef SUBPILOT_NUMERICS_H
#define SUBPILOT_NUMERICS_H

#define RK4_MAX_STATES 64
#define NUMERICS_MAX_N 16   /* the largest matrix of solve, invert and expm */

/* number of equal sub-steps of at most max_step in dt (0 for dt <= 0) */
int substeps(double dt, double max_step);

/* dx = f(ctx, x) */
typedef void (*Rhs)(const void *ctx, const double *x, double *dx);

/* n classical RK4 steps of h on the n_states-vector x, in place */
void rk4_advance(Rhs f, const void *ctx, int n_states, double *x, int n, double h);

/* x = a^-1 b for the n x n row-major a and the n x m b (n, m <= NUMERICS_MAX_N); 0 if a is singular */
int solve(int n, int m, const double *a, const double *b, double *x);

/* inv = a^-1 for the n x n row-major a (n <= NUMERICS_MAX_N); 0 if a is singular */
int invert(int n, const double *a, double *inv);

/* out = exp(a) for the n x n row-major a (n <= NUMERICS_MAX_N); 0 if a is not finite or the
   Pade denominator is singular */
int expm(int n, const double *a, double *out);

/* x limited to [-lim, lim], the comparisons of the Python's limiters in their order */
static inline double clamp(double x, double lim) { return x < -lim ? -lim : (x > lim ? lim : x); }

#endif
