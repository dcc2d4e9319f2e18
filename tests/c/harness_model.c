/*
 * harness_model.c - the model's entry points (sigma, the *_from variants, model, coriolis,
 * gravity, potential, det, forward_dynamics, inverse_dynamics) on edge vectors, at the named
 * points and the singular points, at random points, and for periodicity; every
 * row again through the *_batch entry points, and the batches on mixed rows.
 */
#include "harness.h"

/* rows for the batch group: every probe's inputs */
#define POOL_MAX 4096
static double POOL_Q[POOL_MAX * N], POOL_QD[POOL_MAX * N], POOL_U[POOL_MAX * N], POOL_G[POOL_MAX * NF];
static long POOL_N;

static void pool_add(const double *q, const double *qd, const double *u, const double *guess)
{
    if (POOL_N >= POOL_MAX) {
        return;
    }
    copyv(POOL_Q + POOL_N * N, q, N);
    copyv(POOL_QD + POOL_N * N, qd, N);
    copyv(POOL_U + POOL_N * N, u, N);
    copyv(POOL_G + POOL_N * NF, guess ? guess : QP_HOME, NF);
    ++POOL_N;
}

int probe(const double *q, const double *qd, const double *u, const double *guess)
{
    pool_add(q, qd, u, guess);
    return probe_model(q, qd, u, guess);
}

/* ---- the model: edge vectors ---------------------------------------------- */

void g_model_edges(void)
{
    double q[N], qd[N], u[N], gs[NF];
    int e, i, s;
    for (e = 0; e < N_EDGE; ++e) {
        const double v = EDGE[e];
        const int refused = !(fabs(v) <= LIMIT);
        for (i = 0; i < N; ++i) {
            copyv(q, MD_HOME, N);
            q[i] = v;
            s = probe(q, QD0, U0, NULL);
            CHECK(refused ? s == ST_INPUT : s != ST_INPUT, "sigma: one q component at the edge value is refused iff beyond the INPUT_LIMIT");
            (void)probe(q, QD0, U0, QP_HOME);
            /* the same offset from home, where the value is small enough to matter */
            if (!QUICK || e % 3 == 0) {
                copyv(q, MD_HOME, N);
                q[i] += v;
                (void)probe(q, QD0, U0, NULL);
            }
        }
        fill(q, N, v);
        (void)probe(q, QD0, U0, NULL);
        (void)probe(q, QD0, U0, QP_HOME);
        for (i = 0; i < N; ++i) {
            copyv(qd, QD0, N);
            qd[i] = v;
            (void)probe(MD_HOME, qd, U0, NULL);
            copyv(u, U0, N);
            u[i] = v;
            (void)probe(MD_HOME, QD0, u, NULL);
        }
        fill(qd, N, v);
        fill(u, N, v);
        (void)probe(MD_HOME, qd, U0, NULL);
        (void)probe(MD_HOME, QD0, u, NULL);
        (void)probe(MD_HOME, qd, u, QP_HOME);
        /* guesses: all the edge value, or home's sigma with one entry at it */
        fill(gs, NF, v);
        s = probe(MD_HOME, QD0, U0, gs);
        for (i = 0; i < NF && !(QUICK && i > 0); ++i) {
            copyv(gs, QP_HOME, NF);
            gs[i] = v;
            (void)probe(MD_HOME, QD0, U0, gs);
        }
    }
    /* every row again through the *_batch entry points */
    probe_batches(POOL_N, POOL_Q, POOL_QD, POOL_U, POOL_G);
    POOL_N = 0;
}

/* ---- the model: named points, random points, periodicity ----------------- */

int sigma_status(const double *q)
{
    double qp[NF];
    return M(sigma)(q, qp);
}

static double wrap_pi(double d)
{
    return d - 6.283185307179586 * floor(d / 6.283185307179586 + 0.5);
}

void g_model_points(void)
{
    double q[N], qd[N], u[N], qp[NF], qp2[NF];
    int i, k, s, s2;
    s = probe(MD_HOME, QD0, U0, NULL);
    CHECK(s == ST_OK, "table: HOME is inside the workspace");
    s = probe(MD_START, QD0, U0, NULL);
    CHECK(s == ST_OK, "table: START is inside the workspace");
    s = probe(MD_GOAL, QD0, U0, QP_HOME);
    CHECK(s == ST_OK, "table: GOAL is inside the workspace");
    if (MD_HAS_OUT) {
        s = probe(MD_OUT, QD0, U0, NULL);
        CHECK(s != ST_OK && s != ST_INPUT, "table: OUT is outside the workspace");
        (void)probe(MD_OUT, QD0, U0, QP_HOME);
    }
#if MD_N_SINGULAR > 0
    double det[1];
    for (k = 0; k < MD_N_SINGULAR && VERBOSE; ++k) {
        fill(det, 1, 0.0);
        s2 = M(det)(MD_SINGULAR[k], det);
        printf("  %s/%s: singular point %d: sigma %d, det %d (%.3g)\n", MECH_NAME, GROUP, k,
               sigma_status(MD_SINGULAR[k]), s2, det[0]);
    }
    for (k = 0; k < MD_N_SINGULAR; ++k) {
        /* an exact type-2 point: refused (NEAR_SINGULAR, or NO_ASSEMBLY when the elbows coincide) */
        s = probe(MD_SINGULAR[k], QD0, U0, NULL);
        CHECK(s == ST_SINGULAR || s == ST_ASSEMBLY || s == ST_RESULT, "singular point: sigma refuses it");
        (void)probe(MD_SINGULAR[k], QD0, U0, QP_HOME);
        ctx_set("det", MD_SINGULAR[k], NULL, NULL, NULL);
        fill(det, 1, NAN);
        s2 = M(det)(MD_SINGULAR[k], det);
        if (s2 == ST_OK) {
            CHECK(fabs(det[0]) < DET_TOL, "singular point: |det| < DET_TOL");
        }
        /* a ring of points around it, down to 1e-12 rad away */
        for (i = 0; i < 40; ++i) {
            double r = pow(10.0, -1.0 - 11.0 * (i / 39.0)), a = 2.399963229728653 * i;
            copyv(q, MD_SINGULAR[k], N);
            q[0] += r * cos(a);
            q[N - 1] += r * sin(a);
            (void)probe(q, QD0, U0, i % 2 ? NULL : QP_HOME);
        }
    }
#endif
    /* random points: q over two turns around home, qdot in +-10 rad/s, u in +-5 N m */
    for (k = 0; k < (QUICK ? 60 : 300); ++k) {
        for (i = 0; i < N; ++i) {
            q[i] = MD_HOME[i] + rng_uniform(-3.2, 3.2);
            qd[i] = rng_uniform(-10.0, 10.0);
            u[i] = rng_uniform(-5.0, 5.0);
        }
        (void)probe(q, qd, u, k % 3 == 0 ? QP_HOME : NULL);
    }
    /* near home: every warm start must agree with the cold one */
    for (k = 0; k < 60; ++k) {
        double res[1];
        for (i = 0; i < N; ++i) {
            q[i] = MD_HOME[i] + rng_uniform(-0.05, 0.05);
        }
        (void)probe(q, QD0, U0, QP_HOME);
        ctx_set("sigma_from", q, NULL, NULL, QP_HOME);
        fill(qp, NF, NAN);
        fill(qp2, NF, NAN);
        s = M(sigma)(q, qp);
        s2 = M(sigma_from)(q, QP_HOME, qp2, res);
        CHECK(s == s2, "sigma_from(nearby guess): the same status as the cold solve");
        if (s == ST_OK && s2 == ST_OK) {
            int same = 1;
            for (i = 0; i < NF; ++i) {
                same = same && fabs(wrap_pi(qp[i] - qp2[i])) <= 1e-9;
            }
            CHECK(same, "sigma_from(nearby guess): the same q' as the cold solve");
        }
    }
    /* sigma is 2 pi periodic in every (revolute) independent coordinate; not in a length (MD_Q_PERIODIC 0) */
    for (k = 0; k < (MD_Q_PERIODIC ? 3 : 0); ++k) {
        const double *base = k == 0 ? MD_HOME : k == 1 ? MD_START : MD_GOAL;
        for (i = 0; i < N; ++i) {
            int j, same = 1;
            copyv(q, base, N);
            q[i] += 6.283185307179586;
            ctx_set("sigma", q, NULL, NULL, NULL);
            fill(qp, NF, NAN);
            fill(qp2, NF, NAN);
            s = M(sigma)(base, qp);
            s2 = M(sigma)(q, qp2);
            CHECK(s == s2, "sigma: the status is 2 pi periodic");
            for (j = N; j < NF; ++j) {
                same = same && fabs(wrap_pi(qp[j] - qp2[j])) <= 1e-9;
            }
            CHECK(same, "sigma: the dependent coordinates are 2 pi periodic");
        }
    }
    probe_batches(POOL_N, POOL_Q, POOL_QD, POOL_U, POOL_G);
    POOL_N = 0;
}

/* ---- batches --------------------------------------------------------------- */

void g_batches(void)
{
    int st[4];
    double out[64];
    long k;
    int i;
    /* (the edge and point groups ran their rows through the batches already) mixed rows here */
    POOL_N = 0;
    for (k = 0; k < (QUICK ? 64 : 256); ++k) {
        double q[N], qd[N], u[N], gs[NF];
        for (i = 0; i < N; ++i) {
            q[i] = k % 7 == 0 ? EDGE[(k / 7) % N_EDGE] : MD_HOME[i] + rng_uniform(-3.2, 3.2);
            qd[i] = k % 11 == 0 ? EDGE[(k / 11) % N_EDGE] : rng_uniform(-10.0, 10.0);
            u[i] = k % 13 == 0 ? EDGE[(k / 13) % N_EDGE] : rng_uniform(-5.0, 5.0);
        }
        copyv(gs, QP_HOME, NF);
        if (k % 5 == 0) gs[k % NF] = EDGE[k % N_EDGE];
        pool_add(q, qd, u, gs);
    }
    probe_batches(POOL_N, POOL_Q, POOL_QD, POOL_U, POOL_G);
    probe_batches(1, POOL_Q, POOL_QD, POOL_U, POOL_G);
    probe_batches(0, POOL_Q, POOL_QD, POOL_U, POOL_G);
    probe_batches(-3, POOL_Q, POOL_QD, POOL_U, POOL_G);
    /* n = 0 with a NULL argument is still NULL_POINTER */
    ctx_set("sigma_batch", NULL, NULL, NULL, NULL);
    {
        int s0 = M(sigma_batch)(0, POOL_Q, out, NULL);
        CHECK(s0 == ST_NULL || s0 == ST_OK, "sigma_batch: n = 0 with a NULL status array is NULL_POINTER or OK");
    }
    CHECK(M(sigma_batch)(1, NULL, out, st) == ST_NULL, "sigma_batch: a NULL q is NULL_POINTER");
    {
        /* the single call takes guess = NULL (a cold start); the batch may refuse it or cold-start */
        int s1;
        fill(out, 64, NAN);
        st[0] = -1;
        s1 = M(sigma_from_batch)(1, POOL_Q, NULL, out, out + 32, st);
        CHECK(in_set(s1, SET_MODEL), "sigma_from_batch(guess NULL): documented status");
        if (s1 != ST_NULL) {
            double qp1[NF], r1[1];
            int t1 = M(sigma_from)(POOL_Q, NULL, qp1, r1);
            CHECK(st[0] == t1 && same_bits(out, qp1, NF), "sigma_from_batch(guess NULL): row = sigma_from(guess NULL)");
        }
    }
    CHECK(M(model_batch)(1, POOL_Q, POOL_QD, out, out + 8, out + 32, NULL, st) == ST_NULL,
          "model_batch: a NULL g is NULL_POINTER");
    CHECK(M(coriolis_batch)(1, POOL_Q, NULL, out, st) == ST_NULL, "coriolis_batch: a NULL qdot is NULL_POINTER");
    CHECK(M(gravity_batch)(1, POOL_Q, NULL, st) == ST_NULL, "gravity_batch: a NULL g is NULL_POINTER");
    CHECK(M(potential_batch)(1, NULL, out, st) == ST_NULL, "potential_batch: a NULL q is NULL_POINTER");
    CHECK(M(det_batch)(1, POOL_Q, out, NULL) == ST_NULL, "det_batch: a NULL status is NULL_POINTER");
    CHECK(M(forward_dynamics_batch)(1, POOL_Q, POOL_QD, NULL, out, st) == ST_NULL,
          "forward_dynamics_batch: a NULL u is NULL_POINTER");
    CHECK(M(inverse_dynamics_batch)(1, POOL_Q, POOL_QD, NULL, out, st) == ST_NULL,
          "inverse_dynamics_batch: a NULL qddot is NULL_POINTER");
}
