/*
 * SteadyStateDecoupling: subpilot.compensators.SteadyStateDecoupling for the native runtime,
 * the native twin of the Python FMU SteadyStateDecoupling.  Traced from the Python
 * (steady_state_decoupling_generated.h): the filter's matrices as expressions of the six
 * parameters (compensators.steady_state_system through subpilot.lti), the errors
 * (ordered_minus_measured), the line of LIM(U) and kn_to_fps.  The filter's exact ZOH step is
 * compensator_step.h's, the limit's branches error_limit.h's; here the constructor's check of
 * the command speed and the branches of error_limit_at and _errors, in the Python's order.
 */
#include <math.h>

#include "config.h"
#include "model.h"
#include "steady_state_decoupling_generated.h"
#include "error_limit.h"
#include "compensator_step.h"

typedef struct {
    int error_limit_on, use_measured_speed;
    double command_limit_ft;   /* LIM(U) at the command speed (SteadyStateDecoupling._command_limit_ft) */
    Compensator filter;
} Decoupling;

const size_t MODEL_DATA_SIZE = sizeof(Decoupling);

static const char *const WHO = "SteadyStateDecoupling";

int model_initialize(double *v, void *data, double t0, char *why) {
    Decoupling *d = data;
    (void)t0;
    d->error_limit_on = v[VR_error_limit_on] != 0.0;
    d->use_measured_speed = v[VR_limit_speed_source] == 0.0;   /* CHOICES_limit_speed_source[0]: "measured" */
    const double speed_fps = kn_to_fps(v[VR_command_speed_kn]);
    d->command_limit_ft = speed_fps < LIMIT_BREAK_SPEED_FPS ? LIMIT_LOW_SPEED_FT : limit_line_ft(speed_fps);
    if (d->error_limit_on && !d->use_measured_speed && d->command_limit_ft <= 0.0) {
        say(why, "command_speed_kn = %.17g: must be > 0 and < %.4g kn, where the error limit LIM(U) is defined",
            v[VR_command_speed_kn], LIMIT_ZERO_SPEED_FPS * KN_PER_FPS);
        return 0;
    }
    double a[FILTER_STATES][FILTER_STATES], b[FILTER_STATES][2], c[2][FILTER_STATES], dd[2][2];
    steady_state_matrices(v[VR_K1], v[VR_K2], v[VR_depth_zero_rad_s], v[VR_depth_pole_rad_s],
                          v[VR_pitch_zero_rad_s], v[VR_pitch_pole_rad_s], a, b, c, dd);
    compensator_setup(&d->filter, FILTER_STATES, &a[0][0], &b[0][0], &c[0][0], &dd[0][0]);
    return 1;
}

/* SteadyStateDecoupling._errors: (e_th rad, e_z ft), the depth error limited */
static int errors(const void *unit, const double *v, double t, double e[2], char *why) {
    const Decoupling *d = unit;
    double raw[2];
    ordered_minus_measured(v[VR_ordered_depth_ft], v[VR_ordered_pitch_deg], v[VR_depth_ft], v[VR_pitch_deg], raw);
    if (!(isfinite(raw[0]) && isfinite(raw[1]))) { say(why, "%s: non-finite input at t = %g s", WHO, t); return 0; }
    if (d->error_limit_on) {
        double lim = d->command_limit_ft;
        if (d->use_measured_speed && !positive_error_limit_ft(WHO, t, v[VR_speed_fps], &lim, why)) return 0;
        raw[0] = clamp(raw[0], lim);
    }
    e[0] = raw[1], e[1] = raw[0];
    return 1;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    Decoupling *d = data;
    return compensator_advance(&d->filter, WHO, errors, d, v, t, dt, why);
}

int model_outputs(double *v, const void *data, double t, char *why) {
    const Decoupling *d = data;
    return compensator_outputs(&d->filter, errors, d, v, t, &v[FIRST_OUTPUT_VR], why);
}
