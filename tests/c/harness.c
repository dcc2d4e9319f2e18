/*
 * harness.c - every C entry point of a generated mechanism on edge-case vectors.
 *
 *   clang -std=c99 -DMECH=rpdr -DMECHU=RPDR -Igenerated/rpdr -Itests/c \
 *         -fsanitize=address,undefined,float-divide-by-zero -fno-sanitize-recover=all \
 *         tests/c/harness.c generated/rpdr/[a-z]*.c -lm -o build/harness/rpdr-asan
 *   build/harness/rpdr-asan [--no-fork] [--quick] [--verbose] [--group NAME]
 *
 * The checks themselves are in checks.h (shared with the fuzz target). Each
 * group of cases runs in a forked child (a sanitizer abort, a crash or a hang
 * then counts as one failure of that group and the other groups still run);
 * --no-fork runs everything in one process (used under valgrind, with --quick:
 * fewer random cases and a quarter of the controller variants). The
 * counters live in shared memory, so a child's checks are counted even when it
 * dies. The last line is `harness: N passed, N failed`; the exit status is 1
 * when anything failed.
 */
#define _DEFAULT_SOURCE
#include <float.h>
#include <limits.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

#include "checks.h"

/* ---- counting ------------------------------------------------------------ */

struct shared_counts {
    long passed;
    long failed;
};
static struct shared_counts *SH;
static struct shared_counts LOCAL_COUNTS;
static const char *GROUP = "";
static int FORK = 1, VERBOSE = 0, QUICK = 0;   /* --quick: fewer random cases (valgrind) */

/* the first few failures of each kind are printed, then only counted */
#define MAX_KINDS 256
#define PRINT_PER_KIND 3
static const char *kind_what[MAX_KINDS];
static long kind_count[MAX_KINDS];
static int n_kinds;

static const char *base_name(const char *path)
{
    const char *s = strrchr(path, '/');
    return s ? s + 1 : path;
}

static void check_hook(int ok, const char *file, int line, const char *what)
{
    int k;
    if (ok) {
        SH->passed += 1;
        return;
    }
    SH->failed += 1;
    for (k = 0; k < n_kinds; ++k) {
        if (kind_what[k] == what) {
            break;
        }
    }
    if (k == n_kinds && n_kinds < MAX_KINDS) {
        kind_what[n_kinds] = what;
        kind_count[n_kinds] = 0;
        ++n_kinds;
    }
    if (k < MAX_KINDS) {
        kind_count[k] += 1;
        if (kind_count[k] > PRINT_PER_KIND) {
            return;
        }
    }
    fprintf(stderr, "FAIL [%s/%s] %s (%s:%d)\n", MECH_NAME, GROUP, what, base_name(file), line);
    ctx_print(stderr);
}

static void kinds_summary(void)
{
    int k;
    for (k = 0; k < n_kinds; ++k) {
        if (kind_count[k] > PRINT_PER_KIND) {
            fprintf(stderr, "FAIL [%s/%s] ... %ld failures in all of: %s\n", MECH_NAME, GROUP, kind_count[k],
                    kind_what[k]);
        }
    }
    n_kinds = 0;
    fflush(stderr);
}

/* Run fn in a child (or inline with --no-fork); a child that dies counts as one failure. */
static void isolate(const char *name, void (*fn)(void *), void *arg)
{
    pid_t pid;
    int wst = 0;
    if (!FORK) {
        fn(arg);
        return;
    }
    fflush(stdout);
    fflush(stderr);
    pid = fork();
    if (pid < 0) {
        perror("fork");
        SH->failed += 1;
        return;
    }
    if (pid == 0) {
        fn(arg);
        kinds_summary();
        fflush(stdout);
        fflush(stderr);
        exit(0);   /* exit, not _exit: LeakSanitizer runs in the child too */
    }
    if (waitpid(pid, &wst, 0) < 0) {
        perror("waitpid");
        SH->failed += 1;
        return;
    }
    if (!(WIFEXITED(wst) && WEXITSTATUS(wst) == 0)) {
        SH->failed += 1;
        if (WIFSIGNALED(wst)) {
            fprintf(stderr, "FAIL [%s/%s] %s: the child died of signal %d (report above)\n", MECH_NAME, GROUP,
                    name, WTERMSIG(wst));
        } else {
            fprintf(stderr, "FAIL [%s/%s] %s: the child exited with status %d (sanitizer report above)\n",
                    MECH_NAME, GROUP, name, WEXITSTATUS(wst));
        }
    }
}

struct group {
    const char *name;
    void (*fn)(void);
};

static void group_trampoline(void *arg)
{
    const struct group *g = (const struct group *)arg;
    GROUP = g->name;
    g->fn();
    if (!FORK) {
        kinds_summary();
    }
}

/* ---- edge values ----------------------------------------------------------- */

#define N_EDGE 26
static double EDGE[N_EDGE];

static void init_edges(void)
{
    int k = 0;
    EDGE[k++] = 0.0;
    EDGE[k++] = -0.0;
    EDGE[k++] = 1e-300;
    EDGE[k++] = -1e-300;
    EDGE[k++] = 4.9406564584124654e-324;   /* the smallest subnormal */
    EDGE[k++] = -4.9406564584124654e-324;
    EDGE[k++] = DBL_MIN;
    EDGE[k++] = 1.0;
    EDGE[k++] = -1.0;
    EDGE[k++] = 3.141592653589793;
    EDGE[k++] = -3.141592653589793;
    EDGE[k++] = 6.283185307179586;
    EDGE[k++] = LIMIT;                      /* 1e6: the INPUT_LIMIT, still accepted */
    EDGE[k++] = -LIMIT;
    EDGE[k++] = nextafter(LIMIT, INFINITY); /* the first refused value */
    EDGE[k++] = nextafter(-LIMIT, -INFINITY);
    EDGE[k++] = LIMIT + 1.0;
    EDGE[k++] = -(LIMIT + 1.0);
    EDGE[k++] = 1e300;
    EDGE[k++] = -1e300;
    EDGE[k++] = DBL_MAX;
    EDGE[k++] = -DBL_MAX;
    EDGE[k++] = NAN;
    EDGE[k++] = -NAN;
    EDGE[k++] = INFINITY;
    EDGE[k++] = -INFINITY;
}

static const double QD0_VALUES[3] = { 0.4, -0.3, 0.2 };
static const double U0_VALUES[3] = { 0.1, -0.2, 0.05 };
static double QD0[N], U0[N], QP_HOME[NF];

static void init_defaults(void)
{
    int i;
    for (i = 0; i < N; ++i) {
        QD0[i] = QD0_VALUES[i % 3];
        U0[i] = U0_VALUES[i % 3];
    }
    fill(QP_HOME, NF, 0.0);
    (void)M(sigma)(MD_HOME, QP_HOME);
}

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

static int probe(const double *q, const double *qd, const double *u, const double *guess)
{
    pool_add(q, qd, u, guess);
    return probe_model(q, qd, u, guess);
}

/* ---- the model: edge vectors ---------------------------------------------- */

static void g_model_edges(void)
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

static int sigma_status(const double *q)
{
    double qp[NF];
    return M(sigma)(q, qp);
}

static double wrap_pi(double d)
{
    return d - 6.283185307179586 * floor(d / 6.283185307179586 + 0.5);
}

static void g_model_points(void)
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
    /* sigma is 2 pi periodic in every (revolute) independent coordinate */
    for (k = 0; k < 3; ++k) {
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

/* ---- the model: status transitions along segments, bisected to the ulp ---- */

static void seg_point(const double *a, const double *b, double t, double *q)
{
    int i;
    for (i = 0; i < N; ++i) {
        q[i] = a[i] + t * (b[i] - a[i]);
    }
}

static long N_TRANSITIONS;

static void probe_transition(const double *qa, const double *qb)
{
    double guess[NF], q[N];
    int i;
    if (VERBOSE) {
        double da[1] = { 0.0 }, db[1] = { 0.0 };
        int sa = sigma_status(qa), sb = sigma_status(qb), ta = M(det)(qa, da), tb = M(det)(qb, db);
        printf("  %s/%s: sigma %d -> %d between", MECH_NAME, GROUP, sa, sb);
        for (i = 0; i < N; ++i) printf(" %.17g", qa[i]);
        printf(" and the next double; det %d:%.3g -> %d:%.3g\n", ta, da[0], tb, db[0]);
    }
    (void)probe(qa, QD0, U0, NULL);
    (void)probe(qb, QD0, U0, NULL);
    fill(guess, NF, 0.0);
    if (M(sigma)(qa, guess) == ST_OK) {
        (void)probe(qb, QD0, U0, guess);
    }
    /* one ulp further on each side, component by component */
    for (i = 0; i < N; ++i) {
        copyv(q, qb, N);
        q[i] = nextafter(qb[i], qb[i] + (qb[i] - qa[i]));
        (void)probe(q, QD0, U0, NULL);
        copyv(q, qa, N);
        q[i] = nextafter(qa[i], qa[i] - (qb[i] - qa[i]));
        (void)probe(q, QD0, U0, NULL);
    }
    ++N_TRANSITIONS;
}

/* On a -> b between t = lo (status s_lo) and t = hi (another status): shrink [lo, hi] to
 * adjacent points, ql keeping s_lo and qh not. */
static void bisect_status(const double *a, const double *b, double lo, double hi, int s_lo, double *ql,
        double *qh)
{
    double qm[N];
    int it;
    seg_point(a, b, lo, ql);
    seg_point(a, b, hi, qh);
    for (it = 0; it < 200; ++it) {
        double mid = 0.5 * (lo + hi);
        if (!(mid > lo && mid < hi)) {
            break;
        }
        seg_point(a, b, mid, qm);
        if (same_bits(qm, ql, N) || same_bits(qm, qh, N)) {
            break;
        }
        if (sigma_status(qm) == s_lo) {
            lo = mid;
            copyv(ql, qm, N);
        } else {
            hi = mid;
            copyv(qh, qm, N);
        }
    }
}

/* Sample a -> b; wherever sigma's status changes, bisect to adjacent doubles and probe
 * both sides, and go on bisecting inside the interval until every change in it (e.g.
 * OK -> NEAR_SINGULAR -> NO_ASSEMBLY across a narrow band) has been found. */
static void scan_segment(const double *a, const double *b, int samples)
{
    double qb[N], ql[N], qh[N];
    int k, sa, sb;
    seg_point(a, b, 0.0, qb);
    sa = sigma_status(qb);
    for (k = 1; k <= samples; ++k) {
        double lo = (double)(k - 1) / samples, hi = (double)k / samples;
        seg_point(a, b, hi, qb);
        sb = sigma_status(qb);
        if (sb != sa) {
            int s_cur = sa, guard;
            for (guard = 0; guard < 8 && s_cur != sb; ++guard) {
                double t_l, t_h;
                bisect_status(a, b, lo, hi, s_cur, ql, qh);
                probe_transition(ql, qh);
                s_cur = sigma_status(qh);
                /* continue from qh's parameter: recover t from the largest component step */
                {
                    int i, best = 0;
                    for (i = 1; i < N; ++i) {
                        if (fabs(b[i] - a[i]) > fabs(b[best] - a[best])) best = i;
                    }
                    t_l = (qh[best] - a[best]) / (b[best] - a[best]);
                    t_h = hi;
                }
                if (!(t_l >= lo && t_l < t_h)) {
                    break;
                }
                lo = t_l;
            }
        }
        sa = sb;
    }
}

static void g_model_boundaries(void)
{
    double b[N];
    int i, k;
    if (MD_HAS_OUT) {
        scan_segment(MD_HOME, MD_OUT, 96);
        scan_segment(MD_START, MD_OUT, 96);
    }
    for (k = 0; k < MD_N_SINGULAR; ++k) {
        for (i = 0; i < N; ++i) {
            b[i] = MD_HOME[i] + 1.5 * (MD_SINGULAR[k][i] - MD_HOME[i]);
        }
        scan_segment(MD_HOME, b, 96);
    }
    for (i = 0; i < N; ++i) {
        copyv(b, MD_HOME, N);
        b[i] += 3.2;
        scan_segment(MD_HOME, b, 96);
        copyv(b, MD_HOME, N);
        b[i] -= 3.2;
        scan_segment(MD_HOME, b, 96);
    }
    for (k = 0; k < (QUICK ? 6 : 16); ++k) {
        for (i = 0; i < N; ++i) {
            b[i] = MD_HOME[i] + rng_uniform(-4.0, 4.0);
        }
        scan_segment(MD_HOME, b, 64);
    }
    if (VERBOSE) {
        printf("  %s/%s: %ld status transitions bisected to the ulp\n", MECH_NAME, GROUP, N_TRANSITIONS);
    }
    if (MD_HAS_OUT || MD_N_SINGULAR > 0) {
        CHECK(N_TRANSITIONS > 0, "boundaries: the scans found the workspace boundary");
    } else {
        CHECK(N_TRANSITIONS == 0, "boundaries: no boundary, sigma OK at every sampled point (full rotation)");
    }
}

/* ---- batches --------------------------------------------------------------- */

static void g_batches(void)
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
}

/* ---- NULL pointers ---------------------------------------------------------- */

/* Each required pointer NULL in turn: NULL_POINTER, no crash, and the other outputs 0. */
static void g_null_pointers(void)
{
    double qp[NF], D[NN], Cqd[N], g[N], C[NN], V[1], det[1], qdd[N], res[1], tau[N], u[N];
    const char *zero_msg = "NULL_POINTER: every non-NULL output is set to 0 (header: on any non-zero status)";
    int s, which;
    const double *q = MD_HOME, *qd = QD0, *uu = U0;
    pcfg_t pc = good_pcfg();
    ccfg_t cc = good_ccfg();
    ctl_t c;
    plant_t p;

#define RESET_OUTS() do { fill(qp, NF, NAN); fill(D, NN, NAN); fill(Cqd, N, NAN); fill(g, N, NAN); \
        fill(C, NN, NAN); fill(V, 1, NAN); fill(det, 1, NAN); fill(qdd, N, NAN); fill(res, 1, NAN); \
        fill(tau, N, NAN); fill(u, N, NAN); } while (0)
    static char note[48];
#define EXPECT_NULL(fn) do { ctx_set(fn, NULL, NULL, NULL, NULL); \
        snprintf(note, sizeof note, "argument %d is NULL", which + 1); ctx_note = note; \
        CHECK(s == ST_NULL, fn ": a NULL required pointer is NULL_POINTER"); } while (0)

    for (which = 0; which < 2; ++which) {
        RESET_OUTS();
        s = M(sigma)(which == 0 ? NULL : q, which == 1 ? NULL : qp);
        EXPECT_NULL("sigma");
        if (which != 1) CHECK(all_zero(qp, NF), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(sigma_from)(which == 0 ? NULL : q, NULL, which == 1 ? NULL : qp, which == 2 ? NULL : res);
        EXPECT_NULL("sigma_from");
        if (which != 1) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 2) CHECK(all_zero(res, 1), zero_msg);
    }
    for (which = 0; which < 6; ++which) {
        RESET_OUTS();
        s = M(model)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : qp,
                     which == 3 ? NULL : D, which == 4 ? NULL : Cqd, which == 5 ? NULL : g);
        EXPECT_NULL("model");
        if (which != 2) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 3) CHECK(all_zero(D, NN), zero_msg);
        if (which != 4) CHECK(all_zero(Cqd, N), zero_msg);
        if (which != 5) CHECK(all_zero(g, N), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(coriolis)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : C);
        EXPECT_NULL("coriolis");
        if (which != 2) CHECK(all_zero(C, NN), zero_msg);
    }
    for (which = 0; which < 2; ++which) {
        RESET_OUTS();
        s = M(gravity)(which == 0 ? NULL : q, which == 1 ? NULL : g);
        EXPECT_NULL("gravity");
        if (which != 1) CHECK(all_zero(g, N), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(gravity_from)(which == 0 ? NULL : q, NULL, which == 1 ? NULL : qp, which == 2 ? NULL : g);
        EXPECT_NULL("gravity_from");
        if (which != 1) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 2) CHECK(all_zero(g, N), zero_msg);
    }
    for (which = 0; which < 2; ++which) {
        RESET_OUTS();
        s = M(potential)(which == 0 ? NULL : q, which == 1 ? NULL : V);
        EXPECT_NULL("potential");
        if (which != 1) CHECK(all_zero(V, 1), zero_msg);
        RESET_OUTS();
        s = M(det)(which == 0 ? NULL : q, which == 1 ? NULL : det);
        EXPECT_NULL("det");
        if (which != 1) CHECK(all_zero(det, 1), zero_msg);
    }
    for (which = 0; which < 4; ++which) {
        RESET_OUTS();
        s = M(forward_dynamics)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : uu,
                                which == 3 ? NULL : qdd);
        EXPECT_NULL("forward_dynamics");
        if (which != 3) CHECK(all_zero(qdd, N), zero_msg);
    }
    for (which = 0; which < 5; ++which) {
        RESET_OUTS();
        s = M(forward_dynamics_from)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : uu, NULL,
                                     which == 3 ? NULL : qp, which == 4 ? NULL : qdd);
        EXPECT_NULL("forward_dynamics_from");
        if (which != 3) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 4) CHECK(all_zero(qdd, N), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(friction)(which == 0 ? NULL : &pc, which == 1 ? NULL : qd, which == 2 ? NULL : tau);
        EXPECT_NULL("friction");
        if (which != 2) CHECK(all_zero(tau, N), zero_msg);
    }
    /* controller */
    which = 0;
    s = M(controller_init)(NULL, &cc);
    EXPECT_NULL("controller_init");
    which = 1;
    s = M(controller_init)(&c, NULL);
    EXPECT_NULL("controller_init");
    which = 0;
    s = M(controller_reset)(NULL);
    EXPECT_NULL("controller_reset");
    ctx_note = NULL;
    CHECK(checked_ctl_init(&c, &cc) == ST_OK, "controller_init: the table's configuration is accepted");
    for (which = 0; which < 4; ++which) {
        RESET_OUTS();
        s = M(controller_step_timed)(which == 0 ? NULL : &c, which == 1 ? NULL : q, which == 2 ? NULL : qd,
                                     1e-3, which == 3 ? NULL : u);
        EXPECT_NULL("controller_step_timed");
        if (which != 3) CHECK(all_zero(u, N), zero_msg);
        RESET_OUTS();
        s = M(controller_step)(which == 0 ? NULL : &c, which == 1 ? NULL : q, which == 2 ? NULL : qd,
                               which == 3 ? NULL : u);
        EXPECT_NULL("controller_step");
        if (which != 3) CHECK(all_zero(u, N), zero_msg);
    }
    ctx_note = NULL;
    /* allowed NULL: qdot in filtered mode */
    cc.velocity = U(VELOCITY_FILTERED);
    CHECK(checked_ctl_init(&c, &cc) == ST_OK, "controller_init: filtered mode accepted");
    s = checked_ctl_step(&c, &cc, q, NULL, 1e-3, 1, NULL);
    CHECK(s == ST_OK, "controller_step_timed: qdot may be NULL in filtered mode");
    s = checked_ctl_step(&c, &cc, q, NULL, 0.0, 0, NULL);
    CHECK(s == ST_OK, "controller_step: qdot may be NULL in filtered mode");
    /* plant */
    for (which = 0; which < 4; ++which) {
        s = M(plant_init)(which == 0 ? NULL : &p, which == 1 ? NULL : &pc, which == 2 ? NULL : q,
                          which == 3 ? NULL : qd);
        EXPECT_NULL("plant_init");
    }
    ctx_note = NULL;
    CHECK(checked_plant_init(&p, &pc, q, qd) == ST_OK, "plant_init: the table's configuration is accepted");
    which = 0;
    s = M(plant_step)(NULL, uu);
    EXPECT_NULL("plant_step");
    which = 1;
    s = M(plant_step)(&p, NULL);
    EXPECT_NULL("plant_step");
    {
        double log[4 * 2 * N], ulog[4 * N];
        long done = 7;
        fill(ulog, 4 * N, 0.0);
        for (which = 0; which < 6; ++which) {
            fill(log, 4 * 2 * N, NAN);
            done = 7;
            s = M(plant_run)(which == 0 ? NULL : &pc, which == 1 ? NULL : q, which == 2 ? NULL : qd, 4,
                             which == 3 ? NULL : ulog, which == 4 ? NULL : log, which == 5 ? NULL : &done);
            EXPECT_NULL("plant_run");
        }
    }
    {
        double log[4 * NLOG];
        int st[4];
        long done = 7;
        cc = good_ccfg();
        for (which = 0; which < 7; ++which) {
            s = M(simulate)(which == 0 ? NULL : &cc, which == 1 ? NULL : &pc, which == 2 ? NULL : q,
                            which == 3 ? NULL : qd, 4, which == 4 ? NULL : log, which == 5 ? NULL : st,
                            which == 6 ? NULL : &done);
            EXPECT_NULL("simulate");
        }
    }
    ctx_note = NULL;
#undef RESET_OUTS
#undef EXPECT_NULL
}

/* ---- friction --------------------------------------------------------------- */

static void g_friction(void)
{
    pcfg_t pc = good_pcfg();
    double qd[N], tau[N], tau_neg[N];
    int e, i, s, s2, variant;
    for (variant = 0; variant < 7; ++variant) {
        pc = good_pcfg();
        /* valid configurations (plant_init accepts every one), some extreme */
        switch (variant) {
        case 1: fill(pc.viscous, N, 0.0); fill(pc.coulomb, N, 0.0); fill(pc.static_friction, N, 0.0); break;
        case 2: pc.stribeck_velocity = 1e-300; pc.smoothing_velocity = 1e-300; break;
        case 3: pc.stribeck_velocity = 4.9406564584124654e-324; pc.smoothing_velocity = 4.9406564584124654e-324; break;
        case 4: pc.stribeck_velocity = 1e300; pc.smoothing_velocity = 1e300; break;
        case 5: fill(pc.viscous, N, 1e300); fill(pc.coulomb, N, 1e300); fill(pc.static_friction, N, 1e300); break;
        case 6: fill(pc.viscous, N, DBL_MAX); break;
        default: break;
        }
        {
            static const char *notes[7] = { "the paper's friction", "no friction", "v_s = eps = 1e-300",
                                            "v_s = eps = 4.94e-324", "v_s = eps = 1e300",
                                            "b = f_c = f_s = 1e300", "b = DBL_MAX" };
            plant_t p;
            ctx_note = notes[variant];
            ctx_set("plant_init", MD_HOME, QD0, NULL, NULL);
            /* variants 4-6 put a parameter beyond INPUT_LIMIT: both plant_init and friction refuse them */
            CHECK(M(plant_init)(&p, &pc, MD_HOME, QD0) == (variant <= 3 ? ST_OK : U(STATUS_BAD_CONFIG)),
                  "friction: plant_init accepts the test configuration iff its parameters are within INPUT_LIMIT");
        }
        for (e = 0; e < N_EDGE; ++e) {
            for (i = 0; i < N; ++i) {
                copyv(qd, QD0, N);
                qd[i] = EDGE[e];
                (void)checked_friction(&pc, qd);
            }
            fill(qd, N, EDGE[e]);
            s = checked_friction(&pc, qd);
            if (usable(qd, N) && s == ST_OK) {
                /* odd in qdot, and 0 at rest */
                for (i = 0; i < N; ++i) {
                    qd[i] = -qd[i];
                }
                fill(tau, N, NAN);
                fill(tau_neg, N, NAN);
                s = M(friction)(&pc, qd, tau_neg);
                for (i = 0; i < N; ++i) {
                    qd[i] = -qd[i];
                }
                s2 = M(friction)(&pc, qd, tau);
                if (s == ST_OK && s2 == ST_OK) {
                    int odd = 1;
                    for (i = 0; i < N; ++i) {
                        odd = odd && tau_neg[i] == -tau[i];
                    }
                    CHECK(odd, "friction: odd in qdot");
                }
            }
        }
        fill(qd, N, 0.0);
        fill(tau, N, NAN);
        ctx_set("friction", NULL, qd, NULL, NULL);
        s = M(friction)(&pc, qd, tau);
        CHECK((variant <= 3 ? s == ST_OK : s == U(STATUS_BAD_CONFIG)) && all_zero(tau, N), "friction: 0 at rest");
    }
    ctx_note = NULL;
}

/* Invalid friction parameters, each in its own process: whatever friction does with
 * them, it must not divide by zero, return NaN or Inf, or crash. */
struct bad_friction {
    const char *what;
    pcfg_t cfg;
};
static struct bad_friction BAD_FRICTION[16];
static int N_BAD_FRICTION;

static void one_bad_friction(void *arg)
{
    const struct bad_friction *b = (const struct bad_friction *)arg;
    const double speeds[3] = { 0.0, 0.3, -2.0 };
    double qd[N];
    int k;
    ctx_note = b->what;
    if (VERBOSE) {
        printf("  %s/%s: %s\n", MECH_NAME, GROUP, b->what);
        fflush(stdout);
    }
    for (k = 0; k < 3; ++k) {
        fill(qd, N, speeds[k]);
        (void)checked_friction(&b->cfg, qd);
    }
}

static void g_friction_bad_config(void)
{
    int k;
    pcfg_t base = good_pcfg();
#define BAD(desc, stmt) do { pcfg_t cfg_ = base; stmt; BAD_FRICTION[N_BAD_FRICTION].what = desc; \
        BAD_FRICTION[N_BAD_FRICTION].cfg = cfg_; ++N_BAD_FRICTION; } while (0)
    N_BAD_FRICTION = 0;
    BAD("stribeck_velocity = 0", cfg_.stribeck_velocity = 0.0);
    BAD("smoothing_velocity = 0", cfg_.smoothing_velocity = 0.0);
    BAD("stribeck_velocity = NaN", cfg_.stribeck_velocity = NAN);
    BAD("smoothing_velocity = -1", cfg_.smoothing_velocity = -1.0);
    BAD("viscous = NaN", fill(cfg_.viscous, N, NAN));
    BAD("coulomb = Inf", fill(cfg_.coulomb, N, INFINITY));
    BAD("static_friction = -Inf", fill(cfg_.static_friction, N, -INFINITY));
    BAD("viscous = -1", fill(cfg_.viscous, N, -1.0));
#undef BAD
    for (k = 0; k < N_BAD_FRICTION; ++k) {
        plant_t p;
        ctx_set("plant_init", MD_HOME, QD0, NULL, NULL);
        CHECK(M(plant_init)(&p, &BAD_FRICTION[k].cfg, MD_HOME, QD0) == ST_CONFIG,
              "plant_init: the invalid friction parameter is BAD_CONFIG");
        isolate(BAD_FRICTION[k].what, one_bad_friction, &BAD_FRICTION[k]);
    }
}

/* ---- controller: configurations ------------------------------------------ */

static void g_controller_config(void)
{
    ctl_t c;
    ccfg_t base = good_ccfg(), cfg;
    int s, k;
#define EXPECT_BAD(stmt) do { cfg = base; stmt; s = checked_ctl_init(&c, &cfg); \
        CHECK(s == ST_CONFIG, "controller_init: " #stmt " is BAD_CONFIG"); } while (0)
#define EXPECT_OK(stmt) do { cfg = base; stmt; s = checked_ctl_init(&c, &cfg); \
        CHECK(s == ST_OK, "controller_init: " #stmt " is accepted"); } while (0)
    EXPECT_OK((void)0);
    EXPECT_BAD(cfg.rate_hz = 0.0);
    EXPECT_BAD(cfg.rate_hz = -0.0);
    EXPECT_BAD(cfg.rate_hz = -1000.0);
    EXPECT_BAD(cfg.rate_hz = NAN);
    EXPECT_BAD(cfg.rate_hz = INFINITY);
    EXPECT_BAD(cfg.rate_hz = LIMIT + 1.0);
    EXPECT_BAD(cfg.law = 2);
    EXPECT_BAD(cfg.law = -1);
    EXPECT_BAD(cfg.velocity = 2);
    EXPECT_BAD(cfg.safe_action = 2);
    EXPECT_BAD(cfg.encoder_counts = -1);
    EXPECT_BAD((cfg.velocity = U(VELOCITY_FILTERED), cfg.filter_cutoff_hz = 0.0));
    EXPECT_BAD((cfg.velocity = U(VELOCITY_FILTERED), cfg.filter_cutoff_hz = NAN));
    EXPECT_BAD((cfg.velocity = U(VELOCITY_FILTERED), cfg.filter_cutoff_hz = -50.0));
    EXPECT_BAD((cfg.velocity = U(VELOCITY_FILTERED), cfg.filter_cutoff_hz = INFINITY));
    EXPECT_BAD(cfg.kp[0] = NAN);
    EXPECT_BAD(cfg.kp[N - 1] = NAN);
    EXPECT_BAD(cfg.kp[0] = -1.0);
    EXPECT_BAD(cfg.kp[0] = INFINITY);
    EXPECT_BAD(cfg.kv[0] = NAN);
    EXPECT_BAD(cfg.kv[N - 1] = -0.1);
    EXPECT_BAD(cfg.goal[0] = NAN);
    EXPECT_BAD(cfg.goal[N - 1] = INFINITY);
    EXPECT_BAD(cfg.goal[0] = LIMIT + 1.0);
    EXPECT_BAD(cfg.coulomb_feedforward[0] = NAN);
    EXPECT_BAD(cfg.coulomb_feedforward[0] = -INFINITY);
    EXPECT_BAD(cfg.torque_limit[0] = 0.0);
    EXPECT_BAD(cfg.torque_limit[0] = -1.0);
    EXPECT_BAD(cfg.torque_limit[N - 1] = NAN);
    EXPECT_BAD(cfg.region_min[0] = NAN);
    EXPECT_BAD(cfg.region_max[0] = NAN);
    EXPECT_BAD((cfg.region_min[0] = 1.0, cfg.region_max[0] = 1.0));
    EXPECT_BAD((cfg.region_min[0] = 2.0, cfg.region_max[0] = 1.0));
    EXPECT_BAD(cfg.region_hysteresis = -1e-3);
    EXPECT_BAD(cfg.region_hysteresis = NAN);
    EXPECT_BAD(cfg.safety_det_min = -1.0);
    EXPECT_BAD(cfg.safety_det_min = NAN);
    EXPECT_BAD(cfg.det_hysteresis = -1.0);
    EXPECT_BAD(cfg.max_jitter_s = 0.0);
    EXPECT_BAD(cfg.max_jitter_s = -1e-4);
    EXPECT_BAD(cfg.max_jitter_s = NAN);
    EXPECT_BAD(cfg.watchdog_limit = -1);
    /* valid, some extreme */
    EXPECT_OK(fill(cfg.torque_limit, N, INFINITY));
    EXPECT_OK(cfg.filter_cutoff_hz = 0.0);            /* irrelevant in exact mode */
    EXPECT_OK(cfg.rate_hz = LIMIT);
    EXPECT_OK(cfg.rate_hz = 1e-6);
    EXPECT_OK(cfg.encoder_counts = LONG_MAX);
    EXPECT_OK(cfg.encoder_counts = 1);
    EXPECT_OK(fill(cfg.kp, N, LIMIT));
    EXPECT_OK(fill(cfg.kp, N, 0.0));
    EXPECT_OK((cfg.velocity = U(VELOCITY_FILTERED), cfg.filter_cutoff_hz = LIMIT));
    EXPECT_OK((cfg.velocity = U(VELOCITY_FILTERED), cfg.filter_cutoff_hz = 1e-300));
    EXPECT_OK(cfg.max_jitter_s = LIMIT);
    EXPECT_OK(cfg.watchdog_limit = 1);
    /* rate_hz > 0 is all the header asks; these are accepted, and init must still be finite */
    cfg = base;
    cfg.rate_hz = 1e-300;
    ctx_note = "rate_hz = 1e-300";
    (void)checked_ctl_init(&c, &cfg);
    cfg.rate_hz = 4.9406564584124654e-324;
    ctx_note = "rate_hz = 4.94e-324 (the smallest subnormal)";
    (void)checked_ctl_init(&c, &cfg);
    ctx_note = NULL;
    /* goals the loop cannot close at: init reports sigma's failure, g(q_d) = 0 */
    if (MD_HAS_OUT) {
        cfg = base;
        copyv(cfg.goal, MD_OUT, N);
        s = checked_ctl_init(&c, &cfg);
        CHECK(s != ST_OK && s != ST_CONFIG, "controller_init: a goal outside the workspace is sigma's error");
    }
    for (k = 0; k < MD_N_SINGULAR; ++k) {
        cfg = base;
        copyv(cfg.goal, MD_SINGULAR[k], N);
        s = checked_ctl_init(&c, &cfg);
        CHECK(s != ST_OK && s != ST_CONFIG, "controller_init: a singular goal is sigma's error");
    }
    for (k = 0; k < N_EDGE; ++k) {
        cfg = base;
        cfg.goal[0] = EDGE[k];
        s = checked_ctl_init(&c, &cfg);
        if (!usable(cfg.goal, N)) {
            CHECK(s == ST_CONFIG, "controller_init: a refused goal is BAD_CONFIG");
        }
    }
#undef EXPECT_BAD
#undef EXPECT_OK
}

/* ---- controller: steps over variants and edge vectors -------------------- */

static void ctl_sequence(const ccfg_t *cfg)
{
    ctl_t c;
    double q[N], qd[N];
    const double T = 1.0 / cfg->rate_hz;
    const double dts[] = { 1e-3, 0.0, -0.0, -1e-3, 1e-300, 4.9406564584124654e-324, 5e-4, 1.00005e-3, 2e-3,
                           1e-2, 1.0, LIMIT, LIMIT + 1.0, 1e300, NAN, INFINITY, -INFINITY, MD_DT_MIN,
                           MD_DT_MIN * (1.0 - 1e-15), 1e-9, 1e-12 };
    int e, i, k, s;
    s = checked_ctl_init(&c, cfg);
    if (s != ST_OK) {
        return;
    }
    s = checked_ctl_step(&c, cfg, MD_START, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, cfg, MD_HOME, QD0, T, 0, NULL);
    for (e = 0; e < N_EDGE; ++e) {
        for (i = 0; i < N; ++i) {
            copyv(q, MD_HOME, N);
            q[i] = EDGE[e];
            (void)checked_ctl_step(&c, cfg, q, QD0, T, 1, NULL);
            copyv(q, MD_HOME, N);
            q[i] += EDGE[e];
            (void)checked_ctl_step(&c, cfg, q, QD0, T, 0, NULL);
            copyv(qd, QD0, N);
            qd[i] = EDGE[e];
            (void)checked_ctl_step(&c, cfg, MD_HOME, qd, T, 1, NULL);
        }
        (void)checked_ctl_step(&c, cfg, MD_HOME, QD0, EDGE[e], 1, NULL);
        (void)checked_ctl_step(&c, cfg, MD_GOAL, QD0, T, 1, NULL);
        if (c.safe == ST_WATCHDOG) {
            (void)checked_ctl_reset(&c);
        }
    }
    for (k = 0; k < (int)(sizeof dts / sizeof dts[0]); ++k) {
        (void)checked_ctl_step(&c, cfg, MD_HOME, QD0, dts[k], 1, NULL);
        (void)checked_ctl_step(&c, cfg, MD_GOAL, QD0, dts[k], 1, NULL);
    }
    /* places sigma does not reach, and the singular points */
    if (MD_HAS_OUT) {
        (void)checked_ctl_step(&c, cfg, MD_OUT, QD0, T, 1, NULL);
        (void)checked_ctl_step(&c, cfg, MD_OUT, QD0, T, 1, NULL);
    }
    for (k = 0; k < MD_N_SINGULAR; ++k) {
        (void)checked_ctl_step(&c, cfg, MD_SINGULAR[k], QD0, T, 1, NULL);
    }
    (void)checked_ctl_reset(&c);
    /* a random walk, with jumps and a few late samples */
    copyv(q, MD_HOME, N);
    for (k = 0; k < (QUICK ? 150 : 400); ++k) {
        for (i = 0; i < N; ++i) {
            q[i] += rng_uniform(-0.02, 0.02);
            if (k % 97 == 50) q[i] += rng_uniform(-2.0, 2.0);
            qd[i] = rng_uniform(-5.0, 5.0);
        }
        (void)checked_ctl_step(&c, cfg, q, qd, k % 31 == 7 ? 3.0 * T : T, 1, NULL);
        if (k % 101 == 100) {
            (void)checked_ctl_reset(&c);
        }
    }
}

static void g_controller_steps(void)
{
    int law, vel, act, enc, lim, safety, variant = 0;
    const long encs[3] = { 0, 8000, 3 };
    for (law = 0; law < 2; ++law)
        for (vel = 0; vel < 2; ++vel)
            for (act = 0; act < 2; ++act)
                for (enc = 0; enc < 3; ++enc)
                    for (lim = 0; lim < 2; ++lim)
                        for (safety = 0; safety < 2; ++safety) {
                            ccfg_t cfg = good_ccfg();
                            if (QUICK && variant++ % 4 != 0) {
                                continue;   /* a quarter of the 48 variants */
                            }
                            cfg.law = law ? U(LAW_PD_FULL_GRAVITY) : U(LAW_PD_SIMPLE_GRAVITY);
                            cfg.velocity = vel ? U(VELOCITY_FILTERED) : U(VELOCITY_EXACT);
                            cfg.safe_action = act ? U(SAFE_DAMPING) : U(SAFE_ZERO_TORQUE);
                            cfg.encoder_counts = encs[enc];
                            if (lim) copyv(cfg.torque_limit, MD_TORQUE, N);
                            if (safety) {
                                copyv(cfg.region_min, MD_REGION_MIN, N);
                                copyv(cfg.region_max, MD_REGION_MAX, N);
                                cfg.region_hysteresis = 0.05;
                                cfg.safety_det_min = MD_SAFETY_DET;
                                cfg.det_hysteresis = MD_SAFETY_DET;
                                cfg.watchdog_limit = 5;
                            }
                            ctl_sequence(&cfg);
                        }
}

/* ---- controller: the documented safety behaviour, step by step ------------ */

static void g_controller_safety(void)
{
    ctl_t c;
    ccfg_t cfg = good_ccfg();
    double q[N], qd[N], u[N], u2[N], nanq[N];
    const double T = 1e-3;
    int s, i, ok;

    fill(nanq, N, NAN);
    /* the watchdog: 3 consecutive refused samples */
    cfg.watchdog_limit = 3;
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "watchdog: a good sample is OK");
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    CHECK(s == ST_INPUT, "watchdog: a NaN sample is NONFINITE_INPUT");
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "watchdog: 2 < limit refused samples, then a good one, is OK");
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    CHECK(s == ST_INPUT && c.safe == ST_WATCHDOG, "watchdog: the limit-th refused sample trips the watchdog");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, u);
    CHECK(s == ST_WATCHDOG && all_zero(u, N), "watchdog: then SAFE_WATCHDOG with zero torque");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_WATCHDOG, "watchdog: it holds on good samples");
    (void)checked_ctl_reset(&c);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "watchdog: reset leaves safe mode");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, NULL);
    CHECK(s == ST_LATE, "watchdog: a late sample is LATE_SAMPLE");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, NULL);
    CHECK(s == ST_WATCHDOG, "watchdog: limit consecutive late samples trip it");
    (void)checked_ctl_reset(&c);

    /* late samples: the law's u, unchanged in exact mode */
    cfg = good_ccfg();
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, u);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, u2);
    CHECK(s == ST_LATE && same_bits(u, u2, N), "late: u is the law's (exact velocity)");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T + 0.5 * cfg.max_jitter_s, 1, u2);
    CHECK(s == ST_OK && same_bits(u, u2, N), "late: within the jitter bound is OK");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 1e-300, 1, u2);
    CHECK(s == (dt_refused(1e-300) ? ST_INPUT : ST_LATE), "late: dt = 1e-300 is LATE_SAMPLE (or below DT_MIN)");
    if (MD_DT_MIN > 0.0) {
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, MD_DT_MIN, 1, u2);
        CHECK(s == ST_LATE, "late: dt = DT_MIN is accepted, LATE_SAMPLE");
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, nextafter(MD_DT_MIN, 0.0), 1, u2);
        CHECK(s == ST_INPUT, "late: dt just below DT_MIN is refused");
    }

    /* the law itself: u = -Kp (q - q_d) - Kv qdot + g(q_d) */
    ok = 1;
    {
        double gq[N];
        (void)M(gravity)(cfg.goal, gq);
        for (i = 0; i < N; ++i) {
            double want = -cfg.kp[i] * (MD_HOME[i] - cfg.goal[i]) - cfg.kv[i] * QD0[i] + gq[i];
            ok = ok && fabs(u[i] - want) <= 1e-12 * (1.0 + fabs(want));
        }
    }
    CHECK(ok, "law: u = -Kp (q - q_d) - Kv qdot + g(q_d)");

    /* saturation */
    cfg = good_ccfg();
    fill(cfg.torque_limit, N, 1e-3);
    s = checked_ctl_init(&c, &cfg);
    copyv(q, MD_HOME, N);
    q[0] += 1.0;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, u);
    ok = s == ST_OK;
    for (i = 0; i < N; ++i) ok = ok && fabs(u[i]) <= 1e-3;
    CHECK(ok && fabs(u[0]) == 1e-3, "saturation: |u| is clamped to the torque limit");

    /* filtered: v = 0 on the first sample, and again after reset */
    cfg = good_ccfg();
    cfg.velocity = U(VELOCITY_FILTERED);
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, u);
    copyv(q, MD_HOME, N);
    q[0] += 0.01;
    s = checked_ctl_step(&c, &cfg, q, NULL, T, 1, u2);
    CHECK(s == ST_OK && !same_bits(u, u2, N), "filtered: the second sample has a velocity");
    (void)checked_ctl_reset(&c);
    s = checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, u2);
    CHECK(s == ST_OK && same_bits(u, u2, N), "filtered: reset restarts the filter (v = 0)");
    /* a NaN sample keeps the filter: the next sample is as if it had not happened */
    {
        ctl_t c2;
        s = checked_ctl_init(&c, &cfg);
        s = checked_ctl_init(&c2, &cfg);
        s = checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, NULL);
        s = checked_ctl_step(&c2, &cfg, MD_HOME, NULL, T, 1, NULL);
        s = checked_ctl_step(&c, &cfg, nanq, NULL, T, 1, NULL);
        CHECK(s == ST_INPUT, "filtered: a NaN sample is refused");
        s = checked_ctl_step(&c, &cfg, q, NULL, T, 1, u);
        s = checked_ctl_step(&c2, &cfg, q, NULL, T, 1, u2);
        CHECK(same_bits(u, u2, N), "filtered: a refused sample leaves no trace in the filter");
    }

    /* the safe region, with hysteresis */
    cfg = good_ccfg();
    copyv(cfg.region_min, MD_REGION_MIN, N);
    copyv(cfg.region_max, MD_REGION_MAX, N);
    cfg.region_hysteresis = 0.05;
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "region: inside is OK");
    copyv(q, MD_HOME, N);
    q[0] = MD_REGION_MAX[0] + 0.01;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, u);
    CHECK(s == ST_SAFE_REGION && all_zero(u, N), "region: outside is SAFE_OUTSIDE_REGION with zero torque");
    q[0] = MD_REGION_MAX[0] - 0.02;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, NULL);
    CHECK(s == ST_SAFE_REGION, "region: back inside by less than the hysteresis stays safe");
    q[0] = MD_REGION_MAX[0] - 0.1;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "region: back inside by more than the hysteresis leaves safe mode");
    /* the damping action: -Kv v, saturated */
    cfg.safe_action = U(SAFE_DAMPING);
    copyv(cfg.torque_limit, MD_TORQUE, N);
    s = checked_ctl_init(&c, &cfg);
    copyv(q, MD_HOME, N);
    q[0] = MD_REGION_MIN[0] - 0.5;
    fill(qd, N, 2.0);
    s = checked_ctl_step(&c, &cfg, q, qd, T, 1, u);
    ok = s == ST_SAFE_REGION;
    for (i = 0; i < N; ++i) ok = ok && u[i] == -cfg.kv[i] * 2.0;
    CHECK(ok, "region: the damping action is -Kv qdot");
    fill(qd, N, 1e6);
    s = checked_ctl_step(&c, &cfg, q, qd, T, 1, u);
    ok = s == ST_SAFE_REGION;
    for (i = 0; i < N; ++i) ok = ok && u[i] == -MD_TORQUE[i];
    CHECK(ok, "region: the damping action saturates");

    /* the singularity guard: sigma online only to check |det| */
    cfg = good_ccfg();
    cfg.safety_det_min = MD_SAFETY_DET;
    cfg.det_hysteresis = MD_SAFETY_DET;
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "det guard: home is clear of the singularities");
    if (MD_N_SINGULAR > 0) {
        s = checked_ctl_step(&c, &cfg, MD_SINGULAR[0], QD0, T, 1, u);
        CHECK(s == ST_SAFE_SING && all_zero(u, N), "det guard: a singular q is SAFE_NEAR_SINGULAR");
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
        CHECK(s == ST_OK, "det guard: back at home is OK");
    }
    if (MD_HAS_OUT) {
        s = checked_ctl_step(&c, &cfg, MD_OUT, QD0, T, 1, u);
        CHECK(s == ST_SAFE_SING && all_zero(u, N), "det guard: a q sigma cannot reach is SAFE_NEAR_SINGULAR");
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
        CHECK(s == ST_OK, "det guard: back at home is OK");
    }

    /* full gravity outside the workspace: sigma's error, u = 0 */
    cfg = good_ccfg();
    cfg.law = U(LAW_PD_FULL_GRAVITY);
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "full gravity: home is OK");
    if (MD_HAS_OUT) {
        s = checked_ctl_step(&c, &cfg, MD_OUT, QD0, T, 1, u);
        CHECK(is_error(s) && s != ST_INPUT, "full gravity: outside the workspace is sigma's error");
    }
    for (i = 0; i < MD_N_SINGULAR; ++i) {
        s = checked_ctl_step(&c, &cfg, MD_SINGULAR[i], QD0, T, 1, u);
        CHECK(is_error(s) && s != ST_INPUT, "full gravity: at a singular point it is sigma's error");
    }
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "full gravity: home again is OK");

    /* extreme but accepted rates */
    cfg = good_ccfg();
    cfg.rate_hz = 1e-300;
    ctx_note = "rate_hz = 1e-300";
    if (checked_ctl_init(&c, &cfg) == ST_OK) {
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 0.0, 0, NULL);
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 1.0, 1, NULL);
    }
    cfg.rate_hz = 4.9406564584124654e-324;
    ctx_note = "rate_hz = 4.94e-324 (the smallest subnormal)";
    if (checked_ctl_init(&c, &cfg) == ST_OK) {
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 0.0, 0, NULL);
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 1.0, 1, NULL);
    }
    ctx_note = NULL;
    /* a jump of 2e6 rad in a subnormal dt: the filter must not produce NaN */
    cfg = good_ccfg();
    cfg.velocity = U(VELOCITY_FILTERED);
    s = checked_ctl_init(&c, &cfg);
    fill(q, N, -LIMIT);
    (void)checked_ctl_step(&c, &cfg, q, NULL, T, 1, NULL);
    fill(q, N, LIMIT);
    (void)checked_ctl_step(&c, &cfg, q, NULL, 4.9406564584124654e-324, 1, NULL);
    (void)checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, NULL);
}

/* ---- plant --------------------------------------------------------------- */

static void g_plant(void)
{
    plant_t p;
    pcfg_t base = good_pcfg(), cfg;
    double q[N], qd[N], u[N];
    int s, e, i, k;
    const double T = base.period_s;
#define EXPECT_BAD(stmt) do { cfg = base; stmt; s = checked_plant_init(&p, &cfg, MD_HOME, QD0); \
        CHECK(s == ST_CONFIG, "plant_init: " #stmt " is BAD_CONFIG"); } while (0)
#define EXPECT_OK(stmt) do { cfg = base; stmt; s = checked_plant_init(&p, &cfg, MD_HOME, QD0); \
        CHECK(s == ST_OK, "plant_init: " #stmt " is accepted"); } while (0)
    EXPECT_OK((void)0);
    EXPECT_BAD(cfg.period_s = 0.0);
    EXPECT_BAD(cfg.period_s = -1e-3);
    EXPECT_BAD(cfg.period_s = NAN);
    EXPECT_BAD(cfg.period_s = INFINITY);
    EXPECT_BAD(cfg.step_s = 0.0);
    EXPECT_BAD(cfg.step_s = -1e-4);
    EXPECT_BAD(cfg.step_s = NAN);
    EXPECT_BAD(cfg.step_s = INFINITY);
    EXPECT_BAD(cfg.step_s = 3e-4);                      /* does not divide 1 ms */
    EXPECT_BAD(cfg.step_s = 1.5e-4);
    EXPECT_BAD(cfg.step_s = 2.5e-3);                    /* longer than the period */
    EXPECT_BAD(cfg.step_s = 2e-3);
    EXPECT_BAD(cfg.step_s = T / 1e6);                   /* 1e6 substeps > MAX_SUBSTEPS */
    EXPECT_BAD(cfg.step_s = T / (U(MAX_SUBSTEPS) + 1.0));
    EXPECT_BAD(cfg.step_s = 1e-300);
    EXPECT_BAD(cfg.step_s = 4.9406564584124654e-324);
    EXPECT_BAD(cfg.step_s = T * (1.0 + 1e-6));
    EXPECT_BAD(cfg.stribeck_velocity = 0.0);
    EXPECT_BAD(cfg.stribeck_velocity = NAN);
    EXPECT_BAD(cfg.smoothing_velocity = 0.0);
    EXPECT_BAD(cfg.smoothing_velocity = INFINITY);
    EXPECT_BAD(cfg.viscous[0] = -1.0);
    EXPECT_BAD(cfg.viscous[N - 1] = NAN);
    EXPECT_BAD(cfg.coulomb[0] = -0.1);
    EXPECT_BAD(cfg.static_friction[0] = INFINITY);
    EXPECT_OK(cfg.step_s = T);
    EXPECT_OK(cfg.step_s = T / U(MAX_SUBSTEPS));
    EXPECT_OK(cfg.step_s = T * (1.0 + 1e-10));          /* within 1e-9 relative */
    EXPECT_OK((cfg.period_s = 1e-300, cfg.step_s = 1e-300));
    EXPECT_OK((cfg.period_s = 1e300, cfg.step_s = 1e300));
#undef EXPECT_BAD
#undef EXPECT_OK
    /* the initial state */
    for (e = 0; e < N_EDGE; ++e) {
        for (i = 0; i < N; ++i) {
            copyv(q, MD_HOME, N);
            q[i] = EDGE[e];
            (void)checked_plant_init(&p, &base, q, QD0);
            copyv(qd, QD0, N);
            qd[i] = EDGE[e];
            (void)checked_plant_init(&p, &base, MD_HOME, qd);
        }
    }
    if (MD_HAS_OUT) {
        s = checked_plant_init(&p, &base, MD_OUT, QD0);
        CHECK(s != ST_OK, "plant_init: q0 outside the workspace is refused");
    }
    for (k = 0; k < MD_N_SINGULAR; ++k) {
        s = checked_plant_init(&p, &base, MD_SINGULAR[k], QD0);
        CHECK(s != ST_OK, "plant_init: a singular q0 is refused");
    }
    /* steps under edge torques */
    s = checked_plant_init(&p, &base, MD_START, QD0);
    for (e = 0; e < N_EDGE; ++e) {
        for (i = 0; i < N; ++i) {
            copyv(u, U0, N);
            u[i] = EDGE[e];
            (void)checked_plant_step(&p, u);
        }
        fill(u, N, EDGE[e]);
        (void)checked_plant_step(&p, u);
    }
    /* drive it hard until it stops (the boundary, a singularity, or an overflow), then on */
    for (k = 0; k < 4; ++k) {
        int stopped = 0, n;
        s = checked_plant_init(&p, &base, MD_START, QD0);
        for (i = 0; i < N; ++i) {
            u[i] = (k & 1 ? 1.0 : -1.0) * (k < 2 ? 50.0 : 5e5) * (i % 2 ? -1.0 : 1.0);
        }
        for (n = 0; n < 3000 && !stopped; ++n) {
            s = checked_plant_step(&p, u);
            stopped = s != ST_OK;
        }
        if (VERBOSE) {
            printf("  %s/%s: driven at |u| = %g: %s after %d periods (status %d)\n", MECH_NAME, GROUP,
                   fabs(u[0]), stopped ? "stopped" : "still running", n, s);
        }
        fill(u, N, 0.0);
        for (n = 0; n < 5; ++n) {
            (void)checked_plant_step(&p, u);
        }
    }
    /* single substep, many substeps, extreme periods */
    cfg = base;
    cfg.step_s = T;
    if (checked_plant_init(&p, &cfg, MD_START, QD0) == ST_OK) {
        for (k = 0; k < 20; ++k) (void)checked_plant_step(&p, U0);
    }
    cfg.step_s = T / 1000.0;
    if (checked_plant_init(&p, &cfg, MD_START, QD0) == ST_OK) {
        (void)checked_plant_step(&p, U0);
    }
    cfg.period_s = 1e300;
    cfg.step_s = 1e300;
    if (checked_plant_init(&p, &cfg, MD_START, QD0) == ST_OK) {
        s = checked_plant_step(&p, U0);
    }
    cfg.period_s = 4.9406564584124654e-324;
    cfg.step_s = 4.9406564584124654e-324;
    if (checked_plant_init(&p, &cfg, MD_START, QD0) == ST_OK) {
        s = checked_plant_step(&p, U0);
    }
    /* friction extreme but accepted by plant_init: the step must refuse, not overflow silently */
    cfg = base;
    fill(cfg.viscous, N, DBL_MAX);
    if (checked_plant_init(&p, &cfg, MD_START, QD0) == ST_OK) {
        (void)checked_plant_step(&p, U0);
    }
    /* plant_run */
    {
        double ur[12 * N];
        for (k = 0; k < 12 * N; ++k) ur[k] = U0[k % N];
        s = checked_plant_run(&base, MD_START, QD0, 12, ur);
        CHECK(s == ST_OK, "plant_run: 12 samples from START are OK");
        (void)checked_plant_run(&base, MD_START, QD0, 1, ur);
        s = checked_plant_run(&base, MD_START, QD0, 0, ur);
        CHECK(s == ST_OK, "plant_run: 0 samples is OK");
        (void)checked_plant_run(&base, MD_START, QD0, -4, ur);
        ur[4 * N] = NAN;
        s = checked_plant_run(&base, MD_START, QD0, 12, ur);
        CHECK(s == ST_INPUT, "plant_run: a NaN torque stops the run with NONFINITE_INPUT");
        ur[4 * N] = 1e300;
        s = checked_plant_run(&base, MD_START, QD0, 12, ur);
        CHECK(s == ST_INPUT, "plant_run: a torque beyond the limit stops the run with NONFINITE_INPUT");
        ur[4 * N] = LIMIT;
        (void)checked_plant_run(&base, MD_START, QD0, 12, ur);
        cfg = base;
        cfg.step_s = 3e-4;
        s = checked_plant_run(&cfg, MD_START, QD0, 12, ur);
        CHECK(s == ST_CONFIG, "plant_run: a bad configuration is BAD_CONFIG");
        for (e = 0; e < N_EDGE; ++e) {
            copyv(q, MD_START, N);
            q[0] = EDGE[e];
            (void)checked_plant_run(&base, q, QD0, 3, ur);
        }
        if (MD_HAS_OUT) {
            s = checked_plant_run(&base, MD_OUT, QD0, 3, ur);
            CHECK(s != ST_OK, "plant_run: q0 outside the workspace is refused");
        }
    }
}

/* ---- simulate --------------------------------------------------------------- */

static void g_simulate(void)
{
    ccfg_t cc = good_ccfg(), c2;
    pcfg_t pc = good_pcfg(), p2;
    double q[N];
    int s, e, k;
    s = checked_simulate(&cc, &pc, MD_START, QD0, QUICK ? 100 : 300);
    CHECK(s == ST_OK, "simulate: the table's loop from START is OK");
    s = checked_simulate(&cc, &pc, MD_START, QD0, 1);
    CHECK(s == ST_OK, "simulate: 1 sample is OK");
    s = checked_simulate(&cc, &pc, MD_START, QD0, 0);
    s = checked_simulate(&cc, &pc, MD_START, QD0, -1);
    c2 = cc;
    c2.rate_hz = 0.0;
    s = checked_simulate(&c2, &pc, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: a bad controller configuration is BAD_CONFIG");
    c2 = cc;
    c2.kv[0] = NAN;
    s = checked_simulate(&c2, &pc, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: NaN gains are BAD_CONFIG");
    p2 = pc;
    p2.step_s = 3e-4;
    s = checked_simulate(&cc, &p2, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: a step that does not divide the period is BAD_CONFIG");
    p2 = pc;
    p2.step_s = pc.period_s / 1e6;
    s = checked_simulate(&cc, &p2, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: too many substeps is BAD_CONFIG");
    for (e = 0; e < N_EDGE; ++e) {
        copyv(q, MD_START, N);
        q[N - 1] = EDGE[e];
        (void)checked_simulate(&cc, &pc, q, QD0, 3);
    }
    if (MD_HAS_OUT) {
        s = checked_simulate(&cc, &pc, MD_OUT, QD0, 5);
        CHECK(s != ST_OK, "simulate: q0 outside the workspace is refused");
        c2 = cc;
        copyv(c2.goal, MD_OUT, N);
        s = checked_simulate(&c2, &pc, MD_START, QD0, 5);
        CHECK(s != ST_OK, "simulate: a goal outside the workspace is refused");
    }
    /* every variant for a short run, with the safety features on */
    for (k = 0; k < 8; ++k) {
        c2 = cc;
        c2.law = k & 1 ? U(LAW_PD_FULL_GRAVITY) : U(LAW_PD_SIMPLE_GRAVITY);
        c2.velocity = k & 2 ? U(VELOCITY_FILTERED) : U(VELOCITY_EXACT);
        c2.encoder_counts = k & 4 ? 8000 : 0;
        copyv(c2.region_min, MD_REGION_MIN, N);
        copyv(c2.region_max, MD_REGION_MAX, N);
        c2.safety_det_min = MD_SAFETY_DET;
        c2.watchdog_limit = 3;
        (void)checked_simulate(&c2, &pc, MD_START, QD0, QUICK ? 40 : 200);
    }
    /* gains that throw it at the boundary: the run stops at the first plant error */
    c2 = cc;
    fill(c2.kp, N, 1e4);
    fill(c2.kv, N, 0.0);
    s = checked_simulate(&c2, &pc, MD_START, QD0, QUICK ? 400 : 2000);
    if (VERBOSE) {
        printf("  %s/%s: kp = 1e4, kv = 0 for 2000 samples: status %d\n", MECH_NAME, GROUP, s);
    }
    /* the controller's rate and the plant's period disagree (simulate does not check it) */
    p2 = pc;
    p2.period_s = 2e-3;
    p2.step_s = 2e-4;
    (void)checked_simulate(&cc, &p2, MD_START, QD0, 50);
    /* accepted but extreme rates: the log's t column must stay finite */
    c2 = cc;
    c2.rate_hz = 1e-300;
    ctx_note = "rate_hz = 1e-300";
    (void)checked_simulate(&c2, &pc, MD_START, QD0, 4);
    c2.rate_hz = 4.9406564584124654e-324;
    ctx_note = "rate_hz = 4.94e-324 (the smallest subnormal)";
    (void)checked_simulate(&c2, &pc, MD_START, QD0, 4);
    ctx_note = NULL;
}

/* ---- main ------------------------------------------------------------------- */

static const struct group GROUPS[] = {
    { "model_edges", g_model_edges },
    { "model_points", g_model_points },
    { "model_boundaries", g_model_boundaries },
    { "batches", g_batches },
    { "null_pointers", g_null_pointers },
    { "friction", g_friction },
    { "friction_bad_config", g_friction_bad_config },
    { "controller_config", g_controller_config },
    { "controller_steps", g_controller_steps },
    { "controller_safety", g_controller_safety },
    { "plant", g_plant },
    { "simulate", g_simulate },
};

int main(int argc, char **argv)
{
    const char *only = NULL;
    size_t g;
    int a;
    for (a = 1; a < argc; ++a) {
        if (strcmp(argv[a], "--no-fork") == 0) {
            FORK = 0;
        } else if (strcmp(argv[a], "--quick") == 0) {
            QUICK = 1;
        } else if (strcmp(argv[a], "--verbose") == 0) {
            VERBOSE = 1;
        } else if (strcmp(argv[a], "--group") == 0 && a + 1 < argc) {
            only = argv[++a];
        } else if (strcmp(argv[a], "--list") == 0) {
            for (g = 0; g < sizeof GROUPS / sizeof GROUPS[0]; ++g) {
                printf("%s\n", GROUPS[g].name);
            }
            return 0;
        } else {
            fprintf(stderr, "usage: %s [--no-fork] [--quick] [--verbose] [--group NAME] [--list]\n", argv[0]);
            return 2;
        }
    }
    if (FORK) {
        SH = (struct shared_counts *)mmap(NULL, sizeof *SH, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS,
                                          -1, 0);
        if (SH == MAP_FAILED) {
            perror("mmap");
            return 2;
        }
        SH->passed = 0;
        SH->failed = 0;
    } else {
        SH = &LOCAL_COUNTS;
    }
    init_edges();
    init_defaults();
    for (g = 0; g < sizeof GROUPS / sizeof GROUPS[0]; ++g) {
        long p0 = SH->passed, f0 = SH->failed;
        if (only && strcmp(only, GROUPS[g].name) != 0) {
            continue;
        }
        GROUP = GROUPS[g].name;
        isolate(GROUPS[g].name, group_trampoline, (void *)&GROUPS[g]);
        GROUP = GROUPS[g].name;
        printf("%s %-20s %7ld passed, %ld failed\n", MECH_NAME, GROUPS[g].name, SH->passed - p0, SH->failed - f0);
        fflush(stdout);
    }
    printf("harness: %ld passed, %ld failed\n", SH->passed, SH->failed);
    return SH->failed ? 1 : 0;
}
