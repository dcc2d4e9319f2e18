/*
 * checks_model.h - the checked calls of the reduced model: probe_model (every
 * single-row entry point and the *_from variants at one point, and their
 * relations; inverse dynamics takes u as its qddot) and probe_batches (every
 * *_batch, row by row against the single calls).
 */
#ifndef CCGEN_TESTS_C_CHECKS_MODEL_H
#define CCGEN_TESTS_C_CHECKS_MODEL_H

#include <float.h>

#include "checks_core.h"

/* ---- the reduced model ------------------------------------------------- */

/* The model statuses that follow sigma's (solve_regular): the same failure, or OK/NONFINITE_RESULT on OK. */
CC_UNUSED static int follows_sigma(int st, int st_sigma)
{
    return st_sigma == ST_OK ? (st == ST_OK || st == ST_RESULT) : st == st_sigma;
}

/*
 * Every single-row model entry point at (q, qdot, u), sigma_from and the other
 * *_from with guess (which may be NULL), and their relations. Returns sigma's status.
 */
CC_UNUSED static int probe_model(const double *q, const double *qd, const double *u, const double *guess)
{
    double qp[NF], qp_from[NF], res[1], D[NN], Cqd[N], g[N], qp_model[NF], C[NN], grav[N];
    double grav_from[N], qp_grav[NF], V[1], det[1], qdd[N], qdd_from[N], qp_fd[NF];
    double qp_null[NF], res_null[1];
    int ref_q = !usable(q, N), ref_qd = !usable(qd, N), ref_u = !usable(u, N);
    int s_sigma, s, s_det, s_model;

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
    s_model = s;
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
    check_status(s, SET_DYNAMICS, "forward_dynamics: documented status");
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
        check_status(s2, SET_DYNAMICS, "forward_dynamics_from: documented status");
        check_out(s2, qdd_from, N, "forward_dynamics_from: qddot = 0 on error", "forward_dynamics_from: qddot finite");
        check_out(s2, qp_fd, NF, "forward_dynamics_from: qp = 0 on error", "forward_dynamics_from: qp finite");
        CHECK(s2 == s && same_bits(qdd_from, qdd, N), "forward_dynamics_from(guess NULL) = forward_dynamics");
        if (guess) {
            ctx_set("forward_dynamics_from", q, qd, u, guess);
            fill(qdd_from, N, NAN);
            fill(qp_fd, NF, NAN);
            s2 = M(forward_dynamics_from)(q, qd, u, guess, qp_fd, qdd_from);
            check_status(s2, SET_DYNAMICS, "forward_dynamics_from: documented status");
            check_out(s2, qdd_from, N, "forward_dynamics_from: qddot = 0 on error",
                      "forward_dynamics_from: qddot finite");
            check_out(s2, qp_fd, NF, "forward_dynamics_from: qp = 0 on error", "forward_dynamics_from: qp finite");
            CHECK((s2 == ST_INPUT) == (ref_q || ref_qd || ref_u),
                  "forward_dynamics_from: NONFINITE_INPUT iff q, qdot or u is refused");
        }
    }
#if HAS_OUTPUTS
    {
        double out[NOUT];
        ctx_set("outputs", q, NULL, NULL, NULL);
        fill(out, NOUT, NAN);
        s = M(outputs)(q, out);
        check_status(s, SET_MODEL, "outputs: documented status");
        check_out(s, out, NOUT, "outputs: out = 0 on error", "outputs: out finite");
        CHECK((s == ST_INPUT) == ref_q, "outputs: NONFINITE_INPUT iff q is refused");
        CHECK(follows_sigma(s, s_sigma), "outputs: status follows sigma's");
        fill(out, NOUT, NAN);
        CHECK(M(outputs)(NULL, out) == ST_NULL && all_zero(out, NOUT), "outputs(q NULL): NULL_POINTER, out = 0");
        CHECK(M(outputs)(q, NULL) == ST_NULL, "outputs(out NULL): NULL_POINTER");
    }
#endif
    {
        /* inverse dynamics with u as the qddot: its status is the model's, and u = D qddot + Cqdot + g from
         * the model's outputs, to the rounding of n + 2 terms (8 eps of their magnitudes) */
        double uid[N];
        int i, j, close = 1;
        ctx_set("inverse_dynamics", q, qd, u, NULL);
        fill(uid, N, NAN);
        s = M(inverse_dynamics)(q, qd, u, uid);
        check_status(s, SET_MODEL, "inverse_dynamics: documented status");
        check_out(s, uid, N, "inverse_dynamics: u = 0 on error", "inverse_dynamics: u finite");
        CHECK((s == ST_INPUT) == (ref_q || ref_qd || ref_u),
              "inverse_dynamics: NONFINITE_INPUT iff q, qdot or qddot is refused");
        if (!ref_u) {
            CHECK(s_model == ST_OK ? (s == ST_OK || s == ST_RESULT) : s == s_model,
                  "inverse_dynamics: status follows model's");
        }
        if (s == ST_OK && s_model == ST_OK) {
            for (i = 0; i < N; ++i) {
                double ref = Cqd[i] + g[i], mag = fabs(Cqd[i]) + fabs(g[i]);
                for (j = 0; j < N; ++j) {
                    ref += D[i * N + j] * u[j];
                    mag += fabs(D[i * N + j] * u[j]);
                }
                close = close && fabs(uid[i] - ref) <= 8.0 * (N + 2) * DBL_EPSILON * mag + 1e-300;
            }
            CHECK(close, "inverse_dynamics: u = D qddot + Cqdot + g (the model's)");
        }
    }
    return s_sigma;
}

/*
 * Every *_batch on n rows (n may be 0 or negative), compared row by row with
 * the single calls; the return value is the first row's error, else OK.
 * Work arrays come from the caller: q, qd, u (n*N), guess (n*NF).
 */
CC_UNUSED static void probe_batches(long n, const double *q, const double *qd, const double *u, const double *guess)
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
#define BATCH_RET_IN(set, name) do { check_status(ret, set, name ": documented status"); \
        CHECK(ret == first, name ": returns the first row's error"); \
        if (n <= 0) CHECK(st[0] == -1 && isnan(a[0]) && isnan(c[0]), name ": n <= 0 writes nothing"); } while (0)
#define BATCH_RET(name) BATCH_RET_IN(SET_MODEL, name)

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
    BATCH_RET_IN(SET_DYNAMICS, "forward_dynamics_batch");
#if HAS_OUTPUTS
    {
        double *o = (double *)malloc((size_t)cap * NOUT * sizeof(double));
        double one_o[NOUT];
        if (!o) {
            CHECK(0, "batch: out of memory in the harness");
        } else {
            ctx_set("outputs_batch", NULL, NULL, NULL, NULL);
            BATCH_RESET();
            fill(o, cap * NOUT, NAN);
            ret = M(outputs_batch)(n, q, o, st);
            first = ST_OK;
            for (k = 0; k < rows; ++k) {
                fill(one_o, NOUT, NAN);
                s1 = M(outputs)(q + k * N, one_o);
                CHECK(st[k] == s1 && same_bits(o + k * NOUT, one_o, NOUT), "outputs_batch: row = outputs");
                if (s1 != ST_OK && first == ST_OK) first = s1;
            }
            check_status(ret, SET_MODEL, "outputs_batch: documented status");
            CHECK(ret == first, "outputs_batch: returns the first row's error");
            if (n <= 0) CHECK(st[0] == -1 && isnan(o[0]), "outputs_batch: n <= 0 writes nothing");
            CHECK(M(outputs_batch)(rows, q, NULL, st) == ST_NULL, "outputs_batch(out NULL): NULL_POINTER");
            free(o);
        }
    }
#endif

    ctx_set("inverse_dynamics_batch", NULL, NULL, NULL, NULL);
    BATCH_RESET();
    ret = M(inverse_dynamics_batch)(n, q, qd, u, c, st);
    first = ST_OK;
    for (k = 0; k < rows; ++k) {
        fill(one_c, N, NAN);
        s1 = M(inverse_dynamics)(q + k * N, qd + k * N, u + k * N, one_c);
        CHECK(st[k] == s1 && same_bits(c + k * N, one_c, N), "inverse_dynamics_batch: row = inverse_dynamics");
        if (s1 != ST_OK && first == ST_OK) first = s1;
    }
    BATCH_RET("inverse_dynamics_batch");
#undef BATCH_RESET
#undef BATCH_RET
#undef BATCH_RET_IN
done:
    free(a);
    free(b);
    free(c);
    free(d);
    free(r1);
    free(st);
}

#endif /* CCGEN_TESTS_C_CHECKS_MODEL_H */
