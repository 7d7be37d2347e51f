/* MotorCharacteristic in C: the model hooks of the standalone FMU (railcart.fmi standalone.c).
 *
 * Physics only through the motor's C core (src/railcart/physics/motor_c: setup.c builds the
 * characteristic from the FMU's parameters with motor.problems' messages, motor.c evaluates it),
 * which the pythonfmu build's native path runs too. Direct feedthrough and no state: the outputs
 * follow the inputs w and direction at every set and step. The interface is the generated
 * config.h (VR_<name>; rc_params_vr in the order of motor_c/params.h, rc_in_vr, rc_out_vr).
 * Equations: readme.md beside this file.
 */
#include "motor.c"
#include "setup.c"

struct rc_model {
    rc_motor_t *h;  /* the characteristic (rc_motor_new), NULL before setup */
    double in[2];   /* w (rad/s), direction */
    double out[5];  /* M, M_motor, n_motor, slip, P */
};

#define MODEL_STATE_LEN 0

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

static void rc_evaluate(rc_sa *I, rc_model *M, rc_motor_t *h)
{
    M->in[0] = I->v[rc_in_vr[0]];
    M->in[1] = I->v[rc_in_vr[1]];
    if (rc_motor_update(h) == RC_MOTOR_OK)
        for (int k = 0; k < 5; k++) I->v[rc_out_vr[k]] = M->out[k];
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
    rc_evaluate(I, M, h);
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
    rc_evaluate(I, M, M->h);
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
    rc_evaluate(I, M, M->h);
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
    rc_evaluate(I, M, h);
    rc_motor_free(h);
}

static void model_save(const rc_model *M, double *buf) { (void)M, (void)buf; }

static int model_check(rc_sa *I, const rc_model *M, const double *buf, const double *v, char *why, size_t n)
{
    (void)I, (void)M, (void)buf, (void)v, (void)why, (void)n;
    return 0;
}

/* the saved outputs are the values restored (MotorCharacteristic keeps no state of its own) */
static void model_load(rc_sa *I, rc_model *M, const double *buf) { (void)I, (void)M, (void)buf; }
