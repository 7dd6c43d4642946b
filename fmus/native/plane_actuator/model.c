/*
 * PlaneActuatorNative: subpilot.actuator.PlaneActuator for the native runtime, the
 * native twin of the Python FMU PlaneActuator.  The step is actuator_step.h's (the
 * Python's branches around the arithmetic traced from it); here only the mapping of
 * the variables onto one channel.
 */
#include "config.h"
#include "model.h"
#include "actuator_step.h"

const size_t MODEL_DATA_SIZE = sizeof(Actuator);

int model_initialize(double *v, void *data, double t0, char *why) {
    Actuator *a = data;
    if (!actuator_setup(a, v, VR_time_constant_s, VR_limiter_on, VR_command_limit_on, VR_max_angle_deg,
                        VR_speed_schedule_on, VR_schedule_gain_rad_per_ft, VR_rate_limit_deg_s,
                        v[VR_initial_angle_deg], "initial_angle_deg", why))
        return 0;
    return actuator_initialize(a, t0, v[VR_speed_fps], why);
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    Actuator *a = data;
    double x;
    if (!actuator_advance(a, &x, t, dt, v[VR_command_deg], v[VR_speed_fps], why)) return 0;
    a->x = x;
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    (void)t, (void)why;
    v[VR_angle_deg] = ((const Actuator *)data)->x;
    return 1;
}
