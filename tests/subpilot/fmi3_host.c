/*
 * A host that is not Python for the FMI 3.0 builds (tests/subpilot/test_native_fmi3.py; and,
 * cross-compiled with mingw-w64, for their win64 DLLs under wine: tests/hosts/test_wine.py):
 * load an FMU's binary (dlopen or LoadLibrary, tests/hosts/c_host/dynlib.h),
 * fmi3InstantiateCoSimulation, initialize, set one Float64 input, step, print the Float64 outputs asked for at every step (%.17g, comma separated), free
 * the instance, unload the library (dlclose, FreeLibrary) or not, and return from main.
 *
 *   fmi3_host LIBRARY TOKEN STEPS STEP_S UNLOAD INPUT_VR INPUT_VALUE OUTPUT_VR...
 */
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"
#include "../hosts/c_host/dynlib.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    fprintf(stderr, "[%d] %s: %s\n", (int)status, category, message);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dynlib_symbol(lib, #name); \
    if (!name) { fprintf(stderr, "no %s\n", #name); return 2; }

int main(int argc, char **argv) {
    if (argc < 9) { fprintf(stderr, "usage: fmi3_host LIBRARY TOKEN STEPS STEP_S UNLOAD IN_VR IN_VALUE OUT_VR...\n"); return 2; }
    dynlib lib = dynlib_open(argv[1]);
    if (!lib) { fprintf(stderr, "%s: %s\n", argv[1], dynlib_error()); return 2; }
    LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3EnterInitializationMode) LOAD(fmi3ExitInitializationMode)
    LOAD(fmi3SetFloat64) LOAD(fmi3GetFloat64) LOAD(fmi3DoStep) LOAD(fmi3Terminate) LOAD(fmi3FreeInstance)
    const int steps = atoi(argv[3]), unload = atoi(argv[5]);
    const double h = atof(argv[4]);
    const fmi3ValueReference in_vr = (fmi3ValueReference)atoi(argv[6]);
    const double in_value = atof(argv[7]);
    const int n_out = argc - 8;
    fmi3ValueReference out_vr[64];
    double out[64];
    for (int i = 0; i < n_out && i < 64; i++) out_vr[i] = (fmi3ValueReference)atoi(argv[8 + i]);
    fmi3Instance c = fmi3InstantiateCoSimulation("host", argv[2], NULL, fmi3False, fmi3True, fmi3False, fmi3False,
                                                 NULL, 0, NULL, logger, NULL);
    if (!c) return 3;
    if (fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning) return 4;
    if (fmi3SetFloat64(c, &in_vr, 1, &in_value, 1) > fmi3Warning) return 4;
    if (fmi3ExitInitializationMode(c) > fmi3Warning) return 4;
    for (int k = 0; k < steps; k++) {
        fmi3Boolean event, terminate, early;
        fmi3Float64 reached;
        if (fmi3DoStep(c, k * h, h, fmi3True, &event, &terminate, &early, &reached) > fmi3Warning) return 5;
        if (event || early || terminate || reached != k * h + h) return 6;
        if (fmi3GetFloat64(c, out_vr, (size_t)n_out, out, (size_t)n_out) > fmi3Warning) return 5;
        for (int i = 0; i < n_out; i++) printf(i ? ",%.17g" : "%.17g", out[i]);
        printf("\n");
    }
    if (fmi3Terminate(c) > fmi3Warning) return 7;
    fmi3FreeInstance(c);
    if (unload && dynlib_close(lib) != 0) return 8;
    return 0;
}
