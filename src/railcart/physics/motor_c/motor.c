/* Motor characteristic of railcart.physics.motor in C: Drive.evaluate_scalar per call.
 *
 * Same formulas, same order of operations (so the same doubles; IEEE + - * / only,
 * built with -ffp-contract=off): motor speed n = i w / (pi/30) (rpm); characteristic
 * in the forward field (linear M_start (1 - n/n_0); Kloss 2 M_k s s_k / (s^2 + s_k^2),
 * s = (n_s - n)/n_s; table: linear interpolation, end segments continued, |M| limited
 * to max |M_j|); direction d = +1, -1 (mirrored, M = d M_f(d n)) or 0 (off, M = 0);
 * reduction through the gear by the direction of the power flow with the linear band
 * of the efficiency over the first n_smooth rpm of back-driving; slip 1 - d n/n_ref
 * (forward field when off); P = M w. See fmu_src/MotorCharacteristic/readme.md.
 *
 * Arrays shared with Python (railcart.physics.motor_native):
 *   cfg: the fields of RC_MOTOR_CFG (motor.h), then the table's speeds (rpm) and
 *        torques (N.m), n_nodes each (read once by rc_motor_new, copied); setup.c's
 *        rc_motor_configure builds it from the FMU's parameters;
 *   in[2]: w (rad/s), direction (-1, 0, +1 as double);
 *   out[5]: M (N.m at the driven shaft), M_motor (N.m), n_motor (rpm), slip (1), P (W).
 * rc_motor_update and rc_motor_step neither allocate nor touch Python; there is no
 * global mutable state (one handle per instance, any number of threads). They refuse an
 * input w outside the declared range [RC_MOTOR_W_MIN, RC_MOTOR_W_MAX] (params.h, motor.W_MAX),
 * inside which every output stays finite. Values in messages as Python's repr shows them
 * (pyrepr.h: no printf, so no locale).
 *
 * Build and API: motor.h (railcart.physics.motor_native compiles motor.c with setup.c).
 */

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "motor.h"
#include "gear.h"
#include "params.h"
#ifndef RAILCART_PYREPR_H
#include "../pyrepr.h"
#endif

static const char RCM_LAYOUT[] =
#define RCM_CFG_NAME(name) #name ","
    RC_MOTOR_CFG(RCM_CFG_NAME) "table_n[n_nodes],table_M[n_nodes]";
#undef RCM_CFG_NAME

enum { RCM_LINEAR = 1, RCM_KLOSS = 2, RCM_TABLE = 4 }; /* the kinds of cfg's characteristic */
enum { RCM_IN_W = 0, RCM_IN_DIRECTION = 1 };
enum { RCM_OUT_M = 0, RCM_OUT_M_MOTOR, RCM_OUT_N_MOTOR, RCM_OUT_SLIP, RCM_OUT_P, RCM_N_OUT };

/* the cfg's doubles the handle keeps as they are (RC_MOTOR_CFG but characteristic and n_nodes) */
#define RCM_KEPT(X) X(i) X(eta) X(n_ref) X(n_smooth) X(M_start) X(n_0) X(M_k) X(s_k) X(n_s) X(slope_lo) \
    X(slope_hi) X(M_max)
#define RCM_FIELD(name) double name;
#define RCM_TAKE(name) m->name = cfg[RC_CFG_##name];

struct rc_motor {
    int kind, n_nodes;
    RCM_KEPT(RCM_FIELD)
    const double *in;
    double *out;
    char msg[RC_MOTOR_MSG_LEN];
    double table[]; /* speeds [n_nodes], then torques [n_nodes] */
};

RC_API const char *rc_motor_layout(void) { return RCM_LAYOUT; }

/* The handle, or NULL for a configuration Python would fail on (unknown characteristic,
 * a zero divisor, a non-finite value, a table with < 2 nodes or speeds not increasing). */
RC_API rc_motor_t *rc_motor_new(const double *cfg, const double *in, double *out)
{
    if (!cfg || !in || !out)
        return NULL;
    for (int k = 0; k < RC_CFG_HEADER; k++)
        if (!isfinite(cfg[k]))
            return NULL;
    double c = cfg[RC_CFG_characteristic];
    int kind = c == RCM_LINEAR ? RCM_LINEAR : c == RCM_KLOSS ? RCM_KLOSS : c == RCM_TABLE ? RCM_TABLE : 0;
    if (!kind || cfg[RC_CFG_eta] == 0.0 || cfg[RC_CFG_n_ref] == 0.0 || cfg[RC_CFG_n_smooth] == 0.0)
        return NULL;
    if ((kind == RCM_LINEAR && cfg[RC_CFG_n_0] == 0.0)
        || (kind == RCM_KLOSS && (cfg[RC_CFG_n_s] == 0.0 || cfg[RC_CFG_s_k] == 0.0)))
        return NULL;
    int n = 0;
    if (kind == RCM_TABLE) {
        double nn = cfg[RC_CFG_n_nodes];
        if (!(nn >= 2 && nn <= RC_MOTOR_MAX_NODES && nn == floor(nn)))
            return NULL;
        n = (int)nn;
        const double *t = cfg + RC_CFG_HEADER;
        for (int k = 0; k < 2 * n; k++)
            if (!isfinite(t[k]))
                return NULL;
        for (int k = 1; k < n; k++)
            if (!(t[k] > t[k - 1]))
                return NULL;
    }
    rc_motor_t *m = malloc(sizeof(rc_motor_t) + 2 * (size_t)n * sizeof(double));
    if (!m)
        return NULL;
    m->kind = kind;
    m->n_nodes = n;
    RCM_KEPT(RCM_TAKE)
    if (n)
        memcpy(m->table, cfg + RC_CFG_HEADER, 2 * (size_t)n * sizeof(double));
    m->in = in;
    m->out = out;
    m->msg[0] = '\0';
    return m;
}

RC_API void rc_motor_free(rc_motor_t *m) { free(m); }

RC_API const char *rc_motor_message(const rc_motor_t *m) { return m->msg; }

/* Forward-field torque at motor speed n (rpm): Linear/Kloss/Table.torque_scalar. */
static double rcm_torque(const rc_motor_t *m, double n)
{
    if (m->kind == RCM_LINEAR)
        return m->M_start * (1.0 - n / m->n_0);
    if (m->kind == RCM_KLOSS) {
        double s = (m->n_s - n) / m->n_s;
        return 2.0 * m->M_k * s * m->s_k / (s * s + m->s_k * m->s_k);
    }
    const int N = m->n_nodes;
    const double *xs = m->table, *Ms = m->table + N;
    double out;
    if (n < xs[0]) {
        out = Ms[0] + m->slope_lo * (n - xs[0]);
    } else if (n >= xs[N - 1]) {
        out = Ms[N - 1] + m->slope_hi * (n - xs[N - 1]);
    } else { /* j = bisect.bisect_right(xs, n) - 1 */
        int lo = 0, hi = N;
        while (lo < hi) {
            int mid = lo + (hi - lo) / 2;
            if (n < xs[mid])
                hi = mid;
            else
                lo = mid + 1;
        }
        int j = lo - 1;
        out = (Ms[j + 1] - Ms[j]) / (xs[j + 1] - xs[j]) * (n - xs[j]) + Ms[j];
    }
    /* min(max(out, -M_max), M_max) as Python's builtins do it (a NaN passes through) */
    if (-m->M_max > out)
        out = -m->M_max;
    if (m->M_max < out)
        out = m->M_max;
    return out;
}

/* Appends text to msg[*len] within cap (NUL-terminated, cut when full). */
static void rcm_put(char *msg, size_t cap, size_t *len, const char *text)
{
    while (*text && *len + 1 < cap)
        msg[(*len)++] = *text++;
    if (cap)
        msg[*len] = '\0';
}

/* A value as Python shows it: repr(x); as_int: repr(int(x)) of an integral x below 1e16 (an FMI
 * Integer's value), repr(x) otherwise. */
static void rcm_put_value(char *msg, size_t cap, size_t *len, double x, int as_int)
{
    char buf[RC_REPR_LEN];
    if (as_int && x == floor(x) && fabs(x) < 1e16) {
        char digits[24];
        int k = 0;
        long long v = (long long)fabs(x);
        do {
            digits[k++] = (char)('0' + v % 10);
            v /= 10;
        } while (v);
        int p = 0;
        if (x < 0)
            buf[p++] = '-';
        while (k)
            buf[p++] = digits[--k];
        buf[p] = '\0';
    } else {
        rc_repr(x, buf);
    }
    rcm_put(msg, cap, len, buf);
}

RC_API int rc_motor_input_problem(double w, double direction, char *msg, size_t msg_len)
{
    size_t len = 0;
    const double d = direction;
    if (msg_len)
        msg[0] = '\0';
    if (isfinite(w) && w >= RC_MOTOR_W_MIN && w <= RC_MOTOR_W_MAX && (d == 1.0 || d == -1.0 || d == 0.0))
        return 0;
    if (!isfinite(w) || w < RC_MOTOR_W_MIN || w > RC_MOTOR_W_MAX) { /* Var.range_problem */
        rcm_put(msg, msg_len, &len, "input w = ");
        rcm_put_value(msg, msg_len, &len, w, 0);
        if (!isfinite(w)) {
            rcm_put(msg, msg_len, &len, " rad/s is not finite");
        } else {
            const int below = w < RC_MOTOR_W_MIN;
            rcm_put(msg, msg_len, &len, below ? " rad/s is below its minimum " : " rad/s is above its maximum ");
            rcm_put_value(msg, msg_len, &len, below ? RC_MOTOR_W_MIN : RC_MOTOR_W_MAX, 0);
            rcm_put(msg, msg_len, &len, " rad/s");
        }
        return 1;
    }
    rcm_put(msg, msg_len, &len, "input direction = ");
    rcm_put_value(msg, msg_len, &len, d, 1);
    rcm_put(msg, msg_len, &len, " must be -1, 0 or +1");
    return 1;
}

/* out from in (motor.Drive.evaluate_scalar); RC_MOTOR_ERROR with out untouched if in is invalid. */
RC_API int rc_motor_update(rc_motor_t *m)
{
    const double w = m->in[RCM_IN_W], d = m->in[RCM_IN_DIRECTION];
    if (rc_motor_input_problem(w, d, m->msg, sizeof m->msg))
        return RC_MOTOR_ERROR;
    const double n = m->i * w / RC_MOTOR_RPM;
    const double M_motor = d == 0.0 ? 0.0 : d * rcm_torque(m, d * n);
    const double M = rc_gear_reduce(m->i, m->eta, m->n_smooth, M_motor, n);
    double *out = m->out;
    out[RCM_OUT_M] = M;
    out[RCM_OUT_M_MOTOR] = M_motor;
    out[RCM_OUT_N_MOTOR] = n;
    out[RCM_OUT_SLIP] = 1.0 - (d == 0.0 ? 1.0 : d) * n / m->n_ref;
    out[RCM_OUT_P] = M * w;
    return RC_MOTOR_OK;
}

/* fmi2DoStep of the stateless FMU: RC_MOTOR_ERROR (message set, out untouched) if the inputs
 * are invalid or t is not finite or h not in (0, inf); else the outputs refreshed, 0. */
RC_API int rc_motor_step(rc_motor_t *m, double t, double h)
{
    size_t len = 0;
    if (!(h > 0.0 && h < INFINITY)) {
        rcm_put(m->msg, sizeof m->msg, &len, "communication step size = ");
        rcm_put_value(m->msg, sizeof m->msg, &len, h, 0);
        rcm_put(m->msg, sizeof m->msg, &len, " s must be positive");
        return RC_MOTOR_ERROR;
    }
    if (!isfinite(t)) {
        rcm_put(m->msg, sizeof m->msg, &len, "current time = ");
        rcm_put_value(m->msg, sizeof m->msg, &len, t, 0);
        rcm_put(m->msg, sizeof m->msg, &len, " s is not finite");
        return RC_MOTOR_ERROR;
    }
    return rc_motor_update(m);
}
