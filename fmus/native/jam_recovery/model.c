/*
 * JamRecovery: subpilot.recovery.JamRecovery for the native runtime, the native twin of the
 * Python FMU JamRecovery (no state; direct feedthrough of the two angles).  Traced from the
 * Python (jam_recovery_generated.h): recovery_start_s and the constants EVENT_TOLERANCE_S,
 * NORMAL, JAMMED, RECOVERING; here the branches of phase_at and outputs, line for line (held
 * to the Python bit for bit by tests/subpilot/test_native_switching.py).
 */
#include "config.h"
#include "model.h"
#include "jam_recovery_generated.h"

typedef struct { double recovery_time_s; } Jam;

const size_t MODEL_DATA_SIZE = sizeof(Jam);

int model_initialize(double *v, void *data, double t0, char *why) {
    Jam *j = data;
    (void)t0, (void)why;
    j->recovery_time_s = recovery_start_s(v[VR_jam_time_s], v[VR_reaction_s]);   /* JamRecovery.__init__ */
    return 1;
}

/* JamRecovery.phase_at */
static double phase_at(const Jam *j, const double *v, double t) {
    if (t + EVENT_TOLERANCE_S < v[VR_jam_time_s]) return NORMAL;
    if (v[VR_recovery] != 0.0 && t + EVENT_TOLERANCE_S >= j->recovery_time_s) return RECOVERING;
    return JAMMED;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    (void)v, (void)data, (void)t, (void)dt, (void)why;   /* no state */
    return 1;
}

/* JamRecovery.outputs (the inputs are finite: the runtime refuses others) */
int model_outputs(double *v, const void *data, double t, char *why) {
    const double phase = phase_at(data, v, t);
    (void)why;
    const double stern = v[VR_stern_plane_in_deg], bow = v[VR_bow_plane_command_in_deg];
    double *y = &v[FIRST_OUTPUT_VR];   /* stern_plane_deg, bow_plane_command_deg, speed_command_kn, blow_lb_s, phase */
    if (phase == NORMAL) {
        y[0] = stern, y[1] = bow, y[2] = v[VR_command_speed_kn], y[3] = 0.0;
    } else if (phase == JAMMED) {
        y[0] = v[VR_jam_deg], y[1] = bow, y[2] = v[VR_command_speed_kn], y[3] = 0.0;
    } else {
        y[0] = v[VR_jam_deg], y[1] = v[VR_recovery_bow_deg], y[2] = v[VR_recovery_speed_kn], y[3] = v[VR_recovery_blow_lb_s];
    }
    y[4] = phase;
    return 1;
}
