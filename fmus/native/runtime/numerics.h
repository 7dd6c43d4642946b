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
 *   pcg64_seed, pcg64_next64, pcg64_uniform
 *                 numpy.random.default_rng(seed) and its Generator.uniform(low, high): numpy's
 *                 SeedSequence hashing of the seed, the PCG64 generator (XSL-RR output) and the
 *                 53-bit double of its next 64 bits, low + (high - low) u; the same integer
 *                 arithmetic and the same two floating-point operations, so equal bit for bit
 *                 (tests/subpilot/test_native_draws.py over many seeds)
 */
#ifndef SUBPILOT_NUMERICS_H
#define SUBPILOT_NUMERICS_H

#include <stdint.h>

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

/* the exact zero-order hold of x' = A x + B u over h (subpilot.lti.zoh_matrices, subpilot.designed.zoh):
   (ad, bd) the blocks of expm([[A h, B h], [0, 0]]) for the row-major n x n a and n x m b
   (n + m <= NUMERICS_MAX_N); 0, and NaN matrices, where expm fails */
int zoh(int n, int m, const double *a, const double *b, double h, double *ad, double *bd);

/* one row of subpilot.lti.affine_function: the products row_x[j] x[j] (n_x of them), then row_u[j] u[j]
   (n_u), summed left to right, the exact zeros left out (0 if every one is) */
static inline double affine_sum(int n_x, const double *row_x, int n_u, const double *row_u, const double *x,
                                const double *u) {
    double s = 0.0;
    int started = 0;
    for (int j = 0; j < n_x + n_u; j++) {
        const double coefficient = j < n_x ? row_x[j] : row_u[j - n_x], value = j < n_x ? x[j] : u[j - n_x];
        if (coefficient == 0.0) continue;
        s = started ? s + coefficient * value : coefficient * value;
        started = 1;
    }
    return s;
}

/* numpy's PCG64 state: the 128-bit state and increment as (high, low) halves (portable C99, no
   128-bit integer type needed) */
typedef struct { uint64_t state_high, state_low, inc_high, inc_low; } Pcg64;

/* g as numpy.random.default_rng(seed) seeds its PCG64: SeedSequence(seed).generate_state(4, uint64),
   the first two words the state, the last two the stream (seed < 2**32: one word of entropy) */
void pcg64_seed(Pcg64 *g, uint32_t seed);

/* the next 64 bits of g (numpy's pcg64_next64) */
uint64_t pcg64_next64(Pcg64 *g);

/* the next draw of numpy's Generator.uniform(low, high): low + (high - low) * (next64 >> 11) 2^-53 */
double pcg64_uniform(Pcg64 *g, double low, double high);

/* x limited to [-lim, lim], the comparisons of the Python's limiters in their order */
static inline double clamp(double x, double lim) { return x < -lim ? -lim : (x > lim ? lim : x); }

#endif
