/* RODAS4 (Hairer and Wanner, rodas.f) with dense output, the events located on it by Brent's
 * method, and one integration segment between friction transitions (segment()).
 * Part of the stepper's translation unit: included by stepper.c after friction.c.
 */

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
