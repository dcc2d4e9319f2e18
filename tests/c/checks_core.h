/*
 * checks_core.h - what every check of checks.h stands on: CHECK, the context of
 * the current call (printed with a failure), and the status and output checks.
 *
 * The includer defines check_hook() (count, or abort for libFuzzer) and may
 * read the context (ctx_*) to print the failing inputs.
 */
#ifndef CCGEN_TESTS_C_CHECKS_CORE_H
#define CCGEN_TESTS_C_CHECKS_CORE_H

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

CC_UNUSED static void ctx_set(const char *fn, const double *q, const double *qd, const double *u, const double *guess)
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

CC_UNUSED static void print_vec(FILE *f, const char *name, const double *x, int n)
{
    int i;
    fprintf(f, " %s=(", name);
    for (i = 0; i < n; ++i) {
        fprintf(f, "%s%.17g", i ? ", " : "", x[i]);
    }
    fprintf(f, ")");
}

CC_UNUSED static void ctx_print(FILE *f)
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
CC_UNUSED static void check_status(int st, unsigned set, const char *what)
{
    CHECK(in_set(st, set), what);
}

CC_UNUSED static void check_out(int st, const double *x, long n, const char *what_zero, const char *what_finite)
{
    if (!x) {
        return;
    }
    if (is_error(st)) {
        CHECK(all_zero(x, n), what_zero);
    }
    CHECK(all_finite(x, n), what_finite);
}

CC_UNUSED static int same_bits(const double *a, const double *b, long n)
{
    return memcmp(a, b, (size_t)n * sizeof(double)) == 0;
}

CC_UNUSED static int close_rel(const double *a, const double *b, long n, double tol)
{
    long i;
    for (i = 0; i < n; ++i) {
        if (!(fabs(a[i] - b[i]) <= tol * (1.0 + fabs(b[i])))) {
            return 0;
        }
    }
    return 1;
}

#endif /* CCGEN_TESTS_C_CHECKS_CORE_H */
