/* RailCart in C: the model hooks of the standalone FMU (railcart.fmi standalone.c).
 *
 * Physics only through the cart's C core (src/railcart/physics/cart_c/cart.c: the RODAS4
 * stepper, validation, configuration and start state), which the pythonfmu build's solver 0
 * runs too. The interface is the generated config.h (value references VR_<name>, the order of
 * the core's arrays: rc_values_vr, rc_in_vr, rc_out_vr). Equations: readme.md beside this file.
 * Solver 0 (RODAS4) only: solvers 1-4 are scipy's, in the pythonfmu build.
 */
#include "cart.c"

struct rc_model {
    rc_t *h;               /* the stepper (rc_new), NULL before setup */
    double cfg[C_LEN];
    double state[S_LEN];   /* t, y, modes, h_next, E0: everything that determines the future */
    double u[U_LEN];       /* M1, M2, M1st, M2st held over a step */
    double out[O_LEN];
};

#define MODEL_STATE_LEN S_LEN

static void model_free(rc_model *M)
{
    if (M->h != NULL) rc_free(M->h);
    M->h = NULL;
}

static void rc_outputs_to_values(rc_sa *I, rc_model *M)
{
    for (int k = 0; k < O_LEN; k++) I->v[rc_out_vr[k]] = M->out[k];
}

static void rc_inputs_from_values(const rc_sa *I, rc_model *M)
{
    for (int k = 0; k < U_LEN; k++) M->u[k] = I->v[rc_in_vr[k]];
}

/* RailCart.setup: every problem logged (Python's order), else the stepper at the start state */
static int model_setup(rc_sa *I, rc_model *M)
{
    double v[V_LEN], q0[6], dq0[6];
    char msg[16384] = "", a[RC_REPR_LEN];
    for (int k = 0; k < V_LEN; k++) v[k] = I->v[rc_values_vr[k]];
    for (int k = 0; k < 6; k++) {
        q0[k] = I->v[rc_q_vr[k]];
        dq0[k] = I->v[rc_dq_vr[k]];
    }
    int count = rc_cart_problems(v, msg, sizeof msg);
    const double solver = I->v[VR_solver];
    if (solver != 0.0) {
        if (solver >= 1.0 && solver <= 4.0)
            snprintf(msg + strlen(msg), sizeof msg - strlen(msg),
                     "parameter solver = %d: this standalone RailCart.fmu has solver 0 (RODAS4 in C) only; "
                     "solvers 1-4 (scipy) are in the pythonfmu build of RailCart.fmu (railcart build writes it "
                     "to build/RailCart.fmu)\n", (int)solver);
        else
            snprintf(msg + strlen(msg), sizeof msg - strlen(msg), "parameter solver = %d must be one of %s\n",
                     (int)solver, RC_SOLVER_CHOICES);
        count++;
    }
    if (I->tolerance_defined)
        count += rc_param_problem(V_default_tolerance, I->tolerance, "fmi2SetupExperiment's tolerance", msg,
                                  sizeof msg);
    if (count == 0) count = rc_cart_start_problems(v, q0, dq0, msg, sizeof msg);
    if (count) {
        rc_say_lines(I, fmi2Error, msg);
        return count;
    }
    const double tol = I->tolerance_defined ? I->tolerance : v[V_default_tolerance];
    model_free(M);
    rc_cart_config(v, I->v[VR_small_angle] != 0.0, tol, M->cfg);
    M->h = rc_new(M->cfg, M->state, M->u, M->out);
    if (M->h == NULL) {
        rc_say(I, fmi2Error, NULL, "rc_new refused the model: out of memory, or the generated mass matrix is not "
               "diagonal on q1..q3 (stepper.c assumes it)");
        return 1;
    }
    rc_inputs_from_values(I, M);
    if (rc_start(M->h, q0, dq0, I->start_time) != 0) {
        rc_say(I, fmi2Error, NULL, "start values: the friction modes at t = %s s cannot be resolved",
               rc_r(I->start_time, a));
        model_free(M);
        return 1;
    }
    rc_outputs(M->h);
    rc_outputs_to_values(I, M);
    return 0;
}

/* RailCart.step on the compiled stepper */
static fmi2Status model_step(rc_sa *I, rc_model *M, double t, double h)
{
    char a[RC_REPR_LEN], b[RC_REPR_LEN];
    rc_inputs_from_values(I, M);
    const int rc = rc_step(M->h, t, h);
    switch (rc) {
    case RC_OK:
        rc_outputs_to_values(I, M);
        return fmi2OK;
    case RC_OK_EVENTS:
        rc_outputs_to_values(I, M);
        rc_say(I, fmi2OK, "logEvents", "%s", rc_message(M->h));
        return fmi2OK;
    case RC_DISCARD:
        rc_say(I, fmi2Discard, NULL, "%s", rc_message(M->h));
        return fmi2Discard;
    case RC_TIME_MISMATCH:
        rc_say(I, fmi2Error, NULL, "fmi2DoStep: currentCommunicationPoint = %s s but the FMU is at t = %s s",
               rc_r(t, a), rc_r(M->state[S_t], b));
        return fmi2Error;
    default:
        rc_say(I, fmi2Error, NULL, "%s", rc_message(M->h));
        return fmi2Error;
    }
}

static void model_changed(rc_sa *I, rc_model *M) { (void)I, (void)M; }

static void model_preview(rc_sa *I, rc_model *M) { (void)I, (void)M; }

static void model_save(const rc_model *M, double *buf) { memcpy(buf, M->state, sizeof M->state); }

/* RailCart.check_model_state: the shape, finite values, then the start values' rules
 * (cart_c/setup.c rc_cart_state_problems, as integrate.CartState.problems) with the saved parameters */
static int model_check(rc_sa *I, const rc_model *M, const double *buf, const double *v, char *why, size_t n)
{
    (void)I, (void)M;
    for (int k = 0; k < 3; k++) {
        const double md = buf[S_modes + k];
        if (!(md == -1.0 || md == 0.0 || md == 1.0)) {
            snprintf(why, n, "the saved cart state has the wrong shape");
            return 1;
        }
    }
    for (int k = 0; k < S_LEN; k++)
        if (!isfinite(buf[k])) {
            snprintf(why, n, "the saved cart state has non-finite values");
            return 1;
        }
    if (!(buf[S_h_next] > 0)) {
        snprintf(why, n, "the saved cart state has non-finite values");
        return 1;
    }
    double values[V_LEN], u[U_LEN];
    char list[8192] = "";
    for (int k = 0; k < V_LEN; k++) values[k] = v[rc_values_vr[k]];
    for (int k = 0; k < U_LEN; k++) u[k] = v[rc_in_vr[k]];
    if (rc_cart_state_problems(values, buf, u, list, sizeof list) == 0) return 0;
    /* one line a problem -> "; " between them */
    size_t len = strlen(list);
    while (len && list[len - 1] == '\n') list[--len] = '\0';
    snprintf(why, n, "the saved cart state is not one the cart can be in: ");
    for (const char *p = list; *p; p++) {
        const size_t used = strlen(why);
        if (used + 3 >= n) break;
        if (*p == '\n') {
            why[used] = ';', why[used + 1] = ' ', why[used + 2] = '\0';
        } else {
            why[used] = *p, why[used + 1] = '\0';
        }
    }
    return 1;
}

/* RailCart.load_model_state: the state, the inputs held, the outputs of both */
static void model_load(rc_sa *I, rc_model *M, const double *buf)
{
    memcpy(M->state, buf, sizeof M->state);
    rc_inputs_from_values(I, M);
    rc_outputs(M->h);
    rc_outputs_to_values(I, M);
}
