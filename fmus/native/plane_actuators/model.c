/*
 * PlaneActuatorsNative: subpilot.actuator.PlaneActuators for the native runtime (stern
 * plane, bow plane, rudder; the speed shared, the rudder on its fixed limit), the native
 * twin of the Python FMU PlaneActuators.  Each channel's step is actuator_step.h's.
 */
#include "config.h"
#include "model.h"
#include "actuator_step.h"

typedef struct { Actuator channel[3]; } Actuators;   /* PlaneActuators.CHANNELS */

const size_t MODEL_DATA_SIZE = sizeof(Actuators);

static const int COMMAND[3] = {VR_stern_plane_command_deg, VR_bow_plane_command_deg, VR_rudder_command_deg};
static const int INITIAL[3] = {VR_initial_stern_plane_deg, VR_initial_bow_plane_deg, VR_initial_rudder_deg};

int model_initialize(double *v, void *data, double t0, char *why) {
    Actuators *d = data;
    for (int i = 0; i < 3; i++) {
        Actuator *a = &d->channel[i];
        if (!actuator_setup(a, v, VR_time_constant_s, VR_limiter_on, VR_command_limit_on, VR_max_angle_deg,
                            VR_speed_schedule_on, VR_schedule_gain_rad_per_ft, VR_rate_limit_deg_s,
                            v[INITIAL[i]], VARIABLES[INITIAL[i]].name, why))
            return 0;
        if (i == 2) a->speed_schedule_on = 0;   /* the rudder keeps its fixed max_angle_deg */
    }
    for (int i = 0; i < 3; i++)
        if (!actuator_initialize(&d->channel[i], t0, v[VR_speed_fps], why)) return 0;
    return 1;
}

int model_step(double *v, void *data, double t, double dt, char *why) {
    Actuators *d = data;
    double x[3];
    for (int i = 0; i < 3; i++)   /* stern, bow, rudder, as PlaneActuators.advance */
        if (!actuator_advance(&d->channel[i], &x[i], t, dt, v[COMMAND[i]], v[VR_speed_fps], why)) return 0;
    for (int i = 0; i < 3; i++) d->channel[i].x = x[i];
    return 1;
}

int model_outputs(double *v, const void *data, double t, char *why) {
    const Actuators *d = data;
    (void)t, (void)why;
    v[VR_stern_plane_deg] = d->channel[0].x, v[VR_bow_plane_deg] = d->channel[1].x, v[VR_rudder_deg] = d->channel[2].x;
    return 1;
}
