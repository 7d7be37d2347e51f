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
 *   cfg: the fields of RC_MOTOR_CFG below, then the table's speeds (rpm) and
 *        torques (N.m), n_nodes each (read once by rc_motor_new, copied);
 *   in[2]: w (rad/s), direction (-1, 0, +1 as double);
 *   out[5]: M (N.m at the driven shaft), M_motor (N.m), n_motor (rpm), slip (1), P (W).
 * rc_motor_update and rc_motor_step neither allocate nor touch Python; there is no
 * global mutable state (one handle per instance, any number of threads).
 *
 * Build: gcc -O2 -std=c99 -fPIC -shared -ffp-contract=off -fno-math-errno motor.c -lm
 * (railcart.physics.motor_native does this).
 */

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define RC_API __attribute__((visibility("default")))

/* configuration fields, in the order of the cfg array (motor_native.CFG_LAYOUT) */
#define RC_MOTOR_CFG(X) \
    X(characteristic)   /* 1 linear, 2 Kloss, 4 table (motor.LINEAR, KLOSS, TABLE) */ \
    X(i)                /* gear ratio, motor / shaft speed (1) */ \
    X(eta)              /* gear efficiency (1) */ \
    X(n_ref)            /* speed the slip refers to (rpm) */ \
    X(n_smooth)         /* efficiency band, motor.N_SMOOTH (rpm) */ \
    X(M_start)          /* linear: torque at standstill (N.m) */ \
    X(n_0)              /* linear: no-load speed (rpm) */ \
    X(M_k)              /* Kloss: breakdown torque (N.m) */ \
    X(s_k)              /* Kloss: breakdown slip (1) */ \
    X(n_s)              /* Kloss: synchronous speed (rpm) */ \
    X(slope_lo)         /* table: slope of the first segment (N.m/rpm) */ \
    X(slope_hi)         /* table: slope of the last segment (N.m/rpm) */ \
    X(M_max)            /* table: largest |M_j| (N.m) */ \
    X(n_nodes)          /* table: number of nodes (0 otherwise) */

#define RC_CFG_ENUM(name) CFG_##name,
enum { RC_MOTOR_CFG(RC_CFG_ENUM) CFG_HEADER };
#define RC_CFG_NAME(name) #name ","
static const char LAYOUT[] = RC_MOTOR_CFG(RC_CFG_NAME) "table_n[n_nodes],table_M[n_nodes]";

enum { LINEAR = 1, KLOSS = 2, TABLE = 4 };
enum { IN_W = 0, IN_DIRECTION = 1 };
enum { OUT_M = 0, OUT_M_MOTOR, OUT_N_MOTOR, OUT_SLIP, OUT_P, N_OUT };
enum { RC_OK = 0, RC_ERROR = 3 };
#define MAX_NODES 100000
#define MSG_LEN 160
#define RPM (3.141592653589793 / 30.0) /* rad/s per rpm: math.pi / 30.0 */

typedef struct {
    int kind, n_nodes;
    double i, eta, n_ref, n_smooth, M_start, n_0, M_k, s_k, n_s, slope_lo, slope_hi, M_max;
    const double *in;
    double *out;
    char msg[MSG_LEN];
    double table[]; /* speeds [n_nodes], then torques [n_nodes] */
} rc_motor_t;

RC_API const char *rc_motor_layout(void) { return LAYOUT; }

/* The handle, or NULL for a configuration Python would fail on (unknown characteristic,
 * a zero divisor, a non-finite value, a table with < 2 nodes or speeds not increasing). */
RC_API rc_motor_t *rc_motor_new(const double *cfg, const double *in, double *out)
{
    if (!cfg || !in || !out)
        return NULL;
    for (int k = 0; k < CFG_HEADER; k++)
        if (!isfinite(cfg[k]))
            return NULL;
    double c = cfg[CFG_characteristic];
    int kind = c == LINEAR ? LINEAR : c == KLOSS ? KLOSS : c == TABLE ? TABLE : 0;
    if (!kind || cfg[CFG_eta] == 0.0 || cfg[CFG_n_ref] == 0.0 || cfg[CFG_n_smooth] == 0.0)
        return NULL;
    if ((kind == LINEAR && cfg[CFG_n_0] == 0.0)
        || (kind == KLOSS && (cfg[CFG_n_s] == 0.0 || cfg[CFG_s_k] == 0.0)))
        return NULL;
    int n = 0;
    if (kind == TABLE) {
        double nn = cfg[CFG_n_nodes];
        if (!(nn >= 2 && nn <= MAX_NODES && nn == floor(nn)))
            return NULL;
        n = (int)nn;
        const double *t = cfg + CFG_HEADER;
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
    m->i = cfg[CFG_i];
    m->eta = cfg[CFG_eta];
    m->n_ref = cfg[CFG_n_ref];
    m->n_smooth = cfg[CFG_n_smooth];
    m->M_start = cfg[CFG_M_start];
    m->n_0 = cfg[CFG_n_0];
    m->M_k = cfg[CFG_M_k];
    m->s_k = cfg[CFG_s_k];
    m->n_s = cfg[CFG_n_s];
    m->slope_lo = cfg[CFG_slope_lo];
    m->slope_hi = cfg[CFG_slope_hi];
    m->M_max = cfg[CFG_M_max];
    if (n)
        memcpy(m->table, cfg + CFG_HEADER, 2 * (size_t)n * sizeof(double));
    m->in = in;
    m->out = out;
    m->msg[0] = '\0';
    return m;
}

RC_API void rc_motor_free(rc_motor_t *m) { free(m); }

RC_API const char *rc_motor_message(const rc_motor_t *m) { return m->msg; }

/* Forward-field torque at motor speed n (rpm): Linear/Kloss/Table.torque_scalar. */
static double torque(const rc_motor_t *m, double n)
{
    if (m->kind == LINEAR)
        return m->M_start * (1.0 - n / m->n_0);
    if (m->kind == KLOSS) {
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

/* x as Python's repr of a float (as_int: of an int, for integral x) would show it: the
 * shortest "%g" that reads back as x, integral values with ".0". */
static void format_double(char *buf, size_t len, double x, int as_int)
{
    if (isnan(x)) {
        snprintf(buf, len, "nan");
        return;
    }
    if (isinf(x)) {
        snprintf(buf, len, x > 0 ? "inf" : "-inf");
        return;
    }
    if (x == floor(x) && fabs(x) < 1e16) {
        snprintf(buf, len, as_int ? "%.0f" : "%.1f", as_int ? x + 0.0 : x);
        return;
    }
    for (int p = 1; p <= 17; p++) {
        snprintf(buf, len, "%.*g", p, x);
        if (strtod(buf, NULL) == x)
            return;
    }
}

/* 0 if the inputs are valid, else RC_ERROR with the message (names input and value). */
static int check_inputs(rc_motor_t *m)
{
    double w = m->in[IN_W], d = m->in[IN_DIRECTION];
    char value[40];
    if (!isfinite(w)) {
        format_double(value, sizeof value, w, 0);
        snprintf(m->msg, MSG_LEN, "input w = %s rad/s is not finite", value);
        return RC_ERROR;
    }
    if (!(d == 1.0 || d == -1.0 || d == 0.0)) {
        format_double(value, sizeof value, d, 1);
        snprintf(m->msg, MSG_LEN, "input direction = %s must be -1, 0 or +1", value);
        return RC_ERROR;
    }
    return RC_OK;
}

/* out from in (motor.Drive.evaluate_scalar); RC_ERROR with out untouched if in is invalid. */
RC_API int rc_motor_update(rc_motor_t *m)
{
    if (check_inputs(m))
        return RC_ERROR;
    const double w = m->in[IN_W], d = m->in[IN_DIRECTION];
    const double n = m->i * w / RPM;
    const double M_motor = d == 0.0 ? 0.0 : d * torque(m, d * n);
    /* rpm, >= 0: the motor drives */
    const double x = M_motor > 0.0 ? n : (M_motor < 0.0 ? -n : 0.0);
    double M;
    if (x >= 0.0) {
        M = m->i * m->eta * M_motor;
    } else if (x <= -m->n_smooth) {
        M = m->i * M_motor / m->eta;
    } else {
        const double share = 1.0 + x / m->n_smooth;
        M = m->i * M_motor * (share * m->eta + (1.0 - share) / m->eta);
    }
    double *out = m->out;
    out[OUT_M] = M;
    out[OUT_M_MOTOR] = M_motor;
    out[OUT_N_MOTOR] = n;
    out[OUT_SLIP] = 1.0 - (d == 0.0 ? 1.0 : d) * n / m->n_ref;
    out[OUT_P] = M * w;
    m->msg[0] = '\0';
    return RC_OK;
}

/* fmi2DoStep of the stateless FMU: RC_ERROR (message set, out untouched) if the inputs
 * are invalid or t is not finite or h not in (0, inf); else the outputs refreshed, 0. */
RC_API int rc_motor_step(rc_motor_t *m, double t, double h)
{
    char value[40];
    if (!(h > 0.0 && h < INFINITY)) {
        format_double(value, sizeof value, h, 0);
        snprintf(m->msg, MSG_LEN, "communication step size = %s s must be positive", value);
        return RC_ERROR;
    }
    if (!isfinite(t)) {
        format_double(value, sizeof value, t, 0);
        snprintf(m->msg, MSG_LEN, "current time = %s s is not finite", value);
        return RC_ERROR;
    }
    return rc_motor_update(m);
}
