/*
 * ZigZag: subpilot.zigzag.ZigZag for the native runtime, the native twin of the Python FMU
 * ZigZag.  Its arithmetic is traced from the Python (zigzag_generated.h: signed_change_deg,
 * surface_command_deg, EXECUTE_TOLERANCE_S); here the branches of ZigZag.__init__'s checks
 * beyond RANGES, _reset, initialize, _update and outputs, line for line and in their order
 * (held to the Python bit for bit by tests/subpilot/test_native_switching.py).
 */
#include <math.h>

#include "config.h"
#include "model.h"
#include "zigzag_generated.h"

/* ZigZag's state, as its get_state lists it */
typedef struct {
    int started;
    double sign;      /* the command's sign: 0 before the first execute, then +-1 */
    int count;        /* reversals made */
    double r0;        /* the response at the first execute, deg */
    double extreme;   /* the least signed change since the last reversal */
    int finished;
} ZigZagState;

const size_t MODEL_DATA_SIZE = sizeof(ZigZagState);

/* ZigZag._update: the switching at time t for the response held from t on */
static void update(ZigZagState *z, const double *v, double t, double response) {
    if (!z->started) {
        if (t + EXECUTE_TOLERANCE_S < v[VR_execute_time_s]) return;
        z->started = 1, z->sign = v[VR_first_sign], z->r0 = response;
    }
    const double change = signed_change_deg(z->sign, v[VR_response_sign], response, z->r0);
    if (z->count < v[VR_reversals]) {
        if (change >= v[VR_trigger_deg]) {
            z->sign = -z->sign;
            z->count += 1;
            z->extreme = INFINITY;
        }
        return;
    }
    if (!z->finished) {
        if (change > z->extreme) z->finished = 1;
        z->extreme = change < z->extreme ? change : z->extreme;   /* Python's min(extreme, change) */
    }
}

int model_initialize(double *v, void *data, double t0, char *why) {
    ZigZagState *z = data;
    static const int signs[2] = {VR_first_sign, VR_response_sign};
    for (int i = 0; i < 2; i++)
        if (v[signs[i]] != 1.0 && v[signs[i]] != -1.0) {
            say(why, "%s = %.17g: must be +1 or -1", VARIABLES[signs[i]].name, v[signs[i]]);
            return 0;
        }
    if (v[VR_reversals] != floor(v[VR_reversals])) {
        say(why, "reversals = %.17g: must be a whole number", v[VR_reversals]);
        return 0;
    }
    /* _reset */
    z->started = 0, z->sign = 0.0, z->count = 0, z->r0 = 0.0, z->extreme = INFINITY, z->finished = 0;
    update(z, v, t0, v[VR_response_deg]);
    return 1;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    (void)dt, (void)why;
    update(data, v, t, v[VR_response_deg]);   /* ZigZag.advance */
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    const ZigZagState *z = data;
    (void)t, (void)why;
    v[VR_command_deg] = surface_command_deg(z->sign, v[VR_amplitude_deg]);
    v[VR_reversal_count] = (double)z->count;
    v[VR_finished] = z->finished ? 1.0 : 0.0;
    return 1;
}
