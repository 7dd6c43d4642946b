/*
 * LinearPlantNative: subpilot.plant.LinearPlant for the native runtime, the native twin
 * of the Python FMU LinearPlant.  The equations are traced from the Python
 * (linear_plant_generated.h: equation (7)'s matrices, the closed-form RK4 map, the
 * initial state, the outputs); here what is not an equation, in LinearPlant's order:
 * the constructor's pitch check, the sub-steps with their map cached per sub-step size,
 * the map applied as LinearPlant.advance writes it (the same sums in the same order) and
 * the state check of _PlantUnit._check.
 */
#include <math.h>

#include "config.h"
#include "model.h"
#include "numerics.h"
#include "linear_plant_generated.h"

static const double MAX_PITCH_DEG = 85.0;   /* subpilot.plant.MAX_PITCH_DEG */

typedef struct {
    double u_c, a[2][3], b[2][2];
    double h, phi[4][4], gamma[4][2];    /* the RK4 map of the sub-step h (LinearPlant._rk4_maps) */
    double x[4];                         /* LinearPlant.STATE_NAMES */
} LinearData;

const size_t MODEL_DATA_SIZE = sizeof(LinearData);

int model_initialize(double *v, void *data, double t0, char *why) {
    LinearData *d = data;
    (void)t0;
    if (!(fabs(v[VR_initial_pitch_deg]) < MAX_PITCH_DEG)) {
        say(why, "initial_pitch_deg=%.17g; allowed: |pitch| < %.1f", v[VR_initial_pitch_deg], MAX_PITCH_DEG);
        return 0;
    }
    d->u_c = kn_to_fps(v[VR_command_speed_kn]);
    linear_matrices(&LINEAR_NOMINAL, d->u_c, d->a, d->b);
    d->h = NAN;
    linear_initial_state(d->u_c, v[VR_initial_pitch_deg], v[VR_initial_depth_ft], d->x);
    return 1;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    static const char *const names[4] = {"z_dot_fps", "q_rad_s", "pitch_rad", "depth_ft"};
    LinearData *d = data;
    const int n = substeps(dt, v[VR_max_substep_s]);
    if (n == 0) return 1;
    const double h = dt / n;
    if (h != d->h) rk4_map(d->a, d->b, h, d->phi, d->gamma), d->h = h;
    const double (*p)[4] = d->phi, (*g)[2] = d->gamma;
    const double ds = v[VR_stern_plane_deg] * RAD_PER_DEG, db = v[VR_bow_plane_deg] * RAD_PER_DEG;
    double x0 = d->x[0], x1 = d->x[1], x2 = d->x[2], x3 = d->x[3];
    for (int k = 0; k < n; k++) {
        const double y0 = p[0][0] * x0 + p[0][1] * x1 + p[0][2] * x2 + p[0][3] * x3 + g[0][0] * ds + g[0][1] * db;
        const double y1 = p[1][0] * x0 + p[1][1] * x1 + p[1][2] * x2 + p[1][3] * x3 + g[1][0] * ds + g[1][1] * db;
        const double y2 = p[2][0] * x0 + p[2][1] * x1 + p[2][2] * x2 + p[2][3] * x3 + g[2][0] * ds + g[2][1] * db;
        const double y3 = p[3][0] * x0 + p[3][1] * x1 + p[3][2] * x2 + p[3][3] * x3 + g[3][0] * ds + g[3][1] * db;
        x0 = y0, x1 = y1, x2 = y2, x3 = y3;
    }
    const double x[4] = {x0, x1, x2, x3};
    for (int i = 0; i < 4; i++)
        if (!isfinite(x[i])) { say(why, "LinearPlant at t=%.6g s: state %s is %g", t + dt, names[i], x[i]); return 0; }
    for (int i = 0; i < 4; i++) d->x[i] = x[i];
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    const LinearData *d = data;
    (void)t, (void)why;
    linear_outputs(v[VR_command_speed_kn], d->u_c, d->x, &v[FIRST_OUTPUT_VR]);
    return 1;
}
