/* The frequency converter of MotorCharacteristic, with speed control (control = 1) or open-loop
 * V/f (control = 2), in C: the
 * program of both builds (the standalone FMU includes it, the pythonfmu build calls it through
 * railcart.physics.vfd; that module's pure-Python path interprets the same equations, and
 * tests/test_vfd.py runs both on the same input sequences and compares the doubles).
 *
 * Equations (fmu_src/MotorCharacteristic/readme.md, "Frequency converter"):
 *   target of the reference: d w_n, w_n = n_n pi/30 (rad/s at the motor), d the input direction;
 *   each change of the target by D_j at time t_j enters the reference as D_j times the unit ramp
 *   S (from 0 to 1 in ramp_time, the S-curve rounded over jerk_time), once per impulse of the
 *   shaper (amplitudes A_k at times t_k, rc_vfd_shaper: physics/shaping.py's closed forms):
 *     w_ref(t) = base + sum_j D_j sum_k A_k S(t - t_j - t_k)
 *   S(x) = (q(x) - q(x - T_a)) / (T_a T_j), q(x) = 0 (x <= 0), x^2/2 (x <= T_j), T_j x - T_j^2/2,
 *   T_a = ramp_time - jerk_time, T_j = jerk_time (T_j = 0: S = min(max(x/T_a, 0), 1));
 *   PI speed controller at the motor, w_m = i w: e = w_ref - w_m,
 *     M_motor = min(max(K_p e + I, -M_max), M_max),
 *   the integrator advanced by fmi2DoStep (explicit Euler over the step, inputs held):
 *     I += K_p/T_i e h unless the output is limited and e drives it further (anti-windup),
 *     then I limited to [-M_max, M_max];
 *   M at the shaft through the gear as the characteristic's (rc_gear_reduce, gear.h).
 * Open-loop V/f (control = 2): the same reference chain with w_n = n_s pi/30 sets the stator
 * frequency (the synchronous speed follows the reference, w_syn = w_ref); constant flux shifts
 * Kloss's curve along the speed axis: s = (w_ref - w_m)/w_n, M_motor = 2 M_k s s_k/(s^2 + s_k^2)
 * (M_k, s_k as rc_motor_configure computes them from characteristic 2 or 3); no integrator, no
 * M_max (the breakdown torque M_k is the limit).
 * The outputs are a function of the state and the inputs at the step start (direct feedthrough).
 *
 * State (RC_VFD_STATE_LEN doubles; what fmi2GetFMUstate saves): I, base, the target, the number
 * of pending changes, their times and sizes. A change is folded into base once all its ramps have
 * ended; RC_VFD_QUEUE pending changes at most (a further change is refused, naming it).
 * No allocation, no global state. Built with -ffp-contract=off, IEEE + - * / and sqrt, exp.
 */
#include <math.h>
#include <string.h>

#include "motor.h"
#include "gear.h"
#include "params.h"
#ifndef RAILCART_PYREPR_H
#include "../pyrepr.h"
#endif

#define RC_VFD_PI 3.141592653589793 /* math.pi */
#define RCV_STR2(x) #x
#define RCV_STR(x) RCV_STR2(x)

/* the shaper's impulses for kind (0 none, 1 zv, 2 zvd, 3 ei) at omega (rad/s), zeta (1):
 * shaping.design's closed forms; the number of impulses, 0 for a kind, omega or zeta it refuses */
RC_API int rc_vfd_shaper(int kind, double omega, double zeta, double *A, double *t)
{
    if (kind == 0) {
        A[0] = 1.0, t[0] = 0.0;
        return 1;
    }
    if (kind < 0 || kind > 3 || !(isfinite(omega) && omega > 0.0) || !(zeta >= 0.0 && zeta < 1.0))
        return 0;
    const double root = sqrt(1.0 - zeta * zeta);
    const double K = exp(-zeta * RC_VFD_PI / root);
    const double half = RC_VFD_PI / (omega * root);
    if (kind == 1) {
        A[0] = 1.0 / (1.0 + K), A[1] = K / (1.0 + K);
        t[0] = 0.0, t[1] = half;
        return 2;
    }
    if (kind == 2) {
        volatile double two = 2.0; /* (1 + K)**2 is pow(1 + K, 2.0) in Python */
        const double s = pow(1.0 + K, two);
        A[0] = 1.0 / s, A[1] = 2.0 * K / s, A[2] = K * K / s;
        t[0] = 0.0, t[1] = half, t[2] = 2.0 * half;
        return 3;
    }
    if (zeta != 0.0)
        return 0;
    const double V = RC_VFD_EI_TOLERANCE;
    A[0] = (1.0 + V) / 4.0, A[1] = (1.0 - V) / 2.0, A[2] = (1.0 + V) / 4.0;
    t[0] = 0.0, t[1] = half, t[2] = 2.0 * half;
    return 3;
}

RC_API int rc_vfd_init(rc_vfd_t *v, const double *params)
{
    memset(v, 0, sizeof *v);
    v->i = params[RC_MP_i];
    v->eta = params[RC_MP_eta];
    v->w_n = params[RC_MP_n_n] * RC_MOTOR_RPM;
    v->T_j = params[RC_MP_jerk_time];
    v->T_a = params[RC_MP_ramp_time] - v->T_j;
    v->K_p = params[RC_MP_K_p];
    v->K_i = params[RC_MP_K_p] / params[RC_MP_T_i];
    v->M_max = params[RC_MP_M_max];
    if (params[RC_MP_control] == RC_CONTROL_VF) { /* the Kloss data of the motor, as the contactor's */
        double cfg[RC_CFG_HEADER];
        size_t used = 0;
        if (rc_motor_configure(params, "", cfg, RC_CFG_HEADER, &used, NULL, 0) != 0
            || cfg[RC_CFG_characteristic] != RC_CH_KLOSS)
            return RC_MOTOR_ERROR;
        v->vf = 1;
        v->M_k = cfg[RC_CFG_M_k];
        v->s_k = cfg[RC_CFG_s_k];
        v->w_n = cfg[RC_CFG_n_s] * RC_MOTOR_RPM;
    }
    v->n_imp = rc_vfd_shaper((int)params[RC_MP_shaper], params[RC_MP_shaper_omega], 0.0, v->A, v->t);
    v->span = v->t[v->n_imp > 0 ? v->n_imp - 1 : 0] + v->T_a + v->T_j;
    return v->n_imp > 0 && v->T_a > 0.0 ? 0 : RC_MOTOR_ERROR;
}

/* the unit ramp S(x) */
static double rcv_ramp(const rc_vfd_t *v, double x)
{
    if (v->T_j == 0.0) {
        const double r = x / v->T_a;
        return r < 0.0 ? 0.0 : (r > 1.0 ? 1.0 : r);
    }
    const double Tj = v->T_j;
    double q0 = 0.0, q1 = 0.0;
    const double y = x - v->T_a;
    if (x > Tj)
        q0 = Tj * x - 0.5 * Tj * Tj;
    else if (x > 0.0)
        q0 = 0.5 * x * x;
    if (y > Tj)
        q1 = Tj * y - 0.5 * Tj * Tj;
    else if (y > 0.0)
        q1 = 0.5 * y * y;
    return (q0 - q1) / (v->T_a * Tj);
}

RC_API double rc_vfd_reference(const rc_vfd_t *v, double time)
{
    const double *s = v->state;
    double w = s[RC_VFD_BASE];
    const int n = (int)s[RC_VFD_COUNT];
    for (int j = 0; j < n; j++) {
        double r = 0.0;
        for (int k = 0; k < v->n_imp; k++)
            r += v->A[k] * rcv_ramp(v, time - s[RC_VFD_TIMES + j] - v->t[k]);
        w += s[RC_VFD_SIZES + j] * r;
    }
    return w;
}

/* out[5] (M, M_motor, n_motor, slip, P) at time, shaft speed w (rad/s) and direction */
RC_API void rc_vfd_output(const rc_vfd_t *v, double time, double w, double direction, double *out)
{
    (void)direction; /* a change of the target enters at the next fmi2DoStep with S(0) = 0 */
    const double w_ref = rc_vfd_reference(v, time);
    const double w_m = v->i * w;
    const double e = w_ref - w_m;
    double M_motor;
    if (v->vf) { /* Kloss of the slip to the synchronous speed w_ref */
        const double s = e / v->w_n;
        M_motor = 2.0 * v->M_k * s * v->s_k / (s * s + v->s_k * v->s_k);
    } else {
        M_motor = v->K_p * e + v->state[RC_VFD_INTEGRATOR];
        if (M_motor > v->M_max)
            M_motor = v->M_max;
        if (M_motor < -v->M_max)
            M_motor = -v->M_max;
    }
    const double n = v->i * w / RC_MOTOR_RPM;
    const double M = rc_gear_reduce(v->i, v->eta, RC_MOTOR_N_SMOOTH, M_motor, n);
    out[0] = M;
    out[1] = M_motor;
    out[2] = n;
    out[3] = e / v->w_n; /* the speed error per rated speed (V/f: the slip s) */
    out[4] = M * w;
}

/* fmi2DoStep from time to time + h with w, direction held: 0, or RC_MOTOR_ERROR with msg set
 * (the queue of changes full) and the state untouched */
RC_API int rc_vfd_step(rc_vfd_t *v, double time, double h, double w, double direction, char *msg,
                       size_t msg_len)
{
    double *s = v->state;
    const double target = direction * v->w_n;
    int n = (int)s[RC_VFD_COUNT];
    if (target != s[RC_VFD_TARGET]) {
        if (n >= RC_VFD_QUEUE) {
            char a[RC_REPR_LEN];
            size_t len = 0;
            const char *parts[] = {"input direction changed at t = ", a, " s while ", RCV_STR(RC_VFD_QUEUE),
                                   " changes of the speed reference are still ramping (the converter "
                                   "holds at most " RCV_STR(RC_VFD_QUEUE) "; wait ramp_time plus the shaper's "
                                   "duration)"};
            rc_repr(time, a);
            for (size_t p = 0; p < sizeof parts / sizeof *parts; p++)
                for (const char *c = parts[p]; *c && len + 1 < msg_len; c++)
                    msg[len++] = *c;
            if (msg_len)
                msg[len] = '\0';
            return RC_MOTOR_ERROR;
        }
        s[RC_VFD_TIMES + n] = time;
        s[RC_VFD_SIZES + n] = target - s[RC_VFD_TARGET];
        s[RC_VFD_COUNT] = (double)++n;
        s[RC_VFD_TARGET] = target;
    }
    /* the PI controller at the step start (none in V/f) */
    const double e = rc_vfd_reference(v, time) - v->i * w;
    const double u = v->K_p * e + s[RC_VFD_INTEGRATOR];
    if (!v->vf && !((u >= v->M_max && e > 0.0) || (u <= -v->M_max && e < 0.0))) {
        double I = s[RC_VFD_INTEGRATOR] + v->K_i * e * h;
        if (I > v->M_max)
            I = v->M_max;
        if (I < -v->M_max)
            I = -v->M_max;
        s[RC_VFD_INTEGRATOR] = I;
    }
    /* changes whose ramps have all ended at the step's end enter base */
    const double end = time + h;
    int kept = 0;
    for (int j = 0; j < n; j++) {
        if (end - s[RC_VFD_TIMES + j] >= v->span) {
            s[RC_VFD_BASE] += s[RC_VFD_SIZES + j];
        } else {
            s[RC_VFD_TIMES + kept] = s[RC_VFD_TIMES + j];
            s[RC_VFD_SIZES + kept] = s[RC_VFD_SIZES + j];
            kept++;
        }
    }
    for (int j = kept; j < n; j++)
        s[RC_VFD_TIMES + j] = 0.0, s[RC_VFD_SIZES + j] = 0.0;
    s[RC_VFD_COUNT] = (double)kept;
    return RC_MOTOR_OK;
}

/* 0 if state (RC_VFD_STATE_LEN doubles) is one this converter can continue from, else 1 with why */
RC_API int rc_vfd_state_problem(const rc_vfd_t *v, const double *state, char *why, size_t n)
{
    (void)v;
    const char *bad = NULL;
    for (int k = 0; k < RC_VFD_STATE_LEN && !bad; k++)
        if (!isfinite(state[k]))
            bad = "the converter's saved state is not finite";
    const double c = state[RC_VFD_COUNT];
    if (!bad && !(c >= 0.0 && c <= RC_VFD_QUEUE && c == floor(c)))
        bad = "the converter's saved number of pending changes is not in 0..16";
    if (!bad)
        return 0;
    size_t len = 0;
    while (*bad && len + 1 < n)
        why[len++] = *bad++;
    if (n)
        why[len] = '\0';
    return 1;
}

/* what railcart.physics.vfd checks at load: QUEUE, STATE_LEN */
RC_API int rc_vfd_queue(void) { return RC_VFD_QUEUE; }
RC_API int rc_vfd_state_len(void) { return RC_VFD_STATE_LEN; }

RC_API double *rc_vfd_state(rc_vfd_t *v) { return v->state; }
RC_API size_t rc_vfd_size(void) { return sizeof(rc_vfd_t); }

/* ---- the pythonfmu wrapper's native hot path (runtime/plan.h) -----------------------------------
 * ctx: an rc_vfd_plan_t (its converter first, so the rc_vfd_* functions take the same address),
 * reading in[2] (w, direction) and writing out[5]; time: the FMU's, set by the Python slave
 * whenever it hands the plan over, advanced by a step. A call this path does not complete (an
 * input outside its range, a full queue) changes nothing and returns RC_MOTOR_ERROR: the wrapper
 * lets Python redo it, which reports it with its message. */
RC_API size_t rc_vfd_plan_size(void) { return sizeof(rc_vfd_plan_t); }

RC_API void rc_vfd_bind(rc_vfd_plan_t *p, const double *in, double *out)
{
    p->in = in;
    p->out = out;
}

RC_API void rc_vfd_set_time(rc_vfd_plan_t *p, double time) { p->time = time; }

RC_API int rc_vfd_plan_update(void *ctx)
{
    rc_vfd_plan_t *p = ctx;
    if (rc_motor_input_problem(p->in[0], p->in[1], p->msg, sizeof p->msg))
        return RC_MOTOR_ERROR;
    rc_vfd_output(&p->v, p->time, p->in[0], p->in[1], p->out);
    return RC_MOTOR_OK;
}

RC_API int rc_vfd_plan_step(void *ctx, double t, double h)
{
    rc_vfd_plan_t *p = ctx;
    if (!(h > 0.0 && h < INFINITY) || !isfinite(t) || t + h == t
        || rc_motor_input_problem(p->in[0], p->in[1], p->msg, sizeof p->msg))
        return RC_MOTOR_ERROR;
    if (rc_vfd_step(&p->v, t, h, p->in[0], p->in[1], p->msg, sizeof p->msg))
        return RC_MOTOR_ERROR;
    p->time = t + h;
    rc_vfd_output(&p->v, p->time, p->in[0], p->in[1], p->out);
    return RC_MOTOR_OK;
}

RC_API const char *rc_vfd_plan_message(void *ctx) { return ((rc_vfd_plan_t *)ctx)->msg; }
