/*
 * railcart native wrapper around pythonfmu's FMI 2.0 co-simulation binary (linux64).
 *
 * Built per FMU by railcart.fmi.shim, which generates the configuration header
 * (RC_CONFIG_HEADER: model identifier, inner library name, libpython soname,
 * variable table with set rules and ranges). The wrapper is
 * binaries/linux64/<model>.so; pythonfmu's unchanged binary sits beside it as
 * RC_INNER_LIBRARY and is loaded at the first fmi2Instantiate.
 *
 * What it adds to pythonfmu:
 *  - the resource location in every legal form (file:///p, file:/p,
 *    file://localhost/p, percent-encoded UTF-8, a plain absolute path) is
 *    decoded and checked (a folder of this FMU, with its entry script intact)
 *    before pythonfmu sees it; anything else is NULL with a logged reason
 *    (pythonfmu itself calls a NULL class and crashes the host);
 *  - native hosts (no Python in the process): loads a libpython with
 *    RTLD_GLOBAL before the inner library: the one named in the user's runtime
 *    file (rc_runtime_file; only if it and the library are trusted), else the
 *    soname from the library search path, or reports what is missing. No path
 *    of the build machine is compiled in;
 *  - the inner instance always logs; warnings/discard/error/fatal always reach
 *    the host, other messages only when the host turned logging on;
 *  - the status channel: after fmi2SetupExperiment, fmi2ExitInitializationMode,
 *    fmi2SetFMUstate and a fmi2DoStep returning fmi2Discard it reads the hidden
 *    Integer _status (value reference 0: 0 ok, 1 warning, 2 discard, 3 error);
 *  - the native hot path (plan.h): in step mode, fmi2SetReal/fmi2SetInteger on
 *    inputs, fmi2DoStep and fmi2Get* on inputs and outputs run on the model's
 *    compiled code without entering Python while the slave's plan is active;
 *    everything else, and every step the compiled code does not complete, goes
 *    to Python after the values were handed back (rc_pull);
 *  - the FMI 2.0 co-simulation state machine (one table of masks per function),
 *    the fmi2Set* rules per variable and value reference / type checks, with
 *    messages naming the variable;
 *  - serialized states carry a checksum; bytes that fail it are refused with
 *    fmi2Error and leave the instance as it was;
 *  - pythonfmu components are kept for reuse (rc_pool): pythonfmu leaks
 *    Python objects each time it creates one;
 *  - after an inner fmi2Fatal the instance is dead: everything but
 *    fmi2FreeInstance is refused and pythonfmu's component is never touched
 *    again (it holds dangling Python pointers);
 *  - at process exit it finalizes pythonfmu's interpreter before the exit-time
 *    destructors of extension modules run and before pythonfmu's own exit code
 *    would use its state after freeing it (both crash native hosts, see rc_load).
 *
 * Every fmi2Error the wrapper returns for a call that was not allowed or failed
 * puts the instance into the FMI error state; fmi2SetFMUstate (a state saved
 * before) and fmi2Reset leave it. A refused fmi2SetFMUstate or
 * fmi2DeSerializeFMUstate (bytes or state not of this FMU) changes nothing.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <link.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <pwd.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <wchar.h>

#include "fmi2Functions.h"
#include "plan.h"

#ifndef RC_CONFIG_HEADER
#error "build with -DRC_CONFIG_HEADER=\"...\" (see railcart.fmi.shim)"
#endif
#include RC_CONFIG_HEADER

/* Expected from the configuration header:
 *   RC_MODEL_IDENTIFIER, RC_INNER_LIBRARY, RC_LIBPYTHON_SONAME, RC_PYTHON_VERSION ("3.11"),
 *   RC_BUILD_PYTHON ("CPython 3.11.7"), RC_GUID, RC_ENTRY_MODULE (pythonfmu's slavemodule.txt),
 *   RC_ENTRY_HASH (FNV-1a 64 of the entry script), RC_NVR, RC_PLAN_VR and the arrays
 *   rc_var_type ('R','I','B','S'; 0: no variable), rc_var_set (bit 1: settable when instantiated,
 *   2: in initialization mode, 4: in step mode), rc_var_name, rc_var_kind (causality,
 *   variability, initial), rc_var_min, rc_var_max (declared range, +-INFINITY if none);
 *   RC_PYTHON_SUPPORTED: the CPythons the FMU's code runs on (railcart.runtime.loader). */

#define RC_RUNTIME_FORMAT "railcart-runtime 1"
#define RC_POOL 2 /* idle pythonfmu components kept per loaded FMU binary */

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
static char rc_load_note[2048];  /* a warning to pass on to each instance */

static void rc_anchor(void) {} /* hidden: dladdr of it gives this library's path */
static void (*rc_inner_finalize)(void);

static volatile int rc_exiting; /* set once the interpreter is finalized at exit */

static void rc_at_exit(void)
{
    static int done;
    if (done++) return;
    rc_exiting = 1;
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

/* FNV-1a, 64 bit: checksum of serialized states, integrity of the entry script. */
static uint64_t rc_fnv1a(uint64_t h, const unsigned char *p, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        h ^= p[i];
        h *= 0x100000001b3ull;
    }
    return h;
}
#define RC_FNV_START 0xcbf29ce484222325ull

/* ------------------------------------------------------------------------- */
/* trust: may code loaded from a path have been put there by another user?    */

/* 0 if path and every folder above it are owned by root or this user and not writable by group
   or others (a folder with the sticky bit may be); else 1 with the reason in why. */
static int rc_untrusted(const char *path, char *why, size_t n)
{
    char real[PATH_MAX];
    if (realpath(path, real) == NULL) {
        snprintf(why, n, "%s: %s", path, strerror(errno));
        return 1;
    }
    const uid_t uid = geteuid();
    size_t len = strlen(real);
    for (;;) {
        struct stat st;
        if (stat(real, &st) != 0) {
            snprintf(why, n, "%s: %s", real, strerror(errno));
            return 1;
        }
        if (st.st_uid != 0 && st.st_uid != uid) {
            snprintf(why, n, "%s is owned by another user (uid %u)", real, (unsigned)st.st_uid);
            return 1;
        }
        if ((st.st_mode & (S_IWGRP | S_IWOTH)) && !(S_ISDIR(st.st_mode) && (st.st_mode & S_ISVTX))) {
            snprintf(why, n, "%s is writable by group or others (mode %o)", real, (unsigned)(st.st_mode & 07777));
            return 1;
        }
        if (len <= 1) return 0;
        while (len > 1 && real[len - 1] != '/') len--; /* up one folder */
        if (len > 1) len--;
        real[len] = '\0';
    }
}

/* ------------------------------------------------------------------------- */
/* the user's runtime file (railcart.runtime.loader.runtime_file)            */

static void rc_runtime_file(char *out, size_t n)
{
    const char *xdg = getenv("XDG_CONFIG_HOME");
    if (xdg != NULL && xdg[0] == '/') {
        snprintf(out, n, "%s/railcart/python-" RC_PYTHON_VERSION ".conf", xdg);
        return;
    }
    struct passwd pw, *res = NULL;
    char buf[4096];
    if (getpwuid_r(geteuid(), &pw, buf, sizeof buf, &res) == 0 && res != NULL && pw.pw_dir != NULL)
        snprintf(out, n, "%s/.config/railcart/python-" RC_PYTHON_VERSION ".conf", pw.pw_dir);
    else
        snprintf(out, n, "(no home folder for uid %u)/.config/railcart/python-" RC_PYTHON_VERSION ".conf",
                 (unsigned)geteuid());
}

/* The value of `key` in the runtime file (first occurrence). 1 if found; else 0 and why says what. */
static int rc_runtime_value(const char *file, const char *key, char *out, size_t n, char *why, size_t wn)
{
    if (access(file, F_OK) != 0) {
        snprintf(why, wn, "there is no runtime file %s", file);
        return 0;
    }
    char reason[1024];
    if (rc_untrusted(file, reason, sizeof reason)) {
        snprintf(why, wn, "the runtime file %s is not trusted: %s", file, reason);
        return 0;
    }
    FILE *f = fopen(file, "r");
    if (f == NULL) {
        snprintf(why, wn, "cannot read %s: %s", file, strerror(errno));
        return 0;
    }
    char line[PATH_MAX + 64];
    int found = 0, first = 1;
    const size_t k = strlen(key);
    while (fgets(line, sizeof line, f) != NULL) {
        line[strcspn(line, "\r\n")] = '\0';
        if (first) {
            first = 0;
            if (strcmp(line, RC_RUNTIME_FORMAT) != 0) {
                snprintf(why, wn, "%s does not start with '" RC_RUNTIME_FORMAT "'", file);
                break;
            }
            continue;
        }
        if (strncmp(line, key, k) == 0 && line[k] == '=') {
            snprintf(out, n, "%s", line + k + 1);
            found = 1;
            break;
        }
    }
    fclose(f);
    if (!found && !first && why[0] == '\0') snprintf(why, wn, "%s names no %s", file, key);
    return found;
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

/* The FMI 2.0 co-simulation state machine: in which states each function may be called. */
enum {
    FN_SET_DEBUG_LOGGING, FN_SETUP_EXPERIMENT, FN_ENTER_INIT, FN_EXIT_INIT, FN_TERMINATE, FN_RESET,
    FN_GET, FN_SET, FN_DO_STEP, FN_CANCEL_STEP, FN_STATE, FN_COUNT
};
static const unsigned rc_allowed[FN_COUNT] = {
    [FN_SET_DEBUG_LOGGING] = LIVE,
    [FN_SETUP_EXPERIMENT] = B(PH_INSTANTIATED),
    [FN_ENTER_INIT] = B(PH_INSTANTIATED),
    [FN_EXIT_INIT] = B(PH_INIT),
    [FN_TERMINATE] = B(PH_STEP) | B(PH_STEP_FAILED),
    [FN_RESET] = LIVE,
    [FN_GET] = LIVE,
    [FN_SET] = SETTABLE,
    [FN_DO_STEP] = B(PH_STEP),
    [FN_CANCEL_STEP] = LIVE,
    [FN_STATE] = LIVE,
};

/* a pythonfmu component and what must live as long as it */
typedef struct {
    fmi2Component c;
    fmi2CallbackFunctions cb; /* given to pythonfmu; componentEnvironment: the rc_inst using it */
    char *resources;          /* the folder it was created for */
} rc_inner;

typedef struct {
    rc_inner *in;
    int phase;
    fmi2CallbackFunctions host; /* copy of the host's callbacks */
    char *name;
    int logging_on;
    size_t ncat;
    char **cat;
    rc_plan *plan;               /* the slave's plan (NULL: not known yet / none) */
    unsigned char slot_in[RC_NVR];  /* 1 + index in plan->in, 0: not a native input */
    unsigned char slot_out[RC_NVR]; /* 1 + index in plan->out, 0: not a native output */
} rc_inst;

#define RC_STATE_MAGIC 0x52437374u /* "RCst" */
#define RC_SER_HEADER 24           /* "RCS2", phase, 3 x 0, payload length (u64 LE), FNV-1a 64 (LE) */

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
    if (cb == NULL || cb->logger == NULL || text == NULL) return;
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
    char buf[8192];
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
    if (I == NULL || message == NULL) return; /* a pooled component: nobody listens */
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
        I->plan = NULL;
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
    fmi2Status s = F.GetInteger(I->in->c, &vr, 1, &v);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    /* the slave reports fmi2Status values (railcart.runtime.status.Status) */
    if (v >= fmi2OK && v <= fmi2Error) return (fmi2Status)v;
    rc_log(I, fmi2Error, "%s: the model reported the unknown status %d", fn, (int)v);
    return fmi2Error;
}

static int rc_check(rc_inst *I, const char *fn, int which)
{
    if (I == NULL) return 0;
    if (I->phase == PH_DEAD) {
        rc_log(I, fmi2Error, "%s: refused: the instance had a fatal error; only fmi2FreeInstance is allowed", fn);
        return 0;
    }
    if (!(rc_allowed[which] & B(I->phase))) {
        rc_log(I, fmi2Error, "%s: not allowed in state '%s' (FMI 2.0 co-simulation state machine)", fn,
               rc_phase_name[I->phase]);
        rc_to_error(I);
        return 0;
    }
    return 1;
}

#define ENTER(fn, which)                                    \
    rc_inst *I = (rc_inst *)c;                              \
    if (!rc_check(I, fn, which)) return fmi2Error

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

/* A libpython for a process without Python: the runtime file's (trusted), else the soname. */
static void *rc_load_libpython(const char **home_out)
{
    static char home[PATH_MAX];
    char file[PATH_MAX], lib[PATH_MAX], why_file[2048] = "", why_lib[2048] = "", reason[1024];
    rc_runtime_file(file, sizeof file);
    *home_out = NULL;
    void *py = NULL;
    if (rc_runtime_value(file, "libpython", lib, sizeof lib, why_file, sizeof why_file)) {
        if (rc_untrusted(lib, reason, sizeof reason)) {
            snprintf(why_file, sizeof why_file, "its libpython %s is not trusted: %s", lib, reason);
        } else {
            py = dlopen(lib, RTLD_NOW | RTLD_GLOBAL);
            if (py == NULL) {
                const char *e = dlerror();
                snprintf(why_file, sizeof why_file, "its libpython %s: %s", lib, e ? e : "cannot be loaded");
            } else {
                char why_home[1024] = "";
                if (rc_runtime_value(file, "home", home, sizeof home, why_home, sizeof why_home)
                    && !rc_untrusted(home, reason, sizeof reason))
                    *home_out = home;
                return py;
            }
        }
    }
    py = dlopen(RC_LIBPYTHON_SONAME, RTLD_NOW | RTLD_GLOBAL);
    if (py != NULL) {
        if (access(file, F_OK) == 0)
            snprintf(rc_load_note, sizeof rc_load_note,
                     RC_MODEL_IDENTIFIER ": %s; using " RC_LIBPYTHON_SONAME " from the library search path", why_file);
        return py;
    }
    const char *e = dlerror();
    snprintf(why_lib, sizeof why_lib, "%s", e ? e : "not found");
    snprintf(rc_load_error, sizeof rc_load_error,
             RC_MODEL_IDENTIFIER ": this process has no Python runtime and libpython could not be loaded: %s; "
             RC_LIBPYTHON_SONAME " on the library search path: %s. The FMU runs Python code on "
             RC_PYTHON_SUPPORTED "; it was built for Python " RC_PYTHON_VERSION " (" RC_BUILD_PYTHON "). Either "
             "register an environment of such a Python with a shared libpython and the packages of "
             "resources/requirements.txt: <env>/bin/python <extracted FMU>/resources/register_python.py "
             "(writes %s); or install a Python " RC_PYTHON_VERSION
             " that provides " RC_LIBPYTHON_SONAME " (e.g. Debian's libpython" RC_PYTHON_VERSION ") or make it "
             "findable with LD_LIBRARY_PATH; or run the FMU from a Python process (e.g. fmpy).",
             why_file, why_lib, file);
    return NULL;
}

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
    void *py = NULL;
    const char *home = NULL;
    if (probe == NULL) {
        py = rc_load_libpython(&home);
        if (py == NULL) {
            pthread_mutex_unlock(&rc_load_lock);
            return 0;
        }
        probe = dlsym(py, "Py_IsInitialized");
        /* the handle is kept for the life of the process: one interpreter, never finalized twice */
    }
    /* A Python process of another minor version is fine: the FMU's loader refuses a Python its code
       cannot run on, and its slave warns of one newer than tested (railcart.runtime.loader). */
    /* Not yet initialized (a native host; pythonfmu will call Py_Initialize): without a home the
       interpreter derives its prefix from "python3" on PATH, which may be another installation whose
       standard library does not match this libpython. Pin it to the registered environment's. */
    int (*is_initialized)(void) = (int (*)(void))probe;
    if (py != NULL && home != NULL && getenv("PYTHONHOME") == NULL && is_initialized != NULL
        && !is_initialized()) {
        void (*set_home)(const wchar_t *) = (void (*)(const wchar_t *))dlsym(py, "Py_SetPythonHome");
        wchar_t *(*decode)(const char *, size_t *) =
            (wchar_t * (*)(const char *, size_t *)) dlsym(py, "Py_DecodeLocale");
        wchar_t *h = decode ? decode(home, NULL) : NULL; /* kept: Python keeps the pointer */
        if (set_home != NULL && h != NULL) set_home(h);
    }

    /* 2. pythonfmu's binary, next to this library */
    Dl_info info;
    char path[PATH_MAX];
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
/* the resource location                                                      */

static int rc_hex(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int rc_valid_utf8(const unsigned char *s)
{
    while (*s) {
        int n = *s < 0x80 ? 0 : (*s >> 5) == 6 ? 1 : (*s >> 4) == 14 ? 2 : (*s >> 3) == 30 ? 3 : -1;
        if (n < 0) return 0;
        unsigned cp = n == 0 ? *s : n == 1 ? (*s & 0x1f) : n == 2 ? (*s & 0x0f) : (*s & 0x07);
        s++;
        for (int i = 0; i < n; i++, s++) {
            if ((*s & 0xc0) != 0x80) return 0;
            cp = (cp << 6) | (*s & 0x3f);
        }
        if ((n == 1 && cp < 0x80) || (n == 2 && cp < 0x800) || (n == 3 && (cp < 0x10000 || cp > 0x10ffff))
            || (cp >= 0xd800 && cp <= 0xdfff))
            return 0; /* overlong, surrogate or out of range */
    }
    return 1;
}

/* The local folder an fmuResourceLocation names (RFC 8089 file URI or an absolute path).
   0 and the decoded path in out; else -1 and the reason in why. */
static int rc_decode_location(const char *uri, char *out, size_t n, char *why, size_t wn)
{
    const char *p;
    int decode = 1;
    if (strncasecmp(uri, "file:", 5) == 0) {
        p = uri + 5;
        if (p[0] == '/' && p[1] == '/') { /* file://authority/path */
            const char *auth = p + 2, *end = strchr(auth, '/');
            size_t alen = end ? (size_t)(end - auth) : strlen(auth);
            if (!(alen == 0 || (alen == 9 && strncasecmp(auth, "localhost", 9) == 0))) {
                snprintf(why, wn, "the host '%.*s' of the file URI is not this machine (use file:///path, "
                         "file:/path or file://localhost/path)", (int)(alen > 200 ? 200 : alen), auth);
                return -1;
            }
            if (end == NULL) {
                snprintf(why, wn, "the file URI names no path");
                return -1;
            }
            p = end;
        }
        if (p[0] != '/') {
            snprintf(why, wn, "the file URI has a relative path (an absolute one is needed)");
            return -1;
        }
    } else if (uri[0] == '/') {
        p = uri; /* a plain absolute path, as some hosts pass: taken literally */
        decode = 0;
    } else {
        const char *colon = strchr(uri, ':');
        if (colon != NULL && colon > uri && (size_t)(colon - uri) < 32)
            snprintf(why, wn, "the URI scheme '%.*s' is not supported (only file: URIs of a local folder)",
                     (int)(colon - uri), uri);
        else
            snprintf(why, wn, "it is neither a file: URI nor an absolute path");
        return -1;
    }
    size_t o = 0;
    for (; *p; p++) {
        unsigned char ch = (unsigned char)*p;
        if (decode && (ch == '?' || ch == '#')) {
            snprintf(why, wn, "the file URI has a query or fragment ('%c'); a '%c' in a folder name must be "
                     "written %%%02X", ch, ch, ch);
            return -1;
        }
        if (decode && ch == '%') {
            int hi = rc_hex((unsigned char)p[1]), lo = hi < 0 ? -1 : rc_hex((unsigned char)p[2]);
            if (hi < 0 || lo < 0) {
                snprintf(why, wn, "'%%' not followed by two hex digits");
                return -1;
            }
            ch = (unsigned char)(hi * 16 + lo);
            if (ch == 0) {
                snprintf(why, wn, "it contains %%00 (a NUL byte)");
                return -1;
            }
            p += 2;
        }
        if (o + 1 >= n) {
            snprintf(why, wn, "the path is longer than %zu bytes", n - 1);
            return -1;
        }
        out[o++] = (char)ch;
    }
    while (o > 1 && out[o - 1] == '/') o--;
    out[o] = '\0';
    if (!rc_valid_utf8((const unsigned char *)out)) {
        snprintf(why, wn, "the decoded path is not valid UTF-8");
        return -1;
    }
    if (strstr(out, "%20") != NULL) {
        snprintf(why, wn, "the folder name contains the characters '%%20', which pythonfmu reads as a space");
        return -1;
    }
    return 0;
}

/* 0 if folder is this FMU's resources folder with the entry script intact; else -1 and why. */
static int rc_check_resources(const char *folder, char *why, size_t wn)
{
    struct stat st;
    if (stat(folder, &st) != 0) {
        snprintf(why, wn, "the folder %s: %s", folder, strerror(errno));
        return -1;
    }
    if (!S_ISDIR(st.st_mode)) {
        snprintf(why, wn, "%s is not a folder", folder);
        return -1;
    }
    char path[PATH_MAX + 64], line[256] = "";
    snprintf(path, sizeof path, "%s/slavemodule.txt", folder);
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        snprintf(path, sizeof path, "%s/resources/slavemodule.txt", folder);
        snprintf(why, wn, "%s is not the resources folder of this FMU (no slavemodule.txt%s)", folder,
                 access(path, F_OK) == 0 ? "; it looks like the FMU's top folder: pass <top>/resources" : "");
        return -1;
    }
    size_t got = fread(line, 1, sizeof line - 1, f);
    fclose(f);
    line[got] = '\0';
    line[strcspn(line, "\r\n")] = '\0';
    if (strcmp(line, RC_ENTRY_MODULE) != 0) {
        snprintf(why, wn, "%s belongs to another FMU (slavemodule.txt names '%.100s', this FMU is '%s')",
                 folder, line, RC_ENTRY_MODULE);
        return -1;
    }
    snprintf(path, sizeof path, "%s/" RC_ENTRY_MODULE ".py", folder);
    f = fopen(path, "rb");
    if (f == NULL) {
        snprintf(why, wn, "cannot read the FMU's entry script %s: %s", path, strerror(errno));
        return -1;
    }
    unsigned char buf[4096];
    uint64_t h = RC_FNV_START;
    size_t k;
    while ((k = fread(buf, 1, sizeof buf, f)) > 0) h = rc_fnv1a(h, buf, k);
    fclose(f);
    if (h != RC_ENTRY_HASH) {
        snprintf(why, wn, "the FMU's entry script %s was modified (checksum mismatch)", path);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------------- */
/* the native plan                                                            */

/* Read "_plan": the slave takes back what the hot path changed and names its plan. */
static void rc_fetch_plan(rc_inst *I)
{
    const fmi2ValueReference vr = RC_PLAN_VR;
    fmi2String s = NULL;
    if (F.GetString(I->in->c, &vr, 1, &s) > fmi2Warning || s == NULL) {
        I->plan = NULL;
        return;
    }
    rc_plan *p = (rc_plan *)(uintptr_t)strtoull(s, NULL, 16);
    if (p == NULL || p->magic != RC_PLAN_MAGIC || p->version != RC_PLAN_VERSION || p->size != sizeof(rc_plan)
        || p->n_in < 0 || p->n_in > RC_PLAN_MAX_IN || p->n_out < 0 || p->n_out > RC_PLAN_MAX_OUT) {
        I->plan = NULL;
        return;
    }
    memset(I->slot_in, 0, sizeof I->slot_in);
    memset(I->slot_out, 0, sizeof I->slot_out);
    for (int i = 0; i < p->n_in; i++) {
        const uint32_t v = p->in_vr[i];
        if (v >= RC_NVR || (rc_var_type[v] != 'R' && rc_var_type[v] != 'I') || strncmp(rc_var_kind[v], "input", 5)) {
            I->plan = NULL;
            return;
        }
        I->slot_in[v] = (unsigned char)(i + 1);
    }
    for (int i = 0; i < p->n_out; i++) {
        const uint32_t v = p->out_vr[i];
        if (v >= RC_NVR || (rc_var_type[v] != 'R' && rc_var_type[v] != 'B')) {
            I->plan = NULL;
            return;
        }
        I->slot_out[v] = (unsigned char)(i + 1);
    }
    I->plan = p;
}

/* Before a call goes to Python: hand back what the hot path changed. */
static void rc_pull(rc_inst *I)
{
    if (I->plan != NULL && I->plan->dirty) rc_fetch_plan(I);
}

/* The plan when the hot path may serve this call. */
static inline rc_plan *rc_hot(const rc_inst *I)
{
    rc_plan *p = I->plan;
    return (p != NULL && p->active && I->phase == PH_STEP) ? p : NULL;
}

static inline int rc_in_range(fmi2ValueReference v, double x)
{
    return isfinite(x) && x >= rc_var_min[v] && x <= rc_var_max[v];
}

/* ------------------------------------------------------------------------- */
/* the pool of pythonfmu components                                           */

static rc_inner *rc_pool[RC_POOL];
static pthread_mutex_t rc_pool_lock = PTHREAD_MUTEX_INITIALIZER;

static rc_inner *rc_pool_take(const char *resources)
{
    rc_inner *found = NULL;
    pthread_mutex_lock(&rc_pool_lock);
    for (int i = 0; i < RC_POOL; i++) {
        if (rc_pool[i] != NULL && strcmp(rc_pool[i]->resources, resources) == 0) {
            found = rc_pool[i];
            rc_pool[i] = NULL;
            break;
        }
    }
    pthread_mutex_unlock(&rc_pool_lock);
    return found;
}

static void rc_inner_free(rc_inner *in)
{
    if (in == NULL) return;
    if (in->c != NULL) F.FreeInstance(in->c);
    free(in->resources);
    free(in);
}

/* A component that served an instance: reset (a fresh Python object) and keep it, or free it. */
static void rc_pool_give(rc_inner *in)
{
    in->cb.componentEnvironment = NULL;
    if (F.Reset(in->c) != fmi2OK) {
        /* pythonfmu's component may hold dangling pointers after a failed reset: leak it */
        free(in->resources);
        free(in);
        return;
    }
    pthread_mutex_lock(&rc_pool_lock);
    for (int i = 0; i < RC_POOL; i++) {
        if (rc_pool[i] == NULL) {
            rc_pool[i] = in;
            in = NULL;
            break;
        }
    }
    pthread_mutex_unlock(&rc_pool_lock);
    rc_inner_free(in); /* pool full */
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
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: GUID '%.200s' does not match the FMU's '%s'",
                  fmuGUID ? fmuGUID : "(null)", RC_GUID);
        return NULL;
    }
    if (fmuResourceLocation == NULL) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: fmuResourceLocation is NULL");
        return NULL;
    }
    char folder[PATH_MAX], why[PATH_MAX + 512];
    if (rc_decode_location(fmuResourceLocation, folder, sizeof folder, why, sizeof why) != 0
        || rc_check_resources(folder, why, sizeof why) != 0) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: unusable fmuResourceLocation '%.1000s': %s",
                  fmuResourceLocation, why);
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
    I->logging_on = loggingOn ? 1 : 0;
    I->phase = PH_INSTANTIATED;
    if (rc_load_note[0]) rc_log(I, fmi2Warning, "%s", rc_load_note);
    I->in = rc_pool_take(folder);
    if (I->in != NULL) {
        I->in->cb.componentEnvironment = I;
    } else {
        rc_inner *in = calloc(1, sizeof *in);
        char uri[PATH_MAX + 16];
        snprintf(uri, sizeof uri, "file://%s", folder); /* the one form pythonfmu 0.7 reads right */
        if (in == NULL || (in->resources = strdup(folder)) == NULL) {
            free(in);
            rc_free_inst(I);
            return NULL;
        }
        in->cb.logger = rc_inner_logger;
        in->cb.allocateMemory = calloc;
        in->cb.freeMemory = free;
        in->cb.stepFinished = NULL;
        in->cb.componentEnvironment = I;
        I->in = in;
        in->c = F.Instantiate(name, fmuType, fmuGUID, uri, &in->cb, visible, fmi2True);
        if (in->c == NULL) {
            rc_log(I, fmi2Error, "fmi2Instantiate: pythonfmu could not create the Python model (see the "
                   "message above)");
            free(in->resources);
            free(in); /* pythonfmu's logger may keep &in->cb: nothing logs after a failed instantiation */
            rc_free_inst(I);
            return NULL;
        }
    }
    rc_fetch_plan(I);
    rc_register_at_exit(); /* after the model's imports */
    return I;
}

void fmi2FreeInstance(fmi2Component c)
{
    rc_inst *I = (rc_inst *)c;
    if (I == NULL) return;
    /* after a fatal error pythonfmu's component holds dangling Python pointers: leak it rather
       than let its destructor release them a second time; after the interpreter was finalized at
       exit (a host freeing instances from its own exit handlers) nothing may call Python */
    if (I->phase != PH_DEAD && !rc_exiting) rc_pool_give(I->in);
    rc_free_inst(I);
    rc_register_at_exit();
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    ENTER("fmi2SetDebugLogging", FN_SET_DEBUG_LOGGING);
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
    ENTER(fn, FN_SETUP_EXPERIMENT);
    fmi2Status s = F.SetupExperiment(I->in->c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    fmi2Status p = rc_python_status(I, fn);
    if (I->phase == PH_DEAD) return fmi2Fatal;
    if (p == fmi2Discard) p = fmi2Error; /* discard is defined for fmi2DoStep only */
    return rc_done(I, fn, p > s ? p : s);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    static const char fn[] = "fmi2EnterInitializationMode";
    ENTER(fn, FN_ENTER_INIT);
    fmi2Status s = F.EnterInitializationMode(I->in->c);
    if (s <= fmi2Warning) I->phase = PH_INIT;
    return rc_done(I, fn, s);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    static const char fn[] = "fmi2ExitInitializationMode";
    ENTER(fn, FN_EXIT_INIT);
    fmi2Status s = F.ExitInitializationMode(I->in->c);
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
    ENTER(fn, FN_TERMINATE);
    rc_pull(I);
    fmi2Status s = F.Terminate(I->in->c);
    if (s <= fmi2Warning) I->phase = PH_TERMINATED;
    rc_register_at_exit();
    return rc_done(I, fn, s);
}

fmi2Status fmi2Reset(fmi2Component c)
{
    static const char fn[] = "fmi2Reset";
    ENTER(fn, FN_RESET);
    I->plan = NULL; /* pythonfmu makes a new Python object: the old plan is gone with it */
    fmi2Status s = F.Reset(I->in->c);
    if (s <= fmi2Warning) {
        I->phase = PH_INSTANTIATED;
        rc_fetch_plan(I);
    }
    return rc_done(I, fn, s);
}

/* -- values ------------------------------------------------------------------ */

/* hot path of the getters: every reference a native input or output of the right type */
static int rc_get_native(const rc_inst *I, const fmi2ValueReference vr[], size_t nvr, unsigned char type,
                         double *tmp)
{
    const rc_plan *p = rc_hot(I);
    if (p == NULL) return 0;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (rc_var_type[v] != type) return 0;
        if (I->slot_out[v]) tmp[i] = p->out[I->slot_out[v] - 1];
        else if (I->slot_in[v]) tmp[i] = p->in[I->slot_in[v] - 1];
        else return 0;
    }
    return 1;
}

#define RC_MAX_NATIVE_GET 64

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    static const char fn[] = "fmi2GetReal";
    ENTER(fn, FN_GET);
    if (!rc_check_get(I, fn, vr, nvr, 'R')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    if (rc_get_native(I, vr, nvr, 'R', value)) return fmi2OK;
    rc_pull(I);
    fmi2Status s = F.GetReal(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    static const char fn[] = "fmi2GetInteger";
    ENTER(fn, FN_GET);
    if (!rc_check_get(I, fn, vr, nvr, 'I')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    double tmp[RC_MAX_NATIVE_GET];
    if (nvr <= RC_MAX_NATIVE_GET && rc_get_native(I, vr, nvr, 'I', tmp)) {
        for (size_t i = 0; i < nvr; i++) value[i] = (fmi2Integer)tmp[i];
        return fmi2OK;
    }
    rc_pull(I);
    fmi2Status s = F.GetInteger(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    static const char fn[] = "fmi2GetBoolean";
    ENTER(fn, FN_GET);
    if (!rc_check_get(I, fn, vr, nvr, 'B')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    double tmp[RC_MAX_NATIVE_GET];
    if (nvr <= RC_MAX_NATIVE_GET && rc_get_native(I, vr, nvr, 'B', tmp)) {
        for (size_t i = 0; i < nvr; i++) value[i] = tmp[i] != 0.0 ? fmi2True : fmi2False;
        return fmi2OK;
    }
    rc_pull(I);
    fmi2Status s = F.GetBoolean(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    static const char fn[] = "fmi2GetString";
    ENTER(fn, FN_GET);
    if (!rc_check_get(I, fn, vr, nvr, 'S')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    rc_pull(I);
    fmi2Status s = F.GetString(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

/* hot path of the setters: every reference a native input of the type, every value in its range.
   Returns 1 when done natively. */
static int rc_set_native(rc_inst *I, const fmi2ValueReference vr[], size_t nvr, unsigned char type,
                         const fmi2Real *x, const fmi2Integer *k)
{
    rc_plan *p = rc_hot(I);
    if (p == NULL) return 0;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (!I->slot_in[v] || rc_var_type[v] != type || !rc_in_range(v, x ? x[i] : (double)k[i])) return 0;
    }
    for (size_t i = 0; i < nvr; i++) p->in[I->slot_in[vr[i]] - 1] = x ? x[i] : (double)k[i];
    p->dirty = 1;
    if (p->update != NULL && p->update(p->ctx) != 0) return 0; /* Python redoes it and says why */
    return 1;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    static const char fn[] = "fmi2SetReal";
    ENTER(fn, FN_SET);
    if (!rc_check_set(I, fn, vr, nvr, 'R')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    if (rc_set_native(I, vr, nvr, 'R', value, NULL)) return fmi2OK;
    rc_pull(I);
    fmi2Status s = F.SetReal(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    static const char fn[] = "fmi2SetInteger";
    ENTER(fn, FN_SET);
    if (!rc_check_set(I, fn, vr, nvr, 'I')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    if (rc_set_native(I, vr, nvr, 'I', NULL, value)) return fmi2OK;
    rc_pull(I);
    fmi2Status s = F.SetInteger(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    static const char fn[] = "fmi2SetBoolean";
    ENTER(fn, FN_SET);
    if (!rc_check_set(I, fn, vr, nvr, 'B')) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    if (value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    rc_pull(I);
    fmi2Status s = F.SetBoolean(I->in->c, vr, nvr, value);
    return s == fmi2OK ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    static const char fn[] = "fmi2SetString";
    ENTER(fn, FN_SET);
    if (!rc_check_set(I, fn, vr, nvr, 'S')) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (value == NULL || value[i] == NULL) {
            rc_log(I, fmi2Error, "%s: NULL string for %s", fn, rc_var_name[vr[i]]);
            rc_to_error(I);
            return fmi2Error;
        }
        if (!rc_valid_utf8((const unsigned char *)value[i])) {
            rc_log(I, fmi2Error, "%s: the value of %s is not valid UTF-8", fn, rc_var_name[vr[i]]);
            rc_to_error(I);
            return fmi2Error;
        }
    }
    if (nvr == 0) return fmi2OK;
    rc_pull(I);
    return rc_done(I, fn, F.SetString(I->in->c, vr, nvr, value));
}

/* -- stepping ----------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    static const char fn[] = "fmi2DoStep";
    ENTER(fn, FN_DO_STEP);
    const double t = currentCommunicationPoint, h = communicationStepSize;
    if (!(h > 0.0) || !isfinite(h)) {
        rc_log(I, fmi2Error, "%s: communicationStepSize = %g s must be positive and finite", fn, h);
        rc_to_error(I);
        return fmi2Error;
    }
    rc_plan *p = rc_hot(I);
    if (p != NULL && isfinite(t) && t + h != t) {
        const int rc = p->step(p->ctx, t, h);
        if (rc == 0 || rc == 1) {
            p->t = t + h;
            p->dirty = 1;
            if (rc == 1 && p->message != NULL && rc_wants(I, "logEvents"))
                rc_emit_to(&I->host, I->name, fmi2OK, "logEvents", p->message(p->ctx));
            return fmi2OK;
        }
        /* not done (error, discard, time mismatch): Python does the step again and reports it */
    }
    rc_pull(I);
    fmi2Status s = F.DoStep(I->in->c, t, h, noSetFMUStatePriorToCurrentPoint);
    if (s == fmi2OK) return s;
    if (s == fmi2Discard) {
        fmi2Status ps = rc_python_status(I, fn);
        if (I->phase == PH_DEAD) return fmi2Fatal;
        if (ps == fmi2Error) return rc_done(I, fn, ps);
        I->phase = PH_STEP_FAILED; /* the step was not done (also when the model said "warning") */
        return fmi2Discard;
    }
    return rc_done(I, fn, s);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    ENTER("fmi2CancelStep", FN_CANCEL_STEP);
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
        rc_pull(I);                                                                       \
        return F.Get##Name(I->in->c, s, value);                                           \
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
    ENTER(fn, FN_STATE);
    if (FMUstate == NULL) {
        rc_log(I, fmi2Error, "%s: FMUstate is NULL", fn);
        rc_to_error(I);
        return fmi2Error;
    }
    rc_pull(I);
    rc_state *st = (rc_state *)*FMUstate;
    if (st != NULL && st->magic == RC_STATE_MAGIC) { /* overwrite a state given back by the master */
        if (st->inner != NULL) {
            fmi2Status s = F.FreeFMUstate(I->in->c, &st->inner);
            if (s > fmi2Warning) return rc_done(I, fn, s);
        }
    } else {
        st = calloc(1, sizeof *st);
        if (st == NULL) return fmi2Error;
        st->magic = RC_STATE_MAGIC;
        *FMUstate = st;
    }
    st->inner = NULL;
    fmi2Status s = F.GetFMUstate(I->in->c, &st->inner);
    st->phase = I->phase;
    return s <= fmi2Warning ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    static const char fn[] = "fmi2SetFMUstate";
    ENTER(fn, FN_STATE);
    rc_state *st = rc_as_state(I, fn, FMUstate);
    if (st == NULL) return fmi2Error;
    rc_pull(I);
    fmi2Status s = F.SetFMUstate(I->in->c, st->inner);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    fmi2Status p = rc_python_status(I, fn);
    if (I->phase == PH_DEAD) return fmi2Fatal;
    if (p >= fmi2Error) return fmi2Error; /* refused: the model left the instance as it was */
    if (p > s) s = p;
    I->phase = st->phase;
    return s;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2FreeFMUstate";
    ENTER(fn, FN_STATE);
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    rc_state *st = rc_as_state(I, fn, *FMUstate);
    if (st == NULL) return fmi2Error;
    fmi2Status s = fmi2OK;
    if (st->inner != NULL) s = F.FreeFMUstate(I->in->c, &st->inner);
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    return s <= fmi2Warning ? s : rc_done(I, fn, s);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    static const char fn[] = "fmi2SerializedFMUstateSize";
    ENTER(fn, FN_STATE);
    rc_state *st = rc_as_state(I, fn, FMUstate);
    if (st == NULL || size == NULL) return fmi2Error;
    size_t n = 0;
    fmi2Status s = F.SerializedFMUstateSize(I->in->c, st->inner, &n);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    *size = n + RC_SER_HEADER;
    return s;
}

static void rc_put_u64(fmi2Byte *p, uint64_t v)
{
    for (int i = 0; i < 8; i++) p[i] = (fmi2Byte)(v >> (8 * i));
}

static uint64_t rc_get_u64(const fmi2Byte *p)
{
    uint64_t v = 0;
    for (int i = 0; i < 8; i++) v |= (uint64_t)(unsigned char)p[i] << (8 * i);
    return v;
}

/* checksum of a serialized state: its phase and length fields, then the payload */
static uint64_t rc_state_sum(const fmi2Byte *bytes, size_t payload)
{
    uint64_t h = rc_fnv1a(RC_FNV_START, (const unsigned char *)bytes + 4, 12);
    return rc_fnv1a(h, (const unsigned char *)bytes + RC_SER_HEADER, payload);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    static const char fn[] = "fmi2SerializeFMUstate";
    ENTER(fn, FN_STATE);
    rc_state *st = rc_as_state(I, fn, FMUstate);
    if (st == NULL || serializedState == NULL) return fmi2Error;
    size_t n = 0;
    fmi2Status s = F.SerializedFMUstateSize(I->in->c, st->inner, &n);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    if (size < n + RC_SER_HEADER) {
        rc_log(I, fmi2Error, "%s: buffer of %zu bytes is too small, %zu needed", fn, size, n + RC_SER_HEADER);
        rc_to_error(I);
        return fmi2Error;
    }
    memcpy(serializedState, "RCS2", 4);
    serializedState[4] = (fmi2Byte)st->phase;
    serializedState[5] = serializedState[6] = serializedState[7] = 0;
    rc_put_u64(serializedState + 8, (uint64_t)n);
    s = F.SerializeFMUstate(I->in->c, st->inner, serializedState + RC_SER_HEADER, n);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    rc_put_u64(serializedState + 16, rc_state_sum(serializedState, n));
    return s;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2DeSerializeFMUstate";
    ENTER(fn, FN_STATE);
    const char *why = NULL;
    if (serializedState == NULL || FMUstate == NULL) why = "serializedState or FMUstate is NULL";
    else if (size < RC_SER_HEADER || memcmp(serializedState, "RCS", 3) != 0) why = "no state header";
    else if (serializedState[3] != '2') why = "written by another version of this FMU's format";
    else if ((unsigned char)serializedState[4] >= PH_DEAD || serializedState[5] || serializedState[6]
             || serializedState[7])
        why = "the header is damaged";
    else if (rc_get_u64(serializedState + 8) != (uint64_t)(size - RC_SER_HEADER))
        why = "its length does not match (truncated or extended)";
    else if (rc_get_u64(serializedState + 16) != rc_state_sum(serializedState, size - RC_SER_HEADER))
        why = "checksum mismatch: the bytes were changed";
    if (why != NULL) {
        rc_log(I, fmi2Error, "%s: the %zu bytes are not an intact serialized state of this FMU (%s); nothing "
               "was changed", fn, serializedState ? size : (size_t)0, why);
        return fmi2Error;
    }
    rc_state *st = calloc(1, sizeof *st);
    if (st == NULL) return fmi2Error;
    st->magic = RC_STATE_MAGIC;
    st->phase = (unsigned char)serializedState[4];
    fmi2Status s = F.DeSerializeFMUstate(I->in->c, serializedState + RC_SER_HEADER, size - RC_SER_HEADER,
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
    ENTER(fn, FN_STATE);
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
