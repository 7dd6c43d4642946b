/*
 * PlaneActuatorNative: the plane (and rudder) actuator as a native FMI 2.0
 * Co-Simulation FMU, with no Python at run time.
 *
 * A second exporter's copy of fmus/subpilot/actuator.py (PlaneActuator), with the
 * same variables (names, causality, units and value references) as the pythonfmu
 * FMU PlaneActuator, so either can be used in a scenario.  The math is a line-by-
 * line port of PlaneActuator.initialize/advance/outputs and of the error limiter
 * LIM(U) (subpilot.compensators.error_limit_ft, thesis section IV.B.c); results
 * agree with the Python FMU to rounding (tests/test_native_actuator.py).
 *
 * Thesis section II.C.3: a first-order lag angle' = (command - angle)/T, T =
 * 0.667 s (DSL REALPL(0., .667, ...)), a position limit of 35 deg or the speed
 * schedule min(35 deg, 0.015 rad/ft * LIM(U)) on the angle and, optionally
 * (command_limit_on), on the command before the lag, an optional rate limit, no
 * wind-up.
 * Over a communication step the command and the speed are held and the motion is
 * solved exactly: linear at the rate limit while the lag would move faster, then
 * the exponential approach; the end point is clamped at the position limit.
 *
 * Layout, after the FMI Reference FMUs: the model (its variables as a struct, its
 * checks and its step) first; the FMI 2.0 API, which knows nothing of the model
 * but its value references, after it.
 *
 * Built by fmus/native/build_native.py (cc -shared -fPIC -O2 -ffp-contract=off,
 * with the FMI 2.0 headers shipped by fmpy).
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MODEL_IDENTIFIER "PlaneActuatorNative"
/* must equal the guid of fmus/native/PlaneActuatorNative.xml (build_native.py checks) */
#define MODEL_GUID "{3c5e8a1e-1976-4b2d-9c11-a0c7e5a7b001}"

/* ========================================================================== */
/* The model                                                                  */
/* ========================================================================== */

/* value references: those of the pythonfmu FMU (inputs, output, parameters) */
enum {
    VR_COMMAND_DEG = 0,
    VR_SPEED_FPS = 1,
    VR_ANGLE_DEG = 2,
    VR_TIME_CONSTANT_S = 3,
    VR_LIMITER_ON = 4,
    VR_MAX_ANGLE_DEG = 5,
    VR_SPEED_SCHEDULE_ON = 6,
    VR_SCHEDULE_GAIN_RAD_PER_FT = 7,
    VR_RATE_LIMIT_DEG_S = 8,
    VR_INITIAL_ANGLE_DEG = 9,
    VR_COMMAND_LIMIT_ON = 10,   /* added last: the earlier value references unchanged */
    N_VR = 11
};

static const char *const VARIABLE_NAMES[N_VR] = {
    "command_deg", "speed_fps", "angle_deg", "time_constant_s", "limiter_on",
    "max_angle_deg", "speed_schedule_on", "schedule_gain_rad_per_ft",
    "rate_limit_deg_s", "initial_angle_deg", "command_limit_on"};

/* subpilot.conversions.DEG_PER_RAD */
static const double DEG_PER_RAD = 180.0 / 3.141592653589793;

/* the error limit LIM(U) of section IV.B.c (subpilot.compensators) */
static const double LIMIT_BREAK_SPEED_FPS = 11.82;
static const double LIMIT_LOW_SPEED_FT = 40.0;
static const double LIMIT_SLOPE_S = -1.6655;
static const double LIMIT_INTERCEPT_FT = 59.6875;
static const double FT_PER_S_PER_KN = 6080.0 / 3600.0;

/* Everything an FMU state holds: parameters, inputs, the angle, the clock. */
typedef struct {
    /* parameters */
    double time_constant_s;
    int limiter_on;
    int command_limit_on;
    double max_angle_deg;
    int speed_schedule_on;
    double schedule_gain_rad_per_ft;
    double rate_limit_deg_s;
    double initial_angle_deg;
    /* inputs */
    double command_deg;
    double speed_fps;
    /* state */
    double angle_deg;   /* the output, valid after initialization */
    double t0_s;        /* start time (fmi2SetupExperiment) */
    double time_s;      /* time of the last completed step */
    int phase;          /* Phase below */
} Model;

static void set_start_values(Model *m) {
    m->time_constant_s = 0.667;
    m->limiter_on = 1;
    m->command_limit_on = 0;
    m->max_angle_deg = 35.0;
    m->speed_schedule_on = 0;
    m->schedule_gain_rad_per_ft = 0.015;
    m->rate_limit_deg_s = 0.0;
    m->initial_angle_deg = 0.0;
    m->command_deg = 0.0;
    m->speed_fps = 0.0;
    m->angle_deg = 0.0;
    m->t0_s = 0.0;
    m->time_s = 0.0;
}

/* error_limit_ft(speed): 40 ft below 11.82 ft/s, else -1.6655 U + 59.6875 */
static double error_limit_ft(double speed_fps) {
    if (speed_fps < LIMIT_BREAK_SPEED_FPS) return LIMIT_LOW_SPEED_FT;
    return LIMIT_SLOPE_S * speed_fps + LIMIT_INTERCEPT_FT;
}

/* Python's min(a, b) and max(a, b): the first argument unless the second is
 * strictly smaller (larger); kept literally so that signed zeros agree too. */
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

static double clamp(double x, double lim) { return py_min(lim, py_max(-lim, x)); }

/* a message buffer filled by a failing model function */
typedef struct { char text[1024]; } Why;

static void why(Why *w, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(w->text, sizeof w->text, fmt, ap);
    va_end(ap);
}

static int check_number(Why *w, const char *name, double value, int has_min, double minimum,
                        int exclusive_min, int has_max, double maximum) {
    int ok = isfinite(value)
             && !(has_min && (exclusive_min ? value <= minimum : value < minimum))
             && !(has_max && value > maximum);
    if (ok) return 1;
    char range[128] = "";
    if (has_min && has_max)
        snprintf(range, sizeof range, " %s %g and <= %g", exclusive_min ? ">" : ">=", minimum, maximum);
    else if (has_min)
        snprintf(range, sizeof range, " %s %g", exclusive_min ? ">" : ">=", minimum);
    else if (has_max)
        snprintf(range, sizeof range, " <= %g", maximum);
    why(w, "invalid parameter: %s = %.17g: must be a finite number%s", name, value, range);
    return 0;
}

/* PlaneActuator.__init__'s checks */
static int check_parameters(const Model *m, Why *w) {
    if (!check_number(w, "time_constant_s", m->time_constant_s, 1, 0.0, 1, 0, 0.0)) return 0;
    if (!check_number(w, "max_angle_deg", m->max_angle_deg, 1, 0.0, 1, 0, 0.0)) return 0;
    if (!check_number(w, "schedule_gain_rad_per_ft", m->schedule_gain_rad_per_ft, 1, 0.0, 1, 0, 0.0)) return 0;
    if (!check_number(w, "rate_limit_deg_s", m->rate_limit_deg_s, 1, 0.0, 0, 0, 0.0)) return 0;
    if (m->limiter_on)
        return check_number(w, "initial_angle_deg", m->initial_angle_deg,
                            1, -m->max_angle_deg, 0, 1, m->max_angle_deg);
    return check_number(w, "initial_angle_deg", m->initial_angle_deg, 0, 0.0, 0, 0, 0.0);
}

/* PlaneActuator.angle_limit_deg: the position limit in force for the speed, deg
 * (inf with the limiter off); 0 with a message where LIM(U) is undefined. */
static int angle_limit_deg(const Model *m, double t, double speed_fps, double *lim, Why *w) {
    if (!m->limiter_on) { *lim = INFINITY; return 1; }
    if (!m->speed_schedule_on) { *lim = m->max_angle_deg; return 1; }
    if (!isfinite(speed_fps)) {
        why(w, "speed_fps = %g at t = %g s is not finite", speed_fps, t);
        return 0;
    }
    double lim_ft = error_limit_ft(speed_fps);
    if (lim_ft <= 0.0) {
        double zero_fps = -LIMIT_INTERCEPT_FT / LIMIT_SLOPE_S;
        why(w, "the error limit LIM(U) = %.4g ft is undefined (<= 0) at U = %.4g ft/s (%.3g kn), "
               "t = %g s; the thesis's limiter is defined below %.4g ft/s (%.3g kn)",
            lim_ft, speed_fps, speed_fps / FT_PER_S_PER_KN, t, zero_fps, zero_fps / FT_PER_S_PER_KN);
        return 0;
    }
    *lim = py_min(m->max_angle_deg, m->schedule_gain_rad_per_ft * DEG_PER_RAD * lim_ft);
    return 1;
}

/* PlaneActuator.initialize */
static int model_initialize(Model *m, Why *w) {
    if (!check_parameters(m, w)) return 0;
    double lim;
    if (!angle_limit_deg(m, m->t0_s, m->speed_fps, &lim, w)) return 0;
    m->angle_deg = clamp(m->initial_angle_deg, lim);
    return 1;
}

/* PlaneActuator.advance: from t to t + dt with the inputs held; on failure the
 * state is left as it was. */
static int model_advance(Model *m, double t, double dt, Why *w) {
    if (!(dt >= 0.0)) {
        why(w, "step dt = %g at t = %g s must be >= 0", dt, t);
        return 0;
    }
    double c = m->command_deg;
    if (!isfinite(c)) {
        why(w, "command_deg = %g at t = %g s is not finite", c, t);
        return 0;
    }
    double lim;
    if (!angle_limit_deg(m, t, m->speed_fps, &lim, w)) return 0;
    double x = clamp(m->angle_deg, lim);
    if (m->limiter_on && m->command_limit_on) c = clamp(c, lim);   /* the command limited before the lag */
    if (dt == 0.0) {
        m->angle_deg = x;
        return 1;
    }
    double T = m->time_constant_s;
    double rate = m->rate_limit_deg_s > 0.0 ? m->rate_limit_deg_s : INFINITY;
    double gap = c - x;
    /* linear phase: the lag would move faster than the rate limit while
     * |c - x| > rate * T; it lasts until the gap has shrunk to rate * T */
    double linear_s = rate < INFINITY ? (fabs(gap) - rate * T) / rate : -1.0;
    if (linear_s >= dt) {
        x += copysign(rate * dt, gap);
    } else {
        double h = dt;
        if (linear_s > 0.0) {
            x = c - copysign(rate * T, gap);
            h = dt - linear_s;
        }
        x = c + (x - c) * exp(-h / T);
    }
    m->angle_deg = clamp(x, lim);
    return 1;
}

/* ========================================================================== */
/* FMI 2.0 Co-Simulation API                                                  */
/* ========================================================================== */

typedef enum {
    PHASE_INSTANTIATED = 0,
    PHASE_INITIALIZATION = 1,
    PHASE_STEPPING = 2,
    PHASE_TERMINATED = 3,
    PHASE_ERROR = 4
} Phase;

static const char *const PHASE_NAMES[] = {
    "instantiated", "initialization mode", "stepping", "terminated", "error"};

typedef struct {
    Model model;
    char *instance_name;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    int logging_on;
} Instance;

/* the magic and version of a serialized FMU state */
static const char STATE_MAGIC[8] = {'P', 'A', 'N', 'S', 'T', 'A', 'T', '2'};

/* hands a finished message to the host's logger, '#' escaped ('#' starts a
 * value-reference tag in FMI 2.0 messages) */
static void log_text(Instance *inst, fmi2Status status, const char *category, const char *text) {
    if (!inst->logger) return;
    char escaped[4096];
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '#') escaped[j++] = '#';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    inst->logger(inst->environment, inst->instance_name, status, category, "%s", escaped);
}

/* Logs an error (always: whatever the debug logging) naming the instance and the
 * time, and returns the status.  fmi2Error and fmi2Fatal put the instance in the
 * error phase: values can still be read, but nothing is set or stepped until
 * fmi2SetFMUstate or fmi2Reset (FMI 2.0, section 2.1.3). */
static fmi2Status fail(Instance *inst, fmi2Status status, const char *fmt, ...) {
    char text[1536], message[2048];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    snprintf(message, sizeof message, MODEL_IDENTIFIER " instance '%s' at t = %.6g s: %s",
             inst->instance_name, inst->model.time_s, text);
    const char *category = status == fmi2Discard ? "logStatusDiscard"
                         : status == fmi2Warning ? "logStatusWarning"
                         : status == fmi2Fatal ? "logStatusFatal" : "logStatusError";
    log_text(inst, status, category, message);
    if (status == fmi2Error || status == fmi2Fatal) inst->model.phase = PHASE_ERROR;
    return status;
}

/* a debug message, only with debug logging on */
static void debug(Instance *inst, const char *fmt, ...) {
    if (!inst->logging_on) return;
    char text[1536];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    log_text(inst, fmi2OK, "logAll", text);
}

/* 1 if the call is allowed in the current phase, else logs and returns 0 */
static int allowed(Instance *inst, const char *function, unsigned phases) {
    if (phases & (1u << inst->model.phase)) return 1;
    fail(inst, fmi2Error, "%s is not allowed in phase '%s'", function, PHASE_NAMES[inst->model.phase]);
    return 0;
}

#define IN_INSTANTIATED (1u << PHASE_INSTANTIATED)
#define IN_INIT (1u << PHASE_INITIALIZATION)
#define IN_STEPPING (1u << PHASE_STEPPING)
#define IN_TERMINATED (1u << PHASE_TERMINATED)
#define IN_ERROR (1u << PHASE_ERROR)

static int known_vr(Instance *inst, const char *function, fmi2ValueReference vr) {
    if (vr < N_VR) return 1;
    fail(inst, fmi2Error, "%s: unknown value reference %u", function, (unsigned)vr);
    return 0;
}

#define CHECK_INSTANCE(c) do { if (!(c)) return fmi2Error; } while (0)
#define CHECK_ARRAY(inst, f, vr, nvr, value) do { \
        if ((nvr) > 0 && (!(vr) || !(value))) return fail(inst, fmi2Error, "%s: null array", f); \
    } while (0)

/* -- inquire version, logging ------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    static const char *const known[] = {"logStatusWarning", "logStatusDiscard", "logStatusError",
                                        "logStatusFatal", "logAll"};
    for (size_t i = 0; i < nCategories; i++) {
        int found = 0;
        for (size_t k = 0; k < sizeof known / sizeof known[0]; k++)
            if (categories && categories[i] && strcmp(categories[i], known[k]) == 0) found = 1;
        if (!found)
            return fail(inst, fmi2Error, "fmi2SetDebugLogging: unknown log category '%s'",
                        categories && categories[i] ? categories[i] : "(null)");
    }
    inst->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* -- creation and destruction ------------------------------------------------- */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName && instanceName[0] ? instanceName : MODEL_IDENTIFIER;
    if (fmuType != fmi2CoSimulation) {
        if (logger)
            logger(env, name, fmi2Error, "logStatusError",
                   MODEL_IDENTIFIER ": fmi2Instantiate: only Co-Simulation (fmi2CoSimulation) is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (logger)
            logger(env, name, fmi2Error, "logStatusError",
                   MODEL_IDENTIFIER ": fmi2Instantiate: GUID '%s' does not match this binary's '%s' "
                   "(model description and binary of different builds)",
                   fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    char *copy = inst ? malloc(strlen(name) + 1) : NULL;
    if (!copy) {
        free(inst);
        if (logger) logger(env, name, fmi2Fatal, "logStatusFatal", MODEL_IDENTIFIER ": out of memory");
        return NULL;
    }
    strcpy(copy, name);
    inst->instance_name = copy;
    inst->logger = logger;
    inst->environment = env;
    inst->logging_on = loggingOn ? 1 : 0;
    set_start_values(&inst->model);
    inst->model.phase = PHASE_INSTANTIATED;
    debug(inst, "fmi2Instantiate: %s", MODEL_IDENTIFIER);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = c;
    if (!inst) return;
    free(inst->instance_name);
    free(inst);
}

/* -- initialization, termination, reset ----------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(inst, "fmi2SetupExperiment", IN_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime))
        return fail(inst, fmi2Error, "fmi2SetupExperiment: start time %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return fail(inst, fmi2Error, "fmi2SetupExperiment: stop time %g is before the start time %g",
                    stopTime, startTime);
    inst->model.t0_s = inst->model.time_s = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!allowed(inst, "fmi2EnterInitializationMode", IN_INSTANTIATED)) return fmi2Error;
    inst->model.phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!allowed(inst, "fmi2ExitInitializationMode", IN_INIT)) return fmi2Error;
    Why w;
    if (!model_initialize(&inst->model, &w)) return fail(inst, fmi2Error, "%s", w.text);
    inst->model.phase = PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!allowed(inst, "fmi2Terminate", IN_STEPPING | IN_ERROR)) return fmi2Error;
    inst->model.phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    set_start_values(&inst->model);
    inst->model.phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* -- getting and setting values ----------------------------------------------------- */

/* the output in initialization mode: what exit would compute, if it can */
static double initial_output(const Model *m) {
    Model trial = *m;
    Why w;
    return model_initialize(&trial, &w) ? trial.angle_deg : m->initial_angle_deg;
}

/* the Real variable of a value reference (NULL: not a Real); the Reference FMUs' getFloat64 */
static double *real_variable(Model *m, fmi2ValueReference vr) {
    switch (vr) {
    case VR_COMMAND_DEG: return &m->command_deg;
    case VR_SPEED_FPS: return &m->speed_fps;
    case VR_ANGLE_DEG: return &m->angle_deg;
    case VR_TIME_CONSTANT_S: return &m->time_constant_s;
    case VR_MAX_ANGLE_DEG: return &m->max_angle_deg;
    case VR_SCHEDULE_GAIN_RAD_PER_FT: return &m->schedule_gain_rad_per_ft;
    case VR_RATE_LIMIT_DEG_S: return &m->rate_limit_deg_s;
    case VR_INITIAL_ANGLE_DEG: return &m->initial_angle_deg;
    default: return NULL;
    }
}

/* the Boolean variable of a value reference (NULL: not a Boolean) */
static int *boolean_variable(Model *m, fmi2ValueReference vr) {
    switch (vr) {
    case VR_LIMITER_ON: return &m->limiter_on;
    case VR_COMMAND_LIMIT_ON: return &m->command_limit_on;
    case VR_SPEED_SCHEDULE_ON: return &m->speed_schedule_on;
    default: return NULL;
    }
}

/* the variable behind vr[i] of the given type, or NULL after logging why not */
static void *variable(Instance *inst, const char *function, fmi2ValueReference vr, int real) {
    if (!known_vr(inst, function, vr)) return NULL;
    void *p = real ? (void *)real_variable(&inst->model, vr) : (void *)boolean_variable(&inst->model, vr);
    if (!p)
        fail(inst, fmi2Error, "%s: %s (value reference %u) is not a %s", function, VARIABLE_NAMES[vr],
             (unsigned)vr, real ? "Real" : "Boolean");
    return p;
}

/* 1 if vr may be set now (inputs always, parameters before initialization ends) */
static int settable(Instance *inst, const char *function, fmi2ValueReference vr) {
    const char *name = VARIABLE_NAMES[vr];
    if (vr == VR_ANGLE_DEG) {
        fail(inst, fmi2Error, "%s: cannot set output '%s'", function, name);
        return 0;
    }
    if (vr != VR_COMMAND_DEG && vr != VR_SPEED_FPS && inst->model.phase == PHASE_STEPPING) {
        fail(inst, fmi2Error, "%s: parameter '%s' is fixed after initialization", function, name);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2GetReal", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        const double *p = variable(inst, "fmi2GetReal", vr[i], 1);
        if (!p) return fmi2Error;
        value[i] = vr[i] == VR_ANGLE_DEG && inst->model.phase == PHASE_INITIALIZATION
                   ? initial_output(&inst->model) : *p;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetReal", vr, nvr, value);
    if (!allowed(inst, "fmi2SetReal", IN_INSTANTIATED | IN_INIT | IN_STEPPING)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        double *p = variable(inst, "fmi2SetReal", vr[i], 1);
        if (!p || !settable(inst, "fmi2SetReal", vr[i])) return fmi2Error;
        if (!isfinite(value[i]))
            return fail(inst, fmi2Error, "fmi2SetReal: non-finite value %g for %s '%s'", value[i],
                        vr[i] <= VR_SPEED_FPS ? "input" : "parameter", VARIABLE_NAMES[vr[i]]);
        *p = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2GetBoolean", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        const int *p = variable(inst, "fmi2GetBoolean", vr[i], 0);
        if (!p) return fmi2Error;
        value[i] = *p ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetBoolean", vr, nvr, value);
    if (!allowed(inst, "fmi2SetBoolean", IN_INSTANTIATED | IN_INIT | IN_STEPPING)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        int *p = variable(inst, "fmi2SetBoolean", vr[i], 0);
        if (!p || !settable(inst, "fmi2SetBoolean", vr[i])) return fmi2Error;
        *p = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

static fmi2Status no_variables_of_type(Instance *inst, const char *function, const char *type,
                                       const fmi2ValueReference vr[], size_t nvr) {
    if (nvr == 0) return fmi2OK;
    return fail(inst, fmi2Error, "%s: this FMU has no %s variables (value reference %u)", function, type,
                vr ? (unsigned)vr[0] : 0u);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    CHECK_INSTANCE(c);
    (void)value;
    return no_variables_of_type(c, "fmi2GetInteger", "Integer", vr, nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    CHECK_INSTANCE(c);
    (void)value;
    return no_variables_of_type(c, "fmi2SetInteger", "Integer", vr, nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    CHECK_INSTANCE(c);
    (void)value;
    return no_variables_of_type(c, "fmi2GetString", "String", vr, nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    CHECK_INSTANCE(c);
    (void)value;
    return no_variables_of_type(c, "fmi2SetString", "String", vr, nvr);
}

/* -- FMU state ------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate) return fail(inst, fmi2Error, "fmi2GetFMUstate: null FMUstate pointer");
    Model *copy = *FMUstate ? (Model *)*FMUstate : malloc(sizeof *copy);
    if (!copy) return fail(inst, fmi2Fatal, "fmi2GetFMUstate: out of memory");
    *copy = inst->model;
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate) return fail(inst, fmi2Error, "fmi2SetFMUstate: null FMUstate");
    inst->model = *(const Model *)FMUstate;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    CHECK_INSTANCE(c);
    if (FMUstate) {
        free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

/* serialized: magic, then the Model struct as bytes (same binary only) */
#define SERIALIZED_SIZE (sizeof STATE_MAGIC + sizeof(uint32_t) + sizeof(Model))

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate || !size) return fail(inst, fmi2Error, "fmi2SerializedFMUstateSize: null argument");
    *size = SERIALIZED_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate || !serializedState) return fail(inst, fmi2Error, "fmi2SerializeFMUstate: null argument");
    if (size < SERIALIZED_SIZE)
        return fail(inst, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size,
                    (size_t)SERIALIZED_SIZE);
    uint32_t model_size = (uint32_t)sizeof(Model);
    memcpy(serializedState, STATE_MAGIC, sizeof STATE_MAGIC);
    memcpy(serializedState + sizeof STATE_MAGIC, &model_size, sizeof model_size);
    memcpy(serializedState + sizeof STATE_MAGIC + sizeof model_size, FMUstate, sizeof(Model));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!serializedState || !FMUstate) return fail(inst, fmi2Error, "fmi2DeSerializeFMUstate: null argument");
    uint32_t model_size = 0;
    if (size >= sizeof STATE_MAGIC + sizeof model_size)
        memcpy(&model_size, serializedState + sizeof STATE_MAGIC, sizeof model_size);
    if (size != SERIALIZED_SIZE || memcmp(serializedState, STATE_MAGIC, sizeof STATE_MAGIC) != 0
        || model_size != sizeof(Model))
        return fail(inst, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes are not a state serialized by "
                    "this build of " MODEL_IDENTIFIER, size);
    Model m;
    memcpy(&m, serializedState + sizeof STATE_MAGIC + sizeof model_size, sizeof m);
    if (m.phase < PHASE_INSTANTIATED || m.phase > PHASE_ERROR || !isfinite(m.angle_deg) || !isfinite(m.time_s))
        return fail(inst, fmi2Error, "fmi2DeSerializeFMUstate: corrupt state");
    Model *copy = malloc(sizeof *copy);
    if (!copy) return fail(inst, fmi2Fatal, "fmi2DeSerializeFMUstate: out of memory");
    *copy = m;
    if (*FMUstate) free(*FMUstate);
    *FMUstate = copy;
    return fmi2OK;
}

/* -- unsupported: no directional derivatives, no input interpolation ---------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *function, const char *reason) {
    CHECK_INSTANCE(c);
    Instance *inst = c;
    fmi2Status status = fail(inst, fmi2Error, "%s is not supported (%s)", function, reason);
    return status;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative=\"false\"");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs=\"false\"");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)nvr, (void)order, (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=\"0\"");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return unsupported(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending");
}

/* -- stepping ------------------------------------------------------------------------------------ */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi2DoStep", IN_STEPPING)) return fmi2Error;
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize))
        return fail(inst, fmi2Error, "fmi2DoStep: non-finite time %g or step %g", currentCommunicationPoint,
                    communicationStepSize);
    if (communicationStepSize < 0.0)
        return fail(inst, fmi2Error, "fmi2DoStep: step size %g s must be >= 0", communicationStepSize);
    Model *m = &inst->model;
    m->time_s = currentCommunicationPoint;
    Why w;
    if (!model_advance(m, currentCommunicationPoint, communicationStepSize, &w))
        /* as the Python FMU: a failed step is a discard, the state is the step's start */
        return fail(inst, fmi2Discard, "step of %.6g s failed: %s", communicationStepSize, w.text);
    m->time_s = currentCommunicationPoint + communicationStepSize;
    debug(inst, "fmi2DoStep: t = %.17g s, angle_deg = %.17g", m->time_s, m->angle_deg);
    return fmi2OK;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStatus", "fmi2DoStep is synchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (s != fmi2LastSuccessfulTime || !value)
        return unsupported(c, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is provided");
    *value = inst->model.time_s;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetIntegerStatus", "no integer status is defined for co-simulation");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    CHECK_INSTANCE(c);
    if (s != fmi2Terminated || !value)
        return unsupported(c, "fmi2GetBooleanStatus", "only fmi2Terminated is provided");
    *value = fmi2False;  /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus", "fmi2DoStep is synchronous");
}
