/*
 * checks.h - the checked calls of every entry point, shared by harness.c and fuzz.c.
 *
 * Each checked_* / probe_* function calls entry points with NaN-prefilled
 * outputs and checks, after every call:
 *   - the status is in the documented set for that entry point;
 *   - on statuses 1..7 every (non-NULL) output is exactly 0;
 *   - no output is ever NaN or infinite;
 *   - a refused input (NaN, infinite or beyond +-INPUT_LIMIT) gives NONFINITE_INPUT;
 *   - the documented relations between entry points (sigma = sigma_from(NULL),
 *     model's g = gravity, det below DET_TOL iff NEAR_SINGULAR, batch rows =
 *     single calls, the state kept on a refused controller sample or a failed
 *     plant step, safe actions, saturation, ...).
 *
 * The includer defines check_hook() (count, or abort for libFuzzer) and may
 * read the context (ctx_*) to print the failing inputs.
 */
#ifndef CCGEN_TESTS_C_CHECKS_H
#define CCGEN_TESTS_C_CHECKS_H

#include <limits.h>
#include <stdio.h>
#include <stdlib.h>

#include "common.h"

/* ok: the property held; what: a short description. Defined by the includer. */
static void check_hook(int ok, const char *file, int line, const char *what);
#define CHECK(cond, what) check_hook(!!(cond), __FILE__, __LINE__, (what))

/* ---- the context of the current call (printed with a failure) --------- */

static const char *ctx_fn = "";
static double ctx_q[N], ctx_qd[N], ctx_u[N], ctx_guess[NF], ctx_dt;
static int ctx_has_guess, ctx_has_q, ctx_has_qd, ctx_has_u;
static const char *ctx_note;   /* set by a caller for the calls that follow; printed with a failure */

static void ctx_set(const char *fn, const double *q, const double *qd, const double *u, const double *guess)
{
    ctx_fn = fn;
    ctx_has_q = q != NULL;
    ctx_has_qd = qd != NULL;
    ctx_has_u = u != NULL;
    ctx_has_guess = guess != NULL;
    if (q) copyv(ctx_q, q, N);
    if (qd) copyv(ctx_qd, qd, N);
    if (u) copyv(ctx_u, u, N);
    if (guess) copyv(ctx_guess, guess, NF);
    ctx_dt = NAN;
}

static void print_vec(FILE *f, const char *name, const double *x, int n)
{
    int i;
    fprintf(f, " %s=(", name);
    for (i = 0; i < n; ++i) {
        fprintf(f, "%s%.17g", i ? ", " : "", x[i]);
    }
    fprintf(f, ")");
}

static void ctx_print(FILE *f)
{
    fprintf(f, "  in %s_%s:", MECH_NAME, ctx_fn);
    if (ctx_has_q) print_vec(f, "q", ctx_q, N);
    if (ctx_has_qd) print_vec(f, "qdot", ctx_qd, N);
    if (ctx_has_u) print_vec(f, "u", ctx_u, N);
    if (ctx_has_guess) print_vec(f, "guess", ctx_guess, NF);
    if (!isnan(ctx_dt)) fprintf(f, " dt=%.17g", ctx_dt);
    if (ctx_note) fprintf(f, " [%s]", ctx_note);
    fprintf(f, "\n");
}

/* status in set; on 1..7 the output is exactly 0, else it is finite */
static void check_status(int st, unsigned set, const char *what)
{
    CHECK(in_set(st, set), what);
}

static void check_out(int st, const double *x, long n, const char *what_zero, const char *what_finite)
{
    if (!x) {
        return;
    }
    if (is_error(st)) {
        CHECK(all_zero(x, n), what_zero);
    }
    CHECK(all_finite(x, n), what_finite);
}

static int same_bits(const double *a, const double *b, long n)
{
    return memcmp(a, b, (size_t)n * sizeof(double)) == 0;
}

static int close_rel(const double *a, const double *b, long n, double tol)
{
    long i;
    for (i = 0; i < n; ++i) {
        if (!(fabs(a[i] - b[i]) <= tol * (1.0 + fabs(b[i])))) {
            return 0;
        }
    }
    return 1;
}

/* ---- the reduced model ------------------------------------------------- */

/* The model statuses that follow sigma's (solve_regular): the same failure, or OK/NONFINITE_RESULT on OK. */
static int follows_sigma(int st, int st_sigma)
{
    return st_sigma == ST_OK ? (st == ST_OK || st == ST_RESULT) : st == st_sigma;
}

/*
 * Every single-row model entry point at (q, qdot, u), sigma_from and the other
 * *_from with guess (which may be NULL), and their relations. Returns sigma's status.
 */
static int probe_model(const double *q, const double *qd, const double *u, const double *guess)
{
    double qp[NF], qp_from[NF], res[1], D[NN], Cqd[N], g[N], qp_model[NF], C[NN], grav[N];
    double grav_from[N], qp_grav[NF], V[1], det[1], qdd[N], qdd_from[N], qp_fd[NF];
    double qp_null[NF], res_null[1];
    int ref_q = !usable(q, N), ref_qd = !usable(qd, N), ref_u = !usable(u, N);
    int s_sigma, s, s_det;

    ctx_set("sigma", q, NULL, NULL, NULL);
    fill(qp, NF, NAN);
    s_sigma = M(sigma)(q, qp);
    check_status(s_sigma, SET_MODEL, "sigma: documented status");
    check_out(s_sigma, qp, NF, "sigma: qp = 0 on error", "sigma: qp finite");
    CHECK((s_sigma == ST_INPUT) == ref_q, "sigma: NONFINITE_INPUT iff q is refused");

    ctx_set("sigma_from", q, NULL, NULL, NULL);
    fill(qp_null, NF, NAN);
    fill(res_null, 1, NAN);
    s = M(sigma_from)(q, NULL, qp_null, res_null);
    check_status(s, SET_MODEL, "sigma_from(guess NULL): documented status");
    check_out(s, qp_null, NF, "sigma_from: qp = 0 on error", "sigma_from: qp finite");
    check_out(s, res_null, 1, "sigma_from: residual = 0 on error", "sigma_from: residual finite");
    CHECK(s == s_sigma && same_bits(qp_null, qp, NF), "sigma_from(guess NULL) = sigma");
    if (s == ST_OK) {
        CHECK(res_null[0] >= 0.0 && res_null[0] <= 1e-8, "sigma_from: OK has residual <= 1e-8 m");
    }
    if (guess) {
        ctx_set("sigma_from", q, NULL, NULL, guess);
        fill(qp_from, NF, NAN);
        fill(res, 1, NAN);
        s = M(sigma_from)(q, guess, qp_from, res);
        check_status(s, SET_MODEL, "sigma_from: documented status");
        check_out(s, qp_from, NF, "sigma_from: qp = 0 on error", "sigma_from: qp finite");
        check_out(s, res, 1, "sigma_from: residual = 0 on error", "sigma_from: residual finite");
        CHECK((s == ST_INPUT) == ref_q, "sigma_from: NONFINITE_INPUT iff q is refused");
        if (s == ST_OK) {
            CHECK(res[0] >= 0.0 && res[0] <= 1e-8, "sigma_from: OK has residual <= 1e-8 m");
        }
    }

    ctx_set("det", q, NULL, NULL, NULL);
    fill(det, 1, NAN);
    s_det = M(det)(q, det);
    check_status(s_det, SET_MODEL, "det: documented status");
    check_out(s_det, det, 1, "det: det = 0 on error", "det: det finite");
    CHECK((s_det == ST_INPUT) == ref_q, "det: NONFINITE_INPUT iff q is refused");
    if (s_det == ST_OK) {
        /* reported even below the threshold: sigma says NEAR_SINGULAR exactly when |det| < DET_TOL */
        CHECK(s_sigma == ST_OK || s_sigma == ST_SINGULAR, "det OK: sigma is OK or NEAR_SINGULAR");
        CHECK((s_sigma == ST_SINGULAR) == !(fabs(det[0]) >= DET_TOL), "det: |det| < DET_TOL iff sigma NEAR_SINGULAR");
    } else {
        CHECK(s_sigma == s_det, "det failed: sigma fails the same way");
    }

    ctx_set("potential", q, NULL, NULL, NULL);
    fill(V, 1, NAN);
    s = M(potential)(q, V);
    check_status(s, SET_MODEL, "potential: documented status");
    check_out(s, V, 1, "potential: V = 0 on error", "potential: V finite");
    CHECK(s_det == ST_OK ? (s == ST_OK || s == ST_RESULT) : s == s_det, "potential: status follows det's");

    ctx_set("gravity", q, NULL, NULL, NULL);
    fill(grav, N, NAN);
    s = M(gravity)(q, grav);
    check_status(s, SET_MODEL, "gravity: documented status");
    check_out(s, grav, N, "gravity: g = 0 on error", "gravity: g finite");
    CHECK(follows_sigma(s, s_sigma), "gravity: status follows sigma's");

    ctx_set("gravity_from", q, NULL, NULL, NULL);
    fill(grav_from, N, NAN);
    fill(qp_grav, NF, NAN);
    s = M(gravity_from)(q, NULL, qp_grav, grav_from);
    check_status(s, SET_MODEL, "gravity_from: documented status");
    check_out(s, grav_from, N, "gravity_from: g = 0 on error", "gravity_from: g finite");
    check_out(s, qp_grav, NF, "gravity_from: qp = 0 on error", "gravity_from: qp finite");
    CHECK(same_bits(grav_from, grav, N), "gravity_from(guess NULL) = gravity");
    if (s == ST_OK) {
        CHECK(same_bits(qp_grav, qp, NF), "gravity_from: qp = sigma(q)");
    }
    if (guess) {
        ctx_set("gravity_from", q, NULL, NULL, guess);
        fill(grav_from, N, NAN);
        fill(qp_grav, NF, NAN);
        s = M(gravity_from)(q, guess, qp_grav, grav_from);
        check_status(s, SET_MODEL, "gravity_from: documented status");
        check_out(s, grav_from, N, "gravity_from: g = 0 on error", "gravity_from: g finite");
        check_out(s, qp_grav, NF, "gravity_from: qp = 0 on error", "gravity_from: qp finite");
        CHECK((s == ST_INPUT) == ref_q, "gravity_from: NONFINITE_INPUT iff q is refused");
    }

    ctx_set("model", q, qd, NULL, NULL);
    fill(qp_model, NF, NAN);
    fill(D, NN, NAN);
    fill(Cqd, N, NAN);
    fill(g, N, NAN);
    s = M(model)(q, qd, qp_model, D, Cqd, g);
    check_status(s, SET_MODEL, "model: documented status");
    check_out(s, qp_model, NF, "model: qp = 0 on error", "model: qp finite");
    check_out(s, D, NN, "model: D = 0 on error", "model: D finite");
    check_out(s, Cqd, N, "model: Cqdot = 0 on error", "model: Cqdot finite");
    check_out(s, g, N, "model: g = 0 on error", "model: g finite");
    CHECK((s == ST_INPUT) == (ref_q || ref_qd), "model: NONFINITE_INPUT iff q or qdot is refused");
    if (!ref_qd) {
        CHECK(follows_sigma(s, s_sigma), "model: status follows sigma's");
    }
    if (s == ST_OK) {
        int i, j, sym = 1, pd = 1;
        CHECK(same_bits(qp_model, qp, NF), "model: qp = sigma(q)");
        CHECK(close_rel(g, grav, N, 1e-9), "model: g = gravity(q)");
        for (i = 0; i < N; ++i) {
            pd = pd && D[i * N + i] > 0.0;
            for (j = 0; j < N; ++j) {
                sym = sym && fabs(D[i * N + j] - D[j * N + i]) <= 1e-9 * (1.0 + fabs(D[i * N + j]));
            }
        }
        CHECK(sym && pd, "model: D symmetric with a positive diagonal");
    }

    ctx_set("coriolis", q, qd, NULL, NULL);
    fill(C, NN, NAN);
    s = M(coriolis)(q, qd, C);
    check_status(s, SET_MODEL, "coriolis: documented status");
    check_out(s, C, NN, "coriolis: C = 0 on error", "coriolis: C finite");
    CHECK((s == ST_INPUT) == (ref_q || ref_qd), "coriolis: NONFINITE_INPUT iff q or qdot is refused");
    if (!ref_qd) {
        CHECK(follows_sigma(s, s_sigma), "coriolis: status follows sigma's");
    }

    ctx_set("forward_dynamics", q, qd, u, NULL);
    fill(qdd, N, NAN);
    s = M(forward_dynamics)(q, qd, u, qdd);
    check_status(s, SET_MODEL, "forward_dynamics: documented status");
    check_out(s, qdd, N, "forward_dynamics: qddot = 0 on error", "forward_dynamics: qddot finite");
    CHECK((s == ST_INPUT) == (ref_q || ref_qd || ref_u),
          "forward_dynamics: NONFINITE_INPUT iff q, qdot or u is refused");
    if (!ref_qd && !ref_u) {
        CHECK(follows_sigma(s, s_sigma), "forward_dynamics: status follows sigma's");
    }
    {
        int s2;
        ctx_set("forward_dynamics_from", q, qd, u, NULL);
        fill(qdd_from, N, NAN);
        fill(qp_fd, NF, NAN);
        s2 = M(forward_dynamics_from)(q, qd, u, NULL, qp_fd, qdd_from);
        check_status(s2, SET_MODEL, "forward_dynamics_from: documented status");
        check_out(s2, qdd_from, N, "forward_dynamics_from: qddot = 0 on error", "forward_dynamics_from: qddot finite");
        check_out(s2, qp_fd, NF, "forward_dynamics_from: qp = 0 on error", "forward_dynamics_from: qp finite");
        CHECK(s2 == s && same_bits(qdd_from, qdd, N), "forward_dynamics_from(guess NULL) = forward_dynamics");
        if (guess) {
            ctx_set("forward_dynamics_from", q, qd, u, guess);
            fill(qdd_from, N, NAN);
            fill(qp_fd, NF, NAN);
            s2 = M(forward_dynamics_from)(q, qd, u, guess, qp_fd, qdd_from);
            check_status(s2, SET_MODEL, "forward_dynamics_from: documented status");
            check_out(s2, qdd_from, N, "forward_dynamics_from: qddot = 0 on error",
                      "forward_dynamics_from: qddot finite");
            check_out(s2, qp_fd, NF, "forward_dynamics_from: qp = 0 on error", "forward_dynamics_from: qp finite");
            CHECK((s2 == ST_INPUT) == (ref_q || ref_qd || ref_u),
                  "forward_dynamics_from: NONFINITE_INPUT iff q, qdot or u is refused");
        }
    }
    return s_sigma;
}

/*
 * Every *_batch on n rows (n may be 0 or negative), compared row by row with
 * the single calls; the return value is the first row's error, else OK.
 * Work arrays come from the caller: q, qd, u (n*N), guess (n*NF).
 */
static void probe_batches(long n, const double *q, const double *qd, const double *u, const double *guess)
{
    long rows = n > 0 ? n : 0, k;
    long cap = rows > 0 ? rows : 1;
    double *a = (double *)malloc((size_t)cap * NF * sizeof(double));
    double *b = (double *)malloc((size_t)cap * NN * sizeof(double));
    double *c = (double *)malloc((size_t)cap * N * sizeof(double));
    double *d = (double *)malloc((size_t)cap * N * sizeof(double));
    double *r1 = (double *)malloc((size_t)cap * sizeof(double));
    int *st = (int *)malloc((size_t)cap * sizeof(int));
    double one_a[NF], one_b[NN], one_c[N], one_d[N], one_r[1];
    int ret, s1, first;

    if (!a || !b || !c || !d || !r1 || !st) {
        CHECK(0, "batch: out of memory in the harness");
        goto done;
    }
#define BATCH_RESET() do { fill(a, cap * NF, NAN); fill(b, cap * NN, NAN); fill(c, cap * N, NAN); \
        fill(d, cap * N, NAN); fill(r1, cap, NAN); for (k = 0; k < cap; ++k) st[k] = -1; } while (0)
#define BATCH_RET(name) do { check_status(ret, SET_MODEL, name ": documented status"); \
        CHECK(ret == first, name ": returns the first row's error"); \
        if (n <= 0) CHECK(st[0] == -1 && isnan(a[0]) && isnan(c[0]), name ": n <= 0 writes nothing"); } while (0)

    /* sigma */
    ctx_set("sigma_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(sigma_batch)(n, q, a, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_a, NF, NAN);
        s1 = M(sigma)(q + k * N, one_a);
        CHECK(st[k] == s1 && same_bits(a + k * NF, one_a, NF), "sigma_batch: row = sigma");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    BATCH_RET("sigma_batch");

    ctx_set("sigma_from_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(sigma_from_batch)(n, q, guess, a, r1, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_a, NF, NAN);
        fill(one_r, 1, NAN);
        s1 = M(sigma_from)(q + k * N, guess + k * NF, one_a, one_r);
        CHECK(st[k] == s1 && same_bits(a + k * NF, one_a, NF) && same_bits(r1 + k, one_r, 1),
              "sigma_from_batch: row = sigma_from");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    BATCH_RET("sigma_from_batch");

    ctx_set("model_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(model_batch)(n, q, qd, a, b, c, d, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_a, NF, NAN);
        fill(one_b, NN, NAN);
        fill(one_c, N, NAN);
        fill(one_d, N, NAN);
        s1 = M(model)(q + k * N, qd + k * N, one_a, one_b, one_c, one_d);
        CHECK(st[k] == s1 && same_bits(a + k * NF, one_a, NF) && same_bits(b + k * NN, one_b, NN)
              && same_bits(c + k * N, one_c, N) && same_bits(d + k * N, one_d, N), "model_batch: row = model");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    BATCH_RET("model_batch");

    ctx_set("coriolis_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(coriolis_batch)(n, q, qd, b, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_b, NN, NAN);
        s1 = M(coriolis)(q + k * N, qd + k * N, one_b);
        CHECK(st[k] == s1 && same_bits(b + k * NN, one_b, NN), "coriolis_batch: row = coriolis");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    check_status(ret, SET_MODEL, "coriolis_batch: documented status");
    CHECK(ret == first, "coriolis_batch: returns the first row's error");

    ctx_set("gravity_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(gravity_batch)(n, q, c, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_c, N, NAN);
        s1 = M(gravity)(q + k * N, one_c);
        CHECK(st[k] == s1 && same_bits(c + k * N, one_c, N), "gravity_batch: row = gravity");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    BATCH_RET("gravity_batch");

    ctx_set("potential_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(potential_batch)(n, q, r1, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_r, 1, NAN);
        s1 = M(potential)(q + k * N, one_r);
        CHECK(st[k] == s1 && same_bits(r1 + k, one_r, 1), "potential_batch: row = potential");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    check_status(ret, SET_MODEL, "potential_batch: documented status");
    CHECK(ret == first, "potential_batch: returns the first row's error");

    ctx_set("det_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(det_batch)(n, q, r1, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_r, 1, NAN);
        s1 = M(det)(q + k * N, one_r);
        CHECK(st[k] == s1 && same_bits(r1 + k, one_r, 1), "det_batch: row = det");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    check_status(ret, SET_MODEL, "det_batch: documented status");
    CHECK(ret == first, "det_batch: returns the first row's error");

    ctx_set("forward_dynamics_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(forward_dynamics_batch)(n, q, qd, u, c, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_c, N, NAN);
        s1 = M(forward_dynamics)(q + k * N, qd + k * N, u + k * N, one_c);
        CHECK(st[k] == s1 && same_bits(c + k * N, one_c, N), "forward_dynamics_batch: row = forward_dynamics");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    BATCH_RET("forward_dynamics_batch");
#undef BATCH_RESET
#undef BATCH_RET
done:
    free(a);
    free(b);
    free(c);
    free(d);
    free(r1);
    free(st);
}

/* ---- friction ------------------------------------------------------------ */

static int checked_friction(const pcfg_t *cfg, const double *qd)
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

static int checked_ctl_init(ctl_t *c, const ccfg_t *cfg)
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
static int checked_ctl_step(ctl_t *c, const ccfg_t *cfg, const double *q, const double *qd, double dt, int timed,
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

static int checked_ctl_reset(ctl_t *c)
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

static int checked_plant_init(plant_t *p, const pcfg_t *cfg, const double *q0, const double *qd0)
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

static int checked_plant_step(plant_t *p, const double *u)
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
static int checked_plant_run(const pcfg_t *cfg, const double *q0, const double *qd0, long n, const double *u)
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
static int checked_simulate(const ccfg_t *cc, const pcfg_t *pc, const double *q0, const double *qd0, long n)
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

#endif /* CCGEN_TESTS_C_CHECKS_H */
