/*
 * checks_control.h - the checked calls of the closed loop's entry points:
 * friction, controller_init/step/step_timed/reset (the state kept on a refused
 * sample, safe actions, saturation, the watchdog), plant_init/step/run (the
 * state kept on a failed step) and simulate.
 */
#ifndef CCGEN_TESTS_C_CHECKS_CONTROL_H
#define CCGEN_TESTS_C_CHECKS_CONTROL_H

#include "checks_core.h"

/* ---- friction ------------------------------------------------------------ */

CC_UNUSED static int checked_friction(const pcfg_t *cfg, const double *qd)
{
    double tau[N];
    int s;
    ctx_set("friction", NULL, qd, NULL, NULL);
    fill(tau, N, NAN);
    s = M(friction)(cfg, qd, tau);
    check_status(s, SET_FRICTION, "friction: documented status");
    check_out(s, tau, N, "friction: tau_f = 0 on error", "friction: tau_f finite");
    if (cfg && qd) {
        CHECK((s == ST_INPUT) == !usable(qd, N), "friction: NONFINITE_INPUT iff qdot is refused");
    }
    return s;
}

/* ---- controller ---------------------------------------------------------- */

CC_UNUSED static int checked_ctl_init(ctl_t *c, const ccfg_t *cfg)
{
    int s;
    ctx_set("controller_init", cfg ? cfg->goal : NULL, NULL, NULL, NULL);
    if (c) {
        fill(c->g_goal, N, NAN);
    }
    s = M(controller_init)(c, cfg);
    check_status(s, SET_INIT, "controller_init: documented status");
    if (c && s != ST_CONFIG && s != ST_NULL) {
        /* g(q_d) is init's output; on a sigma failure at the goal it is 0 */
        check_out(s, c->g_goal, N, "controller_init: g(q_d) = 0 on error", "controller_init: g(q_d) finite");
        CHECK(isfinite(c->period_s) && c->period_s > 0.0, "controller_init: period finite and > 0");
    }
    return s;
}

/* One controller sample (timed: dt; else the nominal period), with every check; cfg is
 * the configuration c was initialised with. Only the state fields the header documents
 * for every mechanism are read (q_prev, v_filt, primed, safe, the counters, period_s). */
CC_UNUSED static int checked_ctl_step(ctl_t *c, const ccfg_t *cfg, const double *q, const double *qd, double dt, int timed,
        double *u_out)
{
    double u[N];
    ctl_t before;
    int s, i;
    ctx_set(timed ? "controller_step_timed" : "controller_step", q, qd, NULL, NULL);
    ctx_dt = timed ? dt : (c ? c->period_s : NAN);
    if (c) {
        before = *c;
    } else {
        memset(&before, 0, sizeof before);
    }
    fill(u, N, NAN);
    s = timed ? M(controller_step_timed)(c, q, qd, dt, u) : M(controller_step)(c, q, qd, u);
    check_status(s, SET_STEP, "controller_step: documented status");
    check_out(s, u, N, "controller_step: u = 0 on error", "controller_step: u finite");
    if (c && q && s != ST_NULL) {
        int exact = cfg->velocity == U(VELOCITY_EXACT);
        double d = timed ? dt : before.period_s;
        int refused = !usable(q, N) || (exact && (!qd || !usable(qd, N))) || dt_refused(d);
        int late = !(fabs(d - before.period_s) <= cfg->max_jitter_s);
        if (refused) {
            CHECK(s == ST_INPUT, "controller_step: a refused input gives NONFINITE_INPUT");
        }
        if (is_error(s)) {
            CHECK(same_bits(c->q_prev, before.q_prev, N) && same_bits(c->v_filt, before.v_filt, N)
                  && c->primed == before.primed,
                  "controller_step: on error the filter and previous sample are kept");
            CHECK(c->bad_total == before.bad_total + 1 || before.bad_total == INT_MAX,
                  "controller_step: an error counts as a refused sample");
        }
        if (s == ST_LATE) {
            CHECK(late, "controller_step: LATE_SAMPLE only when |dt - T| > max_jitter");
        }
        if (!refused && late && !is_error(s)) {
            CHECK(s == ST_LATE || s == ST_SAFE_REGION || s == ST_SAFE_SING || s == ST_WATCHDOG,
                  "controller_step: a late sample is LATE_SAMPLE (or safe mode)");
        }
        if (before.safe == ST_WATCHDOG && !is_error(s)) {
            CHECK(s == ST_WATCHDOG, "controller_step: the watchdog holds until reset");
        }
        if (s == ST_SAFE_REGION || s == ST_SAFE_SING || s == ST_WATCHDOG) {
            CHECK(c->safe == s, "controller_step: a safe status is the controller's safe mode");
            if (cfg->safe_action == U(SAFE_ZERO_TORQUE)) {
                CHECK(all_zero(u, N), "controller_step: safe mode zero_torque gives u = 0");
            }
        }
        for (i = 0; i < N; ++i) {
            CHECK(!(fabs(u[i]) > cfg->torque_limit[i]), "controller_step: |u| <= torque_limit");
        }
        CHECK(c->bad_total >= before.bad_total && c->late_total >= before.late_total,
              "controller_step: the counters never decrease");
    }
    if (u_out) {
        copyv(u_out, u, N);
    }
    return s;
}

CC_UNUSED static int checked_ctl_reset(ctl_t *c)
{
    int s;
    ctx_set("controller_reset", NULL, NULL, NULL, NULL);
    s = M(controller_reset)(c);
    check_status(s, SET_RESET, "controller_reset: documented status");
    if (c) {
        CHECK(s == ST_OK && c->safe == 0 && c->primed == 0 && c->misses == 0,
              "controller_reset: leaves safe mode and forgets the previous sample");
    }
    return s;
}

/* ---- plant -------------------------------------------------------------- */

CC_UNUSED static int checked_plant_init(plant_t *p, const pcfg_t *cfg, const double *q0, const double *qd0)
{
    int s;
    ctx_set("plant_init", q0, qd0, NULL, NULL);
    s = M(plant_init)(p, cfg, q0, qd0);
    check_status(s, SET_PLANT_INIT, "plant_init: documented status");
    if (p && cfg && q0 && qd0 && s != ST_CONFIG) {   /* the configuration is checked first */
        CHECK((s == ST_INPUT) == (!usable(q0, N) || !usable(qd0, N)),
              "plant_init: NONFINITE_INPUT iff q0 or qdot0 is refused");
    }
    if (s == ST_OK) {
        CHECK(all_finite(p->q, N) && all_finite(p->qdot, N) && all_finite(p->qp, NF)
              && isfinite(p->h) && p->h > 0.0 && p->substeps >= 1 && p->substeps <= U(MAX_SUBSTEPS),
              "plant_init: a finite state, 1 <= substeps <= MAX_SUBSTEPS");
    }
    return s;
}

CC_UNUSED static int checked_plant_step(plant_t *p, const double *u)
{
    plant_t before;
    int s;
    ctx_set("plant_step", p ? p->q : NULL, p ? p->qdot : NULL, u, NULL);
    if (p) {
        before = *p;
    } else {
        memset(&before, 0, sizeof before);
    }
    s = M(plant_step)(p, u);
    check_status(s, SET_PLANT_STEP, "plant_step: documented status");
    if (p && u) {
        if (!usable(u, N)) {
            CHECK(s == ST_INPUT, "plant_step: a refused u gives NONFINITE_INPUT");
        }
        if (s != ST_OK) {
            CHECK(same_bits(p->q, before.q, N) && same_bits(p->qdot, before.qdot, N)
                  && same_bits(p->qp, before.qp, NF), "plant_step: on error the state is left as it was");
        }
        CHECK(all_finite(p->q, N) && all_finite(p->qdot, N) && all_finite(p->qp, NF), "plant_step: state finite");
    }
    return s;
}

/* plant_run on n samples of u (n*N doubles; n may be 0 or negative). */
CC_UNUSED static int checked_plant_run(const pcfg_t *cfg, const double *q0, const double *qd0, long n, const double *u)
{
    long rows = n > 0 ? n : 1, done = -1, k;
    double *log = (double *)malloc((size_t)rows * 2 * N * sizeof(double));
    int s;
    if (!log) {
        CHECK(0, "plant_run: out of memory in the harness");
        return -1;
    }
    fill(log, rows * 2 * N, NAN);
    ctx_set("plant_run", q0, qd0, NULL, NULL);
    s = M(plant_run)(cfg, q0, qd0, n, u, log, &done);
    check_status(s, SET_RUN, "plant_run: documented status");
    CHECK(s == ST_NULL || (done >= 0 && done <= (n > 0 ? n : 0)), "plant_run: 0 <= n_done <= n_samples");
    if (s != ST_NULL) {
        CHECK(all_finite(log, (done > 0 ? done : 0) * 2 * N), "plant_run: the valid rows are finite");
        if (s == ST_OK) {
            CHECK(done == (n > 0 ? n : 0), "plant_run: OK fills every row");
        }
        for (k = 0; k + 1 < done; ++k) {
            CHECK(usable(u + k * N, N), "plant_run: rows past a refused u are not valid");
        }
        if (done >= 1) {
            CHECK(same_bits(log, q0, N) && same_bits(log + N, qd0, N), "plant_run: row 0 is (q0, qdot0)");
        }
    }
    free(log);
    return s;
}

/* simulate n samples (n may be 0 or negative). */
CC_UNUSED static int checked_simulate(const ccfg_t *cc, const pcfg_t *pc, const double *q0, const double *qd0, long n)
{
    long rows = n > 0 ? n : 1, done = -1, k;
    double *log = (double *)malloc((size_t)rows * NLOG * sizeof(double));
    int *st = (int *)malloc((size_t)rows * sizeof(int));
    int s;
    if (!log || !st) {
        CHECK(0, "simulate: out of memory in the harness");
        free(log);
        free(st);
        return -1;
    }
    fill(log, rows * NLOG, NAN);
    for (k = 0; k < rows; ++k) st[k] = -1;
    ctx_set("simulate", q0, qd0, NULL, NULL);
    s = M(simulate)(cc, pc, q0, qd0, n, log, st, &done);
    check_status(s, SET_RUN, "simulate: documented status");
    CHECK(s == ST_NULL || (done >= 0 && done <= (n > 0 ? n : 0)), "simulate: 0 <= n_done <= n_samples");
    if (s != ST_NULL) {
        CHECK(all_finite(log, (done > 0 ? done : 0) * NLOG), "simulate: the valid log rows are finite");
        for (k = 0; k < done; ++k) {
            CHECK(in_set(st[k], SET_STEP), "simulate: every row's status is documented");
        }
        if (done >= 1) {
            CHECK(log[0] == 0.0 && same_bits(log + 1, q0, N) && same_bits(log + 1 + N, qd0, N),
                  "simulate: row 0 is (0, q0, qdot0, u)");
        }
        if (s == ST_OK) {
            CHECK(done == n, "simulate: OK fills every row");
        } else if (done > 0) {
            CHECK(st[done - 1] != ST_OK, "simulate: the last row of a stopped run carries an error");
        }
        if (n < 1) {
            CHECK(s == ST_CONFIG, "simulate: n_samples < 1 is BAD_CONFIG");
        }
    }
    free(log);
    free(st);
    return s;
}

#endif /* CCGEN_TESTS_C_CHECKS_CONTROL_H */
