/* mech.h - what bench.c and wcet.c share: the mechanism's names by token pasting, and a test controller.
 *
 * Compile with -DMECH=<m> -DMECHU=<M> -Igenerated/<m>: M(sigma) is <m>_sigma,
 * U(N) is <M>_N, and the public header generated/<m>/<m>.h is included.
 */
#ifndef CCGEN_BENCH_MECH_H
#define CCGEN_BENCH_MECH_H

#include <math.h>
#include <string.h>

#define PASTE2(a, b) a##_##b
#define PASTE(a, b) PASTE2(a, b)
#define M(x) PASTE(MECH, x)
#define U(x) PASTE(MECHU, x)
#define STR2(x) #x
#define STR(x) STR2(x)
#include STR(MECH.h)

#define N U(N)
#define NF U(N_FULL)

/* A PD controller about `goal` at 1 kHz: Kp 10, Kv 0.6, 5 N m torque limit, no safe region. */
static void controller_config(M(controller_config) *c, int law, int velocity, const double *goal)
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
        c->goal[i] = goal[i];
    }
}

/* A plant of one 1 ms period in ten RK4 substeps, without friction. */
static void plant_config(M(plant_config) *p)
{
    memset(p, 0, sizeof *p);
    p->period_s = 1e-3;
    p->step_s = 1e-4;
    p->stribeck_velocity = 0.05;
    p->smoothing_velocity = 0.01;
}

#endif
