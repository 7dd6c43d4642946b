/* Numerical primitives of the native runtime (numerics.h says which Python each one twins). */
#include <math.h>
#include <string.h>

#include "numerics.h"

int substeps(double dt, double max_step) {
    /* Python: max(1, math.ceil(dt / max_step - 1e-9)), tolerant of round-off */
    if (dt <= 0.0) return 0;
    double n = ceil(dt / max_step - 1e-9);
    return n < 1.0 ? 1 : (int)n;
}

void rk4_advance(Rhs f, const void *ctx, int n_states, double *x, int n, double h) {
    /* the arithmetic of subpilot.sixdof_compiled.advance: _axpy and _rk4_sum, in order */
    double k1[RK4_MAX_STATES], k2[RK4_MAX_STATES], k3[RK4_MAX_STATES], k4[RK4_MAX_STATES], y[RK4_MAX_STATES];
    const double half = 0.5 * h, sixth = h / 6.0;
    for (int step = 0; step < n; step++) {
        f(ctx, x, k1);
        for (int i = 0; i < n_states; i++) y[i] = x[i] + half * k1[i];
        f(ctx, y, k2);
        for (int i = 0; i < n_states; i++) y[i] = x[i] + half * k2[i];
        f(ctx, y, k3);
        for (int i = 0; i < n_states; i++) y[i] = x[i] + h * k3[i];
        f(ctx, y, k4);
        for (int i = 0; i < n_states; i++)
            x[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

int invert(int n, const double *a, double *inv) {
    /* Gauss-Jordan elimination on [a | I] with partial pivoting */
    double w[16][32];
    if (n < 1 || n > 16) return 0;
    for (int i = 0; i < n; i++)
        for (int j = 0; j < 2 * n; j++) w[i][j] = j < n ? a[i * n + j] : (j - n == i ? 1.0 : 0.0);
    for (int col = 0; col < n; col++) {
        int pivot = col;
        for (int r = col + 1; r < n; r++)
            if (fabs(w[r][col]) > fabs(w[pivot][col])) pivot = r;
        if (!(fabs(w[pivot][col]) > 0.0) || !isfinite(w[pivot][col])) return 0;
        if (pivot != col) {
            double t[32];
            memcpy(t, w[col], sizeof t);
            memcpy(w[col], w[pivot], sizeof t);
            memcpy(w[pivot], t, sizeof t);
        }
        const double p = w[col][col];
        for (int j = 0; j < 2 * n; j++) w[col][j] /= p;
        for (int r = 0; r < n; r++) {
            if (r == col || w[r][col] == 0.0) continue;
            const double factor = w[r][col];
            for (int j = 0; j < 2 * n; j++) w[r][j] -= factor * w[col][j];
        }
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < n; j++) inv[i * n + j] = w[i][j + n];
    return 1;
}
