/* bench.c - wall-clock timings of the generated C (and, for the RPDR, of the hand-written yardstick) for `make bench`.
 *
 * Built with -DMECH=<m> -DMECHU=<M> (and -DHAND for the RPDR's bench/rpdr_hand.c).
 * Usage: bench POINTS.bin N REPEATS
 *   POINTS.bin holds N rows of (q, qdot) doubles. Every timing is the median over
 *   REPEATS passes of the per-call time, in ns. Prints one JSON object on stdout.
 * Usage: bench run POINTS.bin
 *   One whole closed-loop run from the first row, in static storage; exit status 0 if it completed.
 * Usage: bench traj TRAJ.bin N REPEATS QDD.bin
 *   TRAJ.bin holds N rows of (q, qdot, u) along a closed trajectory of nearby points: sigma and the
 *   model cold, and warm-started from the previous row's q' (the last row's for the first), timed as
 *   above; q'' of the warm forward dynamics goes to QDD.bin (N rows), and the JSON says how far the
 *   warm results are from the cold ones.
 */
#define _POSIX_C_SOURCE 199309L
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "mech.h"
#ifdef HAND
#include "rpdr_hand.h"
#endif

#define MAX_POINTS 100000
#define MAX_REPEATS 101
#define RUN_SAMPLES 2000

static double points[MAX_POINTS][3 * N];   /* (q, qdot) rows, or (q, qdot, u) rows for `traj` */
static double sink;   /* keeps the optimiser from dropping the timed calls */

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(double *x, int n)
{
    qsort(x, (size_t)n, sizeof *x, cmp);
    return n % 2 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

/* One pass of the generated model over the n points: ns per point. */
static double pass_model(long n)
{
    double qp[NF], D[N * N], Cqd[N], g[N], t0 = now_ns();
    long k;
    for (k = 0; k < n; ++k) {
        (void)M(model)(points[k], points[k] + N, qp, D, Cqd, g);
        sink += D[0];
    }
    return (now_ns() - t0) / (double)n;
}

#ifdef HAND
/* One pass of the hand-written RPDR model over the n points: ns per point. */
static double pass_hand(long n)
{
    double qp[NF], D[N * N], Cqd[N], g[N], t0 = now_ns();
    long k;
    for (k = 0; k < n; ++k) {
        (void)rpdr_hand_model(points[k], points[k] + N, qp, D, Cqd, g);
        sink += D[0];
    }
    return (now_ns() - t0) / (double)n;
}
#endif

/* Medians of the generated and (for the RPDR) hand-written model, their passes interleaved
 * so that both see the same machine state. */
static void time_models(long n, int repeats, double *model_ns, double *hand_ns, double *ratio)
{
    double tm[MAX_REPEATS], th[MAX_REPEATS], tr[MAX_REPEATS];
    int r;
    for (r = 0; r < repeats; ++r) {
        tm[r] = pass_model(n);
#ifdef HAND
        th[r] = pass_hand(n);
#else
        th[r] = -1.0;
#endif
        tr[r] = tm[r] / th[r];   /* the ratio within one repeat: both passes saw the same machine */
    }
    *model_ns = median(tm, repeats);
    *hand_ns = median(th, repeats);
    *ratio = median(tr, repeats);
}

static double time_step(long n, int repeats, int law)
{
    double t[MAX_REPEATS], u[N];
    M(controller_config) cfg;
    M(controller) ctl;
    int r;
    long k;
    controller_config(&cfg, law, 0, points[0]);
    if (M(controller_init)(&ctl, &cfg) != 0) {
        return -1.0;
    }
    for (r = 0; r < repeats; ++r) {
        double t0 = now_ns();
        for (k = 0; k < n; ++k) {
            (void)M(controller_step)(&ctl, points[k], points[k] + N, u);
            sink += u[0];
        }
        t[r] = (now_ns() - t0) / (double)n;
    }
    return median(t, repeats);
}

/* One plant period (10 RK4 substeps of 1e-4 s) under a PD law about points[0], from points[k]; with
 * `inertial`, the plant under run-time inertial parameters (the file's values, through theta). */
static double time_plant(long n, int repeats, int law, int inertial)
{
    double t[MAX_REPEATS], u[N];
    M(controller_config) cfg;
    M(controller) ctl;
    M(plant_config) pcfg;
    M(plant) plant;
    int r;
    long k, done = 0;
    controller_config(&cfg, law, 0, points[0]);
    plant_config(&pcfg);
    if (inertial) {
        pcfg.inertial = 1;
        (void)M(plant_params_nominal)(&pcfg.params);
    }
    if (M(controller_init)(&ctl, &cfg) != 0) {
        return -1.0;
    }
    for (r = 0; r < repeats; ++r) {
        double elapsed = 0.0;
        long calls = 0;
        for (k = 0; k < n && k < RUN_SAMPLES; ++k) {
            double t0;
            if (M(plant_init)(&plant, &pcfg, points[k], points[k] + N) != 0) {
                continue;
            }
            (void)M(controller_step)(&ctl, plant.q, plant.qdot, u);
            t0 = now_ns();
            if (M(plant_step)(&plant, u) == 0) {
                ++done;
            }
            elapsed += now_ns() - t0;
            ++calls;
            sink += plant.q[0];
        }
        t[r] = calls ? elapsed / (double)calls : -1.0;
    }
    return done ? median(t, repeats) : -1.0;
}

/* A whole closed-loop run (2000 samples of a PD law about points[0] from the origin of the table)
 * with static storage only: `bench run` under valgrind must report 0 heap allocations. */
static double run_log[RUN_SAMPLES + 1][1 + 3 * N];
static int run_status[RUN_SAMPLES + 1];

static int whole_run(const double *q0)
{
    M(controller_config) c;
    M(plant_config) p;
    double qd0[N];
    long done = 0;
    int i;
    controller_config(&c, 0, 0, q0);
    for (i = 0; i < N; ++i) {
        qd0[i] = 0.0;
    }
    plant_config(&p);
    return M(simulate)(&c, &p, q0, qd0, RUN_SAMPLES + 1, &run_log[0][0], run_status, &done) == 0
           && done == RUN_SAMPLES + 1 ? 0 : 1;
}


/* ---- `traj`: cold and warm-started sigma and model along a trajectory ----------------------------- */

static double traj_qp[MAX_POINTS][NF];     /* the warm chain's q' per row (the guess of the next row) */
static double traj_qdd[MAX_POINTS][N];

/* One pass of `what` over the n rows: ns per row. 0 sigma, 1 sigma_from, 2 model, 3 forward_dynamics,
 * 4 forward_dynamics_from; the warm ones take the previous row's q' (cyclically) as their guess. */
static double pass_traj(long n, int what, int *bad)
{
    double qp[NF], D[N * N], Cqd[N], g[N], res[1], qdd[N], t0 = now_ns();
    long k;
    int st = 0;
    for (k = 0; k < n; ++k) {
        const double *q = points[k], *qd = points[k] + N, *u = points[k] + 2 * N;
        const double *guess = traj_qp[k == 0 ? n - 1 : k - 1];
        switch (what) {
        case 0: st = M(sigma)(q, qp); sink += qp[NF - 1]; break;
        case 1: st = M(sigma_from)(q, guess, traj_qp[k], res); sink += res[0]; break;
        case 2: st = M(model)(q, qd, qp, D, Cqd, g); sink += D[0]; break;
        case 3: st = M(forward_dynamics)(q, qd, u, qdd); sink += qdd[0]; break;
        default: st = M(forward_dynamics_from)(q, qd, u, guess, traj_qp[k], traj_qdd[k]); sink += traj_qdd[k][0];
        }
        *bad += st != 0;
    }
    return (now_ns() - t0) / (double)n;
}

static int traj(long n, int repeats, const char *qdd_path)
{
    static const char *names[5] = { "sigma_cold_ns", "sigma_warm_ns", "model_cold_ns", "forward_cold_ns",
                                    "forward_warm_ns" };
    double t[5][MAX_REPEATS], qp[NF], qdd[N], dqp = 0.0, dqdd = 0.0;
    int bad[5] = { 0, 0, 0, 0, 0 }, r, w, i;
    long k;
    FILE *f;
    for (k = 0; k < n; ++k) {           /* the chain starts from cold sigma everywhere */
        bad[0] += M(sigma)(points[k], traj_qp[k]) != 0;
    }
    for (r = 0; r < repeats; ++r) {     /* interleaved: every route sees the same machine state */
        for (w = 0; w < 5; ++w) {
            t[w][r] = pass_traj(n, w, &bad[w]);
        }
    }
    for (k = 0; k < n; ++k) {           /* warm against cold: the same branch, to Newton's tolerance */
        double scale = 0.0;
        if (M(sigma)(points[k], qp) != 0
            || M(forward_dynamics)(points[k], points[k] + N, points[k] + 2 * N, qdd) != 0) {
            ++bad[0];
            continue;
        }
        for (i = 0; i < NF; ++i) {
            dqp = fmax(dqp, fabs(qp[i] - traj_qp[k][i]));
        }
        for (i = 0; i < N; ++i) {
            scale = fmax(scale, fabs(qdd[i]));
        }
        for (i = 0; i < N; ++i) {
            dqdd = fmax(dqdd, fabs(qdd[i] - traj_qdd[k][i]) / scale);
        }
    }
    f = fopen(qdd_path, "wb");
    if (!f || fwrite(traj_qdd, sizeof(double), (size_t)(n * N), f) != (size_t)(n * N) || fclose(f) != 0) {
        fprintf(stderr, "bench: cannot write %s\n", qdd_path);
        return 2;
    }
    printf("{\"mechanism\": \"%s\", \"points\": %ld, \"repeats\": %d,\n", STR(MECH), n, repeats);
    for (w = 0; w < 5; ++w) {
        printf(" \"%s\": %.3f,\n", names[w], median(t[w], repeats));
    }
    printf(" \"refused\": %d,\n \"warm_vs_cold_qp_max\": %.3g,\n \"warm_vs_cold_qdd_rel_max\": %.3g,\n",
           bad[0] + bad[1] + bad[2] + bad[3] + bad[4], dqp, dqdd);
    printf(" \"sink\": %.3g}\n", sink != sink ? 0.0 : 1.0);
    return 0;
}

/* N rows of `width` doubles from path into points; 0 on success. */
static int read_points(const char *path, long n, int width)
{
    FILE *f = fopen(path, "rb");
    long got = 0;
    if (!f) {
        fprintf(stderr, "bench: cannot open %s\n", path);
        return 2;
    }
    while (got < n && fread(points[got], sizeof(double), (size_t)width, f) == (size_t)width) {
        ++got;
    }
    fclose(f);
    if (got != n) {
        fprintf(stderr, "bench: %s holds %ld rows, expected %ld\n", path, got, n);
        return 2;
    }
    return 0;
}

int main(int argc, char **argv)
{
    long n;
    int repeats, trajectory;
    double model_ns, hand_ns, ratio;
    if (argc == 3 && strcmp(argv[1], "run") == 0) {
        /* the start is the first row of argv[2], read with open/read: stdio would allocate a buffer */
        int fd = open(argv[2], O_RDONLY);
        ssize_t want = (ssize_t)(2 * N * sizeof(double));
        if (fd < 0 || read(fd, points[0], (size_t)want) != want) {
            return 2;
        }
        close(fd);
        return whole_run(points[0]);
    }
    if (!((argc == 4 && strcmp(argv[1], "traj") != 0) || (argc == 6 && strcmp(argv[1], "traj") == 0))) {
        fprintf(stderr, "usage: bench POINTS.bin N REPEATS | bench run POINTS.bin | bench traj TRAJ.bin N REPEATS QDD.bin\n");
        return 2;
    }
    trajectory = argc == 6;
    n = atol(argv[2 + trajectory]);
    repeats = atoi(argv[3 + trajectory]);
    if (n < 1 || n > MAX_POINTS || repeats < 1 || repeats > MAX_REPEATS) {
        fprintf(stderr, "bench: N must be in [1, %d] and REPEATS in [1, %d]\n", MAX_POINTS, MAX_REPEATS);
        return 2;
    }
    if (read_points(argv[1 + trajectory], n, (trajectory ? 3 : 2) * N) != 0) {
        return 2;
    }
    if (trajectory) {
        return traj(n, repeats, argv[5]);
    }
    printf("{\"mechanism\": \"%s\", \"points\": %ld, \"repeats\": %d,\n", STR(MECH), n, repeats);
    time_models(n, repeats, &model_ns, &hand_ns, &ratio);
    printf(" \"model_ns\": %.3f,\n", model_ns);
#ifdef HAND
    printf(" \"hand_ns\": %.3f,\n", hand_ns);
    printf(" \"model_over_hand\": %.4f,\n", ratio);
#endif
    printf(" \"step_simple_ns\": %.3f,\n", time_step(n, repeats, 0));
    printf(" \"step_full_ns\": %.3f,\n", time_step(n, repeats, 1));
    printf(" \"plant_step_ns\": %.3f,\n", time_plant(n, repeats, 0, 0));
    printf(" \"plant_step_params_ns\": %.3f,\n", time_plant(n, repeats, 0, 1));
    printf(" \"sink\": %.3g}\n", sink != sink ? 0.0 : 1.0);
    return 0;
}
