/*
 * railcart native wrapper around pythonfmu's FMI 2.0 co-simulation binary (linux64).
 *
 * Built per FMU by railcart.fmi.shim, which generates the configuration header
 * (RC_CONFIG_HEADER: model identifier, inner library name, libpython, variable
 * table).  The wrapper is binaries/linux64/<model>.so; pythonfmu's unchanged
 * binary sits beside it as RC_INNER_LIBRARY and is loaded at fmi2Instantiate.
 *
 * What it adds to pythonfmu:
 *  - native hosts (no Python in the process): loads the recorded libpython with
 *    RTLD_GLOBAL before the inner library, or reports what is missing;
 *  - the inner instance always logs; warnings/discard/error/fatal always reach
 *    the host, other messages only when the host turned logging on;
 *  - the status channel: after fmi2SetupExperiment, fmi2ExitInitializationMode,
 *    fmi2SetFMUstate and a fmi2DoStep returning fmi2Discard it reads the hidden
 *    Integer _status (value reference 0: 0 ok, 1 warning, 2 discard, 3 error);
 *  - the FMI 2.0 co-simulation state machine, the fmi2Set* rules per variable
 *    and value reference / type checks, with messages naming the variable;
 *  - after an inner fmi2Fatal the instance is dead: everything but
 *    fmi2FreeInstance is refused and pythonfmu's component is never touched
 *    again (it holds dangling Python pointers);
 *  - at process exit it finalizes pythonfmu's interpreter before the exit-time
 *    destructors of extension modules run and before pythonfmu's own exit code
 *    would use its state after freeing it (both crash native hosts, see rc_load).
 *
 * Every fmi2Error the wrapper returns puts the instance into the FMI error
 * state; fmi2SetFMUstate (a state saved before) and fmi2Reset leave it.
 * The OK path of fmi2SetReal/fmi2DoStep/fmi2GetReal adds no Python call.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <wchar.h>

#include "fmi2Functions.h"

#ifndef RC_CONFIG_HEADER
#error "build with -DRC_CONFIG_HEADER=\"...\" (see railcart.fmi.shim)"
#endif
#include RC_CONFIG_HEADER

/* Expected from the configuration header:
 *   RC_MODEL_IDENTIFIER, RC_INNER_LIBRARY, RC_LIBPYTHON_PATH, RC_LIBPYTHON_SONAME,
 *   RC_PYTHON_HOME (sys.base_prefix of the build interpreter, "" if unknown), RC_PYTHON_VERSION ("3.11"), RC_BUILD_PYTHON (description of the build interpreter),
 *   RC_GUID, RC_NVR and the arrays rc_var_type ('R','I','B','S'; 0: no variable),
 *   rc_var_set (bit 1: settable when instantiated, 2: in initialization mode,
 *   4: in step mode), rc_var_name, rc_var_kind (causality, variability, initial). */

/* ------------------------------------------------------------------------- */
/* the inner (pythonfmu) library                                              */

typedef struct {
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
    fmi2GetStatusTYPE *GetStatus;
    fmi2GetRealStatusTYPE *GetRealStatus;
    fmi2GetIntegerStatusTYPE *GetIntegerStatus;
    fmi2GetBooleanStatusTYPE *GetBooleanStatus;
    fmi2GetStringStatusTYPE *GetStringStatus;
} rc_inner_api;

static rc_inner_api F;
static pthread_mutex_t rc_load_lock = PTHREAD_MUTEX_INITIALIZER;
static int rc_loaded;            /* 0 not tried, 1 ok, -1 failed */
static char rc_load_error[4096]; /* why loading failed (kept for later instances) */
static char rc_load_note[1024];  /* a warning to pass on to each instance */

static void rc_anchor(void) {} /* hidden: dladdr of it gives this library's path */
static void (*rc_inner_finalize)(void);

static void rc_at_exit(void)
{
    static int done;
    if (done++) return;
    if (rc_inner_finalize != NULL) rc_inner_finalize();
}

static int rc_count_adds(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    *(unsigned long long *)data = info->dlpi_adds;
    return 1; /* the counter is the same for every object: stop after the first */
}

/* (Re-)register rc_at_exit when shared objects were loaded since the last time (atexit is LIFO:
   it must run before the exit-time destructors of extension modules that Python loaded, e.g.
   scipy's C++ statics, or pythonfmu's Py_Finalize afterwards crashes in them). */
static void rc_register_at_exit(void)
{
    static unsigned long long registered_adds;
    unsigned long long adds = 0;
    if (rc_inner_finalize == NULL) return;
    pthread_mutex_lock(&rc_load_lock);
    dl_iterate_phdr(rc_count_adds, &adds);
    if (adds != registered_adds) {
        registered_adds = adds;
        atexit(rc_at_exit);
    }
    pthread_mutex_unlock(&rc_load_lock);
}

static int rc_same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

/* ------------------------------------------------------------------------- */
/* instances                                                                  */

enum { PH_INSTANTIATED, PH_INIT, PH_STEP, PH_STEP_FAILED, PH_TERMINATED, PH_ERROR, PH_DEAD, PH_COUNT };
static const char *const rc_phase_name[PH_COUNT] = {
    "instantiated", "initialization mode", "step mode", "step failed (after fmi2Discard)",
    "terminated", "error", "fatal"};
#define B(p) (1u << (p))
#define LIVE (B(PH_INSTANTIATED) | B(PH_INIT) | B(PH_STEP) | B(PH_STEP_FAILED) | B(PH_TERMINATED) | B(PH_ERROR))
#define SETTABLE (B(PH_INSTANTIATED) | B(PH_INIT) | B(PH_STEP))

typedef struct {
    fmi2Component inner;
    int phase;
    fmi2CallbackFunctions host; /* copy of the host's callbacks */
    fmi2CallbackFunctions own;  /* given to the inner instance: must live as long as it */
    char *name;
    int logging_on;
    size_t ncat;
    char **cat;
} rc_inst;

#define RC_STATE_MAGIC 0x52437374u /* "RCst" */
#define RC_SER_HEADER 5            /* "RCS1" + phase */

typedef struct {
    unsigned magic;
    int phase;
    fmi2FMUstate inner;
} rc_state;

static const char *rc_default_category(fmi2Status s)
{
    switch (s) {
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    case fmi2Error: return "logStatusError";
    case fmi2Fatal: return "logStatusFatal";
    case fmi2Pending: return "logStatusPending";
    default: return "logAll";
    }
}

/* Pass text to a host logger as a format string that prints it verbatim. */
static void rc_emit_to(const fmi2CallbackFunctions *cb, const char *name, fmi2Status s, const char *category,
                       const char *text)
{
    if (cb == NULL || cb->logger == NULL) return;
    if (category == NULL || category[0] == '\0') category = rc_default_category(s);
    size_t n = strlen(text), pct = 0;
    for (size_t i = 0; i < n; i++) pct += text[i] == '%';
    if (pct == 0) {
        cb->logger(cb->componentEnvironment, name ? name : "", s, category, text);
        return;
    }
    char *buf = malloc(n + pct + 1);
    if (buf == NULL) return;
    char *o = buf;
    for (size_t i = 0; i < n; i++) {
        *o++ = text[i];
        if (text[i] == '%') *o++ = '%';
    }
    *o = '\0';
    cb->logger(cb->componentEnvironment, name ? name : "", s, category, buf);
    free(buf);
}

static int rc_wants(const rc_inst *I, const char *category)
{
    if (!I->logging_on) return 0;
    if (I->ncat == 0) return 1;
    for (size_t i = 0; i < I->ncat; i++) {
        if (strcmp(I->cat[i], "logAll") == 0) return 1;
        if (category != NULL && strcmp(I->cat[i], category) == 0) return 1;
    }
    return 0;
}

static void rc_vlog(const fmi2CallbackFunctions *cb, const char *name, fmi2Status s, const char *fmt, va_list ap)
{
    char buf[2048];
    vsnprintf(buf, sizeof buf, fmt, ap);
    rc_emit_to(cb, name, s, NULL, buf);
}

/* A message of the wrapper itself (printf format). Status >= warning always shown. */
static void rc_log(rc_inst *I, fmi2Status s, const char *fmt, ...)
{
    if (s < fmi2Warning && !rc_wants(I, rc_default_category(s))) return;
    va_list ap;
    va_start(ap, fmt);
    rc_vlog(&I->host, I->name, s, fmt, ap);
    va_end(ap);
}

static void rc_log_cb(const fmi2CallbackFunctions *cb, const char *name, fmi2Status s, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    rc_vlog(cb, name, s, fmt, ap);
    va_end(ap);
}

/* Logger given to pythonfmu. pythonfmu passes each message as the format with
 * no arguments, and railcart's slave escapes '%' as "%%": undo only that, never
 * interpret other conversions (there are no arguments to read). */
static void rc_inner_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status,
                            fmi2String category, fmi2String message, ...)
{
    (void)instanceName;
    rc_inst *I = (rc_inst *)env;
    if (I == NULL || message == NULL) return;
    if (status < fmi2Warning && !rc_wants(I, category)) return;
    size_t n = strlen(message);
    char *text = malloc(n + 1);
    if (text == NULL) return;
    char *o = text;
    for (size_t i = 0; i < n; i++) {
        *o++ = message[i];
        if (message[i] == '%' && message[i + 1] == '%') i++;
    }
    *o = '\0';
    rc_emit_to(&I->host, I->name, status, category, text);
    free(text);
}

static void rc_to_error(rc_inst *I)
{
    if (I->phase != PH_DEAD) I->phase = PH_ERROR;
}

/* Bookkeeping of a returned status: error -> error state, fatal -> dead. */
static fmi2Status rc_done(rc_inst *I, const char *fn, fmi2Status s)
{
    if (s == fmi2Error) {
        rc_to_error(I);
    } else if (s == fmi2Fatal) {
        I->phase = PH_DEAD;
        rc_log(I, fmi2Fatal, "%s: fatal error in the Python model (see the message above); the instance "
               "can only be freed (fmi2FreeInstance)", fn);
    }
    return s;
}

/* The status the Python side reported through _status (value reference 0). */
static fmi2Status rc_python_status(rc_inst *I, const char *fn)
{
    const fmi2ValueReference vr = 0;
    fmi2Integer v = 0;
    fmi2Status s = F.GetInteger(I->inner, &vr, 1, &v);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    switch (v) {
    case 0: return fmi2OK;
    case 1: return fmi2Warning;
    case 2: return fmi2Discard;
    case 3: return fmi2Error;
    default:
        rc_log(I, fmi2Error, "%s: the model reported the unknown status %d", fn, (int)v);
        return fmi2Error;
    }
}

static int rc_check(rc_inst *I, const char *fn, unsigned allowed)
{
    if (I == NULL) return 0;
    if (I->phase == PH_DEAD) {
        rc_log(I, fmi2Error, "%s: refused: the instance had a fatal error; only fmi2FreeInstance is allowed", fn);
        return 0;
    }
    if (!(allowed & B(I->phase))) {
        rc_log(I, fmi2Error, "%s: not allowed in state '%s' (FMI 2.0 co-simulation state machine)", fn,
               rc_phase_name[I->phase]);
        rc_to_error(I);
        return 0;
    }
    return 1;
}

#define ENTER(fn, allowed)                                  \
    rc_inst *I = (rc_inst *)c;                              \
    if (!rc_check(I, fn, allowed)) return fmi2Error

static const char *rc_type_name(unsigned char t)
{
    switch (t) {
    case 'R': return "Real";
    case 'I': return "Integer";
    case 'B': return "Boolean";
    case 'S': return "String";
    default: return "unknown";
    }
}

static int rc_bad_vr(rc_inst *I, const char *fn, fmi2ValueReference v, unsigned char type)
{
    if (v >= RC_NVR || rc_var_type[v] == 0) {
        rc_log(I, fmi2Error, "%s: unknown value reference %u", fn, (unsigned)v);
    } else {
        rc_log(I, fmi2Error, "%s: %s (value reference %u) is a %s variable, not %s", fn, rc_var_name[v],
               (unsigned)v, rc_type_name(rc_var_type[v]), rc_type_name(type));
    }
    rc_to_error(I);
    return 0;
}

static int rc_check_get(rc_inst *I, const char *fn, const fmi2ValueReference vr[], size_t nvr, unsigned char type)
{
    if (nvr > 0 && vr == NULL) {
        rc_log(I, fmi2Error, "%s: vr is NULL", fn);
        rc_to_error(I);
        return 0;
    }
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= RC_NVR || rc_var_type[v] != type) return rc_bad_vr(I, fn, v, type);
    }
    return 1;
}

static int rc_check_set(rc_inst *I, const char *fn, const fmi2ValueReference vr[], size_t nvr, unsigned char type)
{
    const unsigned char mask = (unsigned char)B(I->phase); /* phase is one of SETTABLE here */
    if (nvr > 0 && vr == NULL) {
        rc_log(I, fmi2Error, "%s: vr is NULL", fn);
        rc_to_error(I);
        return 0;
    }
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= RC_NVR || rc_var_type[v] != type) return rc_bad_vr(I, fn, v, type);
        if (!(rc_var_set[v] & mask)) {
            const char *rule;
            if (rc_var_set[v] == 0)
                rule = "it can never be set (calculated outputs and locals are computed by the FMU)";
            else if (I->phase == PH_STEP)
                rule = "after fmi2ExitInitializationMode only inputs and tunable parameters can be set";
            else if (I->phase == PH_INIT)
                rule = "in initialization mode only inputs and variables with initial=\"exact\" can be set";
            else
                rule = "before initialization only inputs and variables with initial=\"exact\" or \"approx\" "
                       "can be set";
            rc_log(I, fmi2Error, "%s: cannot set %s (%s) in state '%s': %s", fn, rc_var_name[v], rc_var_kind[v],
                   rc_phase_name[I->phase], rule);
            rc_to_error(I);
            return 0;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------------- */
/* loading                                                                    */

static int rc_load(void)
{
    pthread_mutex_lock(&rc_load_lock);
    if (rc_loaded != 0) {
        int ok = rc_loaded > 0;
        pthread_mutex_unlock(&rc_load_lock);
        return ok;
    }
    rc_loaded = -1;
    rc_load_note[0] = '\0';

    /* 1. a Python runtime: present in Python processes, loaded here in native hosts */
    void *probe = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    void *py = NULL; /* libpython when it is the recorded one */
    if (probe == NULL) {
        char err1[1024];
        py = dlopen(RC_LIBPYTHON_PATH, RTLD_NOW | RTLD_GLOBAL);
        if (py == NULL) {
            const char *e = dlerror();
            snprintf(err1, sizeof err1, "%s", e ? e : "not found");
            void *other = dlopen(RC_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
            if (other == NULL) {
                const char *e2 = dlerror();
                snprintf(rc_load_error, sizeof rc_load_error,
                         RC_MODEL_IDENTIFIER ": this process has no Python runtime and libpython could not be "
                         "loaded. Tried '%s' (recorded when the FMU was built: %s) and '%s' (library search "
                         "path: %s). The FMU runs Python " RC_PYTHON_VERSION " code and was built with "
                         RC_BUILD_PYTHON ". Install a Python " RC_PYTHON_VERSION " that provides the shared "
                         "library " RC_LIBPYTHON_SONAME " (e.g. Debian's libpython" RC_PYTHON_VERSION
                         ", or pyenv/python.org builds configured with --enable-shared), or make it findable "
                         "with LD_LIBRARY_PATH, or run the FMU from a Python process (e.g. fmpy).",
                         RC_LIBPYTHON_PATH, err1, RC_LIBPYTHON_SONAME, e2 ? e2 : "not found");
                pthread_mutex_unlock(&rc_load_lock);
                return 0;
            }
            snprintf(rc_load_note, sizeof rc_load_note,
                     RC_MODEL_IDENTIFIER ": the libpython recorded at build time (" RC_LIBPYTHON_PATH
                     ") is missing; using " RC_LIBPYTHON_SONAME " from the library search path instead");
            probe = dlsym(other, "Py_IsInitialized");
        } else {
            probe = dlsym(py, "Py_IsInitialized");
        }
        /* the handle is kept for the life of the process: one interpreter, never finalized twice */
    } else {
        const char *(*version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT, "Py_GetVersion");
        const char *v = version ? version() : NULL;
        const size_t k = strlen(RC_PYTHON_VERSION);
        if (v != NULL && !(strncmp(v, RC_PYTHON_VERSION, k) == 0 && (v[k] < '0' || v[k] > '9'))) {
            snprintf(rc_load_note, sizeof rc_load_note,
                     RC_MODEL_IDENTIFIER ": this process runs Python %.20s but the FMU was built for Python "
                     RC_PYTHON_VERSION " (" RC_BUILD_PYTHON ")", v);
        }
        Dl_info pi;
        if (dladdr(probe, &pi) != 0 && pi.dli_fname != NULL && rc_same_file(pi.dli_fname, RC_LIBPYTHON_PATH))
            py = dlopen(RC_LIBPYTHON_PATH, RTLD_NOW | RTLD_NOLOAD);
    }
    /* Not yet initialized (a native host; pythonfmu will call Py_Initialize): without a home the
       interpreter derives its prefix from "python3" on PATH, which may be another installation whose
       standard library does not match this libpython. Pin it to the build interpreter's one. */
    int (*is_initialized)(void) = (int (*)(void))probe;
    if (py != NULL && RC_PYTHON_HOME[0] != '\0' && getenv("PYTHONHOME") == NULL && is_initialized != NULL
        && !is_initialized()) {
        void (*set_home)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(py, "Py_SetPythonHome");
        wchar_t *(*decode)(const char *, size_t *) =
            (wchar_t * (*)(const char *, size_t *)) dlsym(py, "Py_DecodeLocale");
        wchar_t *home = decode ? decode(RC_PYTHON_HOME, NULL) : NULL; /* kept: Python keeps the pointer */
        if (set_home != NULL && home != NULL) set_home(home);
    }

    /* 2. pythonfmu's binary, next to this library */
    Dl_info info;
    char path[4096];
    if (dladdr((void *)&rc_anchor, &info) == 0 || info.dli_fname == NULL) {
        snprintf(rc_load_error, sizeof rc_load_error, RC_MODEL_IDENTIFIER ": cannot locate the wrapper library "
                 "(dladdr failed), so the inner library " RC_INNER_LIBRARY " cannot be found");
        pthread_mutex_unlock(&rc_load_lock);
        return 0;
    }
    const char *slash = strrchr(info.dli_fname, '/');
    int dirlen = slash ? (int)(slash - info.dli_fname) : 1;
    snprintf(path, sizeof path, "%.*s/%s", dirlen, slash ? info.dli_fname : ".", RC_INNER_LIBRARY);
    void *h = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (h == NULL) {
        const char *e = dlerror();
        snprintf(rc_load_error, sizeof rc_load_error,
                 RC_MODEL_IDENTIFIER ": cannot load pythonfmu's library '%s': %s", path, e ? e : "unknown error");
        pthread_mutex_unlock(&rc_load_lock);
        return 0;
    }
    struct { const char *name; void **slot; } table[] = {
#define S(n) {"fmi2" #n, (void **)&F.n}
        S(Instantiate), S(FreeInstance), S(SetupExperiment), S(EnterInitializationMode),
        S(ExitInitializationMode), S(Terminate), S(Reset), S(GetReal), S(GetInteger), S(GetBoolean),
        S(GetString), S(SetReal), S(SetInteger), S(SetBoolean), S(SetString), S(GetFMUstate),
        S(SetFMUstate), S(FreeFMUstate), S(SerializedFMUstateSize), S(SerializeFMUstate),
        S(DeSerializeFMUstate), S(DoStep), S(GetStatus), S(GetRealStatus), S(GetIntegerStatus),
        S(GetBooleanStatus), S(GetStringStatus),
#undef S
    };
    for (size_t i = 0; i < sizeof table / sizeof table[0]; i++) {
        *table[i].slot = dlsym(h, table[i].name);
        if (*table[i].slot == NULL) {
            snprintf(rc_load_error, sizeof rc_load_error,
                     RC_MODEL_IDENTIFIER ": pythonfmu's library '%s' lacks the function %s", path, table[i].name);
            pthread_mutex_unlock(&rc_load_lock);
            return 0;
        }
    }
    /* The inner library stays loaded: unloading it would finalize the interpreter. At exit,
       pythonfmu (1) runs Py_Finalize from the destructor of its static shared_ptr<PyState>, i.e.
       after the exit-time destructors of extension modules loaded later (crash in native hosts,
       e.g. ecos with scipy), and (2) assigns to that destroyed shared_ptr in its library
       destructor: a use after free that corrupts the heap. Releasing the PyState earlier through
       pythonfmu's own finalizePythonInterpreter() (rc_register_at_exit) fixes both: the later
       steps then work on a null pointer. This library is linked with -z nodelete so the handler
       stays valid until exit. */
    rc_inner_finalize = (void (*)(void))dlsym(h, "finalizePythonInterpreter");
    rc_loaded = 1;
    pthread_mutex_unlock(&rc_load_lock);
    rc_register_at_exit();
    return 1;
}

/* ------------------------------------------------------------------------- */
/* FMI 2.0 functions                                                          */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

static void rc_free_inst(rc_inst *I)
{
    if (I == NULL) return;
    for (size_t i = 0; i < I->ncat; i++) free(I->cat[i]);
    free(I->cat);
    free(I->name);
    free(I);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (functions == NULL) return NULL;
    const char *name = instanceName ? instanceName : "";
    if (fmuType != fmi2CoSimulation) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: " RC_MODEL_IDENTIFIER
                  " supports co-simulation only (fmuType = %d)", (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, RC_GUID) != 0) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: GUID '%s' does not match the FMU's '%s'",
                  fmuGUID ? fmuGUID : "(null)", RC_GUID);
        return NULL;
    }
    if (fmuResourceLocation == NULL) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: fmuResourceLocation is NULL");
        return NULL;
    }
    if (!rc_load()) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: %s", rc_load_error);
        return NULL;
    }
    rc_inst *I = calloc(1, sizeof *I);
    if (I == NULL) return NULL;
    I->name = strdup(name);
    if (I->name == NULL) {
        free(I);
        return NULL;
    }
    I->host = *functions;
    I->own.logger = rc_inner_logger;
    I->own.allocateMemory = calloc;
    I->own.freeMemory = free;
    I->own.stepFinished = NULL;
    I->own.componentEnvironment = I;
    I->logging_on = loggingOn ? 1 : 0;
    I->phase = PH_INSTANTIATED;
    if (rc_load_note[0]) rc_log(I, fmi2Warning, "%s", rc_load_note);
    I->inner = F.Instantiate(name, fmuType, fmuGUID, fmuResourceLocation, &I->own, visible, fmi2True);
    if (I->inner == NULL) {
        rc_log(I, fmi2Error, "fmi2Instantiate: pythonfmu could not create the Python model (see the message "
               "above)");
        rc_free_inst(I);
        return NULL;
    }
    rc_register_at_exit(); /* after the model's imports */
    return I;
}

void fmi2FreeInstance(fmi2Component c)
{
    rc_inst *I = (rc_inst *)c;
    if (I == NULL) return;
    /* after a fatal error pythonfmu's component holds dangling Python pointers:
       leak it rather than let its destructor release them a second time */
    if (I->phase != PH_DEAD) F.FreeInstance(I->inner);
    rc_free_inst(I);
    rc_register_at_exit();
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", LIVE);
    char **cat = NULL;
    size_t n = 0;
    if (loggingOn && nCategories > 0) {
        if (categories == NULL) {
            rc_log(I, fmi2Error, "fmi2SetDebugLogging: categories is NULL");
            rc_to_error(I);
            return fmi2Error;
        }
        cat = calloc(nCategories, sizeof *cat);
        if (cat == NULL) return fmi2Error;
        for (; n < nCategories; n++) {
            cat[n] = strdup(categories[n] ? categories[n] : "");
            if (cat[n] == NULL) break;
        }
    }
    for (size_t i = 0; i < I->ncat; i++) free(I->cat[i]);
    free(I->cat);
    I->cat = cat;
    I->ncat = n;
    I->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    static const char fn[] = "fmi2SetupExperiment";
    ENTER(fn, B(PH_INSTANTIATED));
    fmi2Status s = F.SetupExperiment(I->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    fmi2Status p = rc_python_status(I, fn);
    if (I->phase == PH_DEAD) return fmi2Fatal;
    if (p == fmi2Discard) p = fmi2Error; /* discard is defined for fmi2DoStep only */
    return rc_done(I, fn, p > s ? p : s);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    static const char fn[] = "fmi2EnterInitializationMode";
    ENTER(fn, B(PH_INSTANTIATED));
    fmi2Status s = F.EnterInitializationMode(I->inner);
    if (s <= fmi2Warning) I->phase = PH_INIT;
    return rc_done(I, fn, s);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    static const char fn[] = "fmi2ExitInitializationMode";
    ENTER(fn, B(PH_INIT));
    fmi2Status s = F.ExitInitializationMode(I->inner);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    fmi2Status p = rc_python_status(I, fn);
    if (I->phase == PH_DEAD) return fmi2Fatal;
    if (p == fmi2Discard) p = fmi2Error;
    if (p > s) s = p;
    if (s <= fmi2Warning) I->phase = PH_STEP;
    rc_register_at_exit(); /* the model may import more in its setup */
    return rc_done(I, fn, s);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    static const char fn[] = "fmi2Terminate";
    ENTER(fn, B(PH_STEP) | B(PH_STEP_FAILED));
    fmi2Status s = F.Terminate(I->inner);
    if (s <= fmi2Warning) I->phase = PH_TERMINATED;
    rc_register_at_exit();
    return rc_done(I, fn, s);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    static const char fn[] = "fmi2Reset";
    ENTER(fn, LIVE);
    fmi2Status s = F.Reset(I->inner);
    if (s <= fmi2Warning) I->phase = PH_INSTANTIATED;
    return rc_done(I, fn, s);
}

/* -- values ------------------------------------------------------------------ */

#define GETTER(Name, Ctype, T)                                                                      \
    fmi2Status fmi2Get##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, Ctype value[]) \
    {                                                                                               \
        ENTER("fmi2Get" #Name, LIVE);                                                               \
        if (!rc_check_get(I, "fmi2Get" #Name, vr, nvr, T)) return fmi2Error;                       \
        if (nvr == 0) return fmi2OK;                                                                \
        fmi2Status s = F.Get##Name(I->inner, vr, nvr, value);                                       \
        return s == fmi2OK ? s : rc_done(I, "fmi2Get" #Name, s);                                    \
    }

#define SETTER(Name, Ctype, T)                                                                      \
    fmi2Status fmi2Set##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,            \
                             const Ctype value[])                                                   \
    {                                                                                               \
        ENTER("fmi2Set" #Name, SETTABLE);                                                           \
        if (!rc_check_set(I, "fmi2Set" #Name, vr, nvr, T)) return fmi2Error;                       \
        if (nvr == 0) return fmi2OK;                                                                \
        fmi2Status s = F.Set##Name(I->inner, vr, nvr, value);                                       \
        return s == fmi2OK ? s : rc_done(I, "fmi2Set" #Name, s);                                    \
    }

GETTER(Real, fmi2Real, 'R')
GETTER(Integer, fmi2Integer, 'I')
GETTER(Boolean, fmi2Boolean, 'B')
GETTER(String, fmi2String, 'S')
SETTER(Real, fmi2Real, 'R')
SETTER(Integer, fmi2Integer, 'I')
SETTER(Boolean, fmi2Boolean, 'B')

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    static const char fn[] = "fmi2SetString";
    ENTER(fn, SETTABLE);
    if (!rc_check_set(I, fn, vr, nvr, 'S')) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (value == NULL || value[i] == NULL) {
            rc_log(I, fmi2Error, "%s: NULL string for %s", fn, rc_var_name[vr[i]]);
            rc_to_error(I);
            return fmi2Error;
        }
    }
    if (nvr == 0) return fmi2OK;
    return rc_done(I, fn, F.SetString(I->inner, vr, nvr, value));
}

/* -- stepping ----------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    static const char fn[] = "fmi2DoStep";
    ENTER(fn, B(PH_STEP));
    if (!(communicationStepSize > 0.0) || !isfinite(communicationStepSize)) {
        rc_log(I, fmi2Error, "%s: communicationStepSize = %g s must be positive and finite", fn,
               communicationStepSize);
        rc_to_error(I);
        return fmi2Error;
    }
    fmi2Status s = F.DoStep(I->inner, currentCommunicationPoint, communicationStepSize,
                            noSetFMUStatePriorToCurrentPoint);
    if (s == fmi2OK) return s;
    if (s == fmi2Discard) {
        fmi2Status p = rc_python_status(I, fn);
        if (I->phase == PH_DEAD) return fmi2Fatal;
        if (p == fmi2Error) return rc_done(I, fn, p);
        I->phase = PH_STEP_FAILED; /* the step was not done (also when the model said "warning") */
        return fmi2Discard;
    }
    return rc_done(I, fn, s);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep", LIVE);
    rc_log(I, fmi2Error, "fmi2CancelStep: not supported: fmi2DoStep always completes before it returns");
    rc_to_error(I);
    return fmi2Error;
}

/* -- status inquiries (forwarded; they never change the state) ---------------- */

#define STATUS_FN(Name, Ctype)                                                            \
    fmi2Status fmi2Get##Name(fmi2Component c, const fmi2StatusKind s, Ctype *value)       \
    {                                                                                     \
        rc_inst *I = (rc_inst *)c;                                                        \
        if (I == NULL) return fmi2Error;                                                  \
        if (I->phase == PH_DEAD) {                                                        \
            rc_log(I, fmi2Error, "fmi2Get" #Name ": refused: the instance had a fatal error"); \
            return fmi2Error;                                                             \
        }                                                                                 \
        if (value == NULL) return fmi2Error;                                              \
        return F.Get##Name(I->inner, s, value);                                           \
    }

STATUS_FN(Status, fmi2Status)
STATUS_FN(RealStatus, fmi2Real)
STATUS_FN(IntegerStatus, fmi2Integer)
STATUS_FN(BooleanStatus, fmi2Boolean)
STATUS_FN(StringStatus, fmi2String)

/* -- FMU state ----------------------------------------------------------------- */

static rc_state *rc_as_state(rc_inst *I, const char *fn, fmi2FMUstate p)
{
    rc_state *st = (rc_state *)p;
    if (st == NULL || st->magic != RC_STATE_MAGIC) {
        rc_log(I, fmi2Error, "%s: not an FMU state of this FMU", fn);
        rc_to_error(I);
        return NULL;
    }
    return st;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2GetFMUstate";
    ENTER(fn, LIVE);
    if (FMUstate == NULL) {
        rc_log(I, fmi2Error, "%s: FMUstate is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    rc_state *st = (rc_state *)*FMUstate;
    if (st != NULL && st->magic == RC_STATE_MAGIC) { /* overwrite a state given back by the master */
        if (st->inner != NULL) {
            fmi2Status s = F.FreeFMUstate(I->inner, &st->inner);
            if (s > fmi2Warning) return rc_done(I, fn, s);
        }
    } else {
        st = calloc(1, sizeof *st);
        if (st == NULL) return fmi2Error;
        st->magic = RC_STATE_MAGIC;
        *FMUstate = st;
    }
    st->inner = NULL;
    fmi2Status s = F.GetFMUstate(I->inner, &st->inner);
    st->phase = I->phase;
    return s <= fmi2Warning ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    static const char fn[] = "fmi2SetFMUstate";
    ENTER(fn, LIVE);
    rc_state *st = rc_as_state(I, fn, FMUstate);
    if (st == NULL) return fmi2Error;
    fmi2Status s = F.SetFMUstate(I->inner, st->inner);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    fmi2Status p = rc_python_status(I, fn);
    if (I->phase == PH_DEAD) return fmi2Fatal;
    if (p == fmi2Discard) p = fmi2Error;
    if (p > s) s = p;
    if (s <= fmi2Warning) I->phase = st->phase;
    return rc_done(I, fn, s);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2FreeFMUstate";
    ENTER(fn, LIVE);
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    rc_state *st = rc_as_state(I, fn, *FMUstate);
    if (st == NULL) return fmi2Error;
    fmi2Status s = fmi2OK;
    if (st->inner != NULL) s = F.FreeFMUstate(I->inner, &st->inner);
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    return s <= fmi2Warning ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    static const char fn[] = "fmi2SerializedFMUstateSize";
    ENTER(fn, LIVE);
    rc_state *st = rc_as_state(I, fn, FMUstate);
    if (st == NULL || size == NULL) return fmi2Error;
    size_t n = 0;
    fmi2Status s = F.SerializedFMUstateSize(I->inner, st->inner, &n);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    *size = n + RC_SER_HEADER;
    return s;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    static const char fn[] = "fmi2SerializeFMUstate";
    ENTER(fn, LIVE);
    rc_state *st = rc_as_state(I, fn, FMUstate);
    if (st == NULL || serializedState == NULL) return fmi2Error;
    size_t n = 0;
    fmi2Status s = F.SerializedFMUstateSize(I->inner, st->inner, &n);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    if (size < n + RC_SER_HEADER) {
        rc_log(I, fmi2Error, "%s: buffer of %zu bytes is too small, %zu needed", fn, size, n + RC_SER_HEADER);
        rc_to_error(I);
        return fmi2Error;
    }
    memcpy(serializedState, "RCS1", 4);
    serializedState[4] = (fmi2Byte)st->phase;
    s = F.SerializeFMUstate(I->inner, st->inner, serializedState + RC_SER_HEADER, n);
    return s <= fmi2Warning ? s : rc_done(I, fn, s);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2DeSerializeFMUstate";
    ENTER(fn, LIVE);
    if (serializedState == NULL || FMUstate == NULL || size < RC_SER_HEADER
        || memcmp(serializedState, "RCS1", 4) != 0 || (unsigned char)serializedState[4] >= PH_DEAD) {
        rc_log(I, fmi2Error, "%s: the bytes are not a serialized FMU state of this FMU", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    rc_state *st = calloc(1, sizeof *st);
    if (st == NULL) return fmi2Error;
    st->magic = RC_STATE_MAGIC;
    st->phase = (unsigned char)serializedState[4];
    fmi2Status s = F.DeSerializeFMUstate(I->inner, serializedState + RC_SER_HEADER, size - RC_SER_HEADER,
                                         &st->inner);
    if (s > fmi2Warning) {
        free(st);
        return rc_done(I, fn, s);
    }
    *FMUstate = st;
    return s;
}

/* -- not supported ---------------------------------------------------------------- */

static fmi2Status rc_unsupported(fmi2Component c, const char *fn, const char *why)
{
    ENTER(fn, LIVE);
    rc_log(I, fmi2Error, "%s: not supported (%s)", fn, why);
    rc_to_error(I);
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return rc_unsupported(c, "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return rc_unsupported(c, "fmi2SetRealInputDerivatives", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return rc_unsupported(c, "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0");
}
