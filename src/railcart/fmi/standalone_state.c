/* The FMU state of a standalone FMU: get, set (restored values checked before anything changes),
 * free, serialize, deserialize. Included by standalone.c (one translation unit). */

/* -- FMU state ------------------------------------------------------------------- */

static void rc_state_release(rc_sa_state *st)
{
    rc_free_strings(st->s);
    rc_free_strings(st->setup_s);
}

/* the scalars an FMU state keeps, from an instance to a state or back */
#define RC_COPY_SCALARS(dst, src)                                                                          \
    ((dst)->status = (src)->status, (dst)->initialized = (src)->initialized,                              \
     (dst)->tolerance_defined = (src)->tolerance_defined, (dst)->tolerance = (src)->tolerance,            \
     (dst)->start_time = (src)->start_time, (dst)->time = (src)->time)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    ENTER("fmi2GetFMUstate", FN_STATE);
    int reused = 0;
    rc_sa_state *st = rc_state_target(I, FMUstate, sizeof *st, &reused);
    if (st == NULL) return fmi2Error;
    if (reused) rc_state_release(st); /* overwrite a state given back by the master */
    st->phase = I->phase;
    RC_COPY_SCALARS(st, I);
    memcpy(st->v, I->v, sizeof st->v);
    memcpy(st->setup_v, I->setup_v, sizeof st->setup_v);
    if (rc_copy_strings(st->s, I->s) != 0 || rc_copy_strings(st->setup_s, I->setup_s) != 0) return fmi2Error;
    memset(st->model, 0, sizeof st->model);
    if (I->initialized) model_save(I->m, st->model);
    return fmi2OK;
}

static int rc_params_differ(const rc_sa_state *st, const rc_sa *I)
{
    for (unsigned k = 0; k < RC_N_PARAMETERS; k++) {
        const unsigned vr = rc_parameters[k];
        if (rc_var_type[vr] == 'S') {
            if (strcmp(st->s[vr] ? st->s[vr] : "", I->setup_s[vr] ? I->setup_s[vr] : "") != 0) return 1;
        } else if (st->v[vr] != I->setup_v[vr]) {
            return 1;
        }
    }
    return 0;
}

/* Slave._check_state: why a state cannot be restored (NULL: it can) */
static const char *rc_state_problem(rc_sa *I, const rc_sa_state *st, char *why, size_t n)
{
    why[0] = '\0';
    for (unsigned vr = 1; vr < RC_NVR; vr++) {
        if (rc_var_type[vr] == 0 || rc_var_type[vr] == 'S' || isfinite(st->v[vr])) continue;
        size_t used = strlen(why);
        snprintf(why + used, n - used, "%s%s", used ? ", " : "non-finite saved values: ", rc_var_name[vr]);
    }
    if (why[0]) return why;
    char a[RC_REPR_LEN];
    if (!isfinite(st->time)) {
        snprintf(why, n, "saved time = %s is not a finite number", rc_r(st->time, a));
        return why;
    }
    if (!isfinite(st->start_time)) {
        snprintf(why, n, "saved start_time = %s is not a finite number", rc_r(st->start_time, a));
        return why;
    }
    if (st->tolerance_defined && !(0 < st->tolerance && st->tolerance < 1)) {
        snprintf(why, n, "saved tolerance = %s is not in (0, 1)", rc_r(st->tolerance, a));
        return why;
    }
    if (st->initialized && model_check(I, I->m, st->model, st->v, why, n) != 0) return why;
    return NULL;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    static const char fn[] = "fmi2SetFMUstate";
    ENTER(fn, FN_STATE);
    rc_sa_state *st = rc_state_of(I, fn, FMUstate);
    if (st == NULL) return fmi2Error;
    char why[4096];
    I->status = fmi2OK;
    const char *problem = rc_state_problem(I, st, why, sizeof why);
    if (problem == NULL && st->initialized && (!I->initialized || rc_params_differ(st, I))) {
        /* the model of the saved parameters: set up a copy, keep ours until it works */
        rc_sa *trial = calloc(1, sizeof *trial);
        if (trial == NULL) return fmi2Error;
        *(rc_base *)trial = *(rc_base *)I; /* logs through the same host */
        memcpy(trial->v, st->v, sizeof trial->v);
        trial->tolerance_defined = st->tolerance_defined;
        trial->tolerance = st->tolerance;
        trial->start_time = st->start_time;
        trial->m = calloc(1, sizeof *trial->m);
        int ok = trial->m != NULL && rc_copy_strings(trial->s, st->s) == 0;
        char list[4096] = "";
        if (ok) {
            trial->collect = list; /* the problems go into one message below */
            trial->collect_n = sizeof list;
            ok = model_setup(trial, trial->m) == 0;
        }
        rc_free_strings(trial->s);
        if (ok) {
            model_free(I->m);
            free(I->m);
            I->m = trial->m;
        } else {
            if (trial->m != NULL) model_free(trial->m);
            free(trial->m);
            snprintf(why, sizeof why, "%s", list[0] ? list : "the saved parameters are refused");
            problem = why;
        }
        free(trial);
    }
    if (problem != NULL) {
        rc_say(I, fmi2Error, NULL, "fmi2SetFMUstate: cannot restore the state: %s; the instance is unchanged",
               problem);
        return fmi2Error; /* the instance is as it was: not in error state (wrapper.c does the same) */
    }
    memcpy(I->v, st->v, sizeof I->v);
    memcpy(I->setup_v, st->initialized ? st->v : I->setup_v, sizeof I->setup_v);
    rc_free_strings(I->s);
    rc_copy_strings(I->s, st->s);
    if (st->initialized) {
        rc_free_strings(I->setup_s);
        rc_copy_strings(I->setup_s, st->s);
    }
    RC_COPY_SCALARS(I, st);
    if (st->initialized) model_load(I, I->m, st->model);
    I->phase = st->phase;
    I->status = fmi2OK;
    return fmi2OK;
}

/* fmi2FreeFMUstate's part: the state's strings */
static fmi2Status rc_state_forget(void *inst, void *state)
{
    (void)inst;
    rc_state_release(state);
    return fmi2OK;
}

/* The payload of a serialized state: little-endian, fixed layout.
 *   u32 RC_SA_FORMAT, u32 RC_NVR, u32 MODEL_STATE_LEN, i32 status, initialized, tolerance_defined,
 *   f64 tolerance, start_time, time, f64 v[RC_NVR], setup_v[RC_NVR], model[MODEL_STATE_LEN],
 *   then for each String variable (vr ascending): u32 length + bytes of s, then of setup_s. */
typedef struct {
    fmi2Byte *p;
    size_t n, at;
} rc_buf;

static void rc_put(rc_buf *b, const void *x, size_t k)
{
    if (b->p != NULL && b->at + k <= b->n) memcpy(b->p + b->at, x, k);
    b->at += k;
}

static void rc_put_u32(rc_buf *b, uint32_t v)
{
    unsigned char x[4] = {(unsigned char)v, (unsigned char)(v >> 8), (unsigned char)(v >> 16),
                          (unsigned char)(v >> 24)};
    rc_put(b, x, 4);
}

static void rc_put_f64(rc_buf *b, double d)
{
    uint64_t u;
    memcpy(&u, &d, 8);
    fmi2Byte x[8];
    rc_put_u64(x, u);
    rc_put(b, x, 8);
}

static void rc_put_str(rc_buf *b, const char *s)
{
    const size_t k = s ? strlen(s) : 0;
    rc_put_u32(b, (uint32_t)k);
    rc_put(b, s ? s : "", k);
}

static size_t rc_write_payload(const rc_sa_state *st, fmi2Byte *p, size_t n)
{
    rc_buf b = {p, n, 0};
    rc_put_u32(&b, RC_SA_FORMAT);
    rc_put_u32(&b, RC_NVR);
    rc_put_u32(&b, MODEL_STATE_LEN);
    rc_put_u32(&b, (uint32_t)st->status);
    rc_put_u32(&b, (uint32_t)st->initialized);
    rc_put_u32(&b, (uint32_t)st->tolerance_defined);
    rc_put_f64(&b, st->tolerance);
    rc_put_f64(&b, st->start_time);
    rc_put_f64(&b, st->time);
    for (unsigned k = 0; k < RC_NVR; k++) rc_put_f64(&b, st->v[k]);
    for (unsigned k = 0; k < RC_NVR; k++) rc_put_f64(&b, st->setup_v[k]);
    for (int k = 0; k < (int)MODEL_STATE_LEN; k++) rc_put_f64(&b, st->model[k]);
    for (unsigned k = 0; k < RC_NVR; k++)
        if (rc_var_type[k] == 'S') {
            rc_put_str(&b, st->s[k]);
            rc_put_str(&b, st->setup_s[k]);
        }
    return b.at;
}

typedef struct {
    const fmi2Byte *p;
    size_t n, at;
    int bad;
} rc_rd;

static uint32_t rc_get_u32(rc_rd *r)
{
    if (r->at + 4 > r->n) {
        r->bad = 1;
        return 0;
    }
    const unsigned char *x = (const unsigned char *)r->p + r->at;
    r->at += 4;
    return (uint32_t)x[0] | (uint32_t)x[1] << 8 | (uint32_t)x[2] << 16 | (uint32_t)x[3] << 24;
}

static double rc_get_f64(rc_rd *r)
{
    if (r->at + 8 > r->n) {
        r->bad = 1;
        return 0.0;
    }
    uint64_t u = rc_get_u64(r->p + r->at);
    r->at += 8;
    double d;
    memcpy(&d, &u, 8);
    return d;
}

static char *rc_get_str(rc_rd *r)
{
    const uint32_t k = rc_get_u32(r);
    if (r->bad || k > r->n - r->at) {
        r->bad = 1;
        return NULL;
    }
    char *s = malloc((size_t)k + 1);
    if (s == NULL) {
        r->bad = 1;
        return NULL;
    }
    memcpy(s, r->p + r->at, k);
    s[k] = '\0';
    r->at += k;
    if (strlen(s) != k || !rc_valid_utf8((const unsigned char *)s)) r->bad = 1;
    return s;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    static const char fn[] = "fmi2SerializedFMUstateSize";
    ENTER(fn, FN_STATE);
    rc_sa_state *st = rc_state_of(I, fn, FMUstate);
    if (st == NULL || size == NULL) return fmi2Error;
    *size = RC_SER_HEADER + rc_write_payload(st, NULL, 0);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    static const char fn[] = "fmi2SerializeFMUstate";
    ENTER(fn, FN_STATE);
    rc_sa_state *st = rc_state_of(I, fn, FMUstate);
    if (st == NULL || serializedState == NULL) return fmi2Error;
    const size_t n = rc_write_payload(st, NULL, 0);
    if (!rc_serial_fits(I, size, n)) return fmi2Error;
    rc_write_payload(st, serializedState + RC_SER_HEADER, n);
    rc_serial_frame(serializedState, st->phase, n);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    ENTER("fmi2DeSerializeFMUstate", FN_STATE);
    const char *why = rc_serial_problem(serializedState, size, FMUstate);
    rc_sa_state *st = NULL;
    if (why == NULL) {
        st = rc_state_new(sizeof *st, (unsigned char)serializedState[4]);
        if (st == NULL) return fmi2Error;
        rc_rd r = {serializedState + RC_SER_HEADER, size - RC_SER_HEADER, 0, 0};
        if (rc_get_u32(&r) != RC_SA_FORMAT || rc_get_u32(&r) != RC_NVR || rc_get_u32(&r) != MODEL_STATE_LEN) {
            why = "not a state of this FMU's variables";
        } else {
            st->status = (int)rc_get_u32(&r);
            st->initialized = (int)rc_get_u32(&r);
            st->tolerance_defined = (int)rc_get_u32(&r);
            st->tolerance = rc_get_f64(&r);
            st->start_time = rc_get_f64(&r);
            st->time = rc_get_f64(&r);
            for (unsigned k = 0; k < RC_NVR; k++) st->v[k] = rc_get_f64(&r);
            for (unsigned k = 0; k < RC_NVR; k++) st->setup_v[k] = rc_get_f64(&r);
            for (int k = 0; k < (int)MODEL_STATE_LEN; k++) st->model[k] = rc_get_f64(&r);
            for (unsigned k = 0; k < RC_NVR && !r.bad; k++)
                if (rc_var_type[k] == 'S') {
                    st->s[k] = rc_get_str(&r);
                    st->setup_s[k] = rc_get_str(&r);
                }
            if (r.bad || r.at != r.n) why = "its payload is malformed";
            else if (st->status < fmi2OK || st->status > fmi2Error || (st->initialized & ~1)
                     || (st->tolerance_defined & ~1))
                why = "its flags are out of range";
        }
    }
    if (why != NULL) {
        if (st != NULL) {
            rc_state_release(st);
            free(st);
        }
        return rc_serial_refused(I, serializedState, size, why);
    }
    *FMUstate = st;
    return fmi2OK;
}
