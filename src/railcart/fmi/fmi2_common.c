/* FMI 2.0 co-simulation plumbing shared by both FMU builds (one translation unit with each).
 *
 * Included by the pythonfmu envelope (railcart.fmi wrapper.c) and by the standalone FMU's
 * adapter (fmi/standalone.c) after their configuration header (RC_NVR and the variable
 * table rc_var_type, rc_var_set, rc_var_name, rc_var_kind), with RC_INST defined as the
 * includer's instance type, whose struct starts with RC_BASE_FIELDS, and RC_STATE_MAGIC as the
 * first member of its FMU-state type (RC_STATE_FIELDS). The includer defines rc_values (the
 * values of one type) and rc_state_forget (what a state holds), declared below:
 *  - the FMI 2.0 co-simulation state machine, one table of masks (rc_allowed), and rc_check;
 *  - logging: messages of the FMU itself, categories, '%' passed verbatim;
 *  - the checks of value references, types and the fmi2Set* rules, naming the variable;
 *  - fmi2GetTypesPlatform, fmi2GetVersion, fmi2SetDebugLogging, fmi2Get* and fmi2Set* (checked,
 *    then rc_values), fmi2FreeFMUstate and fmi2Instantiate's checks;
 *  - the checks of the FMU-state calls (handle, buffer) and the frame of a serialized state:
 *    "RCS2", phase, payload length, FNV-1a 64 checksum.
 * No Python, no allocation but the logger's copies and the categories.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef RC_INST
#error "define RC_INST (the instance type, starting with RC_BASE_FIELDS) before including fmi2_common.c"
#endif
#ifndef RC_STATE_MAGIC
#error "define RC_STATE_MAGIC (the first member of the FMU-state type) before including fmi2_common.c"
#endif

/* the first members of every instance type */
#define RC_BASE_FIELDS                                                                                \
    int phase;                                                                                        \
    fmi2CallbackFunctions host; /* copy of the host's callbacks */                                    \
    char *name;                                                                                       \
    int logging_on;                                                                                   \
    size_t ncat;                                                                                      \
    char **cat;

typedef struct {
    RC_BASE_FIELDS
} rc_base;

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

/* the first members of every FMU-state type: its build's magic number, the phase it was saved in */
#define RC_STATE_FIELDS \
    unsigned magic;     \
    int phase;

typedef struct {
    RC_STATE_FIELDS
} rc_state_head;
#define RC_SER_HEADER 24           /* "RCS2", phase, 3 x 0, payload length (u64 LE), FNV-1a 64 (LE) */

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

static int rc_wants(const void *inst, const char *category)
{
    const rc_base *I = (const rc_base *)inst;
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
static void rc_log(void *inst, fmi2Status s, const char *fmt, ...)
{
    rc_base *I = (rc_base *)inst;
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

static void rc_to_error(void *inst)
{
    rc_base *I = (rc_base *)inst;
    if (I->phase != PH_DEAD) I->phase = PH_ERROR;
}

static int rc_check(void *inst, const char *fn, int which)
{
    rc_base *I = (rc_base *)inst;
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
    RC_INST *I = (RC_INST *)c;                              \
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

static int rc_bad_vr(void *I, const char *fn, fmi2ValueReference v, unsigned char type)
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

/* 0 (logged, error state) if nvr references are asked for through a NULL array */
static int rc_vr_given(void *I, const char *fn, const fmi2ValueReference vr[], size_t nvr)
{
    if (nvr > 0 && vr == NULL) {
        rc_log(I, fmi2Error, "%s: vr is NULL", fn);
        rc_to_error(I);
        return 0;
    }
    return 1;
}

/* 0 (logged, error state) if nvr values are passed through a NULL array */
static int rc_values_given(void *I, const char *fn, size_t nvr, const void *value)
{
    if (nvr > 0 && value == NULL) {
        rc_log(I, fmi2Error, "%s: value is NULL", fn);
        rc_to_error(I);
        return 0;
    }
    return 1;
}

/* fmi2Get*'s checks: the references, of the type, and the array for the values */
static int rc_check_get(void *I, const char *fn, const fmi2ValueReference vr[], size_t nvr, unsigned char type,
                        const void *value)
{
    if (!rc_vr_given(I, fn, vr, nvr)) return 0;
    for (size_t i = 0; i < nvr; i++) {
        const fmi2ValueReference v = vr[i];
        if (v >= RC_NVR || rc_var_type[v] != type) return rc_bad_vr(I, fn, v, type);
    }
    return rc_values_given(I, fn, nvr, value);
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

/* fmi2SetString's values: none NULL, each valid UTF-8; else 0 (logged, error state) */
static int rc_check_strings(void *I, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                            const fmi2String value[])
{
    for (size_t i = 0; i < nvr; i++) {
        if (value == NULL || value[i] == NULL) {
            rc_log(I, fmi2Error, "%s: NULL string for %s", fn, rc_var_name[vr[i]]);
            rc_to_error(I);
            return 0;
        }
        if (!rc_valid_utf8((const unsigned char *)value[i])) {
            rc_log(I, fmi2Error, "%s: the value of %s is not valid UTF-8", fn, rc_var_name[vr[i]]);
            rc_to_error(I);
            return 0;
        }
    }
    return 1;
}

/* fmi2Set*'s checks: the references, of the type, settable now, and the values (strings: none NULL,
   each valid UTF-8) */
static int rc_check_set(void *inst, const char *fn, const fmi2ValueReference vr[], size_t nvr, unsigned char type,
                        const void *value)
{
    rc_base *I = (rc_base *)inst;
    const unsigned char mask = (unsigned char)B(I->phase); /* phase is one of SETTABLE here */
    if (!rc_vr_given(I, fn, vr, nvr)) return 0;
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
    return type == 'S' ? rc_check_strings(I, fn, vr, nvr, value) : rc_values_given(I, fn, nvr, value);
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

/* Write the frame of a serialized state whose payload (n bytes) is already at bytes + RC_SER_HEADER. */
static void rc_serial_frame(fmi2Byte *bytes, int phase, size_t n)
{
    memcpy(bytes, "RCS2", 4);
    bytes[4] = (fmi2Byte)phase;
    bytes[5] = bytes[6] = bytes[7] = 0;
    rc_put_u64(bytes + 8, (uint64_t)n);
    rc_put_u64(bytes + 16, rc_state_sum(bytes, n));
}

/* fmi2DeSerializeFMUstate's check: NULL if bytes are an intact frame (header, length, checksum) and there is
   a place for the state, else why not. */
static const char *rc_serial_problem(const fmi2Byte *bytes, size_t size, const fmi2FMUstate *FMUstate)
{
    if (bytes == NULL || FMUstate == NULL) return "serializedState or FMUstate is NULL";
    if (size < RC_SER_HEADER || memcmp(bytes, "RCS", 3) != 0) return "no state header";
    if (bytes[3] != '2') return "written by another version of this FMU's format";
    if ((unsigned char)bytes[4] >= PH_DEAD || bytes[5] || bytes[6] || bytes[7]) return "the header is damaged";
    if (rc_get_u64(bytes + 8) != (uint64_t)(size - RC_SER_HEADER))
        return "its length does not match (truncated or extended)";
    if (rc_get_u64(bytes + 16) != rc_state_sum(bytes, size - RC_SER_HEADER))
        return "checksum mismatch: the bytes were changed";
    return NULL;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

/* fmi2Instantiate's checks of the call: 1 if refused (logged through the host's callbacks) */
static int rc_instantiate_refused(const fmi2CallbackFunctions *functions, const char *name, fmi2Type fmuType,
                                  fmi2String fmuGUID)
{
    if (fmuType != fmi2CoSimulation) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: " RC_MODEL_IDENTIFIER
                  " supports co-simulation only (fmuType = %d)", (int)fmuType);
        return 1;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, RC_GUID) != 0) {
        rc_log_cb(functions, name, fmi2Error, "fmi2Instantiate: GUID '%.200s' does not match the FMU's '%s'",
                  fmuGUID ? fmuGUID : "(null)", RC_GUID);
        return 1;
    }
    return 0;
}

/* fmi2DoStep's check of the communication step size h (s): 1 if positive and finite, else 0 (logged, error
   state). */
static int rc_step_size_ok(void *I, double h)
{
    if (!(h > 0.0) || !isfinite(h)) {
        rc_log(I, fmi2Error, "fmi2DoStep: communicationStepSize = %g s must be positive and finite", h);
        rc_to_error(I);
        return 0;
    }
    return 1;
}

/* A new zeroed FMU state of size bytes (NULL: no memory). */
static void *rc_state_new(size_t size, int phase)
{
    rc_state_head *st = calloc(1, size);
    if (st == NULL) return NULL;
    st->magic = RC_STATE_MAGIC;
    st->phase = phase;
    return st;
}

/* FMUstate as one of this FMU's states, else NULL (logged, error state). */
static void *rc_state_of(void *I, const char *fn, fmi2FMUstate FMUstate)
{
    if (FMUstate == NULL || ((const rc_state_head *)FMUstate)->magic != RC_STATE_MAGIC) {
        rc_log(I, fmi2Error, "%s: not an FMU state of this FMU", fn);
        rc_to_error(I);
        return NULL;
    }
    return FMUstate;
}

/* fmi2GetFMUstate's target: the state the host gives back in *FMUstate to be overwritten (*reused = 1), else
   a new one of size bytes put there; NULL if FMUstate is NULL (logged, error state) or no memory. */
static void *rc_state_target(void *I, fmi2FMUstate *FMUstate, size_t size, int *reused)
{
    if (FMUstate == NULL) {
        rc_log(I, fmi2Error, "fmi2GetFMUstate: FMUstate is NULL");
        rc_to_error(I);
        return NULL;
    }
    *reused = *FMUstate != NULL && ((const rc_state_head *)*FMUstate)->magic == RC_STATE_MAGIC;
    if (*reused) return *FMUstate;
    void *st = rc_state_new(size, 0);
    if (st != NULL) *FMUstate = st;
    return st;
}

/* The includer's: what state holds is released (fmi2OK, or the status of the call) */
static fmi2Status rc_state_forget(void *inst, void *state);

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    rc_base *I = (rc_base *)c; /* ENTER's check */
    if (!rc_check(I, "fmi2FreeFMUstate", FN_STATE)) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    rc_state_head *st = rc_state_of(I, "fmi2FreeFMUstate", *FMUstate);
    if (st == NULL) return fmi2Error;
    const fmi2Status s = rc_state_forget(I, st);
    st->magic = 0;
    free(st);
    *FMUstate = NULL;
    return s;
}

/* fmi2SerializeFMUstate's check: 1 if size bytes hold the frame and n bytes of payload, else 0 (logged,
   error state). */
static int rc_serial_fits(void *I, size_t size, size_t n)
{
    if (size < n + RC_SER_HEADER) {
        rc_log(I, fmi2Error, "fmi2SerializeFMUstate: buffer of %zu bytes is too small, %zu needed", size,
               n + RC_SER_HEADER);
        rc_to_error(I);
        return 0;
    }
    return 1;
}

/* fmi2DeSerializeFMUstate's refusal (why: rc_serial_problem's or the payload's); nothing was changed. */
static fmi2Status rc_serial_refused(void *I, const fmi2Byte *bytes, size_t size, const char *why)
{
    rc_log(I, fmi2Error, "fmi2DeSerializeFMUstate: the %zu bytes are not an intact serialized state of this FMU "
           "(%s); nothing was changed", bytes ? size : (size_t)0, why);
    return fmi2Error;
}

/* The includer's fmi2Get* (which: FN_GET, into out) or fmi2Set* (FN_SET, from in) of a type ('R', 'I', 'B',
   'S'; fn: the FMI function's name), after the state machine's and rc_check_get's or rc_check_set's checks */
static fmi2Status rc_values(void *inst, const char *fn, int which, unsigned char type, const fmi2ValueReference vr[],
                            size_t nvr, void *out, const void *in);

#define RC_VALUES_FN(Dir, dir, Name, Ctype, type, which, out, in)                                        \
    fmi2Status fmi2##Dir##Name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, Ctype value[]) \
    {                                                                                                     \
        static const char fn[] = "fmi2" #Dir #Name;                                                       \
        rc_base *I = (rc_base *)c; /* ENTER's check */                                                    \
        if (!rc_check(I, fn, which) || !rc_check_##dir(I, fn, vr, nvr, type, value)) return fmi2Error;   \
        return rc_values(I, fn, which, type, vr, nvr, out, in);                                           \
    }
RC_VALUES_FN(Get, get, Real, fmi2Real, 'R', FN_GET, value, NULL)
RC_VALUES_FN(Get, get, Integer, fmi2Integer, 'I', FN_GET, value, NULL)
RC_VALUES_FN(Get, get, Boolean, fmi2Boolean, 'B', FN_GET, value, NULL)
RC_VALUES_FN(Get, get, String, fmi2String, 'S', FN_GET, value, NULL)
RC_VALUES_FN(Set, set, Real, const fmi2Real, 'R', FN_SET, NULL, value)
RC_VALUES_FN(Set, set, Integer, const fmi2Integer, 'I', FN_SET, NULL, value)
RC_VALUES_FN(Set, set, Boolean, const fmi2Boolean, 'B', FN_SET, NULL, value)
RC_VALUES_FN(Set, set, String, const fmi2String, 'S', FN_SET, NULL, value)

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    rc_base *I = (rc_base *)c; /* ENTER's check; the includer's instance type may be incomplete here */
    if (!rc_check(I, "fmi2SetDebugLogging", FN_SET_DEBUG_LOGGING)) return fmi2Error;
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

/* free what rc_base holds (not the instance) */
static void rc_base_free(void *inst)
{
    rc_base *I = (rc_base *)inst;
    for (size_t i = 0; i < I->ncat; i++) free(I->cat[i]);
    free(I->cat);
    free(I->name);
}
