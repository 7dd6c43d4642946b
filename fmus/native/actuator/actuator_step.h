/*
 * The exact step of subpilot.actuator.PlaneActuator for the native actuators
 * (PlaneActuatorNative, PlaneActuatorsNative): the branches of PlaneActuator.advance,
 * angle_limit_deg and initialize, in their order, around the arithmetic traced from the
 * Python (actuator_generated.h: decay_factor, lag_approach, linear_phase_s, slew,
 * slew_end, scheduled_limit_deg, limit_line_ft).  No arithmetic is written here but the
 * clamp and the comparisons of the branches, so that the native step does the Python's
 * operations in the Python's order (bit for bit on one machine); the branches are held
 * to the Python by tests/subpilot/test_native_units.py over many random cases.
 */
#ifndef SUBPILOT_ACTUATOR_STEP_H
#define SUBPILOT_ACTUATOR_STEP_H

#include <math.h>

#include "model.h"
#include "numerics.h"
#include "actuator_generated.h"
#include "error_limit.h"

/* one channel: PlaneActuator's parameters as its constructor keeps them, and its angle */
typedef struct {
    double time_constant_s, max_angle_deg, schedule_deg_per_ft, rate; /* rate: inf without a rate limit */
    int limiter_on, command_limit_on, speed_schedule_on;
    double decay_h, decay;   /* exp(-h/T) of the last step size h (PlaneActuator._decay) */
    double x;                /* the angle, deg */
} Actuator;

/* PlaneActuator.__init__ (what RANGES does not check); 0 and why on failure */
static int actuator_setup(Actuator *a, const double *v, int vr_T, int vr_limiter, int vr_command_limit,
                          int vr_max, int vr_schedule_on, int vr_gain, int vr_rate, double initial,
                          const char *initial_name, char *why) {
    a->time_constant_s = v[vr_T];
    a->limiter_on = v[vr_limiter] != 0.0;
    a->command_limit_on = v[vr_command_limit] != 0.0;
    a->max_angle_deg = v[vr_max];
    a->speed_schedule_on = v[vr_schedule_on] != 0.0;
    a->rate = v[vr_rate] > 0.0 ? v[vr_rate] : INFINITY;
    a->schedule_deg_per_ft = v[vr_gain] * DEG_PER_RAD;
    a->decay_h = NAN, a->decay = NAN;
    if (a->limiter_on && !(initial >= -a->max_angle_deg && initial <= a->max_angle_deg)) {
        say(why, "%s = %.17g: must be a finite number >= %g and <= %g", initial_name, initial,
            -a->max_angle_deg, a->max_angle_deg);
        return 0;
    }
    a->x = initial;
    return 1;
}

/* PlaneActuator.angle_limit_deg (with compensators.positive_error_limit_ft); 0 and why on failure */
static int angle_limit_deg(const Actuator *a, double t, double speed_fps, double *lim, char *why) {
    if (!a->limiter_on) { *lim = INFINITY; return 1; }
    if (!a->speed_schedule_on) { *lim = a->max_angle_deg; return 1; }
    double lim_ft;
    if (!positive_error_limit_ft("PlaneActuator", t, speed_fps, &lim_ft, why)) return 0;
    *lim = scheduled_limit_deg(a->max_angle_deg, a->schedule_deg_per_ft, lim_ft);
    return 1;
}

/* PlaneActuator.initialize */
static int actuator_initialize(Actuator *a, double t0, double speed_fps, char *why) {
    double lim;
    if (!angle_limit_deg(a, t0, speed_fps, &lim, why)) return 0;
    a->x = fmin(lim, fmax(-lim, a->x));
    return 1;
}

static double actuator_decay(Actuator *a, double h) {
    if (h != a->decay_h) a->decay = decay_factor(h, a->time_constant_s), a->decay_h = h;
    return a->decay;
}

/* PlaneActuator.advance: the angle *x from t to t + dt, command c and speed held; 0 and why
 * on failure, *x untouched (inputs are finite: the runtime refuses others) */
static int actuator_advance(Actuator *a, double *x_out, double t, double dt, double c, double speed_fps,
                            char *why) {
    if (!(dt >= 0.0)) { say(why, "PlaneActuator: step dt = %.17g at t = %g s must be >= 0", dt, t); return 0; }
    double lim = INFINITY, x = a->x;
    if (a->limiter_on) {
        if (!angle_limit_deg(a, t, speed_fps, &lim, why)) return 0;
        x = clamp(x, lim);
        if (a->command_limit_on) c = clamp(c, lim);   /* the command limited before the lag */
    }
    if (dt == 0.0) { *x_out = x; return 1; }
    const double rate = a->rate;
    if (rate == INFINITY) {
        x = lag_approach(x, c, actuator_decay(a, dt));
    } else {
        const double T = a->time_constant_s, gap = c - x, linear_s = linear_phase_s(gap, rate, T);
        if (linear_s >= dt) x = slew(x, gap, rate, dt);
        else if (linear_s > 0.0) x = lag_approach(slew_end(c, gap, rate, T), c, decay_factor(dt - linear_s, T));
        else x = lag_approach(x, c, actuator_decay(a, dt));
    }
    *x_out = clamp(x, lim);
    return 1;
}

#endif
