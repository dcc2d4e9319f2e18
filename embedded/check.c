/* check.c - the test-vector program: sigma, the model, controller and plant steps against the host's values.
 *
 * Built once per real type against build/embedded/<real>/vectors.h (written by
 * embedded/vectors.py). Prints one line per function and
 * "embedded: N passed, M failed"; the exit status (through semihosting, QEMU's
 * own) is 0 only when every case passed. A case passes when every status equals
 * the host's and every output array is within EMB_TOL, normwise relative:
 * max |target - host| / max |host| (0 when both are exactly equal, e.g. the
 * zeroed outputs of a refused input).
 *
 * It then measures the stack each entry point really uses, libm and the
 * soft-float routines included: the stack below the caller is painted, the
 * function called, and the deepest overwritten word found.
 */
#include <math.h>
#include <stdio.h>

#include "emb_names.h"  /* M(x), STR(MECH) and the mechanism's header, -DMECH=<m> */
#include "vectors.h"    /* defines EMB_N, EMB_NF */

#define N EMB_N
#define NF EMB_NF

#define COUNT(a) ((int)(sizeof(a) / sizeof((a)[0])))

typedef struct {
    const char *name;
    int passed, failed;
    double worst;            /* largest normwise relative error seen */
} tally;

/* max |got - want| / max |want|; INFINITY for a NaN or a non-zero result where the host's is all zero */
static double rel_err(const emb_real *got, const emb_real *want, int n)
{
    double num = 0.0, den = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        double d = fabs((double)got[i] - (double)want[i]);
        double a = fabs((double)want[i]);
        if (isnan(d)) {
            return INFINITY;
        }
        if (d > num) {
            num = d;
        }
        if (a > den) {
            den = a;
        }
    }
    if (num == 0.0) {
        return 0.0;
    }
    return den > 0.0 ? num / den : INFINITY;
}

/* One output array: folds its error into *ok and *worst; prints it when out of tolerance. */
static void compare(const char *what, int index, const char *field, const emb_real *got, const emb_real *want,
                    int n, int *ok, double *worst)
{
    double e = rel_err(got, want, n);
    int i;
    if (e > *worst) {
        *worst = e;
    }
    if (!(e <= EMB_TOL)) {
        *ok = 0;
        printf("  FAIL %s[%d].%s: relative error %.3g > %.3g\n", what, index, field, e, (double)EMB_TOL);
        for (i = 0; i < n; ++i) {
            printf("    [%d] target %.17g host %.17g\n", i, (double)got[i], (double)want[i]);
        }
    }
}

static void status_is(const char *what, int index, const char *field, int got, int want, int *ok)
{
    if (got != want) {
        *ok = 0;
        printf("  FAIL %s[%d].%s: status %d, host %d\n", what, index, field, got, want);
    }
}

static void count(tally *t, int ok)
{
    if (ok) {
        t->passed++;
    } else {
        t->failed++;
    }
}

static void check_sigma(tally *t)
{
    int i;
    for (i = 0; i < COUNT(emb_sigma); ++i) {
        const emb_sigma_case *c = &emb_sigma[i];
        emb_real qp[NF];
        int ok = 1;
        status_is("sigma", i, "status", M(sigma)(c->q, qp), c->status, &ok);
        compare("sigma", i, "qp", qp, c->qp, NF, &ok, &t->worst);
        count(t, ok);
    }
}

static void check_model(tally *t)
{
    int i;
    for (i = 0; i < COUNT(emb_model); ++i) {
        const emb_model_case *c = &emb_model[i];
        emb_real qp[NF], D[N * N], Cqdot[N], g[N];
        int ok = 1;
        status_is("model", i, "status", M(model)(c->q, c->qdot, qp, D, Cqdot, g), c->status, &ok);
        compare("model", i, "qp", qp, c->qp, NF, &ok, &t->worst);
        compare("model", i, "D", D, c->D, N * N, &ok, &t->worst);
        compare("model", i, "Cqdot", Cqdot, c->Cqdot, N, &ok, &t->worst);
        compare("model", i, "g", g, c->g, N, &ok, &t->worst);
        count(t, ok);
    }
}

static void check_controller(tally *t)
{
    int i;
    for (i = 0; i < COUNT(emb_controller); ++i) {
        const emb_controller_case *c = &emb_controller[i];
        M(controller) ctl;
        emb_real u1[N], u2[N];
        int ok = 1;
        status_is("controller", i, "init", M(controller_init)(&ctl, &emb_controller_config[c->config]),
                  c->init_status, &ok);
        status_is("controller", i, "step1", M(controller_step)(&ctl, c->q1, c->qdot1, u1), c->status1, &ok);
        status_is("controller", i, "step2", M(controller_step)(&ctl, c->q2, c->qdot2, u2), c->status2, &ok);
        compare("controller", i, "u1", u1, c->u1, N, &ok, &t->worst);
        compare("controller", i, "u2", u2, c->u2, N, &ok, &t->worst);
        count(t, ok);
    }
}

static void check_plant(tally *t)
{
    int i;
    for (i = 0; i < COUNT(emb_plant); ++i) {
        const emb_plant_case *c = &emb_plant[i];
        M(plant) p;
        int ok = 1;
        status_is("plant", i, "init", M(plant_init)(&p, &emb_plant_config[c->config], c->q0, c->qdot0),
                  c->init_status, &ok);
        status_is("plant", i, "step", M(plant_step)(&p, c->u), c->status, &ok);
        compare("plant", i, "q", p.q, c->q, N, &ok, &t->worst);
        compare("plant", i, "qdot", p.qdot, c->qdot, N, &ok, &t->worst);
        count(t, ok);
    }
}

/* ---- measured stack ------------------------------------------------------ */

#define PAINT_WORDS 4096u            /* 16 KB below the caller's stack pointer */
#define PAINT 0xA5C3E1F7UL

/* Arguments of the measured calls (static: not on the measured stack). */
static emb_real s_q[N], s_qdot[N], s_qp[NF], s_D[N * N], s_C[N], s_g[N], s_u[N];
static M(controller) s_ctl;
static M(plant) s_plant;

static void run_sigma(void) { (void)M(sigma)(s_q, s_qp); }
static void run_model(void) { (void)M(model)(s_q, s_qdot, s_qp, s_D, s_C, s_g); }
static void run_controller_init(void) { (void)M(controller_init)(&s_ctl, &emb_controller_config[1]); }
static void run_controller_step(void) { (void)M(controller_step)(&s_ctl, s_q, s_qdot, s_u); }
static void run_plant_init(void) { (void)M(plant_init)(&s_plant, &emb_plant_config[0], s_q, s_qdot); }
static void run_plant_step(void) { (void)M(plant_step)(&s_plant, s_u); }

/* Bytes of stack used by fn and everything it calls (its own wrapper's few bytes included). */
__attribute__((noinline)) static unsigned long stack_used(void (*fn)(void))
{
    unsigned long sp, i;
    volatile unsigned long *lo;
    __asm__ volatile ("mov %0, sp" : "=r"(sp));
    lo = (volatile unsigned long *)(sp & ~3UL) - PAINT_WORDS;
    for (i = 0; i < PAINT_WORDS; ++i) {
        lo[i] = PAINT;
    }
    fn();
    for (i = 0; i < PAINT_WORDS && lo[i] == PAINT; ++i) {
    }
    return (PAINT_WORDS - i) * 4u;
}

static void measure_stack(void)
{
    static const struct { const char *name; void (*fn)(void); } calls[] = {
        { STR(MECH) "_sigma", run_sigma },
        { STR(MECH) "_model", run_model },
        { STR(MECH) "_controller_init", run_controller_init },
        { STR(MECH) "_controller_step", run_controller_step },
        { STR(MECH) "_plant_init", run_plant_init },
        { STR(MECH) "_plant_step", run_plant_step },
    };
    int i;
    for (i = 0; i < N; ++i) {
        s_q[i] = emb_plant[0].q0[i];
        s_qdot[i] = emb_model[1].qdot[i];
        s_u[i] = emb_plant[0].u[i];
    }
    for (i = 0; i < COUNT(calls); ++i) {
        printf("stack-measured %s %lu\n", calls[i].name, stack_used(calls[i].fn));
    }
}

int main(void)
{
    tally t[4] = { { "sigma", 0, 0, 0.0 }, { "model", 0, 0, 0.0 }, { "controller", 0, 0, 0.0 },
                   { "plant", 0, 0, 0.0 } };
    int passed = 0, failed = 0, i;
    printf("embedded: " STR(MECH) " %s build on Cortex-M4F (newlib libm) against %s; tolerance %.0e normwise relative\n",
           EMB_REAL_NAME, EMB_REFERENCE, (double)EMB_TOL);
    check_sigma(&t[0]);
    check_model(&t[1]);
    check_controller(&t[2]);
    check_plant(&t[3]);
    for (i = 0; i < 4; ++i) {
        printf("  %-10s %3d passed, %d failed; worst relative error %.2e\n", t[i].name, t[i].passed, t[i].failed,
               t[i].worst);
        passed += t[i].passed;
        failed += t[i].failed;
    }
    measure_stack();
    printf("embedded: %d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}
