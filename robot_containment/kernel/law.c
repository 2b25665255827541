/*
 * The control law (5)-(8) with the saturation (2) and the joint-limit guard. With A = Jr Jr^T
 * (+ mu^2 I near singularities), active limit rows S, and z_S = -(q_S - b_S) on them
 * (docs/specification.rst, "The law"; docs/mathematics.rst):
 *     w  = Xd_ref - e,   w' = w - J z_S,     v = w' - Jr psi_r,   s = A^-1 v
 *     zeta    = Jr^T s + psi_r + z_S
 *     zetadot = Jr_dot^T s + Jr^T A^-1 (v_dot - A_dot s) + psi_r_dot + z_S_dot
 *     tau     = M zetadot + C zeta + G - J^T f - S^T f_S - Sigma (qd - zeta)
 * which, with no active limit, is eq. (6)-(8) with the corrections of docs/specification.rst.
 */
#include "kernel.h"

/* The work areas in `work`, in order; work_size (layout.c) is their total length. */
void work_views(Law *self, Work *W)
{
    const int n = self->n, m = self->m;
    double *p = PTR(self->work);
    W->J = p; p += m * n;
    W->Jd = p; p += m * n;
    W->Jr = p; p += m * n;
    W->Jdr = p; p += m * n;
    W->psi = p; p += n;
    W->psid = p; p += n;
    W->psir = p; p += n;
    W->psird = p; p += n;
    W->zS = p; p += n;
    W->zSd = p; p += n;
    W->e = p; p += m;
    W->edot = p; p += m;
    W->w = p; p += m;
    W->wdot = p; p += m;
    W->v = p; p += m;
    W->vdot = p; p += m;
    W->s = p; p += m;
    W->sd = p; p += m;
    W->rhs = p; p += m;
    W->f = p; p += m;
    W->A = p; p += m * m;
    W->Adot = p; p += m * m;
    W->L = p; p += m * m;
    W->U = p; p += m * m;
    W->B = p; p += m * m;
    W->frame_scratch = p; p += 6 * self->frames;
    W->zeta_free = p; p += n;
    W->guard_zone = p; p += n;
    W->previous = p; p += n;
}

/* zeta and zetadot for the active set `active` (entries -1, 0, +1). Returns the status bits
   of the solve (damped / singular) and writes manipulability and mu^2. */
static int law_solve(Law *self, Work *W, const double *q, const double *qd, const double *active, double *zeta,
                     double *zetadot, double *manipulability, double *mu2_out, int rates)
{
    const int n = self->n, m = self->m;
    const double *lo = PTR(self->guard_lower), *hi = PTR(self->guard_upper);
    for (int j = 0; j < n; j++) {
        if (fabs(active[j]) == 2.0) { /* a velocity row: zeta_j = +-speed_j, constant */
            W->zS[j] = active[j] < 0.0 ? -PTR(self->guard_speed)[j] : PTR(self->guard_speed)[j];
            W->zSd[j] = 0.0;
            W->psir[j] = 0.0;
            W->psird[j] = 0.0;
        } else if (active[j] != 0.0) {
            const double bound = active[j] < 0.0 ? lo[j] : hi[j];
            W->zS[j] = -(q[j] - bound);
            W->zSd[j] = -qd[j];
            W->psir[j] = 0.0;
            W->psird[j] = 0.0;
        } else {
            W->zS[j] = 0.0;
            W->zSd[j] = 0.0;
            W->psir[j] = W->psi[j];
            W->psird[j] = W->psid[j];
        }
    }
    for (int i = 0; i < m; i++) {
        double acc = W->w[i], accd = W->wdot[i];
        for (int j = 0; j < n; j++) {
            const double Jij = W->J[i * n + j], Jdij = W->Jd[i * n + j];
            const int free = active[j] == 0.0;
            W->Jr[i * n + j] = free ? Jij : 0.0;
            W->Jdr[i * n + j] = free ? Jdij : 0.0;
            acc -= Jij * W->zS[j];
            accd -= Jdij * W->zS[j] + Jij * W->zSd[j];
        }
        /* v = w' - Jr psi_r and its rate */
        for (int j = 0; j < n; j++) {
            acc -= W->Jr[i * n + j] * W->psir[j];
            accd -= W->Jdr[i * n + j] * W->psir[j] + W->Jr[i * n + j] * W->psird[j];
        }
        W->v[i] = acc;
        W->vdot[i] = accd;
    }
    for (int i = 0; i < m; i++)
        for (int k = 0; k < m; k++) {
            double acc = 0.0, accd = 0.0;
            for (int j = 0; j < n; j++) {
                acc += W->Jr[i * n + j] * W->Jr[k * n + j];
                accd += W->Jdr[i * n + j] * W->Jr[k * n + j] + W->Jr[i * n + j] * W->Jdr[k * n + j];
            }
            W->A[i * m + k] = acc;
            W->Adot[i * m + k] = accd;
        }
    /* Singularity policy: mu^2 = mu_max^2 (1 - det / det_threshold) below the threshold, with its exact rate. */
    int status = 0;
    const double det = determinant(W->A, W->U, m);
    *manipulability = sqrt(det > 0.0 ? det : 0.0);
    double mu2 = 0.0;
    if (det < self->det_threshold) {
        status |= STATUS_DAMPED;
        mu2 = self->mu_max2 * (1.0 - (det > 0.0 ? det : 0.0) / self->det_threshold);
        double mu2_rate = 0.0;
        if (det > 0.0 && rates)
            mu2_rate = -self->mu_max2 * determinant_rate(W->A, W->Adot, W->B, W->U, m) / self->det_threshold;
        for (int i = 0; i < m; i++) {
            W->A[i * m + i] += mu2;
            W->Adot[i * m + i] += mu2_rate;
        }
    }
    *mu2_out = mu2;
    const int ok = cholesky(W->A, W->L, m);
    for (int i = 0; i < m; i++) {
        W->s[i] = 0.0;
        W->sd[i] = 0.0;
    }
    if (ok) {
        cholesky_solve(W->L, W->v, W->s, m);
        if (rates) {
            for (int i = 0; i < m; i++) {
                double acc = W->vdot[i];
                for (int k = 0; k < m; k++)
                    acc -= W->Adot[i * m + k] * W->s[k];
                W->rhs[i] = acc;
            }
            cholesky_solve(W->L, W->rhs, W->sd, m);
        }
    } else {
        status |= STATUS_SINGULAR;
    }
    for (int j = 0; j < n; j++) {
        double acc = W->psir[j] + W->zS[j], accd = W->psird[j] + W->zSd[j];
        for (int i = 0; i < m; i++) {
            acc += W->Jr[i * n + j] * W->s[i];
            accd += W->Jdr[i * n + j] * W->s[i] + W->Jr[i * n + j] * W->sd[i];
        }
        zeta[j] = acc;
        if (zetadot != NULL)
            zetadot[j] = accd;
    }
    return status;
}

/* The signals of `out`, in the order of OUT_* (kernel.h). */
void output_views(Law *self, Outputs *o)
{
    const int n = self->n, m = self->m;
    double *out = PTR(self->out);
    double **fields[] = {&o->tau, &o->applied, &o->e, &o->edot, &o->zeta, &o->zetadot, &o->phi, &o->delta,
                         &o->psi, &o->X, &o->active};
    for (int k = 0; k < FIRST_SCALAR; k++)
        *fields[k] = out + out_offset(k, n, m);
    o->scalars = out + out_offset(FIRST_SCALAR, n, m);
}

/* zeta, zetadot (for the active set in o.active), the nonlinearity, the torque and the storage
   terms. Returns the status bits, or -1 with a Python exception set when the callback raised. */
static int law_finish(Law *self, Work *W, Outputs *o, const double *q, const double *qd, const double *ref,
                      const double *held)
{
    const int n = self->n, m = self->m;
    const double *M = PTR(self->M), *C = PTR(self->C), *g = PTR(self->g);
    const double *friction = PTR(self->friction);  /* rows: b, c, v_c (kernel.h) */
    const double *phi_gain = PTR(self->phi), *lam = PTR(self->lam), *b = PTR(self->b);
    const double *sigma = PTR(self->sigma), *limits = PTR(self->limits);
    const double *lo = PTR(self->guard_lower), *hi = PTR(self->guard_upper);
    const double *guard_gain = PTR(self->guard_gain);
    int status = 0;
    for (int j = 0; j < n; j++)
        status |= fabs(o->active[j]) == 1.0 ? STATUS_LIMIT : (o->active[j] != 0.0 ? STATUS_SPEED : 0);
    double manip, mu2;
    status |= law_solve(self, W, q, qd, o->active, o->zeta, o->zetadot, &manip, &mu2, 1);

    /* Nonlinearity P(e) and dP/de: b atan(e), or the user's function through the callback. */
    const double *user = NULL;
    if (self->nonlinearity != NULL) {
        memcpy(PTR(self->user_e), W->e, sizeof(double) * m);
        PyObject *r = PyObject_CallNoArgs(self->nonlinearity);
        if (r == NULL)
            return -1;
        Py_DECREF(r);
        user = PTR(self->user_p);
    }
    double dissipation = 0.0, potential = 0.0;
    for (int i = 0; i < m; i++) {
        const double p = user ? user[i] : b[i] * atan(W->e[i]);
        const double dp = user ? user[m + i] : b[i] / (1.0 + W->e[i] * W->e[i]);
        W->f[i] = dp * phi_gain[i] * p + lam[i] * W->edot[i];
        dissipation += W->e[i] * dp * phi_gain[i] * p + W->edot[i] * lam[i] * W->edot[i];
        potential += 0.5 * phi_gain[i] * p * p + 0.5 * lam[i] * W->e[i] * W->e[i];
    }
    /* Delta = M zetadot + C zeta + G + F(zeta) - J^T f - S^T f_S, F(zeta)_i = b_i zeta_i + c_i tanh(zeta_i / v_i);
       tau = Delta - Sigma phi (8); applied = S(tau) (2). */
    double upsilon = 0.0, kinetic = 0.0, storage_rate = 0.0;
    int finite = 1;
    for (int i = 0; i < n; i++)
        o->phi[i] = qd[i] - o->zeta[i];
    for (int i = 0; i < n; i++) {
        double inertial = 0.0, mphi = 0.0;
        for (int j = 0; j < n; j++) {
            const double Mij = i <= j ? M[i + n * j] : M[j + n * i];
            inertial += Mij * o->zetadot[j] + C[i + n * j] * o->zeta[j];
            mphi += Mij * o->phi[j];
        }
        kinetic += 0.5 * o->phi[i] * mphi;
        double jf = 0.0, jl = 0.0;
        for (int k = 0; k < m; k++) {
            jf += W->J[k * n + i] * W->f[k];
            jl += W->J[k * n + i] * lam[k] * W->edot[k];
        }
        if (fabs(o->active[i]) == 1.0) {
            const double el = q[i] - (o->active[i] < 0.0 ? lo[i] : hi[i]), eld = qd[i];
            const double p = atan(el), dp = 1.0 / (1.0 + el * el);
            jf += dp * guard_gain[i] * p + guard_gain[i] * eld;  /* the limit row's Phi and Lambda are both guard_gain */
            dissipation += el * dp * guard_gain[i] * p + eld * guard_gain[i] * eld;
            potential += 0.5 * guard_gain[i] * p * p + 0.5 * guard_gain[i] * el * el;
        }
        const double ups = fabs(inertial - jl);
        if (ups > upsilon)
            upsilon = ups;
        const double feed = friction[i] * o->zeta[i] + friction[n + i] * tanh(o->zeta[i] / friction[2 * n + i]);
        o->delta[i] = inertial + g[i] + feed - jf;
        o->tau[i] = o->delta[i] - sigma[i] * o->phi[i];
        const double clipped = o->tau[i] > limits[i] ? limits[i] : (o->tau[i] < -limits[i] ? -limits[i] : o->tau[i]);
        o->applied[i] = held ? held[i] : clipped;
        storage_rate += -o->phi[i] * (o->applied[i] - o->delta[i]);
        if (!(isfinite(o->tau[i]) && isfinite(q[i]) && isfinite(qd[i])))
            finite = 0;
    }
    for (int i = 0; i < 3 * m; i++)
        if (!isfinite(ref[i]))
            finite = 0;
    if (!finite)
        status |= STATUS_NONFINITE;
    o->scalars[SC_MANIP] = manip;
    o->scalars[SC_DAMPING] = mu2;
    o->scalars[SC_DISSIPATION] = dissipation;
    o->scalars[SC_STORAGE_RATE] = storage_rate;
    o->scalars[SC_UPSILON] = upsilon;
    o->scalars[SC_KINETIC] = kinetic;
    o->scalars[SC_POTENTIAL] = potential;
    o->scalars[SC_STATUS] = (double)status;
    return status;
}

/* Velocity guard, after a law_finish with the rows in `active`: each free joint whose zeta
   exceeds its bound speed_j in magnitude becomes a velocity row (active = +-2: zeta_j = +-speed_j,
   its column removed from J). Returns 1 when a row was added (finish again), else 0. */
static int speed_rows(Law *self, const double *zeta, double *active)
{
    const double *speed = PTR(self->guard_speed);
    int added = 0;
    for (int j = 0; j < self->n; j++)
        if (active[j] == 0.0 && fabs(zeta[j]) > speed[j]) {
            active[j] = zeta[j] > 0.0 ? 2.0 : -2.0;
            added = 1;
        }
    return added;
}

/* Evaluate the law at (q, qd) for the reference rows ref = (X_ref, Xd_ref, Xdd_ref). With
   `decide` set, the limit guard's active set is chosen anew (the joints beyond a guard boundary
   whose free solution moves further out); otherwise the previous active set is kept (RK4's
   later stages). When the set changes, the jump of V between the two sets at this state is
   recorded (`storage_jump`). `held` (or NULL) replaces the saturated command as the applied
   torque (sample-and-hold control): the storage rate then uses it. Returns the status bits, or -1
   with a Python exception set when a callback raised. */
int law_eval(Law *self, const double *q, const double *qd, const double *ref, int decide, const double *held)
{
    const int n = self->n, m = self->m;
    Work W;
    Outputs o;
    work_views(self, &W);
    output_views(self, &o);
    const double *xr = ref, *xdr = ref + m, *xddr = ref + 2 * m;
    const double *H = PTR(self->H), *c = PTR(self->c), *extra = PTR(self->psi_extra);

    taskmap_eval(&self->tm, qd, o.X, W.J, W.Jd, W.frame_scratch);
    /* Sub-task Psi = extra - (H q - c), Psi_dot = extra_dot - H qd (Section VI). */
    for (int i = 0; i < n; i++) {
        double acc = extra[i] + c[i], accd = extra[n + i];
        for (int j = 0; j < n; j++) {
            acc -= H[i * n + j] * q[j];
            accd -= H[i * n + j] * qd[j];
        }
        W.psi[i] = acc;
        W.psid[i] = accd;
        o.psi[i] = acc;
    }
    /* Errors (5) and w = Xd_ref - e. */
    for (int i = 0; i < m; i++) {
        double acc = 0.0;
        for (int j = 0; j < n; j++)
            acc += W.J[i * n + j] * qd[j];
        W.e[i] = o.X[i] - xr[i];
        W.edot[i] = acc - xdr[i];
        W.w[i] = xdr[i] - W.e[i];
        W.wdot[i] = xddr[i] - W.edot[i];
        o.e[i] = W.e[i];
        o.edot[i] = W.edot[i];
    }
    o.scalars[SC_JUMP] = 0.0;
    int changed = 0;
    if (decide && self->guard_on) {
        /* Joint-limit guard: the joints beyond a boundary whose free solution moves further out. */
        int any = 0;
        for (int j = 0; j < n; j++) {
            W.previous[j] = o.active[j];
            o.active[j] = 0.0;
            W.guard_zone[j] = 0.0;
            if (q[j] <= PTR(self->guard_lower)[j])
                W.guard_zone[j] = -1.0;
            else if (q[j] >= PTR(self->guard_upper)[j])
                W.guard_zone[j] = 1.0;
            any |= W.guard_zone[j] != 0.0;
        }
        if (any) {
            double manip, mu2;
            law_solve(self, &W, q, qd, o.active, W.zeta_free, NULL, &manip, &mu2, 0);
            for (int j = 0; j < n; j++)
                if (W.guard_zone[j] * W.zeta_free[j] > 0.0)
                    o.active[j] = W.guard_zone[j];
        }
    }
    if (decide && self->speed_on)
        for (int j = 0; j < n; j++) { /* the velocity rows are chosen anew below, from zeta without them */
            if (!self->guard_on)
                W.previous[j] = o.active[j];
            if (fabs(o.active[j]) == 2.0)
                o.active[j] = 0.0;
        }
    int status = law_finish(self, &W, &o, q, qd, ref, held);
    for (int pass = 0; status >= 0 && decide && self->speed_on && pass < n && speed_rows(self, o.zeta, o.active); pass++)
        status = law_finish(self, &W, &o, q, qd, ref, held);
    if (status < 0)
        return -1;
    if (decide && (self->guard_on || self->speed_on))
        for (int j = 0; j < n; j++)
            changed |= o.active[j] != W.previous[j];
    if (changed) {
        /* V at this state with the previous active set, then with the new one. */
        double *chosen = W.guard_zone; /* reuse: keep the new set while evaluating the old */
        for (int j = 0; j < n; j++) {
            chosen[j] = o.active[j];
            o.active[j] = W.previous[j];
        }
        if (law_finish(self, &W, &o, q, qd, ref, held) < 0)
            return -1;
        const double before = o.scalars[SC_KINETIC] + o.scalars[SC_POTENTIAL];
        for (int j = 0; j < n; j++)
            o.active[j] = chosen[j];
        status = law_finish(self, &W, &o, q, qd, ref, held);
        o.scalars[SC_JUMP] = o.scalars[SC_KINETIC] + o.scalars[SC_POTENTIAL] - before;
    }
    self->status = status;
    return status;
}
