/*
 * DesignedCompensator: subpilot.designed.DesignedCompensator for the native runtime, the native
 * twin of the Python FMU DesignedCompensator.  Traced from the Python
 * (designed_compensator_generated.h): the gain table designed_gains.json (data: no parameter of
 * the FMU changes it), the linear dynamics of the four regimes (designed.dynamics) and the
 * arithmetic of the law (initial_state, unclamped_commands, plane_schedule_rad,
 * order_error_and_rate_cap, governor_error_ft, error_band_ft, rate_toward_order,
 * limited_error_ft, reference_error_factor, commands_deg, the interpolation's fraction and blend,
 * fps_to_kn, limit_line_ft).  Here what is not an equation, in the Python's order: the branches of
 * scheduled, band, plane_limit_rad and _law, and advance's exact ZOH (runtime/numerics.c's zoh,
 * where Python has designed.expm, a Taylor series: equal to rounding) kept for the last few
 * (step, regime) pairs as the Python keeps its _maps.
 */
#include <math.h>
#include <string.h>

#include "config.h"
#include "model.h"
#include "numerics.h"
#include "designed_compensator_generated.h"
#include "error_limit.h"

#define N_MODES (N_SPEEDS * 4)   /* (band, integrating, tracking): DesignedCompensator._a's keys */
#define MAPS 8                   /* the (step, regime) maps kept (Python: up to 512) */

typedef struct {
    double h;   /* the step (NAN: empty) */
    int mode;
    double ad[DESIGNED_STATES * DESIGNED_STATES], bd[DESIGNED_STATES * DESIGNED_HELD];
} StepMap;

typedef struct {
    int command_limit_on;
    double reference_factor[N_SPEEDS];   /* DesignedCompensator._ref_factors */
    double x[DESIGNED_STATES];           /* STATES */
    StepMap maps[MAPS];
    int next_map;
} Designed;

const size_t MODEL_DATA_SIZE = sizeof(Designed);

static const char *const WHO = "DesignedCompensator";

int model_initialize(double *v, void *data, double t0, char *why) {
    Designed *d = data;
    (void)t0, (void)why;
    d->command_limit_on = v[VR_command_limit_on] != 0.0;
    for (int b = 0; b < N_SPEEDS; b++) d->reference_factor[b] = reference_error_factor(REFERENCE_OMEGA_RAD_S[b],
                                                                                       REFERENCE_DAMPING[b]);
    for (int k = 0; k < MAPS; k++) d->maps[k].h = NAN;
    d->next_map = 0;
    initial_state(v[VR_depth_ft], v[VR_pitch_deg], d->x);   /* initialize (the inputs are finite: the runtime) */
    return 1;
}

/* DesignedCompensator.scheduled: the 21 numbers at speed_fps */
static void scheduled(double speed_fps, double row[SCHEDULED]) {
    const double kn = fps_to_kn(speed_fps);
    if (kn <= SPEEDS_KN[0] || kn >= SPEEDS_KN[N_SPEEDS - 1]) {
        memcpy(row, ROWS[kn <= SPEEDS_KN[0] ? 0 : N_SPEEDS - 1], sizeof(double) * SCHEDULED);
        return;
    }
    int i = 0;   /* bisect.bisect_right(speeds, kn) - 1 */
    while (i + 1 < N_SPEEDS && SPEEDS_KN[i + 1] <= kn) i++;
    const double f = fraction(kn, SPEEDS_KN[i], SPEEDS_KN[i + 1]);
    for (int k = 0; k < SCHEDULED; k++) row[k] = blend(ROWS[i][k], ROWS[i + 1][k], f);
}

/* DesignedCompensator.band */
static int band(double speed_fps) {
    const double kn = fps_to_kn(speed_fps);
    int i = -1;
    while (i + 1 < N_SPEEDS && SPEEDS_KN[i + 1] <= kn) i++;
    return i < 0 ? 0 : i;
}

/* DesignedCompensator._law: the held inputs, the clamped commands (rad) and the regime; 0 and why
 * where the plane schedule is undefined */
static int law(const Designed *d, const double *v, double t, const double *x, double held[DESIGNED_HELD],
               double commands[2], int *mode, char *why) {
    const double z_o = v[VR_ordered_depth_ft], z = v[VR_depth_ft], u = v[VR_speed_fps];
    double row[SCHEDULED], c[4];
    scheduled(u, row);
    const double v_max = row[19], a_max = row[20], z_r = x[0], v_r = x[1], zd = x[3];
    unclamped_commands(x, row, v[VR_ordered_pitch_deg], z, v[VR_pitch_deg], c);
    const double th = c[0], th_ref = c[1];
    double cs = c[2], cb = c[3];
    double lim = INFINITY;   /* plane_limit_rad */
    if (d->command_limit_on) {
        double lim_ft;
        if (!positive_error_limit_ft(WHO, t, u, &lim_ft, why)) return 0;
        lim = plane_schedule_rad(v[VR_max_angle_deg], v[VR_schedule_gain_rad_per_ft], lim_ft);
    }
    const int clamped = fabs(cs) > lim || fabs(cb) > lim;
    if (clamped) cs = clamp(cs, lim), cb = clamp(cb, lim);
    int tracking = 0;
    const int b = band(u);
    const double factor = d->reference_factor[b];
    double error_cap[2], r;
    order_error_and_rate_cap(z_o, z_r, v_max, a_max, error_cap);
    const double e = error_cap[0], v_cap = error_cap[1];
    if (clamped) {
        const double s = e >= 0.0 ? 1.0 : -1.0;
        r = governor_error_ft(factor, s, zd, v_cap);
    } else {
        tracking = fabs(e) <= error_band_ft(factor, v_max) && !(rate_toward_order(v_r, e) > 0.0 && fabs(v_r) > v_cap);
        r = tracking ? z_o : limited_error_ft(factor, v_cap, e);
    }
    held[0] = r, held[1] = z, held[2] = th, held[3] = th_ref, held[4] = cs, held[5] = cb;
    commands[0] = cs, commands[1] = cb;
    *mode = (b * 2 + !clamped) * 2 + tracking;
    return 1;
}

/* DesignedCompensator._step_map: the exact ZOH of the regime's dynamics over h, computed once */
static const StepMap *step_map(Designed *d, double h, int mode) {
    for (int k = 0; k < MAPS; k++)
        if (d->maps[k].h == h && d->maps[k].mode == mode) return &d->maps[k];
    StepMap *map = &d->maps[d->next_map];
    d->next_map = (d->next_map + 1) % MAPS;
    const int b = mode / 4, integrating = (mode / 2) % 2, tracking = mode % 2;
    double a[DESIGNED_STATES][DESIGNED_STATES], bb[DESIGNED_STATES][DESIGNED_HELD];
    const double w = REFERENCE_OMEGA_RAD_S[b], zeta = REFERENCE_DAMPING[b];
    if (integrating && tracking) dynamics_11(STRUCTURE[0], STRUCTURE[1], STRUCTURE[2], w, zeta, a, bb);
    else if (integrating) dynamics_10(STRUCTURE[0], STRUCTURE[1], STRUCTURE[2], w, zeta, a, bb);
    else if (tracking) dynamics_01(STRUCTURE[0], STRUCTURE[1], STRUCTURE[2], w, zeta, a, bb);
    else dynamics_00(STRUCTURE[0], STRUCTURE[1], STRUCTURE[2], w, zeta, a, bb);
    zoh(DESIGNED_STATES, DESIGNED_HELD, &a[0][0], &bb[0][0], h, map->ad, map->bd);
    map->h = h, map->mode = mode;
    return map;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    Designed *d = data;
    if (!(dt > 0.0)) {
        if (!(dt >= 0.0)) { say(why, "%s: step dt = %.17g at t = %g s must be >= 0", WHO, dt, t); return 0; }
        return 1;
    }
    double held[DESIGNED_HELD], commands[2], x[DESIGNED_STATES];
    int mode;
    if (!law(d, v, t, d->x, held, commands, &mode, why)) return 0;
    const StepMap *map = step_map(d, dt, mode);
    for (int i = 0; i < DESIGNED_STATES; i++)
        x[i] = affine_sum(DESIGNED_STATES, &map->ad[i * DESIGNED_STATES], DESIGNED_HELD, &map->bd[i * DESIGNED_HELD],
                          d->x, held);
    for (int i = 0; i < DESIGNED_STATES; i++)
        if (!isfinite(x[i])) { say(why, "%s: non-finite state at t = %g s", WHO, t + dt); return 0; }
    memcpy(d->x, x, sizeof x);
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    const Designed *d = data;
    double held[DESIGNED_HELD], commands[2];
    int mode;
    if (!law(d, v, t, d->x, held, commands, &mode, why)) return 0;
    commands_deg(commands[0], commands[1], &v[FIRST_OUTPUT_VR]);
    return 1;
}
