/*
 * SignalGenerator: subpilot.signal_generator.SignalGenerator for the native runtime, the native
 * twin of the Python FMU SignalGenerator (no state, no inputs).  Its arithmetic is traced from
 * the Python (signal_generator_generated.h: taken_from_s, pulse_end_s, sine_value and
 * subpilot.interpolation's fraction and blend); here the constructor's checks beyond RANGES and
 * the branches of value_at, line for line and in their order (held to the Python bit for bit by
 * tests/subpilot/test_native_switching.py).
 */
#include <stdio.h>
#include <string.h>

#include "config.h"
#include "model.h"
#include "signal_generator_generated.h"

typedef struct {
    int kind, interpolation, n;
    double times[MAX_BREAKPOINTS], values[MAX_BREAKPOINTS], shifted[MAX_BREAKPOINTS];
} Signal;

const size_t MODEL_DATA_SIZE = sizeof(Signal);

int model_initialize(double *v, void *data, double t0, char *why) {
    Signal *g = data;
    (void)t0;
    g->kind = (int)v[VR_kind], g->interpolation = (int)v[VR_interpolation], g->n = (int)v[VR_breakpoints];
    for (int k = 0; k < g->n; k++) g->times[k] = v[TIME_VRS[k]], g->values[k] = v[VALUE_VRS[k]];
    if (g->kind == KIND_pulse && v[VR_duration_s] < 0.0) {
        say(why, "duration_s = %.17g: must be >= 0", v[VR_duration_s]);
        return 0;
    }
    if (g->kind == KIND_piecewise)
        for (int k = 1; k < g->n; k++)
            if (g->times[k] < g->times[k - 1]) {
                char list[WHY_SIZE / 2] = "";
                for (int j = 0; j < g->n; j++)
                    snprintf(list + strlen(list), sizeof list - strlen(list), "%s%.17g", j ? ", " : "", g->times[j]);
                say(why, "time_1_s ... time_%d_s = [%s]: must be non-decreasing", g->n, list);
                return 0;
            }
    for (int k = 0; k < g->n; k++) g->shifted[k] = taken_from_s(g->times[k]);
    return 1;
}

/* SignalGenerator.value_at */
static double value_at(const Signal *g, const double *v, double t) {
    switch (g->kind) {
    case KIND_constant:
        return v[VR_value];
    case KIND_step:
        return t >= taken_from_s(v[VR_time_s]) ? v[VR_final] : v[VR_initial];
    case KIND_pulse: {
        const int inside = taken_from_s(v[VR_start_s]) <= t
                           && t < taken_from_s(pulse_end_s(v[VR_start_s], v[VR_duration_s]));
        return inside ? v[VR_value] : v[VR_base];
    }
    case KIND_sine:
        if (t < taken_from_s(v[VR_start_s])) return v[VR_offset];
        return sine_value(v[VR_offset], v[VR_amplitude], v[VR_omega_rad_s], v[VR_phase_rad], v[VR_start_s], t);
    default:   /* piecewise: i = bisect.bisect_right(shifted, t) - 1 (the times are non-decreasing) */
        break;
    }
    int i = -1;
    while (i + 1 < g->n && g->shifted[i + 1] <= t) i++;
    if (i < 0) return g->values[0];
    if (g->interpolation == INTERPOLATION_hold || i == g->n - 1) return g->values[i];
    const double t0 = g->times[i], t1 = g->times[i + 1];
    if (t1 <= t0) return g->values[i + 1];
    return blend(g->values[i], g->values[i + 1], fraction(t, t0, t1));
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    (void)v, (void)data;
    if (!(dt >= 0.0)) { say(why, "SignalGenerator: step dt = %.17g at t = %g s must be >= 0", dt, t); return 0; }
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    (void)why;
    const double y = value_at(data, v, t);
    for (int vr = 0; vr < N_VARIABLES; vr++)   /* every output the same value (SignalGenerator.outputs) */
        if (VARIABLES[vr].causality == CAUSALITY_OUTPUT) v[vr] = y;
    return 1;
}
