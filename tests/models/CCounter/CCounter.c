/* CCounter: x integrates k u (readme.md beside this file). FMI 2.0 co-simulation, no Python. */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{8c4e0f6e-6f1d-4a8e-9d2a-ccc0a1e2b3f4}"
enum { VR_U, VR_X, VR_K, VR_N, VR_HOLD, VR_LABEL, VR_FAULT, N_VR };
enum { INSTANTIATED, INIT, STEP, TERMINATED };

typedef struct { /* the FMU state: plain data, the same layout on every 64-bit platform */
    double x, u, k, time;
    int32_t n, hold, fault, mode;
    char label[64];
} State;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    State s;
} Instance;

static void start_values(State *s)
{
    memset(s, 0, sizeof *s);
    s->k = 1.0;
    strcpy(s->label, "counter");
}

#define LOG_ERROR(c, ...) (c)->cb.logger((c)->cb.componentEnvironment, (c)->name, fmi2Error, "logStatusError", __VA_ARGS__)

static fmi2Status bad_vr(Instance *c, fmi2ValueReference vr, const char *type)
{
    LOG_ERROR(c, "no %s variable has value reference %u", type, (unsigned)vr);
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    (void)n, (void)cats;
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    (void)resources, (void)visible;
    if (cb == NULL || cb->logger == NULL || cb->allocateMemory == NULL || cb->freeMemory == NULL) return NULL;
    if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "CCounter: wrong GUID %s or type %d (expected %s, co-simulation)", guid ? guid : "(null)",
                   (int)type, GUID);
        return NULL;
    }
    Instance *c = cb->allocateMemory(1, sizeof(Instance));
    if (c == NULL) return NULL;
    c->cb = *cb;
    strncpy(c->name, name ? name : "", sizeof c->name - 1);
    c->logging = logging;
    start_values(&c->s);
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c != NULL) ((Instance *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop)
{
    (void)tol_defined, (void)tol, (void)stop_defined, (void)stop;
    ((Instance *)c)->s.time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    ((Instance *)c)->s.mode = INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *m = c;
    if (!isfinite(m->s.k)) {
        LOG_ERROR(m, "k = %g is not finite", m->s.k);
        return fmi2Error;
    }
    if (m->logging)
        m->cb.logger(m->cb.componentEnvironment, m->name, fmi2OK, "logAll", "CCounter %s: x = %.17g, k = %.17g",
                     m->s.label, m->s.x, m->s.k);
    m->s.mode = STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    ((Instance *)c)->s.mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    start_values(&((Instance *)c)->s);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_U) v[i] = m->s.u;
        else if (vr[i] == VR_X) v[i] = m->s.x;
        else if (vr[i] == VR_K) v[i] = m->s.k;
        else return bad_vr(m, vr[i], "Real");
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_N) v[i] = m->s.n;
        else if (vr[i] == VR_FAULT) v[i] = m->s.fault;
        else return bad_vr(m, vr[i], "Integer");
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_HOLD) v[i] = m->s.hold;
        else return bad_vr(m, vr[i], "Boolean");
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_LABEL) v[i] = m->s.label;
        else return bad_vr(m, vr[i], "String");
    }
    return fmi2OK;
}

static int fixed_ok(Instance *m, const char *name)
{
    if (m->s.mode == INSTANTIATED || m->s.mode == INIT) return 1;
    LOG_ERROR(m, "%s is a fixed parameter: set it before exitInitializationMode", name);
    return 0;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_U) m->s.u = v[i];
        else if (vr[i] == VR_X && m->s.mode != STEP) m->s.x = v[i];
        else if (vr[i] == VR_K && fixed_ok(m, "k")) m->s.k = v[i];
        else if (vr[i] == VR_X || vr[i] == VR_K) return fmi2Error;
        else return bad_vr(m, vr[i], "settable Real");
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_FAULT && fixed_ok(m, "fault")) m->s.fault = v[i];
        else if (vr[i] == VR_N && m->s.mode != STEP) m->s.n = v[i];
        else return vr[i] == VR_FAULT ? fmi2Error : bad_vr(m, vr[i], "settable Integer");
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_HOLD) m->s.hold = v[i] != fmi2False;
        else return bad_vr(m, vr[i], "settable Boolean");
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{
    Instance *m = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_LABEL) return bad_vr(m, vr[i], "settable String");
        if (v[i] == NULL) {
            LOG_ERROR(m, "label: NULL is no string");
            return fmi2Error;
        }
        if (!fixed_ok(m, "label")) return fmi2Error;
        strncpy(m->s.label, v[i], sizeof m->s.label - 1);
        m->s.label[sizeof m->s.label - 1] = 0;
    }
    return fmi2OK;
}

#ifndef CCOUNTER_NO_STATE
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    Instance *m = c;
    if (*state == NULL && (*state = m->cb.allocateMemory(1, sizeof(State))) == NULL) return fmi2Error;
    memcpy(*state, &m->s, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    Instance *m = c;
    if (state == NULL) {
        LOG_ERROR(m, "fmi2SetFMUstate: NULL state");
        return fmi2Error;
    }
    memcpy(&m->s, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    ((Instance *)c)->cb.freeMemory(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)c, (void)state;
    *size = 4 + sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte out[], size_t size)
{
    Instance *m = c;
    if (state == NULL || size < 4 + sizeof(State)) {
        LOG_ERROR(m, "fmi2SerializeFMUstate: no state, or %u bytes are too few", (unsigned)size);
        return fmi2Error;
    }
    memcpy(out, "CCN1", 4);
    memcpy(out + 4, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *state)
{
    Instance *m = c;
    if (size != 4 + sizeof(State) || memcmp(in, "CCN1", 4) != 0) {
        LOG_ERROR(m, "fmi2DeSerializeFMUstate: not a CCounter state (%u bytes)", (unsigned)size);
        return fmi2Error;
    }
    if (*state == NULL && (*state = m->cb.allocateMemory(1, sizeof(State))) == NULL) return fmi2Error;
    memcpy(*state, in + 4, sizeof(State));
    return fmi2OK;
}
#endif

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[], fmi2Real dz[])
{
    (void)u, (void)nu, (void)z, (void)nz, (void)du, (void)dz;
    LOG_ERROR((Instance *)c, "fmi2GetDirectionalDerivative is not supported");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[])
{
    (void)vr, (void)n, (void)order, (void)v;
    LOG_ERROR((Instance *)c, "fmi2SetRealInputDerivatives is not supported");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[])
{
    (void)vr, (void)n, (void)order, (void)v;
    LOG_ERROR((Instance *)c, "fmi2GetRealOutputDerivatives is not supported");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noset)
{
    Instance *m = c;
    (void)noset;
    if (m->s.mode != STEP) {
        LOG_ERROR(m, "doStep outside step mode");
        return fmi2Error;
    }
    if (!(h > 0.0) || !isfinite(m->s.u)) {
        LOG_ERROR(m, "doStep at t = %.17g: communicationStepSize %.17g must be > 0 and u (%g) finite", t, h, m->s.u);
        return fmi2Error;
    }
    if (m->s.fault == 1) {
        volatile int *nowhere = NULL;
        *nowhere = 1; /* the crash a host must report */
    }
    if (m->s.fault == 2) {
        m->cb.logger(m->cb.componentEnvironment, m->name, fmi2Discard, "logStatusError", "fault 2: discarding the step at t = %g", t);
        return fmi2Discard;
    }
    if (!m->s.hold) m->s.x = m->s.x + m->s.k * m->s.u * h;
    m->s.n += 1;
    m->s.time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    LOG_ERROR((Instance *)c, "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{
    (void)c, (void)s, (void)v;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->s.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{
    (void)c, (void)s, (void)v;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Instance *)c)->s.fault == 2;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{
    (void)c, (void)s, (void)v;
    return fmi2Discard;
}
