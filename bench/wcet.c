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

#include "mech.h"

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
            controller_config(&cfg, law, vel, rows[0]);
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
    plant_config(&pcfg);
    for (k = 0; k < n; ++k) {
        if (M(plant_init)(&plant, &pcfg, rows[k], rows[k] + N) == 0) {
            MEASURE("plant_step", M(plant_step)(&plant, rows[k] + 2 * N));
        }
    }
    return 0;
}
