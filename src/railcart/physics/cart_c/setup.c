/* The cart's setup in C: what RailCart does at fmi2ExitInitializationMode before it steps.
 *
 * The one implementation of these steps for solver 0, in both FMU builds: the pythonfmu FMU's
 * slave calls them through railcart.physics.compiled (CompiledStepper.start, config), the
 * standalone FMU (fmu_src/RailCart/model.c) directly.
 *   rc_cart_problems        parameters.problems: ranges, then l_min < l_max and L inside
 *   rc_cart_start_problems  parameters.start_problems: bounds, rope length, finite energies
 *   rc_cart_config          compiled.config_array: rc_new's configuration (atol from
 *                           integrate.nominal_scales)
 *   rc_start                integrate.CartState.start: y of (q0, dq0), friction modes resolved
 *                           for the inputs held, h_next = 1e-4 s, E0 = T + U
 *   rc_cart_state_problems  integrate.CartState.problems: a saved state by the start values' rules
 *                           and friction modes that agree with the velocities
 * Rules and message texts come from railcart.physics.parameters through the generated
 * checks.h (python -m railcart.physics.layout); values are printed as Python's repr does
 * (pyrepr.h), so the messages are the Python slave's to the byte (tests/test_standalone.py).
 * Messages: one problem a line ("\n" after each) into msg; a message that does not fit is cut.
 *
 * Included by cart.c after stepper.c (it uses rc_t, resolve_modes, N_STATE).
 */
#include <stdarg.h>

#include "checks.h"
#include "../pyrepr.h"

#define RC_H_START 1e-4 /* integrate.CartState.start: first step-size guess (s) */

static void rc_note(char *msg, size_t n, const char *fmt, ...)
{
    if (msg == NULL || n == 0) return;
    size_t used = strlen(msg);
    if (used + 1 >= n) return;
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg + used, n - used, fmt, ap);
    va_end(ap);
    used = strlen(msg);
    if (used + 1 < n) {
        msg[used] = '\n';
        msg[used + 1] = '\0';
    }
}

/* Parameter.problem for rule k and value x; what: "parameter NAME" unless given. 1: a problem. */
RC_API int rc_param_problem(int k, double x, const char *what, char *msg, size_t n)
{
    const rc_param_rule *r = &RC_PARAM_RULES[k];
    const char *why = NULL;
    if (!isfinite(x)) why = "not finite";
    else if (x < r->min || (x == r->min && !r->min_inclusive)) why = r->why_min;
    else if (x > r->max || (x == r->max && !r->max_inclusive)) why = r->why_max;
    if (why == NULL) return 0;
    char a[RC_REPR_LEN];
    if (what != NULL) rc_note(msg, n, "%s = %s%s is outside its range %s: %s", what, rc_r(x, a), r->unit, r->range, why);
    else rc_note(msg, n, "parameter %s = %s%s is outside its range %s: %s", r->name, rc_r(x, a), r->unit, r->range, why);
    return 1;
}

/* parameters.problems of the first n_rules values of v (V_ layout); the number of problems */
static int rc_problems_of(const double *v, int n_rules, char *msg, size_t n)
{
    int count = 0;
    for (int k = 0; k < n_rules; k++) count += rc_param_problem(k, v[k], NULL, msg, n);
    if (count) return count;
    char a[RC_REPR_LEN], b[RC_REPR_LEN], c[RC_REPR_LEN];
    const double lmin = v[V_l_min], lmax = v[V_l_max], L = v[V_L];
    if (lmax <= lmin) {
        rc_note(msg, n, "parameter l_max = %s m must be > l_min = %s m", rc_r(lmax, a), rc_r(lmin, b));
        return 1;
    }
    if (!(lmin <= L && L <= lmax)) {
        rc_note(msg, n, "parameter L = %s m must lie within [l_min, l_max] = [%s, %s] m", rc_r(L, a),
               rc_r(lmin, b), rc_r(lmax, c));
        return 1;
    }
    return 0;
}

/* parameters.problems(v): v in the order of the V_ layout; returns the number of problems */
RC_API int rc_cart_problems(const double *v, char *msg, size_t n) { return rc_problems_of(v, V_LEN, msg, n); }

/* parameters.start_problems(v, q0, dq0) with the parameters' rules over the first n_rules values */
static int rc_start_problems_of(const double *v, int n_rules, const double *q0, const double *dq0, char *msg,
                                size_t n);

/* parameters.start_problems(v, q0, dq0); returns the number of problems */
RC_API int rc_cart_start_problems(const double *v, const double *q0, const double *dq0, char *msg, size_t n)
{
    return rc_start_problems_of(v, V_LEN, q0, dq0, msg, n);
}

static int rc_start_problems_of(const double *v, int n_rules, const double *q0, const double *dq0, char *msg,
                                size_t n)
{
    int count = 0;
    double x[12];
    char a[RC_REPR_LEN], b[RC_REPR_LEN], c[RC_REPR_LEN];
    for (int k = 0; k < 12; k++) {
        const rc_start_rule *r = &RC_START_RULES[k];
        x[k] = k < 6 ? q0[k] : dq0[k - 6];
        const int inside = r->open ? (r->lo < x[k] && x[k] < r->hi) : (r->lo <= x[k] && x[k] <= r->hi);
        if (!isfinite(x[k])) {
            rc_note(msg, n, "start value %s = %s %s is not finite", r->name, rc_r(x[k], a), r->unit);
            count++;
        } else if (!inside) {
            rc_note(msg, n, "start value %s = %s %s is outside its range %s", r->name, rc_r(x[k], a), r->unit,
                   r->range);
            count++;
        }
    }
    if (count || rc_problems_of(v, n_rules, NULL, 0)) return count;
    const double l0 = v[V_L] - v[V_R] * x[4];
    if (!(v[V_l_min] < l0 && l0 < v[V_l_max])) {
        char d[RC_REPR_LEN];
        rc_note(msg, n, "start value q[5] = %s rad gives rope length %s m outside (l_min, l_max) = (%s, %s) m",
               rc_r(x[4], a), rc_fmt_g(l0, b), rc_fmt_g(v[V_l_min], c), rc_fmt_g(v[V_l_max], d));
        return 1;
    }
    double p[P_LEN], E[3];
    for (int k = 0; k < P_LEN; k++) p[k] = v[k]; /* V_ starts with the physical parameters */
    rc_energies(x, x + 6, p, E);
    if (!(isfinite(E[0]) && isfinite(E[1]) && isfinite(E[2]))) {
        char text[1024] = "", e[3][RC_REPR_LEN];
        for (int k = 0; k < 12; k++) {
            size_t used = strlen(text);
            snprintf(text + used, sizeof text - used, "%s%s = %s", k ? ", " : "", RC_START_RULES[k].name,
                     rc_r(x[k], a));
        }
        rc_note(msg, n, "start values %s give non-finite start energies (%s, %s, %s) J", text, rc_r(E[0], e[0]),
               rc_r(E[1], e[1]), rc_r(E[2], e[2]));
        return 1;
    }
    return 0;
}

/* every "start value" in msg from offset `from` on becomes "saved value" (same length) */
static void rc_saved_values(char *msg, size_t from)
{
    for (char *p = msg + from; (p = strstr(p, "start value")) != NULL; p += 11) memcpy(p, "saved", 5);
}

#define RC_V_PARAMETERS (V_LEN - 2) /* parameters.ALL: the V_ layout without NUMERICS */

/* integrate.CartState.problems(values, inputs): the saved state (S_ layout) by the rules of the
 * start values, with the parameters of v (V_ layout; the numerical settings not judged) and the
 * inputs u (U_ layout), and friction modes that agree with the velocities (a sliding element's
 * direction only where it has friction); the number of problems, their messages in msg (lines) */
RC_API int rc_cart_state_problems(const double *v, const double *state, const double *u, char *msg, size_t n)
{
    int count = rc_problems_of(v, RC_V_PARAMETERS, msg, n);
    if (count) return count;
    const double *y = state + S_y;
    const double q3 = y[2] + y[3] / v[V_r];
    const double q[6] = {y[0] + y[1] + q3, y[1] + q3, q3, y[3], y[4], y[5]};
    const double *dq = y + I_V;
    const size_t from = msg ? strlen(msg) : 0;
    count = rc_start_problems_of(v, RC_V_PARAMETERS, q, dq, msg, n);
    if (msg) rc_saved_values(msg, from);
    char a[RC_REPR_LEN];
    const double limit[3] = {u[U_M1st], v[V_W], u[U_M2st]};
    for (int k = 0; k < 3; k++) {
        const double mode = state[S_modes + k], vel = dq[FC[k]];
        const int i = FC[k] + 1;
        if (mode == 0.0 && fabs(vel) > V_REST) {
            rc_note(msg, n, "saved friction mode of the %s is stuck, but dq[%d] = %s is not at rest (|dq[%d]| <= 1e-09)",
                    FRICTION_NAMES[k], i, rc_r(vel, a), i);
            count++;
        } else if (mode != 0.0 && limit[k] > 0.0 && mode * vel < -V_REST) {
            rc_note(msg, n, "saved friction mode of the %s is sliding %s, but dq[%d] = %s moves the other way",
                    FRICTION_NAMES[k], mode > 0 ? "forward" : "backward", i, rc_r(vel, a));
            count++;
        }
    }
    return count;
}

/* compiled.config_array: v (V_ layout), small_angle 0/1, rtol -> cfg (C_LEN) */
RC_API void rc_cart_config(const double *v, int small_angle, double rtol, double *cfg)
{
    memset(cfg, 0, sizeof(double) * C_LEN);
    for (int k = 0; k < P_LEN; k++) cfg[C_p + k] = v[k];
    cfg[C_W] = v[V_W];
    cfg[C_l_min] = v[V_l_min];
    cfg[C_l_max] = v[V_l_max];
    cfg[C_i1] = v[V_i1];
    cfg[C_i2] = v[V_i2];
    cfg[C_small_angle] = small_angle ? 1.0 : 0.0;
    cfg[C_rtol] = rtol;
    /* integrate.nominal_scales: typical magnitude of each state entry */
    double torque = v[V_W] * v[V_r];
    const double hoist = v[V_m2] * v[V_g] * v[V_R];
    if (hoist > torque) torque = hoist;
    if (1.0 > torque) torque = 1.0;
    double s[N_STATE];
    const int c[3] = {V_c1, V_c2, V_c3};
    for (int i = 0; i < 3; i++) {
        if (v[c[i]] > 0) {
            const double twist = torque / v[c[i]];
            s[i] = 1.0 < twist ? 1.0 : twist;
        } else {
            s[i] = 1.0;
        }
    }
    s[3] = 1.0, s[4] = 1.0, s[5] = 0.01;
    s[6] = 1.0, s[7] = 1.0, s[8] = 1.0, s[9] = 0.1, s[10] = 0.1, s[11] = 0.01;
    s[12] = s[13] = s[14] = v[V_m2] * v[V_g] * v[V_L];
    for (int i = 0; i < N_STATE; i++) cfg[C_atol + i] = rtol * s[i];
}

/* integrate.CartState.start into the state array: t, y of (q0, dq0) with zero energy accounts,
 * modes resolved from (1, 1, 1) for the inputs in u, h_next, E0 = T + U. 0, or -1 if the
 * friction modes cannot be resolved (the state is then unchanged). */
RC_API int rc_start(rc_t *m, const double *q0, const double *dq0, double t)
{
    cstate cs;
    memset(&cs, 0, sizeof cs);
    const double r = m->p[P_r];
    cs.t = t;
    cs.y[0] = q0[0] - q0[1];
    cs.y[1] = q0[1] - q0[2];
    cs.y[2] = q0[2] - q0[3] / r;
    for (int k = 3; k < 6; k++) cs.y[k] = q0[k];
    for (int k = 0; k < 6; k++) cs.y[I_V + k] = dq0[k];
    for (int k = 0; k < 3; k++) cs.modes[k] = 1;
    if (resolve_modes(m, &cs, NULL)) return -1;
    double q[6], E[3];
    q_of(m, cs.y, q);
    rc_energies(q, cs.y + I_V, m->p, E);
    double *st = m->state;
    st[S_t] = t;
    memcpy(st + S_y, cs.y, sizeof cs.y);
    for (int k = 0; k < 3; k++) st[S_modes + k] = cs.modes[k];
    st[S_h_next] = RC_H_START;
    st[S_E0] = ((0.0 + E[0]) + E[1]) + E[2];
    return 0;
}
