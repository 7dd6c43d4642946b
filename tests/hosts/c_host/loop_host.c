/*
 * loop_host: a whole closed loop of FMI 2.0 Co-Simulation FMUs in one C process, as
 * Simulink (or any C/C++ master) runs it: every FMU binary is dlopen'ed, the loop is
 * instantiated, initialized and run, every instance is freed, and the loop is
 * instantiated and run again with the libraries kept loaded; then main returns
 * normally (no _exit).  tests/test_loop_host.py writes the plan from an SSP export
 * of a shipped scenario and compares the CSVs with our master.
 *
 *   loop_host [--dlclose] [--runs N] [--logging] PLAN OUTDIR
 *   loop_host --heap-self-test
 *
 *   PLAN       the loop, a plain-text file (below)
 *   OUTDIR     an existing folder: run1.csv, run2.csv, ... are written there, each
 *              "time,<label>,..." then one row per communication point (%.17g)
 *   --dlclose  dlclose every library after the last run, then return from main
 *              (default: return from main with the libraries still loaded)
 *   --runs N   number of runs (default 2)
 *   --logging  instantiate with loggingOn = fmi2True
 *   --heap-self-test  write one byte past a malloc'ed block and free it: under an
 *              active malloc checker (MALLOC_CHECK_=3 with glibc's malloc debug
 *              library in the process) this aborts; it proves the checker is on
 *
 * The plan: one record a line, fields separated by TAB, '#' lines and empty lines
 * ignored; numbers are C strtod syntax (Python's repr round-trips exactly):
 *
 *   time     START  STOP  STEP
 *   unit     NAME   GUID  BINARY.so  RESOURCE_URI        (instance name; the extracted
 *                                                        binaries/linux64/<id>.so; file:// URI)
 *   real     UNIT   VR    VALUE                          (set before initialization)
 *   integer  UNIT   VR    VALUE
 *   boolean  UNIT   VR    0|1
 *   string   UNIT   VR    VALUE                          (TAB, newline, backslash written \t \n \\)
 *   connect  SRC_UNIT  SRC_VR  DST_UNIT  DST_VR  FACTOR  OFFSET
 *                                                        (Real: dst = FACTOR * src + OFFSET)
 *   record   UNIT   VR    LABEL                          (a Real to write to the CSV)
 *
 * The algorithm is libcosim's fixed-step Jacobi with zero-order hold and direct
 * exchange.  Initialization: instantiate, set the plan's values, setupExperiment,
 * enterInitializationMode; read every output (FMI 2.0 allows it in Initialization
 * Mode) and then, as many times as there are units, transfer outputs to inputs, set
 * the inputs, read the outputs (values settle along chains); exitInitializationMode;
 * read the outputs and transfer once more.  A step from t: set every unit's inputs,
 * fmi2DoStep(t, h) of every unit, read every output (at t + h), transfer.
 * Communication points are START + k * STEP.  A transfer applies FACTOR and OFFSET
 * as our master does: FACTOR * src only when FACTOR != 1, + OFFSET only when != 0.
 *
 * Log messages of the FMUs go to stderr ("[Error] unit (category): message", the
 * message a printf format with the varargs applied).  A failed FMI call is reported
 * with the run, the unit, the function, its status and the time.
 *
 * Portable C99 but for loading the binaries (dynlib.h: dlopen, or LoadLibrary on Windows,
 * where BINARY is the extracted binaries/win64/<id>.dll; tests/hosts/test_wine.py builds
 * the host with mingw-w64 and runs it under wine).
 *
 * Exit status: 0 success; 1 usage or plan error; 2 a binary cannot be loaded or
 * lacks an FMI function; 3 an FMI call returned more than fmi2Warning (or
 * fmi2Instantiate returned NULL); 4 a CSV cannot be written.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "dynlib.h"

enum { EXIT_OK = 0, EXIT_USAGE = 1, EXIT_LOAD = 2, EXIT_FMI = 3, EXIT_IO = 4 };

/* -- the FMI functions of one binary ------------------------------------------------ */
typedef struct {
    char *path;
    dynlib handle;
    fmi2GetVersionTYPE *getVersion;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInitializationMode;
    fmi2ExitInitializationModeTYPE *exitInitializationMode;
    fmi2TerminateTYPE *terminate;
    fmi2GetRealTYPE *getReal;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2DoStepTYPE *doStep;
} Library;

typedef enum { V_REAL, V_INTEGER, V_BOOLEAN, V_STRING } ValueType;

typedef struct {
    ValueType type;
    fmi2ValueReference vr;
    double real;
    int integer; /* integer and boolean */
    char *string;
} StartValue;

typedef struct {
    char *name;
    char *guid;
    char *resources;
    Library *lib;
    size_t lib_index;
    StartValue *values;
    size_t n_values;
    /* Real outputs read (sources of connections and recorded ones), and their values */
    fmi2ValueReference *out_vr;
    double *y;
    size_t n_out;
    /* Real inputs set (targets of connections), and their values */
    fmi2ValueReference *in_vr;
    double *u;
    size_t n_in;
    fmi2Component c; /* NULL when not instantiated */
} Unit;

typedef struct {
    size_t src_unit, src_index, dst_unit, dst_index;
    double factor, offset;
} Link;

typedef struct {
    size_t unit, index;
    char *label;
} Recorded;

typedef struct {
    double start, stop, step;
    int have_time;
    Unit *units;
    size_t n_units;
    Library *libs;
    size_t n_libs;
    Link *links;
    size_t n_links;
    Recorded *rec;
    size_t n_rec;
} Plan;

static int fatal_seen = 0; /* an FMU returned fmi2Fatal: no further FMI call at all */

/* -- logging ------------------------------------------------------------------------ */
static const char *status_name(int status) {
    static const char *const names[] = {"OK", "Warning", "Discard", "Error", "Fatal", "Pending"};
    return status >= 0 && status <= 5 ? names[status] : "?";
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    const Unit *unit = (const Unit *)env;
    va_list ap;
    fprintf(stderr, "[%s] %s (%s): ", status_name((int)status),
            instance ? instance : (unit ? unit->name : ""), category ? category : "");
    if (message) {
        va_start(ap, message);
        vfprintf(stderr, message, ap);
        va_end(ap);
    }
    fputc('\n', stderr);
    fflush(stderr);
}

/* an FMI status: 1 if usable (<= fmi2Warning; a warning is said), else 0 with the failure reported */
static int check(fmi2Status status, int run, const Unit *unit, const char *call, double t) {
    if (status == fmi2Warning)
        fprintf(stderr, "loop_host: run %d: unit '%s': %s returned fmi2Warning at t = %.17g s\n", run, unit->name,
                call, t);
    if (status <= fmi2Warning) return 1;
    if (status == fmi2Fatal) fatal_seen = 1;
    fprintf(stderr, "loop_host: run %d: unit '%s': %s returned status %d (fmi2%s) at t = %.17g s\n", run,
            unit->name, call, (int)status, status_name((int)status), t);
    return 0;
}

/* -- small helpers -------------------------------------------------------------------- */
static void *xcalloc(size_t n, size_t size) {
    void *p = calloc(n ? n : 1, size);
    if (!p) {
        fprintf(stderr, "loop_host: out of memory\n");
        exit(EXIT_USAGE);
    }
    return p;
}

static char *xstrdup(const char *s) {
    char *p = (char *)xcalloc(strlen(s) + 1, 1);
    strcpy(p, s);
    return p;
}

/* array (of n elements of size) grown by one zeroed element */
static void *grow(void *array, size_t n, size_t size) {
    char *grown = (char *)realloc(array, (n + 1) * size);
    if (!grown) {
        fprintf(stderr, "loop_host: out of memory\n");
        exit(EXIT_USAGE);
    }
    memset(grown + n * size, 0, size);
    return grown;
}

/* append a zeroed element to array (n elements): a pointer to it */
#define APPEND(array, n) ((array) = grow((array), (n), sizeof *(array)), &(array)[(n)++])

/* the index of v in vrs[0..n), appended if absent */
static size_t vr_index(fmi2ValueReference **vrs, size_t *n, fmi2ValueReference v) {
    size_t i;
    for (i = 0; i < *n; i++)
        if ((*vrs)[i] == v) return i;
    *APPEND(*vrs, *n) = v;
    return *n - 1;
}

static int parse_double(const char *s, double *out) {
    char *end;
    errno = 0;
    *out = strtod(s, &end);
    return end != s && *end == '\0' && errno == 0;
}

static int parse_vr(const char *s, fmi2ValueReference *out) {
    char *end;
    unsigned long v;
    if (*s < '0' || *s > '9') return 0;
    errno = 0;
    v = strtoul(s, &end, 10);
    if (end == s || *end != '\0' || errno != 0 || v > 0xFFFFFFFFUL) return 0;
    *out = (fmi2ValueReference)v;
    return 1;
}

static int parse_int(const char *s, int *out) {
    char *end;
    long v;
    errno = 0;
    v = strtol(s, &end, 10);
    if (end == s || *end != '\0' || errno != 0 || v < -2147483647L - 1 || v > 2147483647L) return 0;
    *out = (int)v;
    return 1;
}

/* \t \n \\ in place */
static void unescape(char *s) {
    char *o = s;
    for (; *s; s++) {
        if (s[0] == '\\' && (s[1] == 't' || s[1] == 'n' || s[1] == '\\')) {
            *o++ = s[1] == 't' ? '\t' : s[1] == 'n' ? '\n' : '\\';
            s++;
        } else {
            *o++ = *s;
        }
    }
    *o = '\0';
}

/* -- the plan ------------------------------------------------------------------------- */
static long find_unit(const Plan *p, const char *name) {
    size_t i;
    for (i = 0; i < p->n_units; i++)
        if (strcmp(p->units[i].name, name) == 0) return (long)i;
    return -1;
}

/* the index of the library of a binary (one per distinct path: instances share it) */
static size_t library_for(Plan *p, const char *path) {
    size_t i;
    Library *lib;
    for (i = 0; i < p->n_libs; i++)
        if (strcmp(p->libs[i].path, path) == 0) return i;
    lib = APPEND(p->libs, p->n_libs);
    lib->path = xstrdup(path);
    return p->n_libs - 1;
}

#define MAX_FIELDS 8

/* split at TAB into fields; returns their number (max + 1: too many) */
static size_t split(char *line, char **fields, size_t max) {
    size_t n = 0;
    char *s = line;
    for (;;) {
        char *tab = strchr(s, '\t');
        if (n == max) return max + 1;
        fields[n++] = s;
        if (!tab) return n;
        *tab = '\0';
        s = tab + 1;
    }
}

/* one line of f into *line (grown as needed; the newline kept): its length, or -1 at the
 * end of the file; getline's contract, in C99 (getline is POSIX, Windows has none) */
static long read_line(char **line, size_t *cap, FILE *f) {
    size_t n = 0;
    for (;;) {
        if (*cap - n < 2) {
            char *grown = (char *)realloc(*line, *cap ? 2 * *cap : 256);
            if (!grown) {
                fprintf(stderr, "loop_host: out of memory\n");
                exit(EXIT_USAGE);
            }
            *line = grown;
            *cap = *cap ? 2 * *cap : 256;
        }
        if (!fgets(*line + n, (int)(*cap - n), f)) return n > 0 ? (long)n : -1;
        n += strlen(*line + n);
        if ((*line)[n - 1] == '\n' || n + 1 < *cap) return (long)n; /* a whole line, or the last */
    }
}

static int plan_error(const char *path, long line, const char *what, const char *detail) {
    fprintf(stderr, "loop_host: %s:%ld: %s%s%s\n", path, line, what, detail ? ": " : "", detail ? detail : "");
    return 0;
}

static int read_plan(const char *path, Plan *p) {
    FILE *f = fopen(path, "r");
    char *line = NULL, *fields[MAX_FIELDS];
    size_t cap = 0, nf;
    long len, lineno = 0;
    int ok = 1;
    if (!f) {
        fprintf(stderr, "loop_host: cannot read the plan %s: %s\n", path, strerror(errno));
        return 0;
    }
    while (ok && (len = read_line(&line, &cap, f)) >= 0) {
        const char *kind;
        lineno++;
        while (len > 0 && (line[len - 1] == '\n' || line[len - 1] == '\r')) line[--len] = '\0';
        if (len == 0 || line[0] == '#') continue;
        nf = split(line, fields, MAX_FIELDS);
        kind = fields[0];
        if (strcmp(kind, "time") == 0) {
            if (nf != 4 || !parse_double(fields[1], &p->start) || !parse_double(fields[2], &p->stop)
                || !parse_double(fields[3], &p->step))
                ok = plan_error(path, lineno, "want: time START STOP STEP", NULL);
            else if (!(p->step > 0.0) || !(p->stop >= p->start))
                ok = plan_error(path, lineno, "need STEP > 0 and STOP >= START", NULL);
            p->have_time = 1;
        } else if (strcmp(kind, "unit") == 0) {
            Unit *u;
            if (nf != 5) {
                ok = plan_error(path, lineno, "want: unit NAME GUID BINARY RESOURCE_URI", NULL);
                continue;
            }
            if (find_unit(p, fields[1]) >= 0) {
                ok = plan_error(path, lineno, "a second unit of that name", fields[1]);
                continue;
            }
            u = APPEND(p->units, p->n_units);
            u->name = xstrdup(fields[1]);
            u->guid = xstrdup(fields[2]);
            u->resources = xstrdup(fields[4]);
            u->lib_index = library_for(p, fields[3]);
        } else if (strcmp(kind, "real") == 0 || strcmp(kind, "integer") == 0 || strcmp(kind, "boolean") == 0
                   || strcmp(kind, "string") == 0) {
            long k;
            StartValue *v;
            fmi2ValueReference vr;
            if (nf != 4) {
                ok = plan_error(path, lineno, "want: TYPE UNIT VR VALUE", NULL);
                continue;
            }
            if ((k = find_unit(p, fields[1])) < 0) {
                ok = plan_error(path, lineno, "unknown unit (declare it first)", fields[1]);
                continue;
            }
            if (!parse_vr(fields[2], &vr)) {
                ok = plan_error(path, lineno, "bad value reference", fields[2]);
                continue;
            }
            v = APPEND(p->units[k].values, p->units[k].n_values);
            v->vr = vr;
            if (kind[0] == 'r') {
                v->type = V_REAL;
                if (!parse_double(fields[3], &v->real)) ok = plan_error(path, lineno, "bad real", fields[3]);
            } else if (kind[0] == 'i') {
                v->type = V_INTEGER;
                if (!parse_int(fields[3], &v->integer)) ok = plan_error(path, lineno, "bad integer", fields[3]);
            } else if (kind[0] == 'b') {
                v->type = V_BOOLEAN;
                if (strcmp(fields[3], "0") != 0 && strcmp(fields[3], "1") != 0)
                    ok = plan_error(path, lineno, "a boolean is 0 or 1", fields[3]);
                v->integer = fields[3][0] == '1';
            } else {
                v->type = V_STRING;
                unescape(fields[3]);
                v->string = xstrdup(fields[3]);
            }
        } else if (strcmp(kind, "connect") == 0) {
            long s, d;
            fmi2ValueReference svr, dvr;
            Link *l;
            size_t i;
            if (nf != 7) {
                ok = plan_error(path, lineno, "want: connect SRC_UNIT SRC_VR DST_UNIT DST_VR FACTOR OFFSET", NULL);
                continue;
            }
            s = find_unit(p, fields[1]);
            d = find_unit(p, fields[3]);
            if (s < 0 || d < 0) {
                ok = plan_error(path, lineno, "unknown unit", s < 0 ? fields[1] : fields[3]);
                continue;
            }
            l = APPEND(p->links, p->n_links);
            if (!parse_vr(fields[2], &svr) || !parse_vr(fields[4], &dvr) || !parse_double(fields[5], &l->factor)
                || !parse_double(fields[6], &l->offset)) {
                ok = plan_error(path, lineno, "bad value reference, factor or offset", NULL);
                continue;
            }
            for (i = 0; i < p->units[d].n_in; i++)
                if (p->units[d].in_vr[i] == dvr) {
                    ok = plan_error(path, lineno, "this input is already connected", fields[4]);
                    break;
                }
            l->src_unit = (size_t)s;
            l->dst_unit = (size_t)d;
            l->src_index = vr_index(&p->units[s].out_vr, &p->units[s].n_out, svr);
            l->dst_index = vr_index(&p->units[d].in_vr, &p->units[d].n_in, dvr);
        } else if (strcmp(kind, "record") == 0) {
            long k;
            fmi2ValueReference vr;
            Recorded *r;
            if (nf != 4) {
                ok = plan_error(path, lineno, "want: record UNIT VR LABEL", NULL);
                continue;
            }
            if ((k = find_unit(p, fields[1])) < 0 || !parse_vr(fields[2], &vr)) {
                ok = plan_error(path, lineno, "unknown unit or bad value reference", fields[1]);
                continue;
            }
            r = APPEND(p->rec, p->n_rec);
            r->unit = (size_t)k;
            r->index = vr_index(&p->units[k].out_vr, &p->units[k].n_out, vr);
            r->label = xstrdup(fields[3]);
        } else {
            ok = plan_error(path, lineno, "unknown record", kind);
        }
    }
    free(line);
    fclose(f);
    if (ok && !p->have_time) ok = plan_error(path, lineno, "no 'time' record", NULL);
    if (ok && p->n_units == 0) ok = plan_error(path, lineno, "no 'unit' record", NULL);
    if (ok) {
        size_t i;
        for (i = 0; i < p->n_units; i++) {
            Unit *u = &p->units[i];
            u->lib = &p->libs[u->lib_index];
            u->y = (double *)xcalloc(u->n_out, sizeof *u->y);
            u->u = (double *)xcalloc(u->n_in, sizeof *u->u);
        }
    }
    return ok;
}

/* -- loading ----------------------------------------------------------------------------- */
/* dlsym into a function pointer (POSIX: the object pointer's bytes are the function's) */
static void resolve(Library *lib, const char *name, void *function_pointer, int *ok) {
    void *f = dynlib_symbol(lib->handle, name);
    if (!f) {
        fprintf(stderr, "loop_host: %s does not export %s\n", lib->path, name);
        *ok = 0;
    }
    memcpy(function_pointer, &f, sizeof f);
}

static int load_library(Library *lib) {
    int ok = 1;
    const char *version;
    lib->handle = dynlib_open(lib->path);
    if (!lib->handle) {
        fprintf(stderr, "loop_host: cannot load %s: %s\n", lib->path, dynlib_error());
        return 0;
    }
#define RESOLVE(field, type, name) resolve(lib, name, &lib->field, &ok)
    RESOLVE(getVersion, fmi2GetVersionTYPE, "fmi2GetVersion");
    RESOLVE(instantiate, fmi2InstantiateTYPE, "fmi2Instantiate");
    RESOLVE(freeInstance, fmi2FreeInstanceTYPE, "fmi2FreeInstance");
    RESOLVE(setupExperiment, fmi2SetupExperimentTYPE, "fmi2SetupExperiment");
    RESOLVE(enterInitializationMode, fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode");
    RESOLVE(exitInitializationMode, fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode");
    RESOLVE(terminate, fmi2TerminateTYPE, "fmi2Terminate");
    RESOLVE(getReal, fmi2GetRealTYPE, "fmi2GetReal");
    RESOLVE(setReal, fmi2SetRealTYPE, "fmi2SetReal");
    RESOLVE(setInteger, fmi2SetIntegerTYPE, "fmi2SetInteger");
    RESOLVE(setBoolean, fmi2SetBooleanTYPE, "fmi2SetBoolean");
    RESOLVE(setString, fmi2SetStringTYPE, "fmi2SetString");
    RESOLVE(doStep, fmi2DoStepTYPE, "fmi2DoStep");
#undef RESOLVE
    if (!ok) return 0;
    version = lib->getVersion();
    if (!version || strcmp(version, fmi2Version) != 0) {
        fprintf(stderr, "loop_host: %s: fmi2GetVersion() is '%s', not '%s'\n", lib->path,
                version ? version : "(null)", fmi2Version);
        return 0;
    }
    return 1;
}

/* -- one run ------------------------------------------------------------------------------ */
static int get_outputs(Unit *u, int run, double t) {
    if (u->n_out == 0) return 1;
    return check(u->lib->getReal(u->c, u->out_vr, u->n_out, u->y), run, u, "fmi2GetReal", t);
}

static int set_inputs(Unit *u, int run, double t) {
    if (u->n_in == 0) return 1;
    return check(u->lib->setReal(u->c, u->in_vr, u->n_in, u->u), run, u, "fmi2SetReal", t);
}

static int get_all(Plan *p, int run, double t) {
    size_t i;
    for (i = 0; i < p->n_units; i++)
        if (!get_outputs(&p->units[i], run, t)) return 0;
    return 1;
}

static int set_all(Plan *p, int run, double t) {
    size_t i;
    for (i = 0; i < p->n_units; i++)
        if (!set_inputs(&p->units[i], run, t)) return 0;
    return 1;
}

/* outputs -> inputs, converted as our master converts */
static void transfer(Plan *p) {
    size_t i;
    for (i = 0; i < p->n_links; i++) {
        const Link *l = &p->links[i];
        double v = p->units[l->src_unit].y[l->src_index];
        if (l->factor != 1.0) v = l->factor * v;
        if (l->offset != 0.0) v = v + l->offset;
        p->units[l->dst_unit].u[l->dst_index] = v;
    }
}

static int set_start_values(Unit *u, int run, double t) {
    size_t i;
    for (i = 0; i < u->n_values; i++) {
        const StartValue *v = &u->values[i];
        fmi2Status s;
        const char *call;
        if (v->type == V_REAL) {
            s = u->lib->setReal(u->c, &v->vr, 1, &v->real);
            call = "fmi2SetReal";
        } else if (v->type == V_INTEGER) {
            fmi2Integer x = v->integer;
            s = u->lib->setInteger(u->c, &v->vr, 1, &x);
            call = "fmi2SetInteger";
        } else if (v->type == V_BOOLEAN) {
            fmi2Boolean x = v->integer ? fmi2True : fmi2False;
            s = u->lib->setBoolean(u->c, &v->vr, 1, &x);
            call = "fmi2SetBoolean";
        } else {
            fmi2String x = v->string;
            s = u->lib->setString(u->c, &v->vr, 1, &x);
            call = "fmi2SetString";
        }
        if (s > fmi2Warning) {
            char what[64];
            snprintf(what, sizeof what, "%s(vr %u)", call, (unsigned)v->vr);
            return check(s, run, u, what, t);
        }
    }
    return 1;
}

static int write_row(FILE *out, const Plan *p, double t) {
    size_t i;
    fprintf(out, "%.17g", t);
    for (i = 0; i < p->n_rec; i++) fprintf(out, ",%.17g", p->units[p->rec[i].unit].y[p->rec[i].index]);
    return fputc('\n', out) != EOF;
}

/* instantiate, initialize, step to the stop time, terminate, free: the exit status */
static int run_once(Plan *p, int run, const char *csv, fmi2Boolean logging_on, const fmi2CallbackFunctions *proto) {
    size_t i;
    long k, n_steps;
    double t = p->start, h = p->step;
    int ok = 1, status = EXIT_OK;
    FILE *out = NULL;
    fmi2CallbackFunctions *callbacks = (fmi2CallbackFunctions *)xcalloc(p->n_units, sizeof *callbacks);

    for (i = 0; ok && i < p->n_units; i++) {
        Unit *u = &p->units[i];
        callbacks[i] = *proto;
        callbacks[i].componentEnvironment = u;
        u->c = u->lib->instantiate(u->name, fmi2CoSimulation, u->guid, u->resources, &callbacks[i], fmi2False,
                                   logging_on);
        if (!u->c) {
            fprintf(stderr, "loop_host: run %d: unit '%s': fmi2Instantiate returned NULL at t = %.17g s\n", run,
                    u->name, t);
            ok = 0;
        }
    }
    for (i = 0; ok && i < p->n_units; i++) ok = set_start_values(&p->units[i], run, t);
    for (i = 0; ok && i < p->n_units; i++) {
        Unit *u = &p->units[i];
        ok = check(u->lib->setupExperiment(u->c, fmi2False, 0.0, p->start, fmi2True, p->stop), run, u,
                   "fmi2SetupExperiment", t);
    }
    for (i = 0; ok && i < p->n_units; i++) {
        Unit *u = &p->units[i];
        ok = check(u->lib->enterInitializationMode(u->c), run, u, "fmi2EnterInitializationMode", t);
    }
    /* initial values settle along chains: as many rounds as there are units */
    ok = ok && get_all(p, run, t);
    for (i = 0; ok && i < p->n_units; i++) {
        transfer(p);
        ok = set_all(p, run, t) && get_all(p, run, t);
    }
    for (i = 0; ok && i < p->n_units; i++) {
        Unit *u = &p->units[i];
        ok = check(u->lib->exitInitializationMode(u->c), run, u, "fmi2ExitInitializationMode", t);
    }
    ok = ok && get_all(p, run, t);
    if (ok) transfer(p);

    if (ok) {
        out = fopen(csv, "w");
        if (!out) {
            fprintf(stderr, "loop_host: cannot write %s: %s\n", csv, strerror(errno));
            ok = 0;
            status = EXIT_IO;
        }
    }
    if (ok) {
        fprintf(out, "time");
        for (i = 0; i < p->n_rec; i++) fprintf(out, ",%s", p->rec[i].label);
        fputc('\n', out);
        write_row(out, p, t);
    }
    /* communication points start + k * step; the last one is the stop time */
    n_steps = (long)((p->stop - p->start) / h + 0.5);
    for (k = 0; ok && k < n_steps; k++) {
        t = p->start + (double)k * h;
        ok = set_all(p, run, t);
        for (i = 0; ok && i < p->n_units; i++) {
            Unit *u = &p->units[i];
            ok = check(u->lib->doStep(u->c, t, h, fmi2True), run, u, "fmi2DoStep", t);
        }
        t = p->start + (double)(k + 1) * h;
        ok = ok && get_all(p, run, t);
        if (ok) {
            transfer(p);
            write_row(out, p, t);
        }
    }
    if (ok && status == EXIT_OK) {
        for (i = 0; ok && i < p->n_units; i++) {
            Unit *u = &p->units[i];
            ok = check(u->lib->terminate(u->c), run, u, "fmi2Terminate", t);
        }
    }
    if (out && fclose(out) != 0 && status == EXIT_OK) {
        fprintf(stderr, "loop_host: cannot write %s\n", csv);
        ok = 0;
        status = EXIT_IO;
    }
    if (!ok && status == EXIT_OK) status = EXIT_FMI;
    /* free every instance (FMI 2.0 allows it in every state but after fmi2Fatal) */
    for (i = 0; i < p->n_units; i++) {
        Unit *u = &p->units[i];
        if (u->c && !fatal_seen) u->lib->freeInstance(u->c);
        u->c = NULL;
    }
    free(callbacks);
    return status;
}

static void free_plan(Plan *p) {
    size_t i, j;
    for (i = 0; i < p->n_units; i++) {
        Unit *u = &p->units[i];
        for (j = 0; j < u->n_values; j++) free(u->values[j].string);
        free(u->values);
        free(u->name);
        free(u->guid);
        free(u->resources);
        free(u->out_vr);
        free(u->y);
        free(u->in_vr);
        free(u->u);
    }
    free(p->units);
    for (i = 0; i < p->n_libs; i++) free(p->libs[i].path);
    free(p->libs);
    free(p->links);
    for (i = 0; i < p->n_rec; i++) free(p->rec[i].label);
    free(p->rec);
    memset(p, 0, sizeof *p);
}

static int heap_self_test(void) {
    /* one byte past the block, then free: only a malloc checker notices */
    volatile size_t n = 24;
    /* volatile: the compiler may neither drop the stores nor the malloc/free pair */
    volatile char *volatile block = (volatile char *)malloc(n);
    size_t i;
    if (!block) return EXIT_USAGE;
    for (i = 0; i <= n; i++) block[i] = 'x';
    free((void *)block);
    printf("loop_host: heap self-test: the overflow went unnoticed (no malloc checker active)\n");
    return EXIT_OK;
}

static int usage(const char *argv0) {
    fprintf(stderr, "usage: %s [--dlclose] [--runs N] [--logging] PLAN OUTDIR\n"
                    "       %s --heap-self-test\n", argv0, argv0);
    return EXIT_USAGE;
}

int main(int argc, char **argv) {
    Plan plan;
    const char *plan_path = NULL, *outdir = NULL;
    int do_dlclose = 0, runs = 2, run, status = EXIT_OK, i;
    fmi2Boolean logging_on = fmi2False;
    fmi2CallbackFunctions proto = {logger, calloc, free, NULL, NULL};
    size_t l;

    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--dlclose") == 0) do_dlclose = 1;
        else if (strcmp(argv[i], "--logging") == 0) logging_on = fmi2True;
        else if (strcmp(argv[i], "--heap-self-test") == 0) return heap_self_test();
        else if (strcmp(argv[i], "--runs") == 0 && i + 1 < argc) {
            if (!parse_int(argv[++i], &runs) || runs < 1) return usage(argv[0]);
        } else if (argv[i][0] == '-' && argv[i][1] == '-') return usage(argv[0]);
        else if (!plan_path) plan_path = argv[i];
        else if (!outdir) outdir = argv[i];
        else return usage(argv[0]);
    }
    if (!plan_path || !outdir) return usage(argv[0]);

    memset(&plan, 0, sizeof plan);
    if (!read_plan(plan_path, &plan)) {
        free_plan(&plan);
        return EXIT_USAGE;
    }
    for (l = 0; l < plan.n_libs; l++)
        if (!load_library(&plan.libs[l])) {
            status = EXIT_LOAD;
            break;
        }
    for (run = 1; status == EXIT_OK && run <= runs; run++) {
        char csv[4096];
        if ((size_t)snprintf(csv, sizeof csv, "%s/run%d.csv", outdir, run) >= sizeof csv) {
            fprintf(stderr, "loop_host: OUTDIR too long\n");
            status = EXIT_USAGE;
            break;
        }
        /* the libraries stay loaded from one run to the next */
        status = run_once(&plan, run, csv, logging_on, &proto);
    }
    if (do_dlclose && !fatal_seen) {
        for (l = 0; l < plan.n_libs; l++)
            if (plan.libs[l].handle && dynlib_close(plan.libs[l].handle) != 0) {
                fprintf(stderr, "loop_host: dlclose(%s): %s\n", plan.libs[l].path, dynlib_error());
                if (status == EXIT_OK) status = EXIT_LOAD;
            }
    }
    free_plan(&plan);
    fflush(NULL);
    return status; /* a normal return: exit handlers and library destructors run */
}
