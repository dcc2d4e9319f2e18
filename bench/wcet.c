/* wcet.c - instruction counts per call of each generated entry point, under callgrind (see bench/wcet.py).
 *
 * Built with -DMECH=<m> -DMECHU=<M>; reads rows of (q, qdot, u) from argv[1]. Around every
 * call it zeroes callgrind's counters, collects only during the call, and dumps the totals
 * under the function's label, so each dump file holds one call's instruction count. That
 * count includes the measurement's own instructions (the argument setup, the call and the
 * client requests); the "baseline" label measures them around an empty function of four
 * pointer arguments, and bench/wcet.py subtracts it. (callgrind's --toggle-collect would
 * avoid the subtraction but loses the body of a function that tail-calls another.)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <valgrind/callgrind.h>

#define PASTE2(a, b) a##_##b
#define PASTE(a, b) PASTE2(a, b)
#define M(x) PASTE(MECH, x)
#define U(x) PASTE(MECHU, x)
#define STR2(x) #x
#define STR(x) STR2(x)
#include STR(MECH.h)

#define N U(N)
#define NF U(N_FULL)
#define MAX_ROWS 4096

static double rows[MAX_ROWS][3 * N];

#define MEASURE(label, call)                       \
    do {                                           \
        CALLGRIND_ZERO_STATS;                      \
        CALLGRIND_TOGGLE_COLLECT;                  \
        (void)(call);                              \
        CALLGRIND_TOGGLE_COLLECT;                  \
        CALLGRIND_DUMP_STATS_AT(label);            \
    } while (0)

/* The measurement's own cost: a call that does nothing, with four pointer arguments. */
__attribute__((noinline)) static int empty(const double *a, const double *b, const double *c, double *d)
{
    __asm__ volatile("" : : "r"(a), "r"(b), "r"(c), "r"(d) : "memory");
    return 0;
}

static void config(M(controller_config) *c, int law, int velocity)
{
    int i;
    memset(c, 0, sizeof *c);
    c->law = law;
    c->velocity = velocity;
    c->rate_hz = 1000.0;
    c->filter_cutoff_hz = 50.0;
    c->max_jitter_s = 0.5e-3;
    c->watchdog_limit = 10;
    for (i = 0; i < N; ++i) {
        c->kp[i] = 10.0;
        c->kv[i] = 0.6;
        c->torque_limit[i] = 5.0;
        c->region_min[i] = -INFINITY;
        c->region_max[i] = INFINITY;
        c->goal[i] = rows[0][i];
    }
}

int main(int argc, char **argv)
{
    FILE *f;
    long n = 0, k;
    double qp[NF], D[N * N], Cqd[N], g[N], qdd[N], u[N];
    M(controller_config) cfg;
    M(controller) ctl;
    M(plant_config) pcfg;
    M(plant) plant;
    int law, vel;
    if (argc != 2 || !(f = fopen(argv[1], "rb"))) {
        fprintf(stderr, "usage: wcet INPUTS.bin\n");
        return 2;
    }
    while (n < MAX_ROWS && fread(rows[n], sizeof(double), 3 * N, f) == 3 * N) {
        ++n;
    }
    fclose(f);
    for (k = 0; k < n; ++k) {
        const double *q = rows[k], *qd = rows[k] + N, *tau = rows[k] + 2 * N;
        MEASURE("baseline", empty(q, qd, tau, qdd));
        MEASURE("sigma", M(sigma)(q, qp));
        MEASURE("model", M(model)(q, qd, qp, D, Cqd, g));
        MEASURE("forward_dynamics", M(forward_dynamics)(q, qd, tau, qdd));
    }
    for (law = 0; law < 2; ++law) {
        for (vel = 0; vel < 2; ++vel) {
            config(&cfg, law, vel);
            if (M(controller_init)(&ctl, &cfg) != 0) {
                fprintf(stderr, "wcet: controller_init failed\n");
                return 1;
            }
            for (k = 0; k < n; ++k) {
                const char *label = law == 0 ? (vel == 0 ? "step_simple_exact" : "step_simple_filtered")
                                             : (vel == 0 ? "step_full_exact" : "step_full_filtered");
                MEASURE(label, M(controller_step)(&ctl, rows[k], rows[k] + N, u));
            }
        }
    }
    memset(&pcfg, 0, sizeof pcfg);
    pcfg.period_s = 1e-3;
    pcfg.step_s = 1e-4;
    pcfg.stribeck_velocity = 0.05;
    pcfg.smoothing_velocity = 0.01;
    for (k = 0; k < n; ++k) {
        if (M(plant_init)(&plant, &pcfg, rows[k], rows[k] + N) == 0) {
            MEASURE("plant_step", M(plant_step)(&plant, rows[k] + 2 * N));
        }
    }
    return 0;
}
