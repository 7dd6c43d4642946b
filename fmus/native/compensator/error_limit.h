/*
 * The depth-error limit LIM(U) of section IV.B.c where it must be defined, for the native
 * actuators (their speed schedule) and the native steady-state decoupling: the branches of
 * subpilot.compensators.error_limit_ft and positive_error_limit_ft around the traced line
 * (limit_line_ft and the LIMIT_* constants of the unit's generated header, included first).
 */
#ifndef SUBPILOT_ERROR_LIMIT_H
#define SUBPILOT_ERROR_LIMIT_H

#include <math.h>

#include "model.h"

/* subpilot.compensators.positive_error_limit_ft: LIM(U) into *lim_ft, or 0 and why (saying
 * who, when and at which speed) where it is undefined (<= 0) or the speed is not finite */
static int positive_error_limit_ft(const char *who, double t, double speed_fps, double *lim_ft, char *why) {
    if (!isfinite(speed_fps)) {
        say(why, "%s: speed_fps = %.17g at t = %g s is not finite", who, speed_fps, t);
        return 0;
    }
    const double lim = speed_fps < LIMIT_BREAK_SPEED_FPS ? LIMIT_LOW_SPEED_FT : limit_line_ft(speed_fps);
    if (lim <= 0.0) {
        say(why, "%s: the error limit LIM(U) = %.4g ft is undefined (<= 0) at U = %.4g ft/s "
            "(%.3g kn), t = %g s; the thesis's limiter is defined below %.4g ft/s (%.3g kn)", who, lim,
            speed_fps, speed_fps * KN_PER_FPS, t, LIMIT_ZERO_SPEED_FPS, LIMIT_ZERO_SPEED_FPS * KN_PER_FPS);
        return 0;
    }
    *lim_ft = lim;
    return 1;
}

#endif
