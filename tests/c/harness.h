/*
 * harness.h - what the harness's translation units share: the runner's counters and
 * options, the edge values and default vectors, and the groups of cases.
 *
 * The harness is one program built from these sources (the Makefile's HARNESS_SRCS):
 *   harness.c                     the runner: counting, forked groups, the edge values, main
 *   harness_model.c               the model's entry points on edge vectors, named and random points, batches
 *   harness_boundaries.c          status transitions along segments, bisected to adjacent doubles
 *   harness_null.c                each required pointer NULL in turn, for every entry point
 *   harness_friction.c            friction over valid and invalid parameters
 *   harness_controller.c          controller_init's configuration checks; steps over every variant
 *   harness_controller_safety.c   the controller's documented safety behaviour, step by step
 *   harness_plant.c               plant_init/step/run, and simulate
 * Each includes this header first. The checks themselves are in checks.h; each unit
 * reports them through its check_hook below to the runner's counters. One random
 * generator (common.h's, via CC_SHARED_RNG) serves every unit, so that a --no-fork run
 * draws the same sequence as when the harness was one file.
 */
#ifndef CCGEN_TESTS_C_HARNESS_H
#define CCGEN_TESTS_C_HARNESS_H

#ifndef _DEFAULT_SOURCE
#define _DEFAULT_SOURCE
#endif
#include <float.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CC_SHARED_RNG harness_rng_state   /* defined in harness.c */
#include "checks.h"

/* ---- the runner (harness.c) ------------------------------------------------- */

extern const char *GROUP;            /* the group running now, for messages */
extern int FORK, VERBOSE, QUICK;     /* --no-fork clears FORK; --quick: fewer random cases (valgrind) */

/* Count one check; on a failure print it (the first few of each kind) and return 1 when
 * the caller should print the context of the failing call. */
int harness_count(int ok, const char *file, int line, const char *what);

/* Run fn in a child (or inline with --no-fork); a child that dies counts as one failure. */
void isolate(const char *name, void (*fn)(void *), void *arg);

/* The checks of checks.h and of each unit count through the runner; the context printed
 * with a failure is this unit's (the checked call ran here). */
CC_UNUSED static void check_hook(int ok, const char *file, int line, const char *what)
{
    if (harness_count(ok, file, line, what)) {
        ctx_print(stderr);
    }
}

/* the edge values: 0, +-0, +-1e-300, +-subnormal, ..., +-NaN, +-Inf (harness.c) */
#define N_EDGE 26
extern double EDGE[N_EDGE];

/* the default qdot and u, and sigma at the table's HOME */
extern double QD0[N], U0[N], QP_HOME[NF];

/* ---- shared by the model groups (harness_model.c) ----------------------------- */

/* probe_model, with the row kept for the batch comparison of the group */
int probe(const double *q, const double *qd, const double *u, const double *guess);

/* sigma's status at q */
int sigma_status(const double *q);

/* ---- the groups, in the order main runs them ---------------------------------- */

void g_model_edges(void);           /* harness_model.c */
void g_model_points(void);
void g_batches(void);
void g_model_boundaries(void);      /* harness_boundaries.c */
void g_null_pointers(void);         /* harness_null.c */
void g_friction(void);              /* harness_friction.c */
void g_friction_bad_config(void);
void g_controller_config(void);     /* harness_controller.c */
void g_controller_steps(void);
void g_controller_safety(void);     /* harness_controller_safety.c */
void g_plant(void);                 /* harness_plant.c */
void g_simulate(void);

#endif /* CCGEN_TESTS_C_HARNESS_H */
