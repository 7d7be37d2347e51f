/* The cart's model as cart.Cart evaluates it: coordinates, friction limits, the equations of
 * motion at a point (generated.c), the derivative, the friction events, the resolution of the
 * stick-slip modes, breakaway, fast stops and the plastic impulse that stops an element.
 * Part of the stepper's translation unit: included by stepper.c after its types and messages.
 */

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
