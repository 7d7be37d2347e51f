/*
 * The FMI 2.0 co-simulation adapter of railcart's standalone FMUs: no Python, no numpy, no
 * file outside the FMU, nothing but the C runtime and libm.
 *
 * One translation unit per model: built by railcart.fmi.standalone with
 *   -DRC_CONFIG_HEADER="config.h"   generated: model identifier, GUID, the variable table of
 *                                   fmi2_common.c, start values, declared ranges as Python
 *                                   prints them (the Python slave's messages)
 *   -DRC_MODEL_SOURCE="model.c"     fmu_src/<Model>/model.c: the model's physics calls (hooks
 *                                   below), which includes the model's C core from physics/
 * What lives here is what railcart.runtime.slave.Slave does for every model, with its messages:
 * values by value reference, fmi2SetupExperiment's checks, the inputs checked at
 * fmi2ExitInitializationMode and before each fmi2DoStep, the step's bookkeeping, and the FMU
 * state (get, set, free, serialize) with restored values checked before anything changes.
 * The state machine, logging, reference checks and the serialized frame are fmi2_common.c's,
 * shared with the pythonfmu envelope (wrapper.c).
 *
 * The model hooks (static functions of RC_MODEL_SOURCE):
 *   model_setup(I, M)            exitInitializationMode / a restored state with other parameters:
 *                                check everything (log each problem, return their number) and
 *                                build; on success the outputs are in I->v
 *   model_step(I, M, t, h)       advance; fmi2OK (outputs written), fmi2Discard or fmi2Error
 *                                (logged by the model)
 *   model_changed(I, M)          after an input was set (direct feedthrough; may be empty)
 *   model_preview(I, M)          before fmi2GetReal of outputs outside step mode (may be empty)
 *   model_free(M)                release what setup built (the struct rc_model itself is the
 *                                adapter's: calloc'ed, zero before the first setup)
 *   MODEL_STATE_LEN, model_save(M, buf), model_check(I, M, buf, why, n), model_load(I, M, buf)
 *                                the model's part of an FMU state, as doubles
 */
#ifndef RC_CONFIG_HEADER
#error "build with -DRC_CONFIG_HEADER=\"...\" (see railcart.fmi.standalone)"
#endif
#ifndef RC_MODEL_SOURCE
#error "build with -DRC_MODEL_SOURCE=\"...\" (see railcart.fmi.standalone)"
#endif

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include RC_CONFIG_HEADER
#include "pyrepr.h"

typedef struct rc_sa rc_sa;
typedef struct rc_model rc_model; /* the model's own, defined by RC_MODEL_SOURCE */
#define RC_INST rc_sa
#define RC_STATE_MAGIC 0x52437361u /* "RCsa": an FMU state of a standalone FMU (rc_sa_state) */
#include "fmi2_common.c"

#define RC_STATUS_VR 0u     /* the hidden Integer _status: the status of the last call */
#define RC_SA_FORMAT 1u

struct rc_sa {
    RC_BASE_FIELDS
    double v[RC_NVR];         /* Real, Integer and Boolean values by value reference */
    char *s[RC_NVR];          /* String values (owned) */
    int status;               /* of the last call, as the slave's _status */
    int initialized;
    int tolerance_defined;
    double tolerance, start_time, time;
    double setup_v[RC_NVR];   /* the parameters the model was set up with */
    char *setup_s[RC_NVR];
    char *collect;            /* non-NULL: rc_say appends messages here ("; " between) */
    size_t collect_n;
    rc_model *m;              /* model_new's */
};

static const char *rc_category_of(fmi2Status s)
{
    switch (s) {
    case fmi2OK: return "logAll";
    case fmi2Warning: return "logStatusWarning";
    case fmi2Discard: return "logStatusDiscard";
    default: return "logStatusError";
    }
}

/* A message of the model to the host: as Slave._log (status >= warning always, else when the
   category was switched on). Raises the status of the call. */
static void rc_say(rc_sa *I, fmi2Status s, const char *category, const char *fmt, ...)
{
    if ((int)s > I->status) I->status = (int)s;
    if (category == NULL) category = rc_category_of(s);
    char buf[8192];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (I->collect != NULL) {
        if (s >= fmi2Error) {
            size_t used = strlen(I->collect);
            snprintf(I->collect + used, I->collect_n - used, "%s%s", used ? "; " : "", buf);
        }
        return;
    }
    if (s < fmi2Warning && !rc_wants(I, category)) return;
    rc_emit_to(&I->host, I->name, s, category, buf);
}

static void rc_say_lines(rc_sa *I, fmi2Status s, const char *text)
{
    const char *p = text;
    while (p && *p) {
        const char *e = strchr(p, '\n');
        size_t n = e ? (size_t)(e - p) : strlen(p);
        if (n) rc_say(I, s, NULL, "%.*s", (int)n, p);
        p = e ? e + 1 : NULL;
    }
}

/* A message of the model to the host (see above); the model's hooks (see the top) */
#include RC_MODEL_SOURCE

typedef struct {
    RC_STATE_FIELDS
    int status, initialized, tolerance_defined;
    double tolerance, start_time, time;
    double v[RC_NVR], setup_v[RC_NVR];
    char *s[RC_NVR], *setup_s[RC_NVR];
    double model[MODEL_STATE_LEN > 0 ? MODEL_STATE_LEN : 1];
} rc_sa_state;

static char *rc_strdup(const char *s)
{
    size_t n = strlen(s) + 1;
    char *o = malloc(n);
    if (o) memcpy(o, s, n);
    return o;
}

static void rc_free_strings(char **s)
{
    for (unsigned k = 0; k < RC_NVR; k++) {
        free(s[k]);
        s[k] = NULL;
    }
}

static int rc_copy_strings(char **dst, char *const *src)
{
    for (unsigned k = 0; k < RC_NVR; k++) {
        dst[k] = NULL;
        if (src[k] != NULL && (dst[k] = rc_strdup(src[k])) == NULL) {
            rc_free_strings(dst);
            return -1;
        }
    }
    return 0;
}

/* the values of a new instance (also after fmi2Reset) */
static int rc_start_values(rc_sa *I)
{
    memcpy(I->v, rc_var_start, sizeof I->v);
    rc_free_strings(I->s);
    for (unsigned k = 0; k < RC_NVR; k++)
        if (rc_var_type[k] == 'S' && (I->s[k] = rc_strdup(rc_var_start_s[k] ? rc_var_start_s[k] : "")) == NULL)
            return -1;
    I->status = fmi2OK;
    I->initialized = 0;
    I->tolerance_defined = 0;
    I->tolerance = 0.0;
    I->start_time = I->time = 0.0;
    return 0;
}

static void rc_free_sa(rc_sa *I)
{
    if (I == NULL) return;
    if (I->m != NULL) {
        model_free(I->m);
        free(I->m);
    }
    rc_free_strings(I->s);
    rc_free_strings(I->setup_s);
    rc_base_free(I);
    free(I);
}

/* Var.range_problem: what NAME = repr(x)[ UNIT] ... (NULL-safe buffer); 1 if a problem */
static int rc_range_problem(unsigned vr, double x, const char *what, char *out, size_t n)
{
    char a[RC_REPR_LEN];
    const char *unit = rc_var_unit[vr];
    if (!isfinite(x)) {
        /* f"{what} {name} = {x!r} {unit or ''} is not finite".replace("  ", " ") */
        snprintf(out, n, "%s %s = %s %s%sis not finite", what, rc_var_name[vr], rc_r(x, a), unit,
                 unit[0] ? " " : "");
        return 1;
    }
    const char *sp = unit[0] ? " " : "";
    if (x < rc_var_min[vr]) {
        snprintf(out, n, "%s %s = %s%s%s is below its minimum %s%s%s", what, rc_var_name[vr], rc_r(x, a), sp,
                 unit, rc_var_min_text[vr], sp, unit);
        return 1;
    }
    if (x > rc_var_max[vr]) {
        snprintf(out, n, "%s %s = %s%s%s is above its maximum %s%s%s", what, rc_var_name[vr], rc_r(x, a), sp,
                 unit, rc_var_max_text[vr], sp, unit);
        return 1;
    }
    return 0;
}


/* ------------------------------------------------------------------------- */
/* FMI 2.0 functions                                                          */

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation, (void)visible; /* the FMU reads no file: any location will do */
    if (functions == NULL) return NULL;
    const char *name = instanceName ? instanceName : "";
    if (rc_instantiate_refused(functions, name, fmuType, fmuGUID)) return NULL;
    rc_sa *I = calloc(1, sizeof *I);
    if (I == NULL) return NULL;
    I->name = rc_strdup(name);
    I->host = *functions;
    I->logging_on = loggingOn ? 1 : 0;
    I->phase = PH_INSTANTIATED;
    I->m = calloc(1, sizeof *I->m);
    if (I->name == NULL || I->m == NULL || rc_start_values(I) != 0) {
        rc_free_sa(I);
        return NULL;
    }
    return I;
}

void fmi2FreeInstance(fmi2Component c) { rc_free_sa((rc_sa *)c); }

/* the end of a call: the status the model reported; fmi2Error puts the instance in error state */
static fmi2Status rc_end(rc_sa *I)
{
    if (I->status >= fmi2Error) {
        rc_to_error(I);
        return fmi2Error;
    }
    return I->status == fmi2Warning ? fmi2Warning : fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)stopTimeDefined, (void)stopTime;
    ENTER("fmi2SetupExperiment", FN_SETUP_EXPERIMENT);
    I->status = fmi2OK;
    char a[RC_REPR_LEN];
    if (toleranceDefined && !(isfinite(tolerance) && 0 < tolerance && tolerance < 1)) {
        rc_say(I, fmi2Error, NULL, "fmi2SetupExperiment: tolerance = %s must lie in (0, 1)", rc_r(tolerance, a));
    } else if (!isfinite(startTime)) {
        rc_say(I, fmi2Error, NULL, "fmi2SetupExperiment: start time = %s is not finite", rc_r(startTime, a));
    } else {
        I->tolerance_defined = toleranceDefined ? 1 : 0;
        I->tolerance = toleranceDefined ? tolerance : 0.0;
        I->start_time = I->time = startTime;
    }
    return rc_end(I);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ENTER("fmi2EnterInitializationMode", FN_ENTER_INIT);
    I->phase = PH_INIT;
    return fmi2OK;
}

/* every input that is not finite or outside its declared range (Slave.input_problems) */
static int rc_input_problems(rc_sa *I)
{
    int count = 0;
    char msg[1024];
    for (unsigned k = 0; k < RC_N_INPUTS; k++) {
        const unsigned vr = rc_inputs[k];
        if (rc_var_type[vr] != 'R' && rc_var_type[vr] != 'I') continue;
        if (rc_range_problem(vr, I->v[vr], "input", msg, sizeof msg)) {
            rc_say(I, fmi2Error, NULL, "%s", msg);
            count++;
        }
    }
    return count;
}

static void rc_keep_setup(rc_sa *I)
{
    memcpy(I->setup_v, I->v, sizeof I->v);
    rc_free_strings(I->setup_s);
    rc_copy_strings(I->setup_s, I->s);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    ENTER("fmi2ExitInitializationMode", FN_EXIT_INIT);
    I->status = fmi2OK;
    if (rc_input_problems(I) == 0 && model_setup(I, I->m) == 0) {
        I->initialized = 1;
        rc_keep_setup(I);
        I->phase = PH_STEP;
    }
    return rc_end(I);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ENTER("fmi2Terminate", FN_TERMINATE);
    I->phase = PH_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    ENTER("fmi2Reset", FN_RESET);
    model_free(I->m);
    memset(I->m, 0, sizeof *I->m);
    rc_free_strings(I->setup_s);
    if (rc_start_values(I) != 0) {
        rc_log(I, fmi2Error, "fmi2Reset: out of memory");
        rc_to_error(I);
        return fmi2Error;
    }
    I->phase = PH_INSTANTIATED;
    return fmi2OK;
}

/* -- values ------------------------------------------------------------------ */

/* fmi2Get* of the type ('R', 'I', 'B', 'S'): the values by value reference (_status: the last call's) */
static void rc_get(rc_sa *I, unsigned char type, const fmi2ValueReference vr[], size_t nvr, void *value)
{
    if (type == 'R' && !I->initialized) model_preview(I, I->m);
    for (size_t i = 0; i < nvr; i++) {
        const unsigned k = vr[i];
        if (type == 'R') ((fmi2Real *)value)[i] = I->v[k];
        else if (type == 'I') ((fmi2Integer *)value)[i] = k == RC_STATUS_VR ? I->status : (fmi2Integer)I->v[k];
        else if (type == 'B') ((fmi2Boolean *)value)[i] = I->v[k] != 0.0 ? fmi2True : fmi2False;
        else ((fmi2String *)value)[i] = I->s[k] ? I->s[k] : "";
    }
}

/* fmi2Set* of the type; then the model's direct feedthrough (in step mode) */
static fmi2Status rc_set(rc_sa *I, unsigned char type, const fmi2ValueReference vr[], size_t nvr, const void *value)
{
    for (size_t i = 0; i < nvr; i++) {
        const unsigned k = vr[i];
        if (type == 'R') I->v[k] = ((const fmi2Real *)value)[i];
        else if (type == 'I') I->v[k] = (double)((const fmi2Integer *)value)[i];
        else if (type == 'B') I->v[k] = ((const fmi2Boolean *)value)[i] ? 1.0 : 0.0;
        else {
            char *copy = rc_strdup(((const fmi2String *)value)[i]);
            if (copy == NULL) return fmi2Error;
            free(I->s[k]);
            I->s[k] = copy;
        }
    }
    I->status = fmi2OK;
    if (I->initialized) model_changed(I, I->m);
    return fmi2OK; /* a warning of the model is logged; the set itself succeeded (as the pythonfmu build) */
}

/* fmi2Get* or fmi2Set* after the checks (see fmi2_common.c) */
static fmi2Status rc_values(void *inst, const char *fn, int which, unsigned char type, const fmi2ValueReference vr[],
                            size_t nvr, void *out, const void *in)
{
    (void)fn;
    if (which == FN_SET) return rc_set(inst, type, vr, nvr, in);
    rc_get(inst, type, vr, nvr, out);
    return fmi2OK;
}

/* -- stepping ----------------------------------------------------------------- */

/* Slave.do_step's checks before the model steps; 0 if the step may go on */
static int rc_step_problem(rc_sa *I, double t, double h)
{
    char a[RC_REPR_LEN], b[RC_REPR_LEN], msg[4096];
    if (!isfinite(t)) {
        rc_say(I, fmi2Error, NULL, "fmi2DoStep: current time = %s s is not finite", rc_r(t, a));
        return 1;
    }
    if (t + h == t) {
        rc_say(I, fmi2Error, NULL, "fmi2DoStep: communication step size = %s s is below the time resolution at "
               "t = %s s (t + h == t in double precision)", rc_r(h, a), rc_r(t, b));
        return 1;
    }
    msg[0] = '\0';
    for (unsigned k = 0; k < RC_N_INPUTS; k++) {
        const unsigned vr = rc_inputs[k];
        if (rc_var_type[vr] != 'R' || isfinite(I->v[vr])) continue;
        size_t used = strlen(msg);
        snprintf(msg + used, sizeof msg - used, "%s%s = %s", used ? ", " : "", rc_var_name[vr], rc_r(I->v[vr], a));
    }
    if (msg[0]) {
        rc_say(I, fmi2Error, NULL, "fmi2DoStep: non-finite input: %s", msg);
        return 1;
    }
    for (unsigned k = 0; k < RC_N_INPUTS; k++) {
        const unsigned vr = rc_inputs[k];
        if (!(rc_var_type[vr] == 'R' || rc_var_type[vr] == 'I')) continue;
        if (isinf(rc_var_min[vr]) && isinf(rc_var_max[vr])) continue;
        if (rc_range_problem(vr, I->v[vr], "input", msg, sizeof msg)) {
            rc_say(I, fmi2Error, NULL, "fmi2DoStep: %s", msg);
            return 1;
        }
    }
    return 0;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    static const char fn[] = "fmi2DoStep";
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER(fn, FN_DO_STEP);
    const double t = currentCommunicationPoint, h = communicationStepSize;
    if (!rc_step_size_ok(I, h)) return fmi2Error;
    I->status = fmi2OK;
    if (rc_step_problem(I, t, h)) return rc_end(I);
    const fmi2Status s = model_step(I, I->m, t, h);
    if (s == fmi2OK || s == fmi2Warning) {
        I->time = t + h;
        return s;
    }
    if (s == fmi2Discard) {
        I->phase = PH_STEP_FAILED;
        return fmi2Discard;
    }
    rc_to_error(I);
    return fmi2Error;
}

/* -- status inquiries ----------------------------------------------------------- */

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    if (c == NULL || value == NULL) return fmi2Error;
    *value = fmi2OK; /* doStep never runs asynchronously */
    return fmi2Discard;
}

/* a status inquiry: fmi2Error without an instance or a place for the value, else fmi2OK if the FMU knows
   the answer (the caller writes it), fmi2Discard if not */
static fmi2Status rc_inquiry(fmi2Component c, const void *value, int known)
{
    if (c == NULL || value == NULL) return fmi2Error;
    return known ? fmi2OK : fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    const fmi2Status r = rc_inquiry(c, value, s == fmi2LastSuccessfulTime);
    if (r == fmi2OK) *value = ((rc_sa *)c)->time;
    return r;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s, (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    const fmi2Status r = rc_inquiry(c, value, s == fmi2Terminated);
    if (r == fmi2OK) *value = fmi2False;
    return r;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s, (void)value;
    return c == NULL ? fmi2Error : fmi2Discard;
}

#include "standalone_state.c"

#include "fmi2_unsupported.c"
