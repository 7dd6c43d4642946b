/*
 * TotalDecoupling: subpilot.compensators.TotalDecoupling for the native runtime, the native
 * twin of the Python FMU TotalDecoupling.  Traced from the Python
 * (total_decoupling_generated.h): the filter's matrices (numbers: the c_ij are printed for
 * 9 kn), the errors (ordered_minus_measured) and the limit's ramp (ramp_limit_ft).  The
 * filter's exact ZOH step is compensator_step.h's; here the constructor's check of
 * limit_final_ft and the branches of error_limit_at and _errors, in the Python's order.
 */
#include <math.h>

#include "config.h"
#include "model.h"
#include "total_decoupling_generated.h"
#include "compensator_step.h"

typedef struct {
    int error_limit_on;
    Compensator filter;
} Decoupling;

const size_t MODEL_DATA_SIZE = sizeof(Decoupling);

static const char *const WHO = "TotalDecoupling";

int model_initialize(double *v, void *data, double t0, char *why) {
    Decoupling *d = data;
    (void)t0;
    if (!(v[VR_limit_final_ft] >= v[VR_limit_initial_ft])) {   /* check_number(minimum=limit_initial_ft) */
        say(why, "limit_final_ft = %.17g: must be a finite number >= %g", v[VR_limit_final_ft], v[VR_limit_initial_ft]);
        return 0;
    }
    d->error_limit_on = v[VR_error_limit_on] != 0.0;
    double a[FILTER_STATES][FILTER_STATES], b[FILTER_STATES][2], c[2][FILTER_STATES], dd[2][2];
    total_decoupling_matrices(a, b, c, dd);
    compensator_setup(&d->filter, FILTER_STATES, &a[0][0], &b[0][0], &c[0][0], &dd[0][0]);
    return 1;
}

/* TotalDecoupling.error_limit_at, with the limiter on */
static double error_limit_at(const double *v, double t) {
    if (t < v[VR_limit_ramp_start_s]) return v[VR_limit_initial_ft];
    const double ramp = ramp_limit_ft(v[VR_limit_initial_ft], v[VR_limit_rate_ft_s], v[VR_limit_ramp_start_s], t);
    return ramp < v[VR_limit_final_ft] ? ramp : v[VR_limit_final_ft];   /* Python's min(final, ramp) */
}

/* TotalDecoupling._errors: (e_z ft, e_th rad), the depth error limited */
static int errors(const void *unit, const double *v, double t, double e[2], char *why) {
    const Decoupling *d = unit;
    ordered_minus_measured(v[VR_ordered_depth_ft], v[VR_ordered_pitch_deg], v[VR_depth_ft], v[VR_pitch_deg], e);
    if (!(isfinite(e[0]) && isfinite(e[1]))) { say(why, "%s: non-finite input at t = %g s", WHO, t); return 0; }
    if (d->error_limit_on) {
        const double lim = error_limit_at(v, t);
        e[0] = clamp(e[0], lim);
    }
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
