/* MotorCharacteristic in C: the model hooks of the standalone FMU (railcart.fmi standalone.c).
 *
 * Physics only through the motor's C core (src/railcart/physics/motor_c: setup.c builds the
 * characteristic from the FMU's parameters with motor.problems' messages, motor.c evaluates it),
 * which the pythonfmu build's native path runs too. Direct feedthrough: the outputs follow the
 * inputs w and direction at every set and step; with control = 1 (the frequency converter,
 * motor_c/vfd.c, which the pythonfmu build runs too) also the converter's state, which doStep
 * advances and the FMU state saves (MODEL_STATE_LEN doubles; zeros for a contactor). The interface is the generated
 * config.h (VR_<name>; rc_params_vr in the order of motor_c/params.h, rc_in_vr, rc_out_vr).
 * Equations: readme.md beside this file.
 */
#include "motor.c"
#include "setup.c"
#include "vfd.c"

struct rc_model {
    rc_motor_t *h;  /* the characteristic (rc_motor_new), NULL before setup */
    double in[2];   /* w (rad/s), direction */
    double out[5];  /* M, M_motor, n_motor, slip, P */
    int converter;  /* control = 1 or 2: the outputs from vfd */
    rc_vfd_t vfd;
};

#define MODEL_STATE_LEN RC_VFD_STATE_LEN

static void model_free(rc_model *M)
{
    if (M->h != NULL) rc_motor_free(M->h);
    M->h = NULL;
}

/* the characteristic of the current parameters, or NULL with the problems in msg (lines) */
static rc_motor_t *rc_build(const rc_sa *I, rc_model *M, char *msg, size_t n, int *count)
{
    double params[RC_MP_LEN];
    for (int k = 0; k < RC_MP_LEN; k++) params[k] = I->v[rc_params_vr[k]];
    const char *table = I->s[VR_table] ? I->s[VR_table] : "";
    const size_t cap = rc_motor_cfg_capacity(table);
    double *cfg = malloc(sizeof(double) * (cap ? cap : 1));
    size_t used = 0;
    rc_motor_t *h = NULL;
    *count = 0;
    if (cfg == NULL) {
        snprintf(msg, n, "out of memory for the motor's table\n");
        *count = 1;
        return NULL;
    }
    const int rc = rc_motor_configure(params, table, cfg, cap, &used, msg, n);
    if (rc > 0) {
        *count = rc;
        const size_t len = strlen(msg);
        if (len + 1 < n && len && msg[len - 1] != '\n') msg[len] = '\n', msg[len + 1] = '\0';
    } else if (rc == 0) {
        h = rc_motor_new(cfg, M->in, M->out);
        if (h == NULL) {
            snprintf(msg, n, "the motor characteristic cannot be built (rc_motor_new refused it)\n");
            *count = 1;
        }
    } else {
        snprintf(msg, n, "rc_motor_configure failed (%d)\n", rc);
        *count = 1;
    }
    free(cfg);
    return h;
}

/* the outputs at time (the converter's reference depends on it) */
static void rc_evaluate(rc_sa *I, rc_model *M, rc_motor_t *h, double time)
{
    M->in[0] = I->v[rc_in_vr[0]];
    M->in[1] = I->v[rc_in_vr[1]];
    if (M->converter) {
        rc_vfd_output(&M->vfd, time, M->in[0], M->in[1], M->out);
        for (int k = 0; k < 5; k++) I->v[rc_out_vr[k]] = M->out[k];
    } else if (rc_motor_update(h) == RC_MOTOR_OK) {
        for (int k = 0; k < 5; k++) I->v[rc_out_vr[k]] = M->out[k];
    }
}

/* the converter of the current parameters (checked), at rest; 0 or 1 for a contactor */
static int rc_converter(const rc_sa *I, rc_vfd_t *v)
{
    double params[RC_MP_LEN];
    for (int k = 0; k < RC_MP_LEN; k++) params[k] = I->v[rc_params_vr[k]];
    if (params[RC_MP_control] != RC_CONTROL_CONVERTER && params[RC_MP_control] != RC_CONTROL_VF) return 1;
    return rc_vfd_init(v, params) == 0 ? 0 : 1;
}

/* MotorCharacteristic.setup: motor.problems, then the start values of the inputs */
static int model_setup(rc_sa *I, rc_model *M)
{
    const size_t n = rc_motor_msg_capacity(I->s[VR_table] ? I->s[VR_table] : "") + 256;
    char *msg = calloc(1, n), problem[RC_MOTOR_MSG_LEN];
    if (msg == NULL) return 1;
    int count = 0;
    rc_motor_t *h = rc_build(I, M, msg, n, &count);
    if (rc_motor_input_problem(I->v[rc_in_vr[0]], I->v[rc_in_vr[1]], problem, sizeof problem)) {
        snprintf(msg + strlen(msg), n - strlen(msg), "start value of %s\n", problem);
        count++;
    }
    if (count) {
        rc_say_lines(I, fmi2Error, msg);
        if (h != NULL) rc_motor_free(h);
        free(msg);
        return count;
    }
    free(msg);
    model_free(M);
    M->h = h;
    M->converter = rc_converter(I, &M->vfd) == 0;
    rc_evaluate(I, M, h, I->time);
    return 0;
}

static fmi2Status model_step(rc_sa *I, rc_model *M, double t, double h)
{
    (void)t, (void)h;
    char problem[RC_MOTOR_MSG_LEN];
    if (rc_motor_input_problem(I->v[rc_in_vr[0]], I->v[rc_in_vr[1]], problem, sizeof problem)) {
        rc_say(I, fmi2Error, NULL, "fmi2DoStep: %s", problem);
        return fmi2Error;
    }
    if (M->converter) {
        char why[512];
        if (rc_vfd_step(&M->vfd, t, h, I->v[rc_in_vr[0]], I->v[rc_in_vr[1]], why, sizeof why)) {
            rc_say(I, fmi2Error, NULL, "fmi2DoStep: %s", why);
            return fmi2Error;
        }
    }
    rc_evaluate(I, M, M->h, t + h); /* the adapter sets I->time = t + h after this */
    return fmi2OK;
}

/* MotorCharacteristic._refresh: the outputs follow an input as soon as it is set */
static void model_changed(rc_sa *I, rc_model *M)
{
    char problem[RC_MOTOR_MSG_LEN];
    if (rc_motor_input_problem(I->v[rc_in_vr[0]], I->v[rc_in_vr[1]], problem, sizeof problem)) {
        rc_say(I, fmi2Warning, NULL, "%s: outputs not updated, the next fmi2DoStep fails", problem);
        return;
    }
    rc_evaluate(I, M, M->h, I->time);
}

/* MotorCharacteristic._preview: before initialization, the outputs of valid parameters and inputs */
static void model_preview(rc_sa *I, rc_model *M)
{
    char problem[RC_MOTOR_MSG_LEN];
    if (rc_motor_input_problem(I->v[rc_in_vr[0]], I->v[rc_in_vr[1]], problem, sizeof problem)) return;
    const size_t n = rc_motor_msg_capacity(I->s[VR_table] ? I->s[VR_table] : "") + 256;
    char *msg = calloc(1, n);
    if (msg == NULL) return;
    int count = 0;
    rc_motor_t *h = rc_build(I, M, msg, n, &count);
    free(msg);
    if (h == NULL) return;
    /* h reads M->in and writes M->out; a converter of these parameters at rest on the stack (M's
       belongs to the last setup) */
    M->in[0] = I->v[rc_in_vr[0]];
    M->in[1] = I->v[rc_in_vr[1]];
    rc_vfd_t v;
    int done;
    if (rc_converter(I, &v) == 0) {
        rc_vfd_output(&v, I->time, M->in[0], M->in[1], M->out);
        done = 1;
    } else {
        done = rc_motor_update(h) == RC_MOTOR_OK;
    }
    if (done)
        for (int k = 0; k < 5; k++) I->v[rc_out_vr[k]] = M->out[k];
    rc_motor_free(h);
}

static void model_save(const rc_model *M, double *buf)
{
    if (M->converter) memcpy(buf, M->vfd.state, sizeof M->vfd.state);
}

/* MotorCharacteristic.check_model_state: a converter's saved state must be one it can continue */
static int model_check(rc_sa *I, const rc_model *M, const double *buf, const double *v, char *why, size_t n)
{
    (void)I;
    if (v[VR_control] != RC_CONTROL_CONVERTER && v[VR_control] != RC_CONTROL_VF) return 0;
    return rc_vfd_state_problem(&M->vfd, buf, why, n);
}

/* the saved outputs are the values restored; a converter continues from its saved state */
static void model_load(rc_sa *I, rc_model *M, const double *buf)
{
    (void)I;
    if (M->converter) memcpy(M->vfd.state, buf, sizeof M->vfd.state);
}
