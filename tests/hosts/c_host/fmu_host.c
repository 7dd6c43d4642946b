/*
 * fmu_host: a minimal FMI 2.0 Co-Simulation host in C, to show that the project's
 * FMUs run outside Python hosts (tests/test_c_host.py builds and runs it).
 *
 *   fmu_host BINARY.so GUID RESOURCE_URI START STOP STEP OUT.csv OUTPUT_VRS [SETTING...]
 *
 *   BINARY.so     the FMU's extracted binaries/linux64/<modelIdentifier>.so (built with
 *                 mingw-w64 for Windows: binaries/win64/<modelIdentifier>.dll)
 *   GUID          the guid of its modelDescription.xml
 *   RESOURCE_URI  file:// URI of the extracted resources folder
 *   START STOP STEP  start time, stop time, fixed communication step, s
 *   OUT.csv       written: "time,vr<N>,..." then one row per communication point
 *                 (the first after fmi2ExitInitializationMode), values as %.17g
 *   OUTPUT_VRS    comma-separated Real value references to record, e.g. "2"
 *   SETTING       r:VR=VALUE (Real) or b:VR=0|1 (Boolean), set before
 *                 initialization; r:VR=VALUE@T sets a Real at the first
 *                 communication point >= T (a step in an input)
 *
 * The FMI functions are resolved by their standard names (no prefix): dlsym, or
 * GetProcAddress on Windows (dynlib.h).
 * Messages of the FMU's logger go to stderr; FMU_HOST_LOGGING=1 instantiates with
 * loggingOn (debug messages too).  Exit status: 0 on success, 1 on a usage error,
 * 2 if the binary cannot be loaded, 3 if an FMI call fails (> fmi2Warning; a call
 * that returns fmi2Warning is said on stderr and the run goes on).
 * FMU_HOST_EXIT=dlclose unloads the library before main returns.
 *
 * The project's Python FMUs embed a Python interpreter: their export library
 * (fmus/export/pyfmi2.c) finds the libpython that built them, so this host needs
 * no environment for them; LD_PRELOAD, PYTHONHOME and PYTHONPATH still work.
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "dynlib.h"

typedef struct {
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2DoStepTYPE *doStep;
} Fmi2;

typedef struct {
    char type;              /* 'r' or 'b' */
    fmi2ValueReference vr;
    double value;
    double at;              /* -inf: before initialization */
    int done;
} Setting;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    static const char *const names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    fprintf(stderr, "[%s] %s (%s): ", status >= 0 && status <= 5 ? names[status] : "?",
            instance ? instance : "", category ? category : "");
    va_list ap;
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *resolve(dynlib lib, const char *name) {
    void *f = dynlib_symbol(lib, name);
    if (!f) fprintf(stderr, "fmu_host: the binary does not export %s\n", name);
    return f;
}

static int check(fmi2Status status, const char *call) {
    if (status == fmi2Warning) fprintf(stderr, "fmu_host: %s returned fmi2Warning\n", call);
    if (status <= fmi2Warning) return 1;
    fprintf(stderr, "fmu_host: %s returned status %d\n", call, (int)status);
    return 0;
}

static int parse_setting(const char *arg, Setting *s) {
    char type;
    unsigned vr;
    int used = 0;
    if (sscanf(arg, "%c:%u=%n", &type, &vr, &used) < 2 || used == 0 || (type != 'r' && type != 'b'))
        return 0;
    char *end;
    s->type = type;
    s->vr = vr;
    s->value = strtod(arg + used, &end);
    s->at = -INFINITY;
    s->done = 0;
    if (end == arg + used) return 0;
    if (*end == '@') {
        if (type != 'r') return 0;
        const char *t = end + 1;
        s->at = strtod(t, &end);
        if (end == t) return 0;
    }
    return *end == '\0';
}

static int apply(const Fmi2 *fmi, fmi2Component c, Setting *s) {
    s->done = 1;
    if (s->type == 'r') return check(fmi->setReal(c, &s->vr, 1, &s->value), "fmi2SetReal");
    fmi2Boolean b = s->value != 0.0 ? fmi2True : fmi2False;
    return check(fmi->setBoolean(c, &s->vr, 1, &b), "fmi2SetBoolean");
}

static int write_row(const Fmi2 *fmi, fmi2Component c, FILE *out, double t,
                     const fmi2ValueReference *vrs, size_t n, double *values) {
    if (!check(fmi->getReal(c, vrs, n, values), "fmi2GetReal")) return 0;
    fprintf(out, "%.17g", t);
    for (size_t i = 0; i < n; i++) fprintf(out, ",%.17g", values[i]);
    fputc('\n', out);
    return 1;
}

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: %s BINARY.so GUID RESOURCE_URI START STOP STEP OUT.csv OUTPUT_VRS "
                        "[r:VR=VALUE[@T] | b:VR=0|1]...\n", argv[0]);
        return 1;
    }
    const char *binary = argv[1], *guid = argv[2], *resources = argv[3], *csv = argv[7];
    double start = atof(argv[4]), stop = atof(argv[5]), step = atof(argv[6]);
    if (!(step > 0.0) || !(stop >= start)) {
        fprintf(stderr, "fmu_host: need STEP > 0 and STOP >= START\n");
        return 1;
    }

    fmi2ValueReference vrs[64];
    size_t n_out = 0;
    for (char *tok = strtok(argv[8], ","); tok; tok = strtok(NULL, ",")) {
        if (n_out == 64) { fprintf(stderr, "fmu_host: at most 64 outputs\n"); return 1; }
        vrs[n_out++] = (fmi2ValueReference)strtoul(tok, NULL, 10);
    }
    int n_settings = argc - 9;
    Setting *settings = calloc(n_settings > 0 ? (size_t)n_settings : 1, sizeof *settings);
    for (int i = 0; i < n_settings; i++)
        if (!parse_setting(argv[9 + i], &settings[i])) {
            fprintf(stderr, "fmu_host: bad setting '%s' (want r:VR=VALUE[@T] or b:VR=0|1)\n", argv[9 + i]);
            return 1;
        }

    dynlib lib = dynlib_open(binary);
    if (!lib) {
        fprintf(stderr, "fmu_host: cannot load %s: %s\n", binary, dynlib_error());
        return 2;
    }
    Fmi2 fmi = {
        (fmi2InstantiateTYPE *)resolve(lib, "fmi2Instantiate"),
        (fmi2FreeInstanceTYPE *)resolve(lib, "fmi2FreeInstance"),
        (fmi2SetupExperimentTYPE *)resolve(lib, "fmi2SetupExperiment"),
        (fmi2EnterInitializationModeTYPE *)resolve(lib, "fmi2EnterInitializationMode"),
        (fmi2ExitInitializationModeTYPE *)resolve(lib, "fmi2ExitInitializationMode"),
        (fmi2TerminateTYPE *)resolve(lib, "fmi2Terminate"),
        (fmi2GetRealTYPE *)resolve(lib, "fmi2GetReal"),
        (fmi2SetRealTYPE *)resolve(lib, "fmi2SetReal"),
        (fmi2SetBooleanTYPE *)resolve(lib, "fmi2SetBoolean"),
        (fmi2DoStepTYPE *)resolve(lib, "fmi2DoStep"),
    };
    if (!fmi.instantiate || !fmi.freeInstance || !fmi.setupExperiment || !fmi.enterInitializationMode
        || !fmi.exitInitializationMode || !fmi.terminate || !fmi.getReal || !fmi.setReal
        || !fmi.setBoolean || !fmi.doStep)
        return 2;

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    /* pythonfmu 0.7.0 passes even error messages to the logger only with logging on */
    const char *debug = getenv("FMU_HOST_LOGGING");
    fmi2Boolean logging_on = debug && strcmp(debug, "1") == 0 ? fmi2True : fmi2False;
    fmi2Component c = fmi.instantiate("fmu_host", fmi2CoSimulation, guid, resources, &callbacks,
                                      fmi2False, logging_on);
    if (!c) {
        fprintf(stderr, "fmu_host: fmi2Instantiate failed\n");
        return 3;
    }
    int ok = 1;
    FILE *out = NULL;
    double *values = calloc(n_out ? n_out : 1, sizeof *values);
    for (int i = 0; ok && i < n_settings; i++)
        if (settings[i].at == -INFINITY) ok = apply(&fmi, c, &settings[i]);
    ok = ok && check(fmi.setupExperiment(c, fmi2False, 0.0, start, fmi2True, stop), "fmi2SetupExperiment")
         && check(fmi.enterInitializationMode(c), "fmi2EnterInitializationMode")
         && check(fmi.exitInitializationMode(c), "fmi2ExitInitializationMode");
    if (ok && !(out = fopen(csv, "w"))) {
        fprintf(stderr, "fmu_host: cannot write %s\n", csv);
        ok = 0;
    }
    if (ok) {
        fprintf(out, "time");
        for (size_t i = 0; i < n_out; i++) fprintf(out, ",vr%u", (unsigned)vrs[i]);
        fputc('\n', out);
        ok = write_row(&fmi, c, out, start, vrs, n_out, values);
    }
    /* communication points start + k * step, as fmpy's fixed-step loop */
    long n_steps = (long)floor((stop - start) / step + 0.5);
    for (long k = 0; ok && k < n_steps; k++) {
        double t = start + k * step;
        for (int i = 0; ok && i < n_settings; i++)
            if (!settings[i].done && t >= settings[i].at) ok = apply(&fmi, c, &settings[i]);
        ok = ok && check(fmi.doStep(c, t, step, fmi2True), "fmi2DoStep")
             && write_row(&fmi, c, out, start + (k + 1) * step, vrs, n_out, values);
    }
    if (ok) ok = check(fmi.terminate(c), "fmi2Terminate");
    if (out) fclose(out);
    fmi.freeInstance(c);
    free(values);
    free(settings);
    /* Leave as real hosts do: FMU_HOST_EXIT=dlclose unloads the library first (as fmpy
     * and libcosim do), otherwise the library stays loaded; either way main returns
     * and the exit handlers and library destructors run. */
    const char *mode = getenv("FMU_HOST_EXIT");
    if (mode && strcmp(mode, "dlclose") == 0 && dynlib_close(lib) != 0) {
        fprintf(stderr, "fmu_host: dlclose failed: %s\n", dynlib_error());
        return 3;
    }
    return ok ? 0 : 3;
}
