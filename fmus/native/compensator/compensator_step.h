/*
 * The co-simulation step of subpilot.compensators._LinearCompensator for the native
 * compensators (SteadyStateDecoupling, TotalDecoupling): the filter x' = A x + B e,
 * y = C x + D e (its matrices traced from subpilot.lti, the unit's generated header)
 * stepped with its exact zero-order hold, as subpilot.lti.ZohStepper does:
 *   (Ad, Bd) = the blocks of expm([[A h, B h], [0, 0]]) (runtime/numerics.c's zoh and expm, where
 *              Python calls scipy.linalg.expm), kept for the next steps of the same h;
 *   x <- Ad x + Bd e and y = C x + D e as subpilot.lti.affine_function writes them (numerics.h's
 *              affine_sum: each row's products summed left to right, the exact zeros left out).
 * The only arithmetic written here is the step's middle t + dt/2.
 */
#ifndef SUBPILOT_COMPENSATOR_STEP_H
#define SUBPILOT_COMPENSATOR_STEP_H

#include <math.h>
#include <string.h>

#include "model.h"
#include "numerics.h"

#define COMPENSATOR_MAX_STATES 8
#define COMPENSATOR_IO 2   /* two errors in, two plane commands out */

typedef struct {
    int n;                                                        /* states */
    double a[COMPENSATOR_MAX_STATES][COMPENSATOR_MAX_STATES], b[COMPENSATOR_MAX_STATES][COMPENSATOR_IO];
    double c[COMPENSATOR_IO][COMPENSATOR_MAX_STATES], d[COMPENSATOR_IO][COMPENSATOR_IO];
    double h;                                                     /* the step of ad, bd (NAN: none yet) */
    double ad[COMPENSATOR_MAX_STATES][COMPENSATOR_MAX_STATES], bd[COMPENSATOR_MAX_STATES][COMPENSATOR_IO];
    double x[COMPENSATOR_MAX_STATES];
} Compensator;

/* the filter of n states from its row-major matrices a (n x n), b (n x 2), c (2 x n), d (2 x 2),
 * its state at zero (_LinearCompensator._setup, initialize) */
static void compensator_setup(Compensator *k, int n, const double *a, const double *b, const double *c,
                              const double *d) {
    k->n = n, k->h = NAN;
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) k->a[i][j] = a[i * n + j];
        for (int j = 0; j < COMPENSATOR_IO; j++) k->b[i][j] = b[i * COMPENSATOR_IO + j], k->c[j][i] = c[j * n + i];
        k->x[i] = 0.0;
    }
    for (int i = 0; i < COMPENSATOR_IO; i++)
        for (int j = 0; j < COMPENSATOR_IO; j++) k->d[i][j] = d[i * COMPENSATOR_IO + j];
}

/* one row of subpilot.lti.affine_function over the n states and the two errors (numerics.h's affine_sum) */
static double affine_row(int n, const double *row_x, const double *row_u, const double *x, const double *u) {
    return affine_sum(n, row_x, COMPENSATOR_IO, row_u, x, u);
}

/* subpilot.lti.zoh_matrices for the step h (runtime/numerics.c's zoh; non-finite matrices where expm
 * fails: the state becomes non-finite and the step reports it, as in Python) */
static void compensator_zoh(Compensator *k, double h) {
    const int n = k->n;
    double a[COMPENSATOR_MAX_STATES * COMPENSATOR_MAX_STATES], b[COMPENSATOR_MAX_STATES * COMPENSATOR_IO];
    double ad[COMPENSATOR_MAX_STATES * COMPENSATOR_MAX_STATES], bd[COMPENSATOR_MAX_STATES * COMPENSATOR_IO];
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) a[i * n + j] = k->a[i][j];
        for (int j = 0; j < COMPENSATOR_IO; j++) b[i * COMPENSATOR_IO + j] = k->b[i][j];
    }
    zoh(n, COMPENSATOR_IO, a, b, h, ad, bd);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) k->ad[i][j] = ad[i * n + j];
        for (int j = 0; j < COMPENSATOR_IO; j++) k->bd[i][j] = bd[i * COMPENSATOR_IO + j];
    }
    k->h = h;
}

/* a unit's _errors: the error vector at t from the inputs in v; 0 and why on failure */
typedef int (*Errors)(const void *unit, const double *v, double t, double e[COMPENSATOR_IO], char *why);

/* _LinearCompensator.outputs: y = C x + D e(t) */
static int compensator_outputs(const Compensator *k, Errors errors, const void *unit, double *v, double t,
                               double *y, char *why) {
    double e[COMPENSATOR_IO];
    if (!errors(unit, v, t, e, why)) return 0;
    for (int i = 0; i < COMPENSATOR_IO; i++) y[i] = affine_row(k->n, k->c[i], k->d[i], k->x, e);
    return 1;
}

/* _LinearCompensator.advance: the state from t to t + dt, the errors held over the step and
 * taken at its middle (the value that keeps a time-scheduled limit second-order accurate);
 * 0 and why (naming who) on failure, the state untouched */
static int compensator_advance(Compensator *k, const char *who, Errors errors, const void *unit, const double *v,
                               double t, double dt, char *why) {
    double x[COMPENSATOR_MAX_STATES], e[COMPENSATOR_IO];
    if (!(dt > 0.0)) {
        if (!(dt >= 0.0)) { say(why, "%s: step dt = %.17g at t = %g s must be >= 0", who, dt, t); return 0; }
        return 1;
    }
    if (!errors(unit, v, t + 0.5 * dt, e, why)) return 0;
    if (dt != k->h) compensator_zoh(k, dt);
    for (int i = 0; i < k->n; i++) x[i] = affine_row(k->n, k->ad[i], k->bd[i], k->x, e);
    for (int i = 0; i < k->n; i++)
        if (!isfinite(x[i])) { say(why, "%s: non-finite state at t = %g s", who, t + dt); return 0; }
    memcpy(k->x, x, sizeof(double) * k->n);
    return 1;
}

#endif
