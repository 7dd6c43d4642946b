/*
 * The FMI 3.0 Co-Simulation API of subpilot's native units: a thin layer over the one
 * runtime, fmi2_runtime.c, compiled into the same translation unit.  Every rule of that
 * runtime (phases, the RANGES checked when initialization ends, optional inputs, the
 * outputs and when they are computed, the failure policy, the FMU state block) holds
 * unchanged; here only what FMI 3.0 names or shapes differently:
 *
 *   fmi3InstantiateCoSimulation    fmi2Instantiate (the instantiation token is config.h's
 *                                  MODEL_GUID); the FMI 3.0 logger behind an FMI 2.0 one
 *   fmi3EnterInitializationMode    fmi2SetupExperiment + fmi2EnterInitializationMode
 *   fmi3Get/SetFloat64             fmi2Get/SetReal (one value per value reference: no arrays)
 *   fmi3Get/SetInt32               fmi2Get/SetInteger
 *   fmi3Get/SetBoolean             fmi2Get/SetBoolean (fmi3Boolean is a bool, one by one)
 *   fmi3Get/SetString              fmi2Get/SetString
 *   fmi3DoStep                     fmi2DoStep; eventHandlingNeeded, earlyReturn false (no
 *                                  event mode, no early return); terminateSimulation true
 *                                  once a step failed (every later step is refused);
 *                                  lastSuccessfulTime the time reached
 *   fmi3Get/Set/Free/Serialize...  the FMU state block, as in FMI 2.0
 *
 * The FMI 2.0 functions are not exported: fmi2Functions.h (which declares them visible) is
 * not included, only its types, so under -fvisibility=hidden they stay internal, and the
 * binary exports the fmi3 functions alone.  A message the FMI 2.0 layer logs names the FMI
 * 3.0 function the host called (the logger adapter writes it in place of the fmi2 name).
 * FMI 3.0's one independent variable, time (s), has the value reference after the unit's
 * own (TIME_VR, fmi3_description.py puts it there): fmi3GetFloat64 gives the instance's time.
 * Everything FMI 3.0 adds that these units do not have (other integer and float widths,
 * binaries, clocks, event mode, configuration mode, model exchange, scheduled execution,
 * derivatives, per-element dependencies) is refused with fmi3Error and a logged message.
 */
#include <ctype.h>
#include <stdbool.h>

#include "fmi2TypesPlatform.h"
#include "fmi2FunctionTypes.h"
#define fmi2Functions_h   /* fmi2Functions.h's guard: its visible declarations are not wanted here */
#define fmi2Version "2.0"
#include "fmi2_runtime.c"

#include "fmi3Functions.h"

#define TIME_VR ((fmi3ValueReference)N_VARIABLES)

/* An FMI 3.0 instance: the FMI 2.0 instance it runs on, the host's logger */
typedef struct {
    Instance *inner;
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment environment;
    const char *calling;   /* the fmi3 function running (named in the messages) */
} Instance3;

/* the FMI 2.0 logger the inner instance logs through: the message, its "fmi2Xxx" names
 * replaced by the FMI 3.0 function the host called, to the host's FMI 3.0 logger */
static void log_adapter(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...) {
    (void)name;
    Instance3 *w = env;
    if (!w || !w->log) return;
    char text[2 * WHY_SIZE + 512], out[sizeof text + 256];
    va_list ap;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message, ap);
    va_end(ap);
    size_t o = 0;
    for (const char *p = text; *p && o + 1 < sizeof out;) {
        if (strncmp(p, "fmi2", 4) == 0 && (p == text || !(p[-1] == '_' || isalnum((unsigned char)p[-1])))) {
            o += (size_t)snprintf(out + o, sizeof out - o, "%s", w->calling);
            if (o >= sizeof out) o = sizeof out - 1;
            for (p += 4; isalnum((unsigned char)*p); p++) {}
        } else {
            out[o++] = *p++;
        }
    }
    out[o] = '\0';
    w->log(w->environment, (fmi3Status)status, category, out);
}

#define ENTER(name) Instance3 *w = instance; if (!w) return fmi3Error; w->calling = name; Instance *inst = w->inner
#define CHECK_N(n, nValues) do { if ((nValues) != (n)) return (fmi3Status)fail(inst, fmi2Error, \
        "%zu values for %zu value references: these units have no arrays", (size_t)(nValues), (size_t)(n)); } while (0)

/* of_type's slow path: the number of value references naming FMI 3.0's time (a Float64), or
 * -1 when one names no variable of the runtime's type `type` (logged, in FMI 3.0's type names) */
static int __attribute__((noinline)) of_type_checked(Instance3 *w, const fmi3ValueReference vr[], size_t nvr,
                                                     VariableType type) {
    static const char *const NAMES[] = {"Float64", "Int32", "Boolean", "String"};
    if (nvr > 0 && !vr) { fail(w->inner, fmi2Error, "%s: null array", w->calling); return -1; }
    int times = 0;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] < N_VARIABLES && VARIABLES[vr[i]].type == type) continue;
        if (vr[i] == TIME_VR && type == TYPE_REAL) { times++; continue; }
        if (vr[i] >= N_VARIABLES)
            fail(w->inner, fmi2Error, "%s: unknown value reference %u", w->calling, (unsigned)vr[i]);
        else
            fail(w->inner, fmi2Error, "%s: %s (value reference %u) is a %s, not a %s", w->calling,
                 VARIABLES[vr[i]].name, (unsigned)vr[i], NAMES[VARIABLES[vr[i]].type], NAMES[type]);
        return -1;
    }
    return times;
}

/* the same, its common case (every value reference a variable of that type) inline: the hot path */
static inline int of_type(Instance3 *w, const fmi3ValueReference vr[], size_t nvr, VariableType type) {
    size_t i = 0;
    if (vr)
        while (i < nvr && vr[i] < N_VARIABLES && VARIABLES[vr[i]].type == type) i++;
    return i == nvr ? 0 : of_type_checked(w, vr, nvr, type);
}

/* -- inquire version, logging ------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    ENTER("fmi3SetDebugLogging");
    return (fmi3Status)fmi2SetDebugLogging(inst, loggingOn, nCategories, categories);
}

/* -- creation and destruction --------------------------------------------------------------- */

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed, (void)requiredIntermediateVariables,
        (void)intermediateUpdate;
    const char *name = instanceName && instanceName[0] ? instanceName : MODEL_IDENTIFIER;
    char text[WHY_SIZE + 256] = "";
    if (eventModeUsed)
        snprintf(text, sizeof text, "%s instance '%s': fmi3InstantiateCoSimulation: eventModeUsed = true, but "
                 "this FMU has no event mode (hasEventMode=\"false\")", MODEL_IDENTIFIER, name);
    else if (nRequiredIntermediateVariables > 0)
        snprintf(text, sizeof text, "%s instance '%s': fmi3InstantiateCoSimulation: %zu intermediate variables "
                 "required, but this FMU provides no intermediate update", MODEL_IDENTIFIER, name,
                 nRequiredIntermediateVariables);
    else if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0)
        snprintf(text, sizeof text, "%s instance '%s': fmi3InstantiateCoSimulation: instantiation token '%s' "
                 "does not match this binary's '%s' (model description and binary of different builds)",
                 MODEL_IDENTIFIER, name, instantiationToken ? instantiationToken : "(null)", MODEL_GUID);
    if (text[0]) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
        return NULL;
    }
    Instance3 *w = calloc(1, sizeof *w);
    if (!w) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Fatal, "logStatusFatal", MODEL_IDENTIFIER ": out of memory");
        return NULL;
    }
    w->log = logMessage;
    w->environment = instanceEnvironment;
    w->calling = "fmi3InstantiateCoSimulation";
    const fmi2CallbackFunctions callbacks = {log_adapter, NULL, NULL, NULL, w};
    w->inner = fmi2Instantiate(name, fmi2CoSimulation, MODEL_GUID, NULL, &callbacks, fmi2False, loggingOn);
    if (!w->inner) {
        free(w);
        return NULL;
    }
    return w;
}

static fmi3Instance no_instance(const char *function, fmi3String instanceName, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback logMessage) {
    char text[512];
    snprintf(text, sizeof text, "%s instance '%s': %s: this FMU is for Co-Simulation only", MODEL_IDENTIFIER,
             instanceName ? instanceName : "(null)", function);
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", text);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    return no_instance("fmi3InstantiateModelExchange", instanceName, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn, (void)clockUpdate,
        (void)lockPreemption, (void)unlockPreemption;
    return no_instance("fmi3InstantiateScheduledExecution", instanceName, instanceEnvironment, logMessage);
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance3 *w = instance;
    if (!w) return;
    fmi2FreeInstance(w->inner);
    free(w);
}

/* -- initialization, termination, reset ------------------------------------------------------ */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER("fmi3EnterInitializationMode");
    fmi2Status s = fmi2SetupExperiment(inst, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    return (fmi3Status)(s > fmi2Warning ? s : fmi2EnterInitializationMode(inst));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    ENTER("fmi3ExitInitializationMode");
    return (fmi3Status)fmi2ExitInitializationMode(inst);
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    ENTER("fmi3Terminate");
    return (fmi3Status)fmi2Terminate(inst);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    ENTER("fmi3Reset");
    return (fmi3Status)fmi2Reset(inst);
}

/* -- getting and setting values: Float64, Int32, Boolean, String ------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t nValues) {
    ENTER("fmi3GetFloat64");
    CHECK_N(nvr, nValues);
    const int times = of_type(w, vr, nvr, TYPE_REAL);
    if (times < 0) return fmi3Error;
    if (times == 0) return (fmi3Status)fmi2GetReal(inst, vr, nvr, values);
    for (size_t i = 0; i < nvr; i++) {   /* time among them: one by one */
        fmi2Status s = vr[i] == TIME_VR ? fmi2OK : fmi2GetReal(inst, &vr[i], 1, &values[i]);
        if (s > fmi2Warning) return (fmi3Status)s;
        if (vr[i] == TIME_VR) values[i] = inst->s->time;
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    ENTER("fmi3SetFloat64");
    CHECK_N(nvr, nValues);
    const int times = of_type(w, vr, nvr, TYPE_REAL);
    if (times < 0) return fmi3Error;
    if (times > 0) return (fmi3Status)fail(inst, fmi2Error, "fmi3SetFloat64: cannot set the independent variable 'time'");
    return (fmi3Status)fmi2SetReal(inst, vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                        size_t nValues) {
    ENTER("fmi3GetInt32");
    CHECK_N(nvr, nValues);
    if (of_type(w, vr, nvr, TYPE_INTEGER) < 0) return fmi3Error;
    return (fmi3Status)fmi2GetInteger(inst, vr, nvr, (fmi2Integer *)values);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Int32 values[],
                        size_t nValues) {
    ENTER("fmi3SetInt32");
    CHECK_N(nvr, nValues);
    if (of_type(w, vr, nvr, TYPE_INTEGER) < 0) return fmi3Error;
    return (fmi3Status)fmi2SetInteger(inst, vr, nvr, (const fmi2Integer *)values);
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Boolean values[],
                          size_t nValues) {
    ENTER("fmi3GetBoolean");
    CHECK_N(nvr, nValues);
    if (of_type(w, vr, nvr, TYPE_BOOLEAN) < 0) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        fmi2Boolean b = fmi2False;
        fmi2Status s = fmi2GetBoolean(inst, &vr[i], 1, &b);
        if (s > fmi2Warning) return (fmi3Status)s;
        values[i] = b != fmi2False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    ENTER("fmi3SetBoolean");
    CHECK_N(nvr, nValues);
    if (of_type(w, vr, nvr, TYPE_BOOLEAN) < 0) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2Boolean b = values[i] ? fmi2True : fmi2False;
        fmi2Status s = fmi2SetBoolean(inst, &vr[i], 1, &b);
        if (s > fmi2Warning) return (fmi3Status)s;
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                         size_t nValues) {
    ENTER("fmi3GetString");
    CHECK_N(nvr, nValues);
    if (of_type(w, vr, nvr, TYPE_STRING) < 0) return fmi3Error;
    return (fmi3Status)fmi2GetString(inst, vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    ENTER("fmi3SetString");
    CHECK_N(nvr, nValues);
    if (of_type(w, vr, nvr, TYPE_STRING) < 0) return fmi3Error;
    return (fmi3Status)fmi2SetString(inst, vr, nvr, values);
}

/* the types these units have no variable of: any value reference is refused (none is of that type) */
#define NO_VARIABLES_OF(fn, T, Q)                                                                              \
    fmi3Status fn(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, Q T values[],              \
                  size_t nValues) {                                                                            \
        ENTER(#fn);                                                                                            \
        (void)values, (void)nValues;                                                                           \
        if (nvr == 0) return fmi3OK;                                                                           \
        if (!vr) return (fmi3Status)fail(inst, fmi2Error, "%s: null array", #fn);                             \
        return (fmi3Status)fail(inst, fmi2Error, "%s: %s%s (value reference %u): this FMU has no " #T          \
                                " variables", #fn, vr[0] < N_VARIABLES ? "" : "unknown variable",              \
                                vr[0] < N_VARIABLES ? VARIABLES[vr[0]].name : "", (unsigned)vr[0]);            \
    }
NO_VARIABLES_OF(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES_OF(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES_OF(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES_OF(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES_OF(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES_OF(fmi3GetUInt32, fmi3UInt32, )
NO_VARIABLES_OF(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES_OF(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES_OF(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES_OF(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES_OF(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES_OF(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES_OF(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES_OF(fmi3SetUInt32, fmi3UInt32, const)
NO_VARIABLES_OF(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES_OF(fmi3SetUInt64, fmi3UInt64, const)

static fmi3Status refused(Instance3 *w, const char *function, const char *reason) {
    if (!w) return fmi3Error;
    w->calling = function;
    return (fmi3Status)fail(w->inner, fmi2Error, "%s is not supported (%s)", function, reason);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                         fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    return nvr == 0 ? fmi3OK : refused(instance, "fmi3GetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)vr, (void)valueSizes, (void)values, (void)nValues;
    return nvr == 0 ? fmi3OK : refused(instance, "fmi3SetBinary", "this FMU has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr, (void)values;
    return nvr == 0 ? fmi3OK : refused(instance, "fmi3GetClock", "this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr, (void)values;
    return nvr == 0 ? fmi3OK : refused(instance, "fmi3SetClock", "this FMU has no clocks");
}

/* -- FMU state: the runtime's block ------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3GetFMUState");
    return (fmi3Status)fmi2GetFMUstate(inst, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    ENTER("fmi3SetFMUState");
    return (fmi3Status)fmi2SetFMUstate(inst, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3FreeFMUState");
    return (fmi3Status)fmi2FreeFMUstate(inst, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    ENTER("fmi3SerializedFMUStateSize");
    return (fmi3Status)fmi2SerializedFMUstateSize(inst, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    ENTER("fmi3SerializeFMUState");
    return (fmi3Status)fmi2SerializeFMUstate(inst, FMUState, (fmi2Byte *)serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    ENTER("fmi3DeserializeFMUState");
    return (fmi3Status)fmi2DeSerializeFMUstate(inst, (const fmi2Byte *)serializedState, size, FMUState);
}

/* -- stepping ------------------------------------------------------------------------------------ */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    ENTER("fmi3DoStep");
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return (fmi3Status)fail(inst, fmi2Error, "fmi3DoStep: null pointer for eventHandlingNeeded, "
                                "terminateSimulation, earlyReturn or lastSuccessfulTime");
    fmi2Status s = fmi2DoStep(inst, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint);
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = inst->s->failure[0] != '\0';
    *lastSuccessfulTime = inst->s->time;
    return (fmi3Status)s;
}

/* -- what these units do not have: refused with a logged message ----------------------------------- */

#define REFUSED(call, reason) { return refused(instance, call, reason); }

fmi3Status fmi3EnterEventMode(fmi3Instance instance) REFUSED("fmi3EnterEventMode", "no event mode")
fmi3Status fmi3EnterStepMode(fmi3Instance instance)
    REFUSED("fmi3EnterStepMode", "no event mode: fmi3ExitInitializationMode enters step mode")
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
    REFUSED("fmi3EnterConfigurationMode", "no structural parameters")
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
    REFUSED("fmi3ExitConfigurationMode", "no structural parameters")
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) REFUSED("fmi3EvaluateDiscreteStates", "no event mode")
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
    REFUSED("fmi3EnterContinuousTimeMode", "Co-Simulation only")

/* fn(instance, the arguments of its signature), refused for `reason` */
#define REFUSE(fn, reason, ...) fmi3Status fn(fmi3Instance instance, __VA_ARGS__) REFUSED(#fn, reason)
#define PER_ELEMENT "providesPerElementDependencies=\"false\": the dependencies are in the ModelStructure"
REFUSE(fmi3UpdateDiscreteStates, "no event mode", fmi3Boolean *discreteStatesNeedUpdate,
       fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
       fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
REFUSE(fmi3GetNumberOfVariableDependencies, PER_ELEMENT, fmi3ValueReference valueReference, size_t *nDependencies)
REFUSE(fmi3GetVariableDependencies, PER_ELEMENT, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
REFUSE(fmi3GetDirectionalDerivative, "providesDirectionalDerivatives=\"false\"", const fmi3ValueReference unknowns[],
       size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
       fmi3Float64 sensitivity[], size_t nSensitivity)
REFUSE(fmi3GetAdjointDerivative, "providesAdjointDerivatives=\"false\"", const fmi3ValueReference unknowns[],
       size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
       fmi3Float64 sensitivity[], size_t nSensitivity)
REFUSE(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder=\"0\"", const fmi3ValueReference vr[], size_t nvr,
       const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)

#define NO_CLOCKS(fn, ...) REFUSE(fn, "this FMU has no clocks", __VA_ARGS__)
NO_CLOCKS(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[],
          fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
          fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[])
NO_CLOCKS(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[],
          fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[])
NO_CLOCKS(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
          const fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[])
NO_CLOCKS(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[],
          const fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3ActivateModelPartition, fmi3ValueReference clockReference, fmi3Float64 activationTime)

#define MODEL_EXCHANGE_ONLY(fn, ...) REFUSE(fn, "Co-Simulation only", __VA_ARGS__)
MODEL_EXCHANGE_ONLY(fmi3CompletedIntegratorStep, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                    fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
MODEL_EXCHANGE_ONLY(fmi3SetTime, fmi3Float64 time)
MODEL_EXCHANGE_ONLY(fmi3SetContinuousStates, const fmi3Float64 continuousStates[], size_t nContinuousStates)
MODEL_EXCHANGE_ONLY(fmi3GetContinuousStateDerivatives, fmi3Float64 derivatives[], size_t nContinuousStates)
MODEL_EXCHANGE_ONLY(fmi3GetEventIndicators, fmi3Float64 eventIndicators[], size_t nEventIndicators)
MODEL_EXCHANGE_ONLY(fmi3GetContinuousStates, fmi3Float64 continuousStates[], size_t nContinuousStates)
MODEL_EXCHANGE_ONLY(fmi3GetNominalsOfContinuousStates, fmi3Float64 nominals[], size_t nContinuousStates)
MODEL_EXCHANGE_ONLY(fmi3GetNumberOfEventIndicators, size_t *nEventIndicators)
MODEL_EXCHANGE_ONLY(fmi3GetNumberOfContinuousStates, size_t *nContinuousStates)
