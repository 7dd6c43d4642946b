/*
 * The interface between the one FMI 2.0 runtime (fmi2_runtime.c) and a unit's model.c,
 * in the shape of the FMI Reference FMUs (src/fmi2Functions.c over a model's config.h
 * and model.c): the runtime knows a unit only by its variable table (config.h, written
 * by build_native.py from the Python twin's model description and RANGES) and the four
 * functions below; a model.c knows no FMI.
 *
 * Every variable's value lives in one array by value reference (v[vr]); a Boolean's slot
 * holds 0 or 1, an Integer's its value, a String parameter's the index of its value among its
 * choices.
 */
#ifndef SUBPILOT_MODEL_H
#define SUBPILOT_MODEL_H

#include <stddef.h>

typedef enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN, TYPE_STRING } VariableType;
typedef enum { CAUSALITY_INPUT, CAUSALITY_OUTPUT, CAUSALITY_PARAMETER } Causality;

#define NOT_OPTIONAL (-2)   /* Variable.follows: an input the host must drive */
#define OPTIONAL_NUMBER (-1) /* Variable.follows: an optional input whose default is its start */

typedef struct {
    const char *name;
    VariableType type;
    Causality causality;
    double start;                 /* Real, Integer: start; Boolean: 0 or 1; String: index of its start among choices */
    int has_min, has_max, exclusive_min;
    double min, max;              /* the unit's RANGES, an Integer's min/max (exclusive_min: the value itself is refused) */
    int follows;                  /* optional input: vr of the parameter it follows, or the two above */
    const char *const *choices;   /* String: the values it may take */
    int n_choices;
} Variable;

#define WHY_SIZE 512

/* what a model function reports when it fails (printf-style, into why[WHY_SIZE]) */
void say(char *why, const char *fmt, ...);

/* -- what a unit's model.c provides ------------------------------------------------------ */
/* bytes of the unit's own data (state, derived constants): copied with the FMU state */
extern const size_t MODEL_DATA_SIZE;
/* after the runtime's range checks: the unit's own checks and its initial state at t0
 * (Unit.__init__ + Unit.initialize); 0 and why on failure */
int model_initialize(double *v, void *data, double t0, char *why);
/* the state from t to t + dt, inputs held (Unit.advance); 0 and why on failure, data untouched */
int model_step(double *v, void *data, double t, double dt, char *why);
/* the outputs at time t into v (Unit.outputs), from the state and, for a unit with direct
 * feedthrough (config.h's HAS_FEEDTHROUGH), the inputs in v; 0 and why on failure */
int model_outputs(double *v, const void *data, double t, char *why);

#endif
