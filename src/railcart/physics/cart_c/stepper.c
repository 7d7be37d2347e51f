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
enum { RC_OK = 0, RC_OK_EVENTS = 1, RC_DISCARD = 2, RC_ERROR = 3, RC_TIME_MISMATCH = 4 };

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

/* ---- model: cart.Cart ------------------------------------------------- */

static void q_of(const rc_t *m, const double *y, double *q)
{
    const double q3 = y[2] + y[3] / m->p[P_r];
    const double q2 = y[1] + q3;
    q[0] = y[0] + q2;
    q[1] = q2;
    q[2] = q3;
    q[3] = y[3];
    q[4] = y[4];
    q[5] = y[5];
}

static void limits(const rc_t *m, double *lim)
{
    lim[0] = m->u[U_M1st];
    lim[1] = m->W;
    lim[2] = m->u[U_M2st];
}

/* The model at one state for fixed modes: mass matrix, forces, the factors
 * of the free part of the mass matrix, accelerations and friction forces.
 * The mass matrix is diagonal on q1..q3 (the driveline) and couples only
 * q4..q6 (rc_new checks this structure of the generated code), so the free
 * part is solved as 3 divisions plus a Cholesky factor of at most 3x3. */
typedef struct {
    double q[6], A[36], f[6], a[6], F[3];
    double dinv[3];          /* 1 / A_ii of free driveline coordinates, 0 if stuck */
    int bi[3], nb;           /* free coordinates among q4..q6 */
    double Lb[9], Lbinv[3];  /* Cholesky factor of A[bi, bi], reciprocal diagonal */
} point_t;

/* x = A_ff^-1 b_f on the free coordinates, exactly 0 on the stuck ones */
static void solve_free(const point_t *pt, const double *b, double *x)
{
    for (int i = 0; i < 3; i++) x[i] = pt->dinv[i] != 0.0 ? b[i] * pt->dinv[i] : 0.0;
    x[3] = x[4] = x[5] = 0.0;
    const int nb = pt->nb;
    const double *L = pt->Lb, *Li = pt->Lbinv;
    double z[3];
    for (int i = 0; i < nb; i++) {
        double s = b[pt->bi[i]];
        for (int k = 0; k < i; k++) s -= L[3 * i + k] * z[k];
        z[i] = s * Li[i];
    }
    for (int i = nb - 1; i >= 0; i--) {
        double s = z[i];
        for (int k = i + 1; k < nb; k++) s -= L[3 * k + i] * z[k];
        z[i] = s * Li[i];
    }
    for (int i = 0; i < nb; i++) x[pt->bi[i]] = z[i];
}

static double time_resolution(double t) { return T_RESOLUTION * fmax(1.0, fabs(t)); }

/* Cart.dynamics: returns 0, or -1 when the (reduced) mass matrix is not positive definite. */
static int eval_point(const rc_t *m, const double *y, const int *modes, point_t *pt)
{
    double lim[3];
    const double *v = y + I_V;
    double *A = pt->A, *f = pt->f, *F = pt->F;
    q_of(m, y, pt->q);
    if (m->small_angle) rc_model_small_angle(pt->q, v, m->u[U_M1], m->u[U_M2], m->p, A, f);
    else rc_model_nonlinear(pt->q, v, m->u[U_M1], m->u[U_M2], m->p, A, f);
    limits(m, lim);
    int stuck[6] = {0, 0, 0, 0, 0, 0};
    for (int k = 0; k < 3; k++) {
        F[k] = 0.0;
        if (modes[k] != 0) {
            F[k] = -lim[k] * modes[k];
            f[FC[k]] += F[k];
        } else {
            stuck[FC[k]] = 1;
        }
    }
    for (int i = 0; i < 3; i++) {
        if (stuck[i]) {
            pt->dinv[i] = 0.0;
        } else {
            if (!(A[7 * i] > 0.0) || !isfinite(A[7 * i])) return -1;
            pt->dinv[i] = 1.0 / A[7 * i];
        }
    }
    int nb = 0;
    for (int i = 3; i < 6; i++)
        if (!stuck[i]) pt->bi[nb++] = i;
    pt->nb = nb;
    double *L = pt->Lb;
    for (int i = 0; i < nb; i++) {
        for (int j = 0; j <= i; j++) {
            double s = A[6 * pt->bi[i] + pt->bi[j]];
            for (int k = 0; k < j; k++) s -= L[3 * i + k] * L[3 * j + k];
            if (i == j) {
                if (!(s > 0.0) || !isfinite(s)) return -1;
                L[3 * i + i] = sqrt(s);
                pt->Lbinv[i] = 1.0 / L[3 * i + i];
            } else {
                L[3 * i + j] = s * pt->Lbinv[j];
            }
        }
    }
    solve_free(pt, f, pt->a);
    for (int k = 0; k < 3; k++) {
        if (modes[k] == 0) {
            const int c = FC[k];
            double s = 0.0;
            for (int j = 0; j < 6; j++) s += A[6 * c + j] * pt->a[j];
            F[k] = s - f[c];
        }
    }
    return 0;
}

static int dynamics(const rc_t *m, const double *y, const int *modes, double *a, double *F)
{
    point_t pt;
    if (eval_point(m, y, modes, &pt)) return -1;
    memcpy(a, pt.a, sizeof pt.a);
    memcpy(F, pt.F, sizeof pt.F);
    return 0;
}

/* dy/dt from an evaluated point (Cart.rhs) */
static void deriv_from(const rc_t *m, const double *y, const point_t *pt, double *dy)
{
    const double *v = y + I_V, *F = pt->F;
    dy[0] = v[0] - v[1];
    dy[1] = v[1] - v[2];
    dy[2] = v[2] - v[3] / m->p[P_r];
    dy[3] = v[3];
    dy[4] = v[4];
    dy[5] = v[5];
    for (int i = 0; i < 6; i++) dy[I_V + i] = pt->a[i];
    const double friction_power = F[0] * v[0] + F[1] * v[3] + F[2] * v[4];
    dy[I_EDISS] = rc_loss_power(v, m->p) - friction_power;
    dy[I_WM1] = m->u[U_M1] * v[0];
    dy[I_WM2] = m->u[U_M2] * v[4];
}

/* dy/dt for fixed modes (Cart.rhs). */
static int rhs(const rc_t *m, const double *y, const int *modes, double *dy)
{
    point_t pt;
    if (eval_point(m, y, modes, &pt)) return -1;
    deriv_from(m, y, &pt, dy);
    return 0;
}

/* Event functions from an evaluated point (Cart.events). */
static void events_from(const rc_t *m, const double *y, const int *modes, const point_t *pt,
                        double *g)
{
    double lim[3], S[3];
    limits(m, lim);
    const double *v = y + I_V;
    for (int k = 0; k < 3; k++) {
        if (lim[k] <= 0.0) g[k] = 1.0;
        else if (modes[k] == 0) g[k] = lim[k] - fabs(pt->F[k]);
        else g[k] = modes[k] * v[FC[k]];
    }
    const double l = m->p[P_L] - m->p[P_R] * y[4];
    g[3] = l - m->l_min;
    g[4] = m->l_max - l;
    rc_payload(pt->q, v, pt->a, m->p, S);
    g[5] = S[0];
}

/* Event functions g[6] (Cart.events): positive while the current mode holds. */
static int events(const rc_t *m, const double *y, const int *modes, double *g)
{
    point_t pt;
    if (eval_point(m, y, modes, &pt)) return -1;
    events_from(m, y, modes, &pt, g);
    return 0;
}

/* Consistent friction modes for cs->y (Cart.resolve_modes); projects the
 * velocities of elements at rest to 0. must_slip[k]: 0 none, +1 / -1 the
 * direction element k breaks away in. Returns 0, or -1 on a singular mass matrix. */
static int resolve_modes(const rc_t *m, cstate *cs, const int *must_slip)
{
    double lim[3], a[6], F[3];
    limits(m, lim);
    double *v = cs->y + I_V;
    int base[3], cand[3], nc = 0, any_must = 0;
    for (int k = 0; k < 3; k++) {
        const double vk = v[FC[k]];
        base[k] = cs->modes[k];
        if (must_slip && must_slip[k]) any_must = 1;
        if (lim[k] <= 0.0) base[k] = vk >= 0 ? 1 : -1;
        else if (must_slip && must_slip[k]) base[k] = must_slip[k];
        else if (fabs(vk) > V_REST) base[k] = vk > 0 ? 1 : -1;
        else cand[nc++] = k;
    }
    if (!nc && !any_must) {
        memcpy(cs->modes, base, sizeof base);
        return 0;
    }
    for (int j = 0; j < nc; j++) v[FC[cand[j]]] = 0.0;
    for (int k = 0; k < 3; k++)
        if (must_slip && must_slip[k]) v[FC[k]] = 0.0;
    if (!nc) {
        memcpy(cs->modes, base, sizeof base);
        return 0;
    }
    /* itertools.product((STUCK, 1, -1), repeat=nc): first candidate slowest */
    static const int choice[3] = {0, 1, -1};
    int ncombo = 1;
    for (int j = 0; j < nc; j++) ncombo *= 3;
    int trial[3];
    for (int c = 0; c < ncombo; c++) {
        memcpy(trial, base, sizeof base);
        int idx = c;
        for (int j = nc - 1; j >= 0; j--) {
            trial[cand[j]] = choice[idx % 3];
            idx /= 3;
        }
        if (dynamics(m, cs->y, trial, a, F)) return -1;
        int ok = 1;
        for (int j = 0; j < nc && ok; j++) {
            const int k = cand[j];
            if (trial[k] == 0) ok = fabs(F[k]) <= lim[k] * (1 + 1e-12);
            else ok = a[FC[k]] * trial[k] > 0;
        }
        if (ok) {
            memcpy(cs->modes, trial, sizeof trial);
            return 0;
        }
    }
    /* borderline: decide each element by its stuck force alone */
    memcpy(trial, base, sizeof base);
    for (int j = 0; j < nc; j++) trial[cand[j]] = 0;
    if (dynamics(m, cs->y, trial, a, F)) return -1;
    for (int j = 0; j < nc; j++) {
        const int k = cand[j];
        if (fabs(F[k]) > lim[k]) trial[k] = F[k] > 0 ? -1 : 1;
    }
    memcpy(cs->modes, trial, sizeof trial);
    return 0;
}

static int breakaway_direction(const rc_t *m, const cstate *cs, int k, int *dir)
{
    double a[6], F[3];
    if (dynamics(m, cs->y, cs->modes, a, F)) return -1;
    *dir = F[k] > 0 ? -1 : 1;
    return 0;
}

static void hold_stuck(const int *modes, double *y)
{
    for (int k = 0; k < 3; k++)
        if (modes[k] == 0) y[I_V + FC[k]] = 0.0;
}

/* x = A_ff^-1 e_c (0 on the coordinates of elements stuck in modes, other than k);
 * *w = x_c (Cart._unit_response). Returns 0, or -1 on a singular mass matrix. */
static int unit_response(const rc_t *m, const double *y, const int *modes, int k, double *x,
                         double *w)
{
    int md[3];
    point_t pt;
    memcpy(md, modes, sizeof md);
    md[k] = 1;
    if (eval_point(m, y, md, &pt)) return -1;
    double e[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    e[FC[k]] = 1.0;
    solve_free(&pt, e, x);
    *w = x[FC[k]];
    return 0;
}

/* The first sliding element to stop at once, or -1 (Cart.fast_stop_element): its
 * limit at least IMPULSE_RATIO times the other generalized forces on its coordinate
 * and the torque scale max(W r, m2 g R, 1) (per r for the cart), or its deceleration
 * stopping it within time_resolution(t). pt: the evaluated point of cs->y in cs->modes. */
static int fast_stop_element(const rc_t *m, const cstate *cs, const point_t *pt)
{
    double lim[3];
    int sliding[3], ns = 0;
    limits(m, lim);
    const double *v = cs->y + I_V;
    for (int k = 0; k < 3; k++)
        if (cs->modes[k] != 0 && lim[k] > 0.0 && fabs(v[FC[k]]) > V_REST) sliding[ns++] = k;
    if (!ns) return -1;
    const double r = m->p[P_r];
    const double torque = fmax(fmax(m->W * r, m->p[P_m2] * m->p[P_g] * m->p[P_R]), 1.0);
    for (int j = 0; j < ns; j++) {
        const int k = sliding[j], c = FC[k];
        const double scale = k == 1 ? torque / r : torque;
        if (lim[k] / IMPULSE_RATIO >= fmax(scale, fabs(pt->f[c] - pt->F[k]))) return k;
    }
    const double tau = time_resolution(cs->t);
    for (int j = 0; j < ns; j++) {
        const int k = sliding[j], c = FC[k];
        const double D = v[c] > 0 ? -pt->a[c] : pt->a[c];
        if (D > 0.0 && fabs(v[c]) <= tau * D) return k;
    }
    return -1;
}

/* Plastic impulse on element k's coordinate c that brings its velocity to exactly 0
 * (Cart.impulse_stop): held through it are the elements stuck with a limit at least
 * element k's; the free velocities change by -v_c A_ff^-1 e_c / w, the kinetic energy
 * lost, v_c^2 / (2 w), goes to E_diss (and *dE). Returns 0, or -1 on a singular mass matrix. */
static int impulse_stop(const rc_t *m, cstate *cs, int k, double *dE)
{
    double lim[3], x[6], w;
    int held[3];
    limits(m, lim);
    for (int j = 0; j < 3; j++) held[j] = (j != k && cs->modes[j] == 0 && lim[j] >= lim[k]) ? 0 : 1;
    if (unit_response(m, cs->y, held, k, x, &w)) return -1;
    if (!(w > 0.0) || !isfinite(w)) return -1;
    const int c = FC[k];
    double *v = cs->y + I_V;
    const double vc = v[c];
    for (int i = 0; i < 6; i++) v[i] -= vc / w * x[i];
    v[c] = 0.0;
    *dE = 0.5 * vc * vc / w;
    cs->y[I_EDISS] += *dE;
    return 0;
}

/* ---- RODAS4 ----------------------------------------------------------- */

/* Jacobian of the state derivative, in blocks (P positions and twists y[0..5],
 * V velocities y[6..11], E energy accumulators y[12..14]):
 *   dP/dt = T V (constant T),  dV/dt = a(P, V),  dE/dt = e(V);
 * Ka = da/dP, Kv = da/dV analytic: A_ff da_f = d(f - A a)_f (generated
 * derivatives, chain rule to twists); JE = de/dV.
 * The stage equations (I/(h gamma) - J) k = b reduce to the 6x6 system
 *   (I/(h gamma) - Kv - h gamma Ka T) k_V = b_V + h gamma Ka b_P,
 *   k_P = h gamma (b_P + T k_V),  k_E = h gamma (b_E + JE k_V).
 * Stuck velocities are decoupled: their k is exactly 0. */
typedef struct {
    double Ka[36], Kv[36], KaT[36], JE[18];
    double S[36];      /* LU of the 6x6 system */
    int piv[6];
    double hg, r;      /* h gamma of the factorization; wheel radius */
    int stuck_v[6];    /* velocity entries held at 0 */
} linsys_t;

static void jacobian(rc_t *m, const double *y, const point_t *pt, linsys_t *ls)
{
    double Dq[36], Dv[36], G[6], col[6], x[6];
    const double *v = y + I_V;
    const double r = m->p[P_r];
    m->n_jac++;
    if (m->small_angle) rc_jacobian_small_angle(pt->q, v, pt->a, m->p, Dq, Dv);
    else rc_jacobian_nonlinear(pt->q, v, pt->a, m->p, Dq, Dv);
    ls->r = r;
    /* position columns: q1 = th1 + th2 + th3 + q4/r, q2 = th2 + th3 + q4/r, q3 = th3 + q4/r */
    double c0[6], c1[6], c2[6];
    for (int i = 0; i < 6; i++) {
        c0[i] = Dq[6 * i];
        c1[i] = c0[i] + Dq[6 * i + 1];
        c2[i] = c1[i] + Dq[6 * i + 2];
    }
    for (int j = 0; j < 6; j++) {
        for (int i = 0; i < 6; i++) {
            switch (j) {
            case 0: col[i] = c0[i]; break;
            case 1: col[i] = c1[i]; break;
            case 2: col[i] = c2[i]; break;
            case 3: col[i] = c2[i] / r + Dq[6 * i + 3]; break;
            default: col[i] = Dq[6 * i + j];
            }
        }
        solve_free(pt, col, x);
        for (int i = 0; i < 6; i++) ls->Ka[6 * i + j] = x[i];
        for (int i = 0; i < 6; i++) col[i] = Dv[6 * i + j];
        solve_free(pt, col, x);
        for (int i = 0; i < 6; i++) ls->Kv[6 * i + j] = x[i];
    }
    /* Ka T */
    for (int i = 0; i < 6; i++) {
        const double *ka = ls->Ka + 6 * i;
        double *kt = ls->KaT + 6 * i;
        kt[0] = ka[0];
        kt[1] = ka[1] - ka[0];
        kt[2] = ka[2] - ka[1];
        kt[3] = ka[3] - ka[2] / r;
        kt[4] = ka[4];
        kt[5] = ka[5];
    }
    /* energy rows: loss power gradient, friction power, work of the inputs */
    rc_loss_power_grad(v, m->p, G);
    for (int j = 0; j < 18; j++) ls->JE[j] = 0.0;
    for (int j = 0; j < 6; j++) ls->JE[j] = G[j];
    for (int k = 0; k < 3; k++) ls->JE[FC[k]] -= pt->F[k];
    ls->JE[6 + 0] = m->u[U_M1];
    ls->JE[12 + 4] = m->u[U_M2];
}

static int lu_factor6(double *M, int *piv)
{
    for (int k = 0; k < 6; k++) {
        int p = k;
        double best = fabs(M[6 * k + k]);
        for (int i = k + 1; i < 6; i++) {
            const double x = fabs(M[6 * i + k]);
            if (x > best) { best = x; p = i; }
        }
        piv[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k)
            for (int j = 0; j < 6; j++) {
                const double t = M[6 * k + j];
                M[6 * k + j] = M[6 * p + j];
                M[6 * p + j] = t;
            }
        const double inv = 1.0 / M[6 * k + k];
        for (int i = k + 1; i < 6; i++) {
            const double l = M[6 * i + k] * inv;
            M[6 * i + k] = l;
            if (l != 0.0)
                for (int j = k + 1; j < 6; j++) M[6 * i + j] -= l * M[6 * k + j];
        }
    }
    return 0;
}

static void lu_solve6(const double *M, const int *piv, double *b)
{
    for (int k = 0; k < 6; k++) {
        if (piv[k] != k) { const double t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
        for (int i = k + 1; i < 6; i++) b[i] -= M[6 * i + k] * b[k];
    }
    for (int i = 5; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < 6; j++) s -= M[6 * i + j] * b[j];
        b[i] = s / M[6 * i + i];
    }
}

static int factor(linsys_t *ls, double h)
{
    const double hg = h * GAM, fac = 1.0 / hg;
    ls->hg = hg;
    for (int i = 0; i < 6; i++)
        for (int j = 0; j < 6; j++) {
            double e = -(ls->Kv[6 * i + j] + hg * ls->KaT[6 * i + j]);
            if (ls->stuck_v[i] || ls->stuck_v[j]) e = 0.0;
            if (i == j) e += fac;
            ls->S[6 * i + j] = e;
        }
    return lu_factor6(ls->S, ls->piv);
}

/* b := (I/(h gamma) - J)^-1 b */
static void solve(const linsys_t *ls, double *b)
{
    const double hg = ls->hg;
    double *bP = b, *bV = b + I_V, *bE = b + I_EDISS;
    for (int i = 0; i < 6; i++) {
        double s = bV[i];
        for (int j = 0; j < 6; j++) s += hg * ls->Ka[6 * i + j] * bP[j];
        bV[i] = ls->stuck_v[i] ? 0.0 : s;
    }
    lu_solve6(ls->S, ls->piv, bV);
    for (int i = 0; i < 6; i++)
        if (ls->stuck_v[i]) bV[i] = 0.0;
    bP[0] = hg * (bP[0] + (bV[0] - bV[1]));
    bP[1] = hg * (bP[1] + (bV[1] - bV[2]));
    bP[2] = hg * (bP[2] + (bV[2] - bV[3] / ls->r));
    bP[3] = hg * (bP[3] + bV[3]);
    bP[4] = hg * (bP[4] + bV[4]);
    bP[5] = hg * (bP[5] + bV[5]);
    for (int i = 0; i < 3; i++) {
        double s = bE[i];
        for (int j = 0; j < 6; j++) s += ls->JE[6 * i + j] * bV[j];
        bE[i] = hg * s;
    }
}

static void dense_eval(const dense_t *d, double t, double *y)
{
    const double s = (t - d->t0) / d->h, s1 = 1.0 - s;
    for (int i = 0; i < N_STATE; i++)
        y[i] = d->y0[i] * s1 + s * (d->y1[i] + s1 * (d->c2[i] + s * d->c3[i]));
}

/* event function k on the dense output at time s */
static double g_at(const rc_t *m, const dense_t *d, const int *modes, int k, double s, int *fail)
{
    double y[N_STATE], g[6];
    dense_eval(d, s, y);
    hold_stuck(modes, y);
    if (events(m, y, modes, g)) { *fail = 1; return 0.0; }
    return g[k];
}

/* Brent's root finder, the algorithm of scipy.optimize.brentq (maxiter 100) */
static double brent(const rc_t *m, const dense_t *d, const int *modes, int k,
                    double xa, double xb, double fa, double fb, double xtol, double rtol, int *fail)
{
    double xpre = xa, xcur = xb, fpre = fa, fcur = fb;
    double xblk = 0.0, fblk = 0.0, spre = 0.0, scur = 0.0;
    if (fpre == 0) return xpre;
    if (fcur == 0) return xcur;
    for (int i = 0; i < 100; i++) {
        if (fpre != 0 && fcur != 0 && (signbit(fpre) != signbit(fcur))) {
            xblk = xpre;
            fblk = fpre;
            spre = scur = xcur - xpre;
        }
        if (fabs(fblk) < fabs(fcur)) {
            xpre = xcur; xcur = xblk; xblk = xpre;
            fpre = fcur; fcur = fblk; fblk = fpre;
        }
        const double delta = (xtol + rtol * fabs(xcur)) / 2;
        const double sbis = (xblk - xcur) / 2;
        if (fcur == 0 || fabs(sbis) < delta) return xcur;
        if (fabs(spre) > delta && fabs(fcur) < fabs(fpre)) {
            double stry;
            if (xpre == xblk) {  /* secant */
                stry = -fcur * (xcur - xpre) / (fcur - fpre);
            } else {             /* inverse quadratic interpolation */
                const double dpre = (fpre - fcur) / (xpre - xcur);
                const double dblk = (fblk - fcur) / (xblk - xcur);
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
            }
            if (2 * fabs(stry) < fmin(fabs(spre), 3 * fabs(sbis) - delta)) {
                spre = scur;
                scur = stry;
            } else {
                spre = sbis;
                scur = sbis;
            }
        } else {
            spre = sbis;
            scur = sbis;
        }
        xpre = xcur;
        fpre = fcur;
        if (fabs(scur) > delta) xcur += scur;
        else xcur += (sbis > 0 ? delta : -delta);
        fcur = g_at(m, d, modes, k, xcur, fail);
        if (*fail) return xcur;
    }
    return xcur;
}

/* Integrate cs until t_end or the first event (Stepper._segment).
 * Returns the event index, -1 when t_end was reached, -2 on error (message set),
 * -3 when element m->fast_k stops at once (nothing integrated).
 * Step size memory: cs->h_next becomes the controller's proposal after the
 * first step of the segment (a communication step starts after an input
 * change, like the previous one did), or the last step size after an event
 * (as the reference). */
static int segment(rc_t *m, cstate *cs, double t_end)
{
    linsys_t ls;
    dense_t d;
    point_t pt0, pt;
    double g_old[6], g_new[6], f0[N_STATE], ynew[N_STATE], dy[N_STATE];
    double k1[N_STATE], k2[N_STATE], k3[N_STATE], k4[N_STATE], k5[N_STATE], k6[N_STATE];
    const int *modes = cs->modes;
    for (int j = 0; j < 6; j++) ls.stuck_v[j] = 0;
    for (int k = 0; k < 3; k++)
        if (modes[k] == 0) ls.stuck_v[FC[k]] = 1;
    if (eval_point(m, cs->y, modes, &pt0)) goto singular;
    if ((m->fast_k = fast_stop_element(m, cs, &pt0)) >= 0) return -3;
    deriv_from(m, cs->y, &pt0, f0);
    events_from(m, cs->y, modes, &pt0, g_old);
    double h = fmin(cs->h_next, t_end - cs->t);
    double h_restart = -1.0;
    int reject = 0, have_jac = 0, nsing = 0;
    for (;;) {
        if (--m->step_budget < 0) {
            msg_set(m, "integrator RODAS4 failed at t = %.9g s: more than %d internal steps in "
                    "this communication step: use a shorter communication step", cs->t, MAX_STEPS);
            return -2;
        }
        const double t = cs->t;
        const double hmin = time_resolution(t);
        if (!have_jac) {
            jacobian(m, cs->y, &pt0, &ls);
            have_jac = 1;
        }
        const double h_prop = h;
        int last = 0;
        if (t + 1.0001 * h >= t_end) { h = t_end - t; last = 1; }
        if (!(h >= hmin) && !last) {
            msg_set(m, "integrator RODAS4 failed at t = %.9g s: step size %.3g s below the minimum",
                    t, h);
            return -2;
        }
        if (factor(&ls, h)) {
            if (++nsing >= 5) goto singular;
            h *= 0.5;
            reject = 1;
            continue;
        }
        const double *y = cs->y;
        m->n_steps++;
        /* stage 1 */
        memcpy(k1, f0, sizeof k1);
        solve(&ls, k1);
        /* stage 2 */
        for (int i = 0; i < N_STATE; i++) ynew[i] = y[i] + A21 * k1[i];
        if (rhs(m, ynew, modes, dy)) goto reject_step;
        for (int i = 0; i < N_STATE; i++) k2[i] = dy[i] + C21 / h * k1[i];
        solve(&ls, k2);
        /* stage 3 */
        for (int i = 0; i < N_STATE; i++) ynew[i] = y[i] + A31 * k1[i] + A32 * k2[i];
        if (rhs(m, ynew, modes, dy)) goto reject_step;
        for (int i = 0; i < N_STATE; i++) k3[i] = dy[i] + (C31 / h * k1[i] + C32 / h * k2[i]);
        solve(&ls, k3);
        /* stage 4 */
        for (int i = 0; i < N_STATE; i++) ynew[i] = y[i] + A41 * k1[i] + A42 * k2[i] + A43 * k3[i];
        if (rhs(m, ynew, modes, dy)) goto reject_step;
        for (int i = 0; i < N_STATE; i++)
            k4[i] = dy[i] + (C41 / h * k1[i] + C42 / h * k2[i] + C43 / h * k3[i]);
        solve(&ls, k4);
        /* stage 5 */
        for (int i = 0; i < N_STATE; i++)
            ynew[i] = y[i] + A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i];
        if (rhs(m, ynew, modes, dy)) goto reject_step;
        for (int i = 0; i < N_STATE; i++)
            k5[i] = dy[i] + (C52 / h * k2[i] + C54 / h * k4[i] + C51 / h * k1[i] + C53 / h * k3[i]);
        solve(&ls, k5);
        /* embedded solution (order 3) and stage 6 */
        for (int i = 0; i < N_STATE; i++) ynew[i] += k5[i];
        if (rhs(m, ynew, modes, dy)) goto reject_step;
        for (int i = 0; i < N_STATE; i++)
            k6[i] = dy[i] + (C61 / h * k1[i] + C62 / h * k2[i] + C65 / h * k5[i]
                             + C64 / h * k4[i] + C63 / h * k3[i]);
        solve(&ls, k6);
        /* new solution (order 4); k6 is the error estimate */
        for (int i = 0; i < N_STATE; i++) ynew[i] += k6[i];
        hold_stuck(modes, ynew);
        double err = 0.0;
        for (int i = 0; i < N_STATE; i++) {
            const double sk = m->atol[i] + m->rtol * fmax(fabs(y[i]), fabs(ynew[i]));
            const double e = k6[i] / sk;
            err += e * e;
        }
        err = sqrt(err / N_STATE);
        if (!isfinite(err)) goto reject_step;
        /* err^(1/4) as two square roots: correctly rounded on every platform (pow is not) */
        const double fac = fmax(1.0 / 6.0, fmin(5.0, sqrt(sqrt(err)) / 0.9));
        double hnew = h / fac;
        if (err > 1.0) {
            m->n_rejected++;
            reject = 1;
            h = hnew;
            continue;
        }
        /* accepted */
        const double t_new = last ? t_end : t + h;
        for (int i = 0; i < N_STATE; i++) {
            if (!isfinite(ynew[i])) {
                msg_set(m, "state became non-finite at t = %.9g s", t_new);
                return -2;
            }
        }
        if (eval_point(m, ynew, modes, &pt)) goto singular;
        events_from(m, ynew, modes, &pt, g_new);
        int crossed = 0;
        for (int k = 0; k < 6; k++)
            if (g_old[k] > 0 && g_new[k] <= 0) crossed = 1;
        if (crossed) {
            d.t0 = t;
            d.h = t_new - t;
            for (int i = 0; i < N_STATE; i++) {
                d.y0[i] = y[i];
                d.y1[i] = ynew[i];
                d.c2[i] = D21 * k1[i] + D22 * k2[i] + D23 * k3[i] + D24 * k4[i] + D25 * k5[i];
                d.c3[i] = D31 * k1[i] + D32 * k2[i] + D33 * k3[i] + D34 * k4[i] + D35 * k5[i];
            }
            double t_ev = t_new;
            int k_ev = -1, fail = 0;
            for (int k = 0; k < 6; k++) {
                if (!(g_old[k] > 0 && g_new[k] <= 0)) continue;
                const double tk = brent(m, &d, modes, k, t, t_new, g_old[k], g_new[k],
                                        1e-14, 1e-15, &fail);
                if (fail) goto singular;
                if (tk <= t_ev) { t_ev = tk; k_ev = k; }
            }
            m->ev_t = t_ev;
            m->ev_k = k_ev;
            m->ev_g = g_at(m, &d, modes, k_ev, t_ev, &fail);
            cs->t = t_ev;
            dense_eval(&d, t_ev, cs->y);
            hold_stuck(modes, cs->y);
            cs->h_next = fmax(h, 1e-12);
            return k_ev;
        }
        if (reject) hnew = fmin(hnew, h);
        if (last && fac == 1.0 / 6.0) hnew = fmax(hnew, h_prop);  /* clipped step, growth-limited */
        if (h_restart < 0) h_restart = hnew;
        memcpy(cs->y, ynew, sizeof ynew);
        cs->t = t_new;
        memcpy(g_old, g_new, sizeof g_old);
        pt0 = pt;
        deriv_from(m, cs->y, &pt0, f0);
        reject = 0;
        have_jac = 0;
        nsing = 0;
        if (last) {
            cs->h_next = h_restart;
            return -1;
        }
        h = hnew;
        continue;
    reject_step:  /* a stage could not be evaluated or the error is not finite */
        m->n_rejected++;
        reject = 1;
        h *= 0.25;
        continue;
    }
singular:
    msg_set(m, "mass matrix not positive definite at t = %.9g s", cs->t);
    return -2;
}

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
    static const char *U_NAMES[U_LEN] = {"M1", "M2", "M1st", "M2st"};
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
