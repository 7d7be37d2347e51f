/* Compiled stepper of the rail-guided cart: one communication step in C.
 *
 * The same model as railcart.physics.cart / integrate.Stepper (the Python
 * reference), behind one call per communication step:
 *   - equations of motion from generated.c (printed from derivation.py);
 *   - stick-slip friction exactly as cart.Cart: modes +1 / -1 sliding, 0 stuck
 *     (velocity held at exactly 0), resolve_modes, breakaway direction;
 *   - events exactly as cart.Cart.events, each located with Brent's method
 *     (xtol 1e-14 s, rtol 1e-15, as scipy.optimize.brentq in the reference) on
 *     the integrator's dense output;
 *   - integrator RODAS4: Rosenbrock method of order 4 (embedded order 3),
 *     L-stable and stiffly accurate, with dense output of order 3.
 *     Coefficients from E. Hairer and G. Wanner, Solving Ordinary Differential
 *     Equations II, 2nd ed., Springer 1996, Sections IV.7 and VI.3 (the
 *     method of p. 452), as tabulated in their code rodas.f (subroutine
 *     ROCOE, METH = 1, version of October 28, 1996); dense output (CONTRO)
 *     and step size control as in that code.
 *     Error control as rodas.f: sk = atol_i + rtol max(|y0_i|, |y1_i|), RMS
 *     norm, h_new = h / max(1/6, min(5, err^(1/4) / 0.9)) (classical
 *     controller); analytic Jacobian from the generated derivatives.
 *   - stops at once (cart.Cart.fast_stop_element, impulse_stop): a sliding element
 *     whose limit is IMPULSE_RATIO times the forces on its coordinate (e.g. a brake
 *     of 1e10 N.m on the moving driveline), or would stop it within
 *     time_resolution(t) = 1e-14 max(1, |t|) s (the minimum step and the event
 *     tolerance), is stopped by a plastic impulse on its coordinate, the kinetic
 *     energy lost going to E_diss; the same impulse takes away the velocity an
 *     element has left at its located velocity-zero event when its deceleration
 *     leaves more than V_REST within the event tolerance;
 *   - bounded work: at most MAX_STEPS internal steps (accepted or rejected) and
 *     MAX_TRANSITIONS friction events per communication step.
 *
 * State layout (double array shared with Python, S_LEN entries):
 *   t (s), y[15] (cart.py layout), modes[3], h_next (s), E0 (J).
 * Everything that determines the future is in that array: saving and
 * restoring it restores the stepper bit-identically.
 *
 * Build: gcc -O2 -std=c99 -fPIC -shared -ffp-contract=off -fno-math-errno stepper.c -lm
 * (railcart.physics.compiled does this).
 */

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef RC_API
#define RC_API __attribute__((visibility("default")))
#endif
#include "generated.c"

#define N_STATE 15
#define I_V 6
#define I_EDISS 12
#define I_WM1 13
#define I_WM2 14
#define N_OUT O_LEN
#define V_REST 1e-9       /* |velocity| below which an element counts as at rest */
#define MAX_TRANSITIONS 1000
#define MAX_STEPS 200000  /* internal steps per communication step */
#define T_RESOLUTION 1e-14  /* time resolution relative to max(1, |t|) */
#define IMPULSE_RATIO 1e6  /* a limit this many times the other forces stops its element at once */
#define MSG_LEN 4096
#define UROUND 2.220446049250313e-16
#define RC_PI 3.141592653589793  /* math.pi */

/* the arrays shared with Python: named indices generated from railcart.physics.layout */
#include "layout.h"

/* return codes of rc_step */

/* RODAS4 (Hairer & Wanner 1996, rodas.f METH = 1) */
static const double GAM = 0.25;
static const double A21 = 1.544, A31 = 0.9466785280815826, A32 = 0.2557011698983284,
    A41 = 3.314825187068521, A42 = 2.896124015972201, A43 = 0.9986419139977817,
    A51 = 1.221224509226641, A52 = 6.019134481288629, A53 = 12.53708332932087,
    A54 = -0.6878860361058950;
static const double C21 = -5.6688, C31 = -2.430093356833875, C32 = -0.2063599157091915,
    C41 = -0.1073529058151375, C42 = -9.594562251023355, C43 = -20.47028614809616,
    C51 = 7.496443313967647, C52 = -10.24680431464352, C53 = -33.99990352819905,
    C54 = 11.70890893206160, C61 = 8.083246795921522, C62 = -7.981132988064893,
    C63 = -31.52159432874371, C64 = 16.31930543123136, C65 = -6.058818238834054;
static const double D21 = 10.12623508344586, D22 = -7.487995877610167,
    D23 = -34.80091861555747, D24 = -7.992771707568823, D25 = 1.025137723295662,
    D31 = -0.6762803392801253, D32 = 6.087714651680015, D33 = 16.43084320892478,
    D34 = 24.76722511418386, D35 = -6.594389125716872;

static const int FC[3] = {0, 3, 4};  /* coordinate of each friction element */
static const char *FRICTION_NAMES[3] = {"brake M1st on q1", "travel resistance W on q4",
                                        "hoist brake M2st on q5"};

typedef struct {
    double p[P_LEN];
    double W, l_min, l_max, i1, i2, rtol;
    double atol[N_STATE];
    int small_angle;
    double *state;     /* S_LEN, owned by the caller */
    const double *u;   /* U_LEN, owned by the caller */
    double *out;       /* N_OUT, owned by the caller */
    char msg[MSG_LEN];
    size_t msg_used;
    long n_steps, n_rejected, n_jac;  /* statistics since rc_new */
    double ev_t, ev_k, ev_g;          /* last located event: time, index, g there */
    long step_budget;                 /* internal steps left in this communication step */
    int fast_k;                       /* element segment() found to stop at once */
} rc_t;

typedef struct {  /* working copy of the cart state inside a step */
    double t;
    double y[N_STATE];
    int modes[3];
    double h_next;
} cstate;

typedef struct {  /* one accepted RODAS4 step, for dense output */
    double t0, h;
    double y0[N_STATE], y1[N_STATE], c2[N_STATE], c3[N_STATE];
} dense_t;

/* ---- messages --------------------------------------------------------- */

static void msg_clear(rc_t *m) { m->msg[0] = 0; m->msg_used = 0; }

static void msg_add(rc_t *m, const char *fmt, ...)
{
    if (m->msg_used + 1 >= MSG_LEN) return;
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(m->msg + m->msg_used, MSG_LEN - m->msg_used, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    m->msg_used += (size_t)n;
    if (m->msg_used >= MSG_LEN - 1) {  /* truncated */
        m->msg_used = MSG_LEN - 1;
        memcpy(m->msg + MSG_LEN - 5, " ...", 5);
    }
}

static void msg_set(rc_t *m, const char *fmt, ...)
{
    msg_clear(m);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m->msg, MSG_LEN, fmt, ap);
    va_end(ap);
    m->msg_used = strlen(m->msg);
}

/* ---- model: cart.Cart (friction.c) ------------------------------------ */
#include "friction.c"

/* ---- RODAS4, events, integration segments (rodas4.c) ------------------ */
#include "rodas4.c"

/* ---- outputs (Cart.outputs) ------------------------------------------- */

static int outputs(rc_t *m)
{
    const double *st = m->state;
    const double *y = st + S_y;
    const double *dq = y + I_V;
    int modes[3];
    double q[6], a[6], F[3], S[3], E[3];
    for (int k = 0; k < 3; k++) modes[k] = (int)st[S_modes + k];
    double *o = m->out;
    if (dynamics(m, y, modes, a, F)) {
        for (int i = 0; i < N_OUT; i++) o[i] = NAN;
        return -1;
    }
    const double *p = m->p;
    const double r = p[P_r];
    q_of(m, y, q);
    rc_payload(q, dq, a, p, S);
    rc_energies(q, dq, p, E);
    const double M_c = p[P_c1] * y[0] + p[P_b1] * (dq[0] - dq[1]);
    const double M_s2 = p[P_c2] * y[1] + p[P_b2] * (dq[1] - dq[2]);
    const double M_s3 = p[P_c3] * y[2] + p[P_b3] * (dq[2] - dq[3] / r);
    const double W_in = y[I_WM1] + y[I_WM2];
    for (int i = 0; i < 6; i++) o[O_q1 + i] = q[i];
    for (int i = 0; i < 6; i++) o[O_dq1 + i] = dq[i];
    o[O_M_coupling] = M_c;
    o[O_M_shaft2] = M_s2;
    o[O_M_shaft3] = M_s3;
    o[O_F_traction] = M_s3 / r;
    o[O_M_brake] = F[0];
    o[O_F_resistance] = F[1];
    o[O_M_hoist_brake] = F[2];
    o[O_v_cart] = dq[3];
    o[O_a_cart] = a[3];
    o[O_swing_deg] = q[5] * (180.0 / RC_PI);
    o[O_rope_length] = p[P_L] - p[P_R] * y[4];
    o[O_v_hoist] = p[P_R] * dq[4];
    o[O_x_payload] = S[1];
    o[O_y_payload] = S[2];
    o[O_rope_tension] = S[0];
    o[O_n_motor] = dq[0] * m->i1 * m->i2 * 30.0 / RC_PI;
    o[O_E_kin] = E[0];
    o[O_E_pot] = E[1] + E[2];
    o[O_E_diss] = y[I_EDISS];
    o[O_W_in] = W_in;
    o[O_E_residual] = E[0] + E[1] + E[2] + y[I_EDISS] - W_in - st[S_E0];
    o[O_brake_holding] = (double)(modes[0] == 0 && m->u[U_M1st] > 0);
    o[O_cart_standstill] = (double)(modes[1] == 0 && m->W > 0);
    o[O_hoist_brake_holding] = (double)(modes[2] == 0 && m->u[U_M2st] > 0);
    return 0;
}

/* ---- public API --------------------------------------------------------- */

RC_API int rc_layout(int *out)
{
    out[0] = C_LEN;
    out[1] = S_LEN;
    out[2] = U_LEN;
    out[3] = N_OUT;
    out[4] = N_STATE;
    return 5;
}

/* The names of the arrays' fields, in order (railcart.physics.layout.signature()). */
RC_API const char *rc_layout_names(void) { return RC_LAYOUT_NAMES; }

RC_API rc_t *rc_new(const double *cfg, double *state, const double *u, double *out)
{
    rc_t *m = calloc(1, sizeof(rc_t));
    if (!m) return NULL;
    memcpy(m->p, cfg + C_p, sizeof m->p);
    m->W = cfg[C_W];
    m->l_min = cfg[C_l_min];
    m->l_max = cfg[C_l_max];
    m->i1 = cfg[C_i1];
    m->i2 = cfg[C_i2];
    m->small_angle = cfg[C_small_angle] != 0.0;
    m->rtol = cfg[C_rtol];
    memcpy(m->atol, cfg + C_atol, sizeof m->atol);
    m->state = state;
    m->u = u;
    m->out = out;
    /* the mass matrix must be diagonal on q1..q3 (see point_t) */
    double q[6] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6}, A[36];
    for (int pass = 0; pass < 2; pass++) {
        if (pass) rc_mass_small_angle(q, m->p, A);
        else rc_mass_nonlinear(q, m->p, A);
        for (int i = 0; i < 6; i++)
            for (int j = 0; j < 6; j++)
                if (i != j && (i < 3 || j < 3) && A[6 * i + j] != 0.0) {
                    free(m);
                    return NULL;
                }
    }
    return m;
}

RC_API void rc_free(rc_t *m) { free(m); }

RC_API const char *rc_message(const rc_t *m) { return m->msg; }

/* the last event located: time (s), index, event function there (on the dense output) */
RC_API void rc_last_event(const rc_t *m, double *out)
{
    out[0] = m->ev_t;
    out[1] = m->ev_k;
    out[2] = m->ev_g;
}

RC_API void rc_stats(const rc_t *m, long *out)
{
    out[0] = m->n_steps;
    out[1] = m->n_rejected;
    out[2] = m->n_jac;
}

/* Advance the state from t by h with the inputs held (Stepper.step).
 * RC_OK / RC_OK_EVENTS (message: the transitions): state advanced, outputs written;
 * RC_DISCARD (rope limit, slack rope) / RC_ERROR: state unchanged, message set;
 * RC_TIME_MISMATCH: t is not the state's time, nothing done. */
RC_API int rc_step(rc_t *m, double t, double h)
{
    double *st = m->state;
    if (fabs(t - st[S_t]) > 1e-9 * fmax(1.0, fabs(t))) return RC_TIME_MISMATCH;
    msg_clear(m);
    if (!(h > 0) || !isfinite(h)) {
        msg_set(m, "communication step size = %.17g s must be positive", h);
        return RC_ERROR;
    }
    if (h < time_resolution(t)) {
        msg_set(m, "communication step size = %.17g s is below the time resolution %.3g s of the "
                "stepper at t = %.17g s", h, time_resolution(t), t);
        return RC_ERROR;
    }
    static const char *U_NAMES[U_LEN] = RC_U_NAMES;
    for (int i = 0; i < U_LEN; i++) {
        if (!isfinite(m->u[i])) {
            msg_set(m, "input %s = %g N.m is not finite", U_NAMES[i], m->u[i]);
            return RC_ERROR;
        }
        if (i >= U_M1st && m->u[i] < 0.0) {
            msg_set(m, "input %s = %.17g N.m must be >= 0 (a brake moment)", U_NAMES[i], m->u[i]);
            return RC_ERROR;
        }
    }
    cstate cs;
    cs.t = t;
    memcpy(cs.y, st + S_y, sizeof cs.y);
    for (int k = 0; k < 3; k++) cs.modes[k] = (int)st[S_modes + k];
    cs.h_next = st[S_h_next];
    st[S_t] = t;
    const double t_end = t + h;
    int n_trans = 0;
    m->step_budget = MAX_STEPS;
    if (resolve_modes(m, &cs, NULL)) {
        msg_set(m, "mass matrix not positive definite at t = %.9g s", cs.t);
        return RC_ERROR;
    }
    for (int it = 0; it < MAX_TRANSITIONS; it++) {
        const int k = segment(m, &cs, t_end);
        if (k == -2) return RC_ERROR;
        if (k == -3) {  /* stops at once (fast_stop_element): a plastic impulse */
            const int kf = m->fast_k;
            double dE;
            if (impulse_stop(m, &cs, kf, &dE) || resolve_modes(m, &cs, NULL)) {
                msg_set(m, "mass matrix not positive definite at t = %.9g s", cs.t);
                return RC_ERROR;
            }
            msg_add(m, "%st = %.9g s: %s stopped at once (%.6g J dissipated) -> mode %d",
                    n_trans ? "; " : "", cs.t, FRICTION_NAMES[kf], dE, cs.modes[kf]);
            n_trans++;
            continue;
        }
        hold_stuck(cs.modes, cs.y);
        int done = k == -1;
        if (!done) {
            if (k >= 3) {
                if (k == 3)
                    msg_set(m, "rope length reached l_min = %g m at t = %.6g s: drum fully wound",
                            m->l_min, cs.t);
                else if (k == 4)
                    msg_set(m, "rope length reached l_max = %g m at t = %.6g s: rope run out",
                            m->l_max, cs.t);
                else
                    msg_set(m, "rope tension fell to zero at t = %.6g s (swing angle %.1f deg): "
                            "the rope goes slack, outside the model", cs.t, cs.y[5] * (180.0 / RC_PI));
                return RC_DISCARD;
            }
            int must_slip[3] = {0, 0, 0};
            if (cs.modes[k] == 0 && breakaway_direction(m, &cs, k, &must_slip[k])) {
                msg_set(m, "mass matrix not positive definite at t = %.9g s", cs.t);
                return RC_ERROR;
            }
            double dE;
            /* velocity zero located to the event tolerance, but the deceleration leaves more
             * than V_REST there: stop it with the impulse (energy to E_diss) */
            if (cs.modes[k] != 0 && fabs(cs.y[I_V + FC[k]]) > V_REST
                && impulse_stop(m, &cs, k, &dE)) {
                msg_set(m, "mass matrix not positive definite at t = %.9g s", cs.t);
                return RC_ERROR;
            }
            if (resolve_modes(m, &cs, must_slip)) {
                msg_set(m, "mass matrix not positive definite at t = %.9g s", cs.t);
                return RC_ERROR;
            }
            msg_add(m, "%st = %.9g s: %s -> mode %d", n_trans ? "; " : "", cs.t, FRICTION_NAMES[k],
                    cs.modes[k]);
            n_trans++;
            if (t_end - cs.t <= 1e-15 * fmax(1.0, fabs(t_end))) {
                cs.t = t_end;
                done = 1;
            }
        }
        if (done) {
            st[S_t] = cs.t;
            memcpy(st + S_y, cs.y, sizeof cs.y);
            for (int j = 0; j < 3; j++) st[S_modes + j] = cs.modes[j];
            st[S_h_next] = cs.h_next;
            outputs(m);
            return n_trans ? RC_OK_EVENTS : RC_OK;
        }
    }
    msg_set(m, "more than %d stick-slip transitions in one step at t = %.9g s", MAX_TRANSITIONS, cs.t);
    return RC_ERROR;
}

/* Outputs of the current state into out (Cart.outputs); -1 (NaN outputs) if singular. */
RC_API int rc_outputs(rc_t *m) { return outputs(m); }

/* Resolve the friction modes of the current state (Cart.resolve_modes, no breakaway). */
RC_API int rc_resolve(rc_t *m)
{
    double *st = m->state;
    cstate cs;
    cs.t = st[S_t];
    memcpy(cs.y, st + S_y, sizeof cs.y);
    for (int k = 0; k < 3; k++) cs.modes[k] = (int)st[S_modes + k];
    if (resolve_modes(m, &cs, NULL)) return -1;
    memcpy(st + S_y, cs.y, sizeof cs.y);
    for (int k = 0; k < 3; k++) st[S_modes + k] = cs.modes[k];
    return 0;
}

/* ---- for tests: the model functions at a given state ----------------- */

static void modes_of(const double *md, int *modes)
{
    for (int k = 0; k < 3; k++) modes[k] = (int)md[k];
}

RC_API int rc_eval_rhs(rc_t *m, const double *y, const double *md, double *dy)
{
    int modes[3];
    modes_of(md, modes);
    return rhs(m, y, modes, dy);
}

RC_API int rc_eval_dynamics(rc_t *m, const double *y, const double *md, double *a, double *F)
{
    int modes[3];
    modes_of(md, modes);
    return dynamics(m, y, modes, a, F);
}

RC_API int rc_eval_events(rc_t *m, const double *y, const double *md, double *g)
{
    int modes[3];
    modes_of(md, modes);
    return events(m, y, modes, g);
}

/* y and md (modes) in/out; ms: must_slip directions */
RC_API int rc_eval_resolve(rc_t *m, double *y, double *md, const double *ms)
{
    cstate cs;
    int must[3];
    memcpy(cs.y, y, sizeof cs.y);
    modes_of(md, cs.modes);
    modes_of(ms, must);
    if (resolve_modes(m, &cs, must)) return -1;
    memcpy(y, cs.y, sizeof cs.y);
    for (int k = 0; k < 3; k++) md[k] = cs.modes[k];
    return 0;
}
