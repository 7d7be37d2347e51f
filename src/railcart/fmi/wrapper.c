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

#define RC_INST rc_inst
#define RC_STATE_MAGIC 0x52437374u /* "RCst": an FMU state of a pythonfmu build (rc_state) */
#include "fmi2_common.c"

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

#include "pythonfmu_load.c"

/* ------------------------------------------------------------------------- */
/* instances                                                                  */

typedef struct {
    RC_BASE_FIELDS
    rc_inner *in;
    rc_plan *plan;               /* the slave's plan (NULL: not known yet / none) */
    unsigned char slot_in[RC_NVR];  /* 1 + index in plan->in, 0: not a native input */
    unsigned char slot_out[RC_NVR]; /* 1 + index in plan->out, 0: not a native output */
} rc_inst;

typedef struct {
    RC_STATE_FIELDS
    fmi2FMUstate inner;
} rc_state;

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

#include "pythonfmu_location.c"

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
/* FMI 2.0 functions                                                          */

static void rc_free_inst(rc_inst *I)
{
    if (I == NULL) return;
    rc_base_free(I);
    free(I);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (functions == NULL) return NULL;
    const char *name = instanceName ? instanceName : "";
    if (rc_instantiate_refused(functions, name, fmuType, fmuGUID)) return NULL;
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

#define RC_MAX_NATIVE_GET 64

/* hot path of the getters: every reference a native input or output of the type; 1 when done */
static int rc_get_native(const rc_inst *I, const fmi2ValueReference vr[], size_t nvr, unsigned char type,
                         void *value)
{
    const rc_plan *p = rc_hot(I);
    double tmp[RC_MAX_NATIVE_GET];
    double *x = type == 'R' ? (double *)value : tmp;
    if (p == NULL || (type != 'R' && nvr > RC_MAX_NATIVE_GET)) return 0;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (rc_var_type[v] != type) return 0;
        if (I->slot_out[v]) x[i] = p->out[I->slot_out[v] - 1];
        else if (I->slot_in[v]) x[i] = p->in[I->slot_in[v] - 1];
        else return 0;
    }
    for (size_t i = 0; i < nvr && type != 'R'; i++) {
        if (type == 'I') ((fmi2Integer *)value)[i] = (fmi2Integer)tmp[i];
        else ((fmi2Boolean *)value)[i] = tmp[i] != 0.0 ? fmi2True : fmi2False;
    }
    return 1;
}

/* hot path of the setters: every reference a native input of the type, every value in its range.
   Returns 1 when done natively. */
static int rc_set_native(rc_inst *I, const fmi2ValueReference vr[], size_t nvr, unsigned char type,
                         const void *value)
{
    rc_plan *p = rc_hot(I);
    if (p == NULL || (type != 'R' && type != 'I')) return 0;
    const fmi2Real *x = type == 'R' ? value : NULL;
    const fmi2Integer *k = type == 'I' ? value : NULL;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (!I->slot_in[v] || rc_var_type[v] != type || !rc_in_range(v, x ? x[i] : (double)k[i])) return 0;
    }
    for (size_t i = 0; i < nvr; i++) p->in[I->slot_in[vr[i]] - 1] = x ? x[i] : (double)k[i];
    p->dirty = 1;
    if (p->update != NULL && p->update(p->ctx) != 0) return 0; /* Python redoes it and says why */
    return 1;
}

/* fmi2Get* or fmi2Set* after the checks (see fmi2_common.c): natively when the hot path serves it, else
   pythonfmu's */
static fmi2Status rc_values(void *inst, const char *fn, int which, unsigned char type, const fmi2ValueReference vr[],
                            size_t nvr, void *out, const void *in)
{
    rc_inst *I = inst;
    if (nvr == 0) return fmi2OK;
    if (which == FN_GET ? rc_get_native(I, vr, nvr, type, out) : rc_set_native(I, vr, nvr, type, in)) return fmi2OK;
    rc_pull(I);
    const fmi2Component p = I->in->c;
    fmi2Status s;
    if (which == FN_GET)
        s = type == 'R' ? F.GetReal(p, vr, nvr, out) : type == 'I' ? F.GetInteger(p, vr, nvr, out)
          : type == 'B' ? F.GetBoolean(p, vr, nvr, out) : F.GetString(p, vr, nvr, out);
    else
        s = type == 'R' ? F.SetReal(p, vr, nvr, in) : type == 'I' ? F.SetInteger(p, vr, nvr, in)
          : type == 'B' ? F.SetBoolean(p, vr, nvr, in) : F.SetString(p, vr, nvr, in);
    return rc_done(I, fn, s);
}

/* -- stepping ----------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    static const char fn[] = "fmi2DoStep";
    ENTER(fn, FN_DO_STEP);
    const double t = currentCommunicationPoint, h = communicationStepSize;
    if (!rc_step_size_ok(I, h)) return fmi2Error;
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

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2GetFMUstate";
    ENTER(fn, FN_STATE);
    int reused = 0;
    rc_state *st = rc_state_target(I, FMUstate, sizeof *st, &reused);
    if (st == NULL) return fmi2Error;
    rc_pull(I);
    if (reused && st->inner != NULL) { /* overwrite a state given back by the master */
        fmi2Status s = F.FreeFMUstate(I->in->c, &st->inner);
        if (s > fmi2Warning) return rc_done(I, fn, s);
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
    rc_state *st = rc_state_of(I, fn, FMUstate);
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

/* fmi2FreeFMUstate's part: pythonfmu's state */
static fmi2Status rc_state_forget(void *inst, void *state)
{
    rc_inst *I = inst;
    rc_state *st = state;
    fmi2Status s = st->inner != NULL ? F.FreeFMUstate(I->in->c, &st->inner) : fmi2OK;
    return s <= fmi2Warning ? s : rc_done(I, "fmi2FreeFMUstate", s);
}

/* The state and in *n the size of its inner (pythonfmu's) serialized state; NULL (with the call's status in *s)
   if it is not one of this FMU's, out is NULL or pythonfmu failed. */
static rc_state *rc_serial_size(rc_inst *I, const char *fn, fmi2FMUstate FMUstate, const void *out, size_t *n,
                                fmi2Status *s)
{
    rc_state *st = rc_state_of(I, fn, FMUstate);
    *s = fmi2Error;
    if (st == NULL || out == NULL) return NULL;
    *s = F.SerializedFMUstateSize(I->in->c, st->inner, n);
    if (*s <= fmi2Warning) return st;
    *s = rc_done(I, fn, *s);
    return NULL;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    ENTER("fmi2SerializedFMUstateSize", FN_STATE);
    size_t n = 0;
    fmi2Status s;
    if (rc_serial_size(I, "fmi2SerializedFMUstateSize", FMUstate, size, &n, &s) == NULL) return s;
    *size = n + RC_SER_HEADER;
    return s;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    static const char fn[] = "fmi2SerializeFMUstate";
    ENTER(fn, FN_STATE);
    size_t n = 0;
    fmi2Status s;
    rc_state *st = rc_serial_size(I, fn, FMUstate, serializedState, &n, &s);
    if (st == NULL) return s;
    if (!rc_serial_fits(I, size, n)) return fmi2Error;
    s = F.SerializeFMUstate(I->in->c, st->inner, serializedState + RC_SER_HEADER, n);
    if (s > fmi2Warning) return rc_done(I, fn, s);
    rc_serial_frame(serializedState, st->phase, n);
    return s;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    static const char fn[] = "fmi2DeSerializeFMUstate";
    ENTER(fn, FN_STATE);
    const char *why = rc_serial_problem(serializedState, size, FMUstate);
    if (why != NULL) return rc_serial_refused(I, serializedState, size, why);
    rc_state *st = rc_state_new(sizeof *st, (unsigned char)serializedState[4]);
    if (st == NULL) return fmi2Error;
    fmi2Status s = F.DeSerializeFMUstate(I->in->c, serializedState + RC_SER_HEADER, size - RC_SER_HEADER,
                                         &st->inner);
    if (s > fmi2Warning) {
        free(st);
        return rc_done(I, fn, s);
    }
    *FMUstate = st;
    return s;
}

#include "fmi2_unsupported.c"
