/*
 * The FMI 2.0 Co-Simulation API, written once for every native unit of subpilot
 * (the shape of the FMI Reference FMUs' src/fmi2Functions.c): instances, phases,
 * get/set of Real, Integer, Boolean and String variables by value reference, the unit's RANGES checked
 * when initialization ends, optional inputs that follow their default, FMU state
 * get/set/serialize, and logging that names the instance, the variable, the value and
 * the time.  It knows a unit only by config.h (its variable table, generated from the
 * Python twin) and model.h (four functions of its model.c).
 *
 * Outputs, as subpilot.fmi_adapter computes them: when initialization ends and after every
 * step; for a unit with direct feedthrough (HAS_FEEDTHROUGH) when they are read after a step
 * or after an input changed, at the time reached and for the inputs set by then.
 *
 * Failures follow the Python FMUs' policy (subpilot.fmi_adapter): an invalid parameter
 * fails fmi2ExitInitializationMode with fmi2Error, a non-finite value fails fmi2SetReal
 * with fmi2Error, a failed step is fmi2Discard; each is logged, the outputs become NaN
 * and every later fmi2DoStep is refused.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "config.h"
#include "model.h"

typedef enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEPPING, PHASE_TERMINATED } Phase;
static const char *const PHASE_NAMES[] = {"instantiated", "initialization", "stepping", "terminated"};

/* Everything an FMU state holds, followed in memory by the unit's MODEL_DATA_SIZE bytes. */
typedef struct {
    uint32_t magic, size;               /* STATE_MAGIC and the whole block's size (serialized states) */
    int phase;
    double t0, time;
    double v[N_VARIABLES];               /* every variable's value, by value reference */
    unsigned char set_by_host[N_VARIABLES];
    int dirty;                           /* an input set or a step made since the outputs were computed */
    char failure[WHY_SIZE];              /* the first failure ("" while all is well) */
} State;

#define STATE_MAGIC 0x53504e31u /* "SPN1" */
#define DATA_OFFSET ((sizeof(State) + 15) / 16 * 16)
#define BLOCK_SIZE (DATA_OFFSET + MODEL_DATA_SIZE)

typedef struct {
    char *name;
    fmi2CallbackLogger logger;
    void *environment;
    int logging_on;
    State *s;   /* BLOCK_SIZE bytes: the State, then the unit's data */
} Instance;

static void *data_of(State *s) { return (char *)s + DATA_OFFSET; }

void say(char *why, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, WHY_SIZE, fmt, ap);
    va_end(ap);
}

static void log_message(Instance *inst, fmi2Status status, const char *category, const char *text) {
    if (inst->logger) inst->logger(inst->environment, inst->name, status, category, "%s", text);
}

/* log at status, naming model, instance and time; remembers the first error */
static fmi2Status fail(Instance *inst, fmi2Status status, const char *fmt, ...) {
    char text[WHY_SIZE], line[WHY_SIZE + 256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    snprintf(line, sizeof line, "%s instance '%s' at t = %.6g s: %s", MODEL_IDENTIFIER, inst->name,
             inst->s->time, text);
    if (status >= fmi2Error && !inst->s->failure[0]) snprintf(inst->s->failure, WHY_SIZE, "%s", line);
    log_message(inst, status, status == fmi2Discard ? "logStatusDiscard"
                : status == fmi2Fatal ? "logStatusFatal" : "logStatusError", line);
    return status;
}

static void poison_outputs(State *s) {
    for (int vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLES[vr].causality == CAUSALITY_OUTPUT) s->v[vr] = NAN;
}

static void set_start_values(State *s) {
    memset(s, 0, BLOCK_SIZE);
    s->magic = STATE_MAGIC;
    s->size = (uint32_t)BLOCK_SIZE;
    for (int vr = 0; vr < N_VARIABLES; vr++) s->v[vr] = VARIABLES[vr].start;
}

static int allowed(Instance *inst, const char *function, unsigned phases) {
    if (phases & (1u << inst->s->phase)) return 1;
    fail(inst, fmi2Error, "%s is not allowed in phase '%s'", function, PHASE_NAMES[inst->s->phase]);
    return 0;
}

#define IN_INSTANTIATED (1u << PHASE_INSTANTIATED)
#define IN_INIT (1u << PHASE_INITIALIZATION)
#define IN_STEPPING (1u << PHASE_STEPPING)
#define IN_TERMINATED (1u << PHASE_TERMINATED)
#define CHECK_INSTANCE(c) do { if (!(c)) return fmi2Error; } while (0)
#define CHECK_ARRAY(inst, f, vr, nvr, value) do { \
        if ((nvr) > 0 && (!(vr) || !(value))) return fail(inst, fmi2Error, "%s: null array", f); \
    } while (0)

/* the unit's RANGES and the finiteness of every Real parameter, the min/max of every Integer
 * one; 0 and why if one fails, in the words of subpilot.checks.check_range ("x = 0: must be a
 * finite number > 0") */
static int check_parameters(const State *s, char *why) {
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        const Variable *var = &VARIABLES[vr];
        if (var->causality != CAUSALITY_PARAMETER || (var->type != TYPE_REAL && var->type != TYPE_INTEGER)) continue;
        const double x = s->v[vr];
        const int low = var->has_min && (var->exclusive_min ? !(x > var->min) : !(x >= var->min));
        const int high = var->has_max && !(x <= var->max);
        if (isfinite(x) && !low && !high) continue;
        char allowed[128] = "";
        if (var->has_min)
            snprintf(allowed, sizeof allowed, " %s %g", var->exclusive_min ? ">" : ">=", var->min);
        if (var->has_max)
            snprintf(allowed + strlen(allowed), sizeof allowed - strlen(allowed), "%s <= %g",
                     var->has_min ? " and" : "", var->max);
        say(why, "%s = %.17g: must be a finite number%s", var->name, x, allowed);
        return 0;
    }
    return 1;
}

/* optional inputs the host never set: their default (a number, or a parameter's value) */
static void default_inputs(State *s) {
    for (int vr = 0; vr < N_VARIABLES; vr++) {
        const Variable *var = &VARIABLES[vr];
        if (var->causality != CAUSALITY_INPUT || var->follows == NOT_OPTIONAL || s->set_by_host[vr]) continue;
        s->v[vr] = var->follows >= 0 ? s->v[var->follows] : var->start;
    }
}

/* the outputs of the state s at its time, checked finite; 0 and why on failure */
static int outputs(State *s, char *why) {
    s->dirty = 0;
    if (!model_outputs(s->v, data_of(s), s->time, why)) return 0;
    for (int vr = 0; vr < N_VARIABLES; vr++)
        if (VARIABLES[vr].causality == CAUSALITY_OUTPUT && !isfinite(s->v[vr])) {
            say(why, "output '%s' is not finite (%g)", VARIABLES[vr].name, s->v[vr]);
            return 0;
        }
    return 1;
}

/* what fmi2ExitInitializationMode does, on the state s; 0 and why on failure */
static int initialize(State *s, char *why) {
    char reason[WHY_SIZE];
    if (!check_parameters(s, reason)) { say(why, "invalid parameter: %s", reason); return 0; }
    default_inputs(s);
    if (!model_initialize(s->v, data_of(s), s->t0, reason)) { say(why, "invalid parameter: %s", reason); return 0; }
    if (!outputs(s, reason)) { say(why, "%s", reason); return 0; }
    return 1;
}

/* a feedthrough unit's outputs, recomputed if an input or the state changed since; 0 on failure */
static int fresh_outputs(Instance *inst);

/* -- inquire version, logging ------------------------------------------------------------ */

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

/* -- creation and destruction -------------------------------------------------------------- */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName && instanceName[0] ? instanceName : MODEL_IDENTIFIER;
    if (fmuType != fmi2CoSimulation) {
        if (logger) logger(env, name, fmi2Error, "logStatusError",
                           MODEL_IDENTIFIER ": fmi2Instantiate: only Co-Simulation (fmi2CoSimulation) is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (logger) logger(env, name, fmi2Error, "logStatusError",
                           MODEL_IDENTIFIER ": fmi2Instantiate: GUID '%s' does not match this binary's '%s' "
                           "(model description and binary of different builds)",
                           fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    char *copy = inst ? malloc(strlen(name) + 1) : NULL;
    State *s = copy ? malloc(BLOCK_SIZE) : NULL;
    if (!s) {
        free(copy);
        free(inst);
        if (logger) logger(env, name, fmi2Fatal, "logStatusFatal", MODEL_IDENTIFIER ": out of memory");
        return NULL;
    }
    strcpy(copy, name);
    inst->name = copy;
    inst->logger = logger;
    inst->environment = env;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->s = s;
    set_start_values(s);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = c;
    if (!inst) return;
    free(inst->s);
    free(inst->name);
    free(inst);
}

/* -- initialization, termination, reset ------------------------------------------------------ */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    (void)toleranceDefined, (void)tolerance;
    if (!allowed(inst, "fmi2SetupExperiment", IN_INSTANTIATED)) return fmi2Error;
    if (!isfinite(startTime))
        return fail(inst, fmi2Error, "fmi2SetupExperiment: start time %g is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return fail(inst, fmi2Error, "fmi2SetupExperiment: stop time %g is before the start time %g",
                    stopTime, startTime);
    inst->s->t0 = inst->s->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!allowed(inst, "fmi2EnterInitializationMode", IN_INSTANTIATED)) return fmi2Error;
    inst->s->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!allowed(inst, "fmi2ExitInitializationMode", IN_INIT)) return fmi2Error;
    if (inst->s->failure[0]) {
        poison_outputs(inst->s);
        return fail(inst, fmi2Error, "cannot initialize: %s", inst->s->failure);
    }
    char why[WHY_SIZE];
    if (!initialize(inst->s, why)) {
        poison_outputs(inst->s);
        return fail(inst, fmi2Error, "%s", why);
    }
    inst->s->phase = PHASE_STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!allowed(inst, "fmi2Terminate", IN_STEPPING | IN_INIT)) return fmi2Error;
    inst->s->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    set_start_values(inst->s);
    return fmi2OK;
}

/* -- getting and setting values --------------------------------------------------------------- */

static int known_vr(Instance *inst, const char *function, fmi2ValueReference vr, VariableType type) {
    if (vr >= N_VARIABLES) {
        fail(inst, fmi2Error, "%s: unknown value reference %u", function, (unsigned)vr);
        return 0;
    }
    if (VARIABLES[vr].type != type) {
        fail(inst, fmi2Error, "%s: %s (value reference %u) is not a %s", function, VARIABLES[vr].name,
             (unsigned)vr, type == TYPE_REAL ? "Real" : type == TYPE_INTEGER ? "Integer" :
             type == TYPE_BOOLEAN ? "Boolean" : "String");
        return 0;
    }
    return 1;
}

/* 1 if vr may be set now: inputs always, parameters before initialization ends, outputs never */
static int settable(Instance *inst, const char *function, fmi2ValueReference vr) {
    const Variable *var = &VARIABLES[vr];
    if (var->causality == CAUSALITY_OUTPUT) {
        fail(inst, fmi2Error, "%s: cannot set output '%s'", function, var->name);
        return 0;
    }
    if (var->causality == CAUSALITY_PARAMETER && inst->s->phase >= PHASE_STEPPING) {
        fail(inst, fmi2Error, "%s: parameter '%s' is fixed after initialization; not changed", function, var->name);
        return 0;
    }
    return 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2GetReal", vr, nvr, value);
    const double *v = inst->s->v;
    State *trial = NULL;
    if (inst->s->phase == PHASE_STEPPING) fresh_outputs(inst);
    if (inst->s->phase == PHASE_INITIALIZATION && !inst->s->failure[0]) {
        /* outputs in initialization mode: what exit would compute from what is set so far */
        trial = malloc(BLOCK_SIZE);
        char why[WHY_SIZE];
        if (trial) {
            memcpy(trial, inst->s, BLOCK_SIZE);
            if (initialize(trial, why)) v = trial->v;
        }
    }
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2GetReal", vr[i], TYPE_REAL)) { free(trial); return fmi2Error; }
        value[i] = VARIABLES[vr[i]].causality == CAUSALITY_OUTPUT ? v[vr[i]] : inst->s->v[vr[i]];
    }
    free(trial);
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetReal", vr, nvr, value);
    if (!allowed(inst, "fmi2SetReal", IN_INSTANTIATED | IN_INIT | IN_STEPPING)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2SetReal", vr[i], TYPE_REAL) || !settable(inst, "fmi2SetReal", vr[i]))
            return fmi2Error;
        const Variable *var = &VARIABLES[vr[i]];
        if (!isfinite(value[i])) {
            fmi2Status status = fail(inst, fmi2Error, "non-finite value %g for %s '%s' refused", value[i],
                                     var->causality == CAUSALITY_INPUT ? "input" : "parameter", var->name);
            poison_outputs(inst->s);
            return status;
        }
        inst->s->v[vr[i]] = value[i];
        inst->s->set_by_host[vr[i]] = 1;
        if (var->causality == CAUSALITY_INPUT) inst->s->dirty = 1;
    }
    return fmi2OK;
}

static int fresh_outputs(Instance *inst) {
    State *s = inst->s;
    if (!HAS_FEEDTHROUGH || !s->dirty || s->failure[0] || s->phase != PHASE_STEPPING) return 1;
    char why[WHY_SIZE];
    if (outputs(s, why)) return 1;
    fail(inst, fmi2Error, "%s", why);
    poison_outputs(s);
    return 0;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2GetString", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2GetString", vr[i], TYPE_STRING)) return fmi2Error;
        value[i] = VARIABLES[vr[i]].choices[(int)inst->s->v[vr[i]]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetString", vr, nvr, value);
    if (!allowed(inst, "fmi2SetString", IN_INSTANTIATED | IN_INIT)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2SetString", vr[i], TYPE_STRING) || !settable(inst, "fmi2SetString", vr[i]))
            return fmi2Error;
        const Variable *var = &VARIABLES[vr[i]];
        int k = 0;
        while (k < var->n_choices && !(value[i] && strcmp(value[i], var->choices[k]) == 0)) k++;
        if (k == var->n_choices) {
            char allowed_values[256] = "";
            for (int j = 0; j < var->n_choices; j++)
                snprintf(allowed_values + strlen(allowed_values), sizeof allowed_values - strlen(allowed_values),
                         "%s'%s'", j ? ", " : "", var->choices[j]);
            return fail(inst, fmi2Error, "invalid parameter: %s = '%s'; allowed: %s", var->name,
                        value[i] ? value[i] : "(null)", allowed_values);
        }
        inst->s->v[vr[i]] = k;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2GetInteger", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2GetInteger", vr[i], TYPE_INTEGER)) return fmi2Error;
        value[i] = (fmi2Integer)inst->s->v[vr[i]];
    }
    return fmi2OK;
}

/* an Integer parameter's min/max are checked with the RANGES, at fmi2ExitInitializationMode */
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetInteger", vr, nvr, value);
    if (!allowed(inst, "fmi2SetInteger", IN_INSTANTIATED | IN_INIT)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2SetInteger", vr[i], TYPE_INTEGER) || !settable(inst, "fmi2SetInteger", vr[i]))
            return fmi2Error;
        inst->s->v[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2GetBoolean", vr, nvr, value);
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2GetBoolean", vr[i], TYPE_BOOLEAN)) return fmi2Error;
        value[i] = inst->s->v[vr[i]] != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    CHECK_ARRAY(inst, "fmi2SetBoolean", vr, nvr, value);
    if (!allowed(inst, "fmi2SetBoolean", IN_INSTANTIATED | IN_INIT)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (!known_vr(inst, "fmi2SetBoolean", vr[i], TYPE_BOOLEAN) || !settable(inst, "fmi2SetBoolean", vr[i]))
            return fmi2Error;
        inst->s->v[vr[i]] = value[i] ? 1.0 : 0.0;
    }
    return fmi2OK;
}

/* -- FMU state: the whole block (State and the unit's data) ------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate) return fail(inst, fmi2Error, "fmi2GetFMUstate: null FMUstate pointer");
    fresh_outputs(inst);   /* the state holds current outputs (restored clean) */
    void *copy = *FMUstate ? *FMUstate : malloc(BLOCK_SIZE);
    if (!copy) return fail(inst, fmi2Fatal, "fmi2GetFMUstate: out of memory");
    memcpy(copy, inst->s, BLOCK_SIZE);
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate) return fail(inst, fmi2Error, "fmi2SetFMUstate: null FMUstate");
    memcpy(inst->s, FMUstate, BLOCK_SIZE);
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

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate || !size) return fail(inst, fmi2Error, "fmi2SerializedFMUstateSize: null argument");
    *size = BLOCK_SIZE;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!FMUstate || !serializedState) return fail(inst, fmi2Error, "fmi2SerializeFMUstate: null argument");
    if (size < BLOCK_SIZE)
        return fail(inst, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes, %zu needed", size,
                    (size_t)BLOCK_SIZE);
    memcpy(serializedState, FMUstate, BLOCK_SIZE);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = c;
    CHECK_INSTANCE(inst);
    if (!serializedState || !FMUstate) return fail(inst, fmi2Error, "fmi2DeSerializeFMUstate: null argument");
    State head;
    if (size >= sizeof head) memcpy(&head, serializedState, sizeof head);
    if (size != BLOCK_SIZE || head.magic != STATE_MAGIC || head.size != BLOCK_SIZE
        || head.phase < PHASE_INSTANTIATED || head.phase > PHASE_TERMINATED)
        return fail(inst, fmi2Error, "fmi2DeSerializeFMUstate: %zu bytes are not a state serialized by "
                    "this build of " MODEL_IDENTIFIER, size);
    void *copy = *FMUstate ? *FMUstate : malloc(BLOCK_SIZE);
    if (!copy) return fail(inst, fmi2Fatal, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(copy, serializedState, BLOCK_SIZE);
    *FMUstate = copy;
    return fmi2OK;
}

/* -- unsupported: no directional derivatives, no input interpolation ------------------------------- */

static fmi2Status unsupported(fmi2Component c, const char *function, const char *reason) {
    CHECK_INSTANCE(c);
    return fail(c, fmi2Error, "%s is not supported (%s)", function, reason);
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
    State *s = inst->s;
    if (s->failure[0]) return fail(inst, fmi2Discard, "cannot step: %s", s->failure);
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize) || communicationStepSize < 0.0)
        return fail(inst, fmi2Error, "fmi2DoStep: time %g, step %g s: must be finite, the step >= 0",
                    currentCommunicationPoint, communicationStepSize);
    s->time = currentCommunicationPoint;
    char why[WHY_SIZE];
    if (!model_step(s->v, data_of(s), currentCommunicationPoint, communicationStepSize, why)) {
        fmi2Status status = fail(inst, fmi2Discard, "step of %.6g s failed: %s", communicationStepSize, why);
        snprintf(s->failure, WHY_SIZE, "step of %.6g s failed: %s", communicationStepSize, why);
        return status;
    }
    s->time = currentCommunicationPoint + communicationStepSize;
    if (HAS_FEEDTHROUGH) {   /* computed when read, for the inputs set by then (fresh_outputs) */
        s->dirty = 1;
        return fmi2OK;
    }
    if (!outputs(s, why)) {   /* as a failed step: subpilot.fmi_adapter's do_step is then False */
        fmi2Status status = fail(inst, fmi2Discard, "%s", why);
        snprintf(s->failure, WHY_SIZE, "%s", why);
        poison_outputs(s);
        return status;
    }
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
    *value = inst->s->time;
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
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s, (void)value;
    return unsupported(c, "fmi2GetStringStatus", "fmi2DoStep is synchronous");
}
