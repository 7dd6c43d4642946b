/*
 * pyfmi2.c: the FMI 2.0 Co-Simulation export library of this project's FMUs.
 *
 * It takes the place of pythonfmu 0.7.0's binary (libpythonfmu-export.so) behind
 * pythonfmu's Python API: the FMU's resources hold the script (its module name in
 * resources/slavemodule.txt) whose Fmi2Slave subclass this library instantiates
 * and calls (do_step, get_real, set_real, _get_fmu_state, ...), exactly as
 * pythonfmu's own binary does.  What it does differently, and why:
 *
 *  - It never finalizes the interpreter.  pythonfmu's binary finalizes it from an
 *    ELF destructor, after the host's exit handlers, and that destructor assigns
 *    to a static std::shared_ptr that __cxa_finalize has already destroyed: a
 *    write into a freed 128-byte heap block, which aborts a later free() ("corrupted
 *    double-linked list", seen in scipy's libgfortran at exit), in Python hosts
 *    (fmpy) and C hosts alike.  An interpreter this library started stays alive,
 *    idle, until the process ends; a host's exit handlers then run with nothing of
 *    Python left to tear down.
 *  - It is plain C, with no C++ runtime, no static objects with destructors and no
 *    threads, and is linked with -z nodelete: unloading it (dlclose, as fmpy's
 *    freeInstance does) is a no-op, so no Python object can outlive the code it
 *    came from.
 *  - It does not link libpython, and needs no LD_PRELOAD either: every Python
 *    C-API function is looked up at run time, in the process when it already has
 *    Python (a Python host), or else in the libpython recorded at build time in
 *    resources/pyfmi2_python.txt ($PYFMI2_LIBPYTHON overrides), loaded with
 *    RTLD_GLOBAL.  An interpreter started here gets the recorded home (unless
 *    $PYTHONHOME is set) and the recorded site-packages, so a C host needs no
 *    environment at all.
 *  - A Python exception in an FMI call is logged (with its message) and answered
 *    with fmi2Error; the instance stays intact and can be freed or reset.
 *  - Messages of status warning, discard, error and fatal are always passed to the
 *    host's logger; messages of status OK only with debug logging on.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "fmi2Functions.h"

/* -- the Python C-API, looked up at run time --------------------------------------
 * Only functions (no data symbols, no inline helpers that reach into the runtime's
 * internals), so that nothing of this file needs libpython at load time.          */
#define PY_API(X)                                                                           \
    X(int, Py_IsInitialized, (void))                                                        \
    X(void, Py_InitializeEx, (int))                                                         \
    X(PyThreadState *, PyEval_SaveThread, (void))                                           \
    X(PyGILState_STATE, PyGILState_Ensure, (void))                                          \
    X(void, PyGILState_Release, (PyGILState_STATE))                                         \
    X(void, Py_IncRef, (PyObject *))                                                        \
    X(void, Py_DecRef, (PyObject *))                                                        \
    X(PyObject *, PyDict_New, (void))                                                       \
    X(PyObject *, PyDict_GetItemString, (PyObject *, const char *))                         \
    X(PyObject *, PyRun_StringFlags, (const char *, int, PyObject *, PyObject *, PyCompilerFlags *)) \
    X(PyObject *, PyObject_GetAttrString, (PyObject *, const char *))                       \
    X(PyObject *, PyObject_Call, (PyObject *, PyObject *, PyObject *))                      \
    X(PyObject *, PyObject_VectorcallMethod, (PyObject *, PyObject *const *, size_t, PyObject *)) \
    X(int, PyObject_IsTrue, (PyObject *))                                                   \
    X(PyObject *, PyTuple_New, (Py_ssize_t))                                                \
    X(int, PyTuple_SetItem, (PyObject *, Py_ssize_t, PyObject *))                           \
    X(PyObject *, PyList_New, (Py_ssize_t))                                                 \
    X(int, PyList_SetItem, (PyObject *, Py_ssize_t, PyObject *))                            \
    X(PyObject *, PyList_GetItem, (PyObject *, Py_ssize_t))                                 \
    X(Py_ssize_t, PyList_Size, (PyObject *))                                                \
    X(PyObject *, PyLong_FromLong, (long))                                                  \
    X(PyObject *, PyLong_FromUnsignedLong, (unsigned long))                                 \
    X(long, PyLong_AsLong, (PyObject *))                                                    \
    X(PyObject *, PyFloat_FromDouble, (double))                                             \
    X(double, PyFloat_AsDouble, (PyObject *))                                               \
    X(PyObject *, PyBool_FromLong, (long))                                                  \
    X(PyObject *, PyUnicode_FromString, (const char *))                                     \
    X(PyObject *, PyUnicode_InternFromString, (const char *))                               \
    X(const char *, PyUnicode_AsUTF8, (PyObject *))                                         \
    X(PyObject *, PyBytes_FromStringAndSize, (const char *, Py_ssize_t))                    \
    X(int, PyBytes_AsStringAndSize, (PyObject *, char **, Py_ssize_t *))                    \
    X(PyObject *, PyErr_Occurred, (void))                                                   \
    X(void, PyErr_Fetch, (PyObject **, PyObject **, PyObject **))                           \
    X(void, PyErr_Clear, (void))

#define DECLARE(ret, name, args) static ret(*p_##name) args;
PY_API(DECLARE)
#undef DECLARE

/* optional: Py_SetPythonHome is deprecated since 3.11 (setenv is the fallback) */
static void (*p_Py_SetPythonHome)(const wchar_t *);
static wchar_t *(*p_Py_DecodeLocale)(const char *, size_t *);

static int api_ready = 0;
static char api_error[2048];
static PyObject *loader_ns = NULL; /* namespace of LOADER_SOURCE (never released) */
static PyObject *py_none = NULL;   /* None, borrowed from loader_ns */

enum { M_SETUP, M_ENTER, M_EXIT, M_STEP, M_TERMINATE, M_GET_REAL, M_SET_REAL, M_GET_INTEGER,
       M_SET_INTEGER, M_GET_BOOLEAN, M_SET_BOOLEAN, M_GET_STRING, M_SET_STRING, M_GET_STATE,
       M_SET_STATE, M_STATE_TO_BYTES, M_STATE_FROM_BYTES, M_COUNT };
static const char *const METHOD_NAMES[M_COUNT] = {
    "setup_experiment", "enter_initialization_mode", "exit_initialization_mode", "do_step",
    "terminate", "get_real", "set_real", "get_integer", "set_integer", "get_boolean",
    "set_boolean", "get_string", "set_string", "_get_fmu_state", "_set_fmu_state",
    "_fmu_state_to_bytes", "_fmu_state_from_bytes"};
static PyObject *method_name[M_COUNT]; /* interned, never released */

/* The Python half of the loader: find the script's Fmi2Slave class (the one whose
 * MRO reaches Fmi2Slave deepest, as pythonfmu's binary picks it), describe an
 * exception, drain an instance's log queue. */
static const char LOADER_SOURCE[] =
    "import sys, os, importlib, traceback\n"
    "NONE = None\n"
    "def add_site_dirs(dirs):\n"
    "    import site\n"
    "    for d in dirs.split(os.pathsep):\n"
    "        if d and os.path.isdir(d) and d not in sys.path:\n"
    "            site.addsitedir(d)\n"
    "    if not getattr(sys, 'argv', None):\n"
    "        sys.argv = ['']\n"
    "def find_class(resources):\n"
    "    with open(os.path.join(resources, 'slavemodule.txt')) as f:\n"
    "        name = f.readline().strip()\n"
    "    if resources not in sys.path:\n"
    "        sys.path.insert(0, resources)\n"
    "    module = importlib.import_module(name)\n"
    "    best, depth = None, -1\n"
    "    for obj in list(vars(module).values()):\n"
    "        if isinstance(obj, type):\n"
    "            names = [k.__name__ for k in obj.__mro__]\n"
    "            if 'Fmi2Slave' in names and names.index('Fmi2Slave') > depth:\n"
    "                best, depth = obj, names.index('Fmi2Slave')\n"
    "    if best is None:\n"
    "        raise ImportError(f'no Fmi2Slave subclass in module {name!r} ({module.__file__})')\n"
    "    return best\n"
    "def slave_kwargs(instance_name, resources, visible):\n"
    "    # the keywords pythonfmu's binary passes; its 'logger' (an address) is of no\n"
    "    # use to Python: messages go through the instance's log queue\n"
    "    return dict(instance_name=instance_name, resources=resources, logger=0, visible=visible)\n"
    "def describe(exc_type, exc, tb):\n"
    "    if exc is None and exc_type is None:\n"
    "        return 'unknown error'\n"
    "    if exc is None:\n"
    "        return f'{getattr(exc_type, \"__name__\", exc_type)}'\n"
    "    if not isinstance(exc, BaseException):\n"
    "        exc = exc_type(exc)\n"
    "    return ''.join(traceback.format_exception(type(exc), exc, tb)).rstrip()\n"
    "def drain(queue):\n"
    "    out = [(int(m.status), m.category or '', str(m.msg)) for m in queue]\n"
    "    del queue[:]\n"
    "    return out\n";

typedef struct {
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    size_t n_categories;
    char **categories;
    PyObject *cls;       /* the Fmi2Slave subclass */
    PyObject *instance;  /* an instance of it */
    PyObject *queue;     /* instance.log_queue (pythonfmu never rebinds it) */
    PyObject *kwargs;    /* the constructor's keywords, kept for fmi2Reset */
    PyObject *strings;   /* the values of the last fmi2GetString, kept alive */
    fmi2FMUstate serialized_for; /* the state last serialized, and its bytes */
    PyObject *serialized;
    double last_successful_time;
    int terminate_requested;
} Instance;

/* -- logging ----------------------------------------------------------------------- */
static int category_enabled(const Instance *in, const char *category) {
    size_t i;
    if (in->n_categories == 0) return 1;
    for (i = 0; i < in->n_categories; i++)
        if (strcmp(in->categories[i], category) == 0) return 1;
    return 0;
}

static void log_message(const Instance *in, fmi2Status status, const char *category, const char *message) {
    if (!in->cb.logger) return;
    if (status == fmi2OK && !(in->logging_on && category_enabled(in, category))) return;
    /* The message is a printf format (FMI 2.0, 2.1.5): '%' is written '%%' and no
     * argument is passed, so hosts that format it (C hosts) and hosts that cannot
     * (Python ones: a ctypes callback has no varargs) both show the text. */
    {
        char buf[8192];
        size_t i = 0;
        const char *m = message;
        while (*m && i + 2 < sizeof buf) {
            if (*m == '%') buf[i++] = '%';
            buf[i++] = *m++;
        }
        buf[i] = '\0';
        in->cb.logger(in->cb.componentEnvironment, in->name, status, category, buf);
    }
}

static void log_format(const Instance *in, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    log_message(in, status, category, buf);
}

/* Forward what the instance queued (pythonfmu's LogMsg objects); returns the worst
 * status among them (fmi2OK if none), which the FMI call then returns: an FMU that
 * logs an error during a call has failed that call.  GIL held. */
static fmi2Status drain_log(const Instance *in) {
    fmi2Status worst = fmi2OK;
    PyObject *drain, *args, *items;
    Py_ssize_t i, n;
    if (!in->queue || p_PyList_Size(in->queue) <= 0) {
        if (p_PyErr_Occurred()) p_PyErr_Clear();
        return fmi2OK;
    }
    drain = p_PyDict_GetItemString(loader_ns, "drain");
    args = p_PyTuple_New(1);
    p_Py_IncRef(in->queue);
    p_PyTuple_SetItem(args, 0, in->queue);
    items = p_PyObject_Call(drain, args, NULL);
    p_Py_DecRef(args);
    if (!items) {
        p_PyErr_Clear();
        log_message(in, fmi2Warning, "logStatusWarning", "the FMU's log queue could not be read");
        return fmi2Warning;
    }
    n = p_PyList_Size(items);
    for (i = 0; i < n; i++) {
        /* (status, category, message), a tuple built by drain() */
        PyObject *const *t = ((PyTupleObject *)p_PyList_GetItem(items, i))->ob_item;
        long status = p_PyLong_AsLong(t[0]);
        const char *cat = p_PyUnicode_AsUTF8(t[1]);
        const char *msg = p_PyUnicode_AsUTF8(t[2]);
        if (status < fmi2OK || status > fmi2Fatal) status = fmi2Error;
        if (cat && msg) log_message(in, (fmi2Status)status, cat[0] ? cat : "logAll", msg);
        if ((fmi2Status)status > worst) worst = (fmi2Status)status;
    }
    if (p_PyErr_Occurred()) p_PyErr_Clear();
    p_Py_DecRef(items);
    return worst;
}

/* A Python exception is pending: log it (what + traceback) and clear it.  GIL held. */
static fmi2Status python_error(const Instance *in, const char *what) {
    PyObject *type = NULL, *value = NULL, *tb = NULL, *describe, *args, *text;
    const char *msg = NULL;
    p_PyErr_Fetch(&type, &value, &tb);
    describe = p_PyDict_GetItemString(loader_ns, "describe");
    args = p_PyTuple_New(3);
    /* the tuple takes the fetched references; None where there is none */
    if (!type) { p_Py_IncRef(py_none); type = py_none; }
    if (!value) { p_Py_IncRef(py_none); value = py_none; }
    if (!tb) { p_Py_IncRef(py_none); tb = py_none; }
    p_PyTuple_SetItem(args, 0, type);
    p_PyTuple_SetItem(args, 1, value);
    p_PyTuple_SetItem(args, 2, tb);
    text = describe ? p_PyObject_Call(describe, args, NULL) : NULL;
    if (text) msg = p_PyUnicode_AsUTF8(text);
    if (in) {
        drain_log(in);
        log_format(in, fmi2Error, "logStatusError", "%s: Python exception: %s", what,
                   msg ? msg : "(its description failed)");
    }
    if (p_PyErr_Occurred()) p_PyErr_Clear();
    if (text) p_Py_DecRef(text);
    p_Py_DecRef(args);
    return fmi2Error;
}

/* -- finding Python ------------------------------------------------------------------ */
static char *read_setting(const char *resources, const char *key) {
    char path[4096], line[8192];
    size_t klen = strlen(key);
    FILE *f;
    snprintf(path, sizeof path, "%s/pyfmi2_python.txt", resources);
    f = fopen(path, "r");
    if (!f) return NULL;
    while (fgets(line, sizeof line, f)) {
        if (strncmp(line, key, klen) == 0 && line[klen] == '=') {
            char *value = line + klen + 1;
            value[strcspn(value, "\r\n")] = '\0';
            fclose(f);
            return strdup(value);
        }
    }
    fclose(f);
    return NULL;
}

static int resolve_api(void *handle) {
#define RESOLVE(ret, name, args)                                                               \
    p_##name = (ret(*) args)dlsym(handle, #name);                                              \
    if (!p_##name) {                                                                           \
        snprintf(api_error, sizeof api_error, "the Python C-API function %s was not found", #name); \
        return -1;                                                                             \
    }
    PY_API(RESOLVE)
#undef RESOLVE
    p_Py_SetPythonHome = (void (*)(const wchar_t *))dlsym(handle, "Py_SetPythonHome");
    p_Py_DecodeLocale = (wchar_t * (*)(const char *, size_t *)) dlsym(handle, "Py_DecodeLocale");
    return 0;
}

/* Called under no lock the first time; FMI hosts instantiate from one thread at a time
 * per FMU (FMI 2.0 section 2.1.5), and this runs before any instance exists. */
static int ensure_python(const char *resources) {
    void *handle = RTLD_DEFAULT;
    char *home = NULL, *sites = NULL;
    int started = 0, i;
    PyGILState_STATE gil;

    if (api_ready) return 0;
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        /* not a Python process: load the recorded libpython, its symbols global so that
         * extension modules (numpy ...) find them */
        const char *env = getenv("PYFMI2_LIBPYTHON");
        char *recorded = read_setting(resources, "libpython");
        const char *path = env && env[0] ? env : recorded;
        if (!path) {
            snprintf(api_error, sizeof api_error,
                     "this process has no Python and %s/pyfmi2_python.txt names no libpython "
                     "(set PYFMI2_LIBPYTHON to a libpython3.x.so)", resources);
            free(recorded);
            return -1;
        }
        handle = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
        if (!handle) {
            snprintf(api_error, sizeof api_error, "cannot load libpython %s: %s (set PYFMI2_LIBPYTHON)",
                     path, dlerror());
            free(recorded);
            return -1;
        }
        free(recorded);
    }
    if (resolve_api(handle) != 0) return -1;

    if (!p_Py_IsInitialized()) {
        home = read_setting(resources, "home");
        if (home && !getenv("PYTHONHOME")) {
            if (p_Py_SetPythonHome && p_Py_DecodeLocale) {
                wchar_t *w = p_Py_DecodeLocale(home, NULL); /* kept: Python keeps the pointer */
                if (w) p_Py_SetPythonHome(w);
            } else {
                setenv("PYTHONHOME", home, 0);
            }
        }
        p_Py_InitializeEx(0); /* no signal handlers: the host owns its signals */
        started = 1;
    } else {
        started = 0;
    }

    gil = p_PyGILState_Ensure();
    loader_ns = p_PyDict_New();
    {
        PyObject *r = p_PyRun_StringFlags(LOADER_SOURCE, Py_file_input, loader_ns, loader_ns, NULL);
        if (!r) {
            p_PyErr_Clear();
            snprintf(api_error, sizeof api_error, "the loader's Python code failed to run");
            p_PyGILState_Release(gil);
            return -1;
        }
        p_Py_DecRef(r);
    }
    py_none = p_PyDict_GetItemString(loader_ns, "NONE");
    for (i = 0; i < M_COUNT; i++) method_name[i] = p_PyUnicode_InternFromString(METHOD_NAMES[i]);
    if (started) {
        /* the interpreter is ours: give it the site-packages it was built with */
        sites = read_setting(resources, "site");
        if (sites) {
            PyObject *f = p_PyDict_GetItemString(loader_ns, "add_site_dirs");
            PyObject *args = p_PyTuple_New(1), *r;
            p_PyTuple_SetItem(args, 0, p_PyUnicode_FromString(sites));
            r = p_PyObject_Call(f, args, NULL);
            if (r) p_Py_DecRef(r); else p_PyErr_Clear();
            p_Py_DecRef(args);
        }
    }
    p_PyGILState_Release(gil);
    if (started) {
        /* release the GIL that Py_InitializeEx gave this thread; the thread state is
         * kept for good (the interpreter is never finalized) */
        gil = p_PyGILState_Ensure();
        p_PyGILState_Release(gil);
        p_PyEval_SaveThread();
    }
    free(home);
    free(sites);
    api_ready = 1;
    return 0;
}

/* -- helpers --------------------------------------------------------------------------- */
#define GET_INSTANCE(c, fname)                                                   \
    Instance *in = (Instance *)(c);                                              \
    if (!in) return fmi2Error;                                                   \
    if (!in->instance) {                                                         \
        log_message(in, fmi2Error, "logStatusError", fname ": the instance was not created"); \
        return fmi2Error;                                                        \
    }

/* instance.<method>(*args); returns a new reference or NULL (exception pending). */
static PyObject *call(Instance *in, int method, PyObject *const *args, size_t nargs) {
    PyObject *stack[4];
    size_t i;
    stack[0] = in->instance;
    for (i = 0; i < nargs; i++) stack[i + 1] = args[i];
    return p_PyObject_VectorcallMethod(method_name[method], stack, (nargs + 1) | PY_VECTORCALL_ARGUMENTS_OFFSET, NULL);
}

static fmi2Status finish(Instance *in, PyObject *result, const char *what) {
    if (!result) return python_error(in, what);
    p_Py_DecRef(result);
    return drain_log(in);
}

static fmi2Status call_noargs(fmi2Component c, int method, const char *what) {
    GET_INSTANCE(c, "fmi2 call");
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        fmi2Status s = finish(in, call(in, method, NULL, 0), what);
        p_PyGILState_Release(gil);
        return s;
    }
}

static PyObject *vr_list(const fmi2ValueReference vr[], size_t nvr) {
    PyObject *list = p_PyList_New((Py_ssize_t)nvr);
    size_t i;
    if (!list) return NULL;
    for (i = 0; i < nvr; i++) p_PyList_SetItem(list, (Py_ssize_t)i, p_PyLong_FromUnsignedLong(vr[i]));
    return list;
}

static int create_instance(Instance *in) {
    PyObject *args = p_PyTuple_New(0);
    in->instance = p_PyObject_Call(in->cls, args, in->kwargs);
    p_Py_DecRef(args);
    if (!in->instance) return -1;
    in->queue = p_PyObject_GetAttrString(in->instance, "log_queue");
    if (!in->queue) p_PyErr_Clear();
    return 0;
}

static void release_instance(Instance *in) {
    if (in->queue) { p_Py_DecRef(in->queue); in->queue = NULL; }
    if (in->instance) { p_Py_DecRef(in->instance); in->instance = NULL; }
    if (in->strings) { p_Py_DecRef(in->strings); in->strings = NULL; }
    if (in->serialized) { p_Py_DecRef(in->serialized); in->serialized = NULL; in->serialized_for = NULL; }
}

/* -- FMI 2.0: general ----------------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Instance *in = (Instance *)c;
    size_t i;
    if (!in) return fmi2Error;
    for (i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    in->categories = NULL;
    in->n_categories = 0;
    in->logging_on = loggingOn ? 1 : 0;
    if (nCategories > 0 && categories) {
        in->categories = (char **)calloc(nCategories, sizeof(char *));
        if (!in->categories) return fmi2Error;
        for (i = 0; i < nCategories; i++)
            if (categories[i]) in->categories[in->n_categories++] = strdup(categories[i]);
    }
    return fmi2OK;
}

static char *resource_path(const char *uri) {
    /* file:///a/b%20c/ -> /a/b c (percent-decoded); a plain path is taken as is */
    const char *p = uri;
    char *out, *o;
    size_t n;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    out = o = (char *)malloc(strlen(p) + 1);
    if (!out) return NULL;
    while (*p) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            *o++ = (char)strtol(hex, NULL, 16);
            p += 3;
        } else {
            *o++ = *p++;
        }
    }
    *o = '\0';
    n = strlen(out);
    while (n > 1 && out[n - 1] == '/') out[--n] = '\0';
    return out;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *in;
    char *resources;
    PyGILState_STATE gil;
    (void)fmuGUID;
    if (!functions || !instanceName) return NULL;
    in = (Instance *)calloc(1, sizeof(Instance));
    if (!in) return NULL;
    in->name = strdup(instanceName);
    in->cb = *functions;
    in->logging_on = loggingOn ? 1 : 0;
    in->last_successful_time = 0.0;
    if (fmuType != fmi2CoSimulation) {
        log_message(in, fmi2Error, "logStatusError", "fmi2Instantiate: this FMU supports Co-Simulation only");
        fmi2FreeInstance(in);
        return NULL;
    }
    if (!fmuResourceLocation || !(resources = resource_path(fmuResourceLocation))) {
        log_message(in, fmi2Error, "logStatusError", "fmi2Instantiate: no resource location");
        fmi2FreeInstance(in);
        return NULL;
    }
    if (ensure_python(resources) != 0) {
        log_format(in, fmi2Fatal, "logStatusFatal", "fmi2Instantiate: %s", api_error);
        free(resources);
        fmi2FreeInstance(in);
        return NULL;
    }
    gil = p_PyGILState_Ensure();
    {
        PyObject *find = p_PyDict_GetItemString(loader_ns, "find_class");
        PyObject *args = p_PyTuple_New(1);
        p_PyTuple_SetItem(args, 0, p_PyUnicode_FromString(resources));
        in->cls = p_PyObject_Call(find, args, NULL);
        p_Py_DecRef(args);
    }
    if (in->cls) {
        /* the keywords pythonfmu's binary passes (its logger, an address, is of no use
         * to Python: messages go through the instance's log queue) */
        PyObject *make = p_PyDict_GetItemString(loader_ns, "slave_kwargs");
        PyObject *a = p_PyTuple_New(3);
        p_PyTuple_SetItem(a, 0, p_PyUnicode_FromString(instanceName));
        p_PyTuple_SetItem(a, 1, p_PyUnicode_FromString(resources));
        p_PyTuple_SetItem(a, 2, p_PyBool_FromLong(visible ? 1 : 0));
        in->kwargs = p_PyObject_Call(make, a, NULL);
        p_Py_DecRef(a);
    }
    if (!in->cls || !in->kwargs || p_PyErr_Occurred() || create_instance(in) != 0) {
        python_error(in, "fmi2Instantiate");
        release_instance(in);
        p_PyGILState_Release(gil);
        free(resources);
        fmi2FreeInstance(in);
        return NULL;
    }
    drain_log(in);
    p_PyGILState_Release(gil);
    free(resources);
    return in;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *in = (Instance *)c;
    size_t i;
    if (!in) return;
    if (api_ready && (in->instance || in->cls || in->kwargs)) {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        if (in->instance) drain_log(in);
        release_instance(in);
        if (in->cls) p_Py_DecRef(in->cls);
        if (in->kwargs) p_Py_DecRef(in->kwargs);
        p_PyGILState_Release(gil);
    }
    for (i = 0; i < in->n_categories; i++) free(in->categories[i]);
    free(in->categories);
    free(in->name);
    free(in);
}

/* -- FMI 2.0: initialization, termination, reset --------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GET_INSTANCE(c, "fmi2SetupExperiment");
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *args[3];
        fmi2Status s;
        args[0] = p_PyFloat_FromDouble(startTime);
        if (!stopTimeDefined) p_Py_IncRef(py_none);
        if (!toleranceDefined) p_Py_IncRef(py_none);
        args[1] = stopTimeDefined ? p_PyFloat_FromDouble(stopTime) : py_none;
        args[2] = toleranceDefined ? p_PyFloat_FromDouble(tolerance) : py_none;
        in->last_successful_time = startTime;
        s = finish(in, call(in, M_SETUP, args, 3), "fmi2SetupExperiment");
        p_Py_DecRef(args[0]);
        p_Py_DecRef(args[1]);
        p_Py_DecRef(args[2]);
        p_PyGILState_Release(gil);
        return s;
    }
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return call_noargs(c, M_ENTER, "fmi2EnterInitializationMode");
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return call_noargs(c, M_EXIT, "fmi2ExitInitializationMode");
}
fmi2Status fmi2Terminate(fmi2Component c) { return call_noargs(c, M_TERMINATE, "fmi2Terminate"); }

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *in = (Instance *)c;
    PyGILState_STATE gil;
    fmi2Status s = fmi2OK;
    if (!in || !in->cls) return fmi2Error;
    gil = p_PyGILState_Ensure();
    if (in->instance) drain_log(in);
    release_instance(in);
    if (create_instance(in) != 0) s = python_error(in, "fmi2Reset");
    else s = drain_log(in);
    in->terminate_requested = 0;
    p_PyGILState_Release(gil);
    return s;
}

/* -- FMI 2.0: values ---------------------------------------------------------------------- */
/* instance.<method>(vrs) as a list of nvr values (a new reference), or NULL with *s the
 * status to return (the error logged).  GIL held. */
static PyObject *get_values(Instance *in, int method, const char *fname, const fmi2ValueReference vr[],
                            size_t nvr, fmi2Status *s) {
    PyObject *vrs = vr_list(vr, nvr), *res;
    res = vrs ? call(in, method, &vrs, 1) : NULL;
    if (vrs) p_Py_DecRef(vrs);
    if (!res) {
        *s = python_error(in, fname);
        return NULL;
    }
    if (p_PyList_Size(res) != (Py_ssize_t)nvr) {
        if (p_PyErr_Occurred()) p_PyErr_Clear();
        log_format(in, fmi2Error, "logStatusError", "%s: %s returned no list of %zu values", fname,
                   METHOD_NAMES[method], nvr);
        p_Py_DecRef(res);
        *s = fmi2Error;
        return NULL;
    }
    *s = fmi2OK;
    return res;
}

/* The getters of Real, Integer and Boolean: the values of get_<type>(vrs), each
 * converted by CONVERT(item). */
#define GET_VALUES(FNAME, METHOD, CONVERT)                                                       \
    GET_INSTANCE(c, FNAME);                                                                      \
    {                                                                                            \
        PyGILState_STATE gil = p_PyGILState_Ensure();                                           \
        fmi2Status s;                                                                            \
        size_t i;                                                                                \
        PyObject *res = get_values(in, METHOD, FNAME, vr, nvr, &s);                              \
        if (res) {                                                                               \
            for (i = 0; i < nvr; i++) {                                                          \
                PyObject *item = p_PyList_GetItem(res, (Py_ssize_t)i);                           \
                value[i] = CONVERT;                                                              \
            }                                                                                    \
            s = p_PyErr_Occurred() ? python_error(in, FNAME) : fmi2OK;                           \
            p_Py_DecRef(res);                                                                    \
            if (s == fmi2OK) s = drain_log(in);                                                  \
        }                                                                                        \
        p_PyGILState_Release(gil);                                                              \
        return s;                                                                                \
    }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    GET_VALUES("fmi2GetReal", M_GET_REAL, p_PyFloat_AsDouble(item))
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    GET_VALUES("fmi2GetInteger", M_GET_INTEGER, (fmi2Integer)p_PyLong_AsLong(item))
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    GET_VALUES("fmi2GetBoolean", M_GET_BOOLEAN, p_PyObject_IsTrue(item) > 0 ? fmi2True : fmi2False)
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    GET_INSTANCE(c, "fmi2GetString");
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        fmi2Status s;
        size_t i;
        PyObject *res = get_values(in, M_GET_STRING, "fmi2GetString", vr, nvr, &s);
        if (res) {
            /* the strings stay valid until the next fmi2GetString: the list keeps them */
            for (i = 0; i < nvr && s == fmi2OK; i++) {
                value[i] = p_PyUnicode_AsUTF8(p_PyList_GetItem(res, (Py_ssize_t)i));
                if (!value[i]) s = python_error(in, "fmi2GetString");
            }
            if (in->strings) p_Py_DecRef(in->strings);
            in->strings = res;
            if (s == fmi2OK) s = drain_log(in);
        }
        p_PyGILState_Release(gil);
        return s;
    }
}

#define SET_VALUES(FNAME, METHOD, CONVERT)                                                       \
    GET_INSTANCE(c, FNAME);                                                                      \
    {                                                                                            \
        PyGILState_STATE gil = p_PyGILState_Ensure();                                           \
        PyObject *args[2];                                                                       \
        fmi2Status s;                                                                            \
        size_t i;                                                                                \
        args[0] = vr_list(vr, nvr);                                                              \
        args[1] = p_PyList_New((Py_ssize_t)nvr);                                                 \
        for (i = 0; args[1] && i < nvr; i++) p_PyList_SetItem(args[1], (Py_ssize_t)i, CONVERT);  \
        if (!args[0] || !args[1] || p_PyErr_Occurred()) s = python_error(in, FNAME);           \
        else s = finish(in, call(in, METHOD, args, 2), FNAME);                                  \
        if (args[0]) p_Py_DecRef(args[0]);                                                       \
        if (args[1]) p_Py_DecRef(args[1]);                                                       \
        p_PyGILState_Release(gil);                                                              \
        return s;                                                                                \
    }

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    SET_VALUES("fmi2SetReal", M_SET_REAL, p_PyFloat_FromDouble(value[i]))
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    SET_VALUES("fmi2SetInteger", M_SET_INTEGER, p_PyLong_FromLong(value[i]))
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    SET_VALUES("fmi2SetBoolean", M_SET_BOOLEAN, p_PyBool_FromLong(value[i] ? 1 : 0))
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    SET_VALUES("fmi2SetString", M_SET_STRING, p_PyUnicode_FromString(value[i] ? value[i] : ""))
}

/* -- FMI 2.0: FMU state ------------------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    GET_INSTANCE(c, "fmi2GetFMUstate");
    if (!state) return fmi2Error;
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *res = call(in, M_GET_STATE, NULL, 0);
        fmi2Status s = fmi2OK;
        if (!res) s = python_error(in, "fmi2GetFMUstate");
        else {
            if (*state) {
                if (*state == in->serialized_for) {
                    p_Py_DecRef(in->serialized);
                    in->serialized = NULL;
                    in->serialized_for = NULL;
                }
                p_Py_DecRef((PyObject *)*state);
            }
            *state = (fmi2FMUstate)res;
            s = drain_log(in);
        }
        p_PyGILState_Release(gil);
        return s;
    }
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    GET_INSTANCE(c, "fmi2SetFMUstate");
    if (!state) {
        log_message(in, fmi2Error, "logStatusError", "fmi2SetFMUstate: no state");
        return fmi2Error;
    }
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *arg = (PyObject *)state;
        fmi2Status s = finish(in, call(in, M_SET_STATE, &arg, 1), "fmi2SetFMUstate");
        p_PyGILState_Release(gil);
        return s;
    }
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *in = (Instance *)c;
    if (!in || !state) return fmi2Error;
    if (*state && api_ready) {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        if (*state == in->serialized_for) {
            p_Py_DecRef(in->serialized);
            in->serialized = NULL;
            in->serialized_for = NULL;
        }
        p_Py_DecRef((PyObject *)*state);
        p_PyGILState_Release(gil);
    }
    *state = NULL;
    return fmi2OK;
}

/* the bytes of a state (cached for the size-then-serialize pair of calls).  GIL held. */
static PyObject *state_bytes(Instance *in, fmi2FMUstate state) {
    PyObject *arg = (PyObject *)state, *res;
    if (state == in->serialized_for && in->serialized) return in->serialized;
    res = call(in, M_STATE_TO_BYTES, &arg, 1);
    if (!res) return NULL;
    if (in->serialized) p_Py_DecRef(in->serialized);
    in->serialized = res;
    in->serialized_for = state;
    return res;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    GET_INSTANCE(c, "fmi2SerializedFMUstateSize");
    if (!state || !size) return fmi2Error;
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *bytes = state_bytes(in, state);
        char *data;
        Py_ssize_t n;
        fmi2Status s = fmi2OK;
        if (!bytes || p_PyBytes_AsStringAndSize(bytes, &data, &n) != 0) s = python_error(in, "fmi2SerializedFMUstateSize");
        else *size = (size_t)n;
        p_PyGILState_Release(gil);
        return s;
    }
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serializedState[], size_t size) {
    GET_INSTANCE(c, "fmi2SerializeFMUstate");
    if (!state || !serializedState) return fmi2Error;
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *bytes = state_bytes(in, state);
        char *data;
        Py_ssize_t n;
        fmi2Status s = fmi2OK;
        if (!bytes || p_PyBytes_AsStringAndSize(bytes, &data, &n) != 0) s = python_error(in, "fmi2SerializeFMUstate");
        else if ((size_t)n > size) {
            log_format(in, fmi2Error, "logStatusError", "fmi2SerializeFMUstate: %zu bytes given, %zd needed", size, n);
            s = fmi2Error;
        } else memcpy(serializedState, data, (size_t)n);
        p_PyGILState_Release(gil);
        return s;
    }
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *state) {
    GET_INSTANCE(c, "fmi2DeSerializeFMUstate");
    if (!serializedState || !state) return fmi2Error;
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *bytes = p_PyBytes_FromStringAndSize(serializedState, (Py_ssize_t)size), *res = NULL;
        fmi2Status s = fmi2OK;
        if (bytes) res = call(in, M_STATE_FROM_BYTES, &bytes, 1);
        if (bytes) p_Py_DecRef(bytes);
        if (!res) s = python_error(in, "fmi2DeSerializeFMUstate");
        else {
            if (*state) p_Py_DecRef((PyObject *)*state);
            *state = (fmi2FMUstate)res;
            s = drain_log(in);
        }
        p_PyGILState_Release(gil);
        return s;
    }
}

/* -- FMI 2.0: what the model description says these FMUs do not provide ------------------- */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (c) log_message((Instance *)c, fmi2Error, "logStatusError", "fmi2GetDirectionalDerivative: not provided by this FMU");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c) log_message((Instance *)c, fmi2Error, "logStatusError", "fmi2SetRealInputDerivatives: this FMU cannot interpolate inputs");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c) log_message((Instance *)c, fmi2Error, "logStatusError", "fmi2GetRealOutputDerivatives: not provided by this FMU");
    return fmi2Error;
}

/* -- FMI 2.0: stepping ------------------------------------------------------------------------ */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    GET_INSTANCE(c, "fmi2DoStep");
    {
        PyGILState_STATE gil = p_PyGILState_Ensure();
        PyObject *args[2], *res;
        fmi2Status s;
        args[0] = p_PyFloat_FromDouble(currentCommunicationPoint);
        args[1] = p_PyFloat_FromDouble(communicationStepSize);
        res = call(in, M_STEP, args, 2);
        p_Py_DecRef(args[0]);
        p_Py_DecRef(args[1]);
        if (!res) {
            s = python_error(in, "fmi2DoStep");
        } else {
            int ok = p_PyObject_IsTrue(res);
            p_Py_DecRef(res);
            if (ok < 0) s = python_error(in, "fmi2DoStep");
            else if (ok) {
                in->last_successful_time = currentCommunicationPoint + communicationStepSize;
                s = fmi2OK;
            } else {
                /* do_step() -> False: the step is refused (the reason is in the log) */
                in->last_successful_time = currentCommunicationPoint;
                in->terminate_requested = 1;
                s = fmi2Discard;
            }
            {
                /* a step that logged an error failed, unless it was refused (discard) */
                fmi2Status logged = drain_log(in);
                if (ok && logged > s) s = logged;
            }
        }
        p_PyGILState_Release(gil);
        return s;
    }
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (c) log_message((Instance *)c, fmi2Error, "logStatusError", "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    if (c) log_message((Instance *)c, fmi2Discard, "logStatusDiscard", "fmi2GetStatus: no asynchronous step to report on");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *in = (Instance *)c;
    if (!in || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = in->last_successful_time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *in = (Instance *)c;
    if (!in || !value) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = in->terminate_requested ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}
