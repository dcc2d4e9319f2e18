/*
 * common.h - shared by the C robustness tools (harness.c, fuzz.c, soak.c).
 *
 * Written once for every mechanism: compile with -DMECH=<m> -DMECHU=<M> and
 * -Igenerated/<m>; the public header generated/<m>/<m>.h is included through
 * a macro, and every generated name is reached by token pasting:
 * M(sigma) is <m>_sigma, U(STATUS_OK) is <M>_STATUS_OK.
 *
 * The only mechanism-specific text is the small table of configurations
 * below (a point inside the workspace, a goal, gains, known singular points),
 * selected by the header's include guard.
 */
#ifndef CCGEN_TESTS_C_COMMON_H
#define CCGEN_TESTS_C_COMMON_H

#include <math.h>
#include <stddef.h>
#include <string.h>

#if !defined(MECH) || !defined(MECHU)
#error "compile with -DMECH=<mechanism> -DMECHU=<MECHANISM> -Igenerated/<mechanism>"
#endif

#define PASTE2(a, b) a##_##b
#define PASTE(a, b) PASTE2(a, b)
#define M(x) PASTE(MECH, x)
#define U(x) PASTE(MECHU, x)
#define STR2(x) #x
#define STR(x) STR2(x)

#include STR(MECH.h)

#define MECH_NAME STR(MECH)

/* not every includer uses every helper */
#if defined(__GNUC__)
#define CC_UNUSED __attribute__((unused))
#else
#define CC_UNUSED
#endif

/* sizes */
#define N U(N)            /* independent coordinates */
#define NF U(N_FULL)      /* free-system coordinates */
#define NLOG U(N_LOG)     /* columns of a simulate log row */
#define NN (N * N)        /* D, C */
#define LIMIT U(INPUT_LIMIT)
#define DET_TOL U(DET_TOL)
/* The file's `outputs`: the header defines <M>_N_OUTPUTS only when it lists some (tests/data/mylinkout.toml,
 * rrr3out.toml; no built-in does). An identifier left after macro expansion is 0 in #if. */
#if U(N_OUTPUTS) > 0
#define HAS_OUTPUTS 1
#define NOUT U(N_OUTPUTS)
#else
#define HAS_OUTPUTS 0
#endif

typedef M(controller_config) ccfg_t;
typedef M(controller) ctl_t;
typedef M(plant_config) pcfg_t;
typedef M(plant) plant_t;

#define ST_OK U(STATUS_OK)
#define ST_INPUT U(STATUS_NONFINITE_INPUT)
#define ST_ASSEMBLY U(STATUS_NO_ASSEMBLY)
#define ST_SINGULAR U(STATUS_NEAR_SINGULAR)
#define ST_RESULT U(STATUS_NONFINITE_RESULT)
#define ST_CONFIG U(STATUS_BAD_CONFIG)
#define ST_NULL U(STATUS_NULL_POINTER)
#define ST_CONVERGE U(STATUS_NOT_CONVERGED)
#define ST_LATE U(STATUS_LATE_SAMPLE)
#define ST_SAFE_REGION U(STATUS_SAFE_OUTSIDE_REGION)
#define ST_SAFE_SING U(STATUS_SAFE_NEAR_SINGULAR)
#define ST_WATCHDOG U(STATUS_SAFE_WATCHDOG)
#define ST_BRANCH U(STATUS_WRONG_BRANCH)
#define ST_INERTIA U(STATUS_SINGULAR_INERTIA)
#define ST_COUNT 14       /* the documented codes are 0 .. 13 */

/* Sets of statuses, as bit masks. */
#define BIT(s) (1u << (s))
/* the reduced model: sigma, model, coriolis, gravity, potential, det, inverse dynamics, batches
 * (WRONG_BRANCH: the generated branch breaks the file's assembly rule at q, documented for each of them) */
#define SET_MODEL (BIT(ST_OK) | BIT(ST_INPUT) | BIT(ST_ASSEMBLY) | BIT(ST_SINGULAR) | BIT(ST_RESULT) \
                   | BIT(ST_NULL) | BIT(ST_CONVERGE) | BIT(ST_BRANCH))
/* what solves D qddot = ...: forward dynamics and the plant may also find D numerically singular */
#define SET_DYNAMICS (SET_MODEL | BIT(ST_INERTIA))
#define SET_FRICTION (BIT(ST_OK) | BIT(ST_INPUT) | BIT(ST_RESULT) | BIT(ST_CONFIG) | BIT(ST_NULL))
/* init: the configuration check, then g(q_d) through sigma(q_d) */
#define SET_INIT (SET_MODEL | BIT(ST_CONFIG))
#define SET_RESET (BIT(ST_OK) | BIT(ST_NULL))
#define SET_STEP (SET_MODEL | BIT(ST_LATE) | BIT(ST_SAFE_REGION) | BIT(ST_SAFE_SING) | BIT(ST_WATCHDOG))
#define SET_PLANT_INIT (SET_MODEL | BIT(ST_CONFIG))
#define SET_PLANT_STEP SET_DYNAMICS
#define SET_RUN (SET_DYNAMICS | BIT(ST_CONFIG))
#define SET_ALL ((1u << ST_COUNT) - 1u)

CC_UNUSED static int in_set(int st, unsigned set)
{
    return st >= 0 && st < ST_COUNT && (set & BIT(st)) != 0;
}

/* statuses 1..7 and WRONG_BRANCH: the call failed, every output must be exactly 0 */
CC_UNUSED static int is_error(int st)
{
    return (st >= ST_INPUT && st <= ST_CONVERGE) || st == ST_BRANCH;
}

CC_UNUSED static int all_finite(const double *x, long n)
{
    long i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) {
            return 0;
        }
    }
    return 1;
}

/* exactly +0.0 or -0.0 */
CC_UNUSED static int all_zero(const double *x, long n)
{
    long i;
    for (i = 0; i < n; ++i) {
        if (x[i] != 0.0) {
            return 0;
        }
    }
    return 1;
}

CC_UNUSED static void fill(double *x, long n, double v)
{
    long i;
    for (i = 0; i < n; ++i) {
        x[i] = v;
    }
}

CC_UNUSED static void copyv(double *dst, const double *src, long n)
{
    long i;
    for (i = 0; i < n; ++i) {
        dst[i] = src[i];
    }
}

#define DEG (3.14159265358979323846 / 180.0)

/* usable as an input: finite and within +-INPUT_LIMIT (NaN fails the comparison) */
CC_UNUSED static int usable(const double *x, long n)
{
    long i;
    for (i = 0; i < n; ++i) {
        if (!(fabs(x[i]) <= LIMIT)) {
            return 0;
        }
    }
    return 1;
}

/* A small deterministic generator (xorshift64*), so that every run is the same. A program
 * of several translation units defines CC_SHARED_RNG to the name of one state they share
 * (defined once, = CC_RNG_SEED); else each includer has its own. */
#define CC_RNG_SEED 0x9E3779B97F4A7C15ull
#ifdef CC_SHARED_RNG
extern unsigned long long CC_SHARED_RNG;
#define rng_state CC_SHARED_RNG
#else
CC_UNUSED static unsigned long long rng_state = CC_RNG_SEED;
#endif
CC_UNUSED static unsigned long long rng_next(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 0x2545F4914F6CDD1Dull;
}
/* uniform in [a, b) */
CC_UNUSED static double rng_uniform(double a, double b)
{
    return a + (b - a) * ((double)(rng_next() >> 11) * (1.0 / 9007199254740992.0));
}

/* ---- the per-mechanism table ------------------------------------------- */

#if defined(RPDR_H)
#ifdef RPDR_DT_MIN
#define MD_DT_MIN RPDR_DT_MIN
#endif
/* The RPDR: box D is -30..30 deg x 120..180 deg; the paper's loop runs from
 * (-26, 122) deg to (30, 180) deg. */
static const double MD_HOME[N] = { 0.0 * DEG, 150.0 * DEG };
static const double MD_START[N] = { -26.0 * DEG, 122.0 * DEG };
static const double MD_GOAL[N] = { 30.0 * DEG, 180.0 * DEG };
static const double MD_OUT[N] = { 180.0 * DEG, 0.0 * DEG };    /* elbows 0.86 m apart > 0.61 m */
static const double MD_KP[N] = { 10.0, 10.0 };
static const double MD_KV[N] = { 0.65, 0.6 };
static const double MD_TORQUE[N] = { 20.0, 20.0 };
static const double MD_REGION_MIN[N] = { -60.0 * DEG, 90.0 * DEG };
static const double MD_REGION_MAX[N] = { 60.0 * DEG, 220.0 * DEG };
#define MD_SAFETY_DET 1e-3
/* the type-2 singularities of the sheet (|det psi_q'| = 0 exactly, to rounding) */
#define MD_N_SINGULAR 2
static const double MD_SINGULAR[MD_N_SINGULAR][N] = {
    { 56.94426884914600 * DEG, 123.05573115085400 * DEG },
    { -56.94426884914600 * DEG, 236.94426884914600 * DEG },
};
#define MD_HAS_OUT 1
#elif defined(FOURBAR_H)
#ifdef FOURBAR_DT_MIN
#define MD_DT_MIN FOURBAR_DT_MIN
#endif
/* A crank-rocker: the crank turns fully and the loop never goes singular. */
static const double MD_HOME[N] = { 0.7 };
static const double MD_START[N] = { 0.0 };
static const double MD_GOAL[N] = { 1.2 };
static const double MD_OUT[N] = { 0.0 };
static const double MD_KP[N] = { 2.0 };
static const double MD_KV[N] = { 0.3 };
static const double MD_TORQUE[N] = { 5.0 };
static const double MD_REGION_MIN[N] = { -1.0 };
static const double MD_REGION_MAX[N] = { 2.5 };
#define MD_SAFETY_DET 1e-4
#define MD_N_SINGULAR 0
static const double MD_SINGULAR[1][N] = { { 0.0 } };
#define MD_HAS_OUT 0
#elif defined(SLIDERCRANK_H)
#ifdef SLIDERCRANK_DT_MIN
#define MD_DT_MIN SLIDERCRANK_DT_MIN
#endif
/* crank 0.1 m < rod 0.3 m, no offset: every crank angle assembles, never singular. */
static const double MD_HOME[N] = { 0.7 };
static const double MD_START[N] = { 0.0 };
static const double MD_GOAL[N] = { 1.2 };
static const double MD_OUT[N] = { 0.0 };
static const double MD_KP[N] = { 2.0 };
static const double MD_KV[N] = { 0.3 };
static const double MD_TORQUE[N] = { 5.0 };
static const double MD_REGION_MIN[N] = { -1.0 };
static const double MD_REGION_MAX[N] = { 2.5 };
#define MD_SAFETY_DET 1e-4
#define MD_N_SINGULAR 0
static const double MD_SINGULAR[1][N] = { { 0.0 } };
#define MD_HAS_OUT 0
#elif defined(RRR3_H) || defined(RRR3OUT_H)
/* (rrr3out: tests/data's copy of the 3-RRR with outputs, the same geometry) */
#ifdef RRR3_DT_MIN
#define MD_DT_MIN RRR3_DT_MIN
#elif defined(RRR3OUT_DT_MIN)
#define MD_DT_MIN RRR3OUT_DT_MIN
#endif
/* The 3-RRR: home and goal at its reference configuration (README; |det| = 8.1e-4 there, the
 * singular surfaces are nearer the test suite's goal, where START is). */
static const double MD_HOME[N] = { -0.6751315329370318, 1.419263569456164, -2.7695266353302275 };
static const double MD_START[N] = { -0.6751315329370318 + 0.15, 1.419263569456164 - 0.1,
                                    -2.7695266353302275 + 0.1 };
static const double MD_GOAL[N] = { -0.6751315329370318, 1.419263569456164, -2.7695266353302275 };
static const double MD_OUT[N] = { -0.6751315329370318 + 3.0, 1.419263569456164, -2.7695266353302275 };
static const double MD_KP[N] = { 4.0, 4.0, 4.0 };
static const double MD_KV[N] = { 0.6, 0.6, 0.6 };
static const double MD_TORQUE[N] = { 5.0, 5.0, 5.0 };
static const double MD_REGION_MIN[N] = { -1.5, 0.6, -3.6 };
static const double MD_REGION_MAX[N] = { 0.3, 2.2, -1.9 };
#define MD_SAFETY_DET 1e-6
#define MD_N_SINGULAR 0
static const double MD_SINGULAR[1][N] = { { 0.0, 0.0, 0.0 } };
#define MD_HAS_OUT 1
#elif defined(MYLINKOUT_H)
#ifdef MYLINKOUT_DT_MIN
#define MD_DT_MIN MYLINKOUT_DT_MIN
#endif
/* tests/data/mylinkout.toml: a four-bar whose crank (0.32 m) cannot turn through 180 deg: the loop closes
 * only for |q| <= 2.678 rad (|A - P| <= 0.75 m); |det psi_q'| is 0.044 or more on -1 .. 1.5 rad. */
static const double MD_HOME[N] = { 0.3 };
static const double MD_START[N] = { 0.0 };
static const double MD_GOAL[N] = { 0.6 };
static const double MD_OUT[N] = { 3.14159265358979323846 };
static const double MD_KP[N] = { 2.0 };
static const double MD_KV[N] = { 0.3 };
static const double MD_TORQUE[N] = { 5.0 };
static const double MD_REGION_MIN[N] = { -1.0 };
static const double MD_REGION_MAX[N] = { 1.5 };
#define MD_SAFETY_DET 1e-3
#define MD_N_SINGULAR 0
static const double MD_SINGULAR[1][N] = { { 0.0 } };
#define MD_HAS_OUT 1
#elif defined(DELTA_H)
#ifdef DELTA_DT_MIN
#define MD_DT_MIN DELTA_DT_MIN
#endif
/* Clavel's Delta: home q = 0 (the platform 0.377 m below the base, |det psi_q'| = 0.026); OUT: the three
 * spheres |P + r_p u_i - B_i| = L_f have no common point (tests/test_numeric_spatial.py). */
static const double MD_HOME[N] = { 0.0, 0.0, 0.0 };
static const double MD_START[N] = { -0.2, 0.1, 0.0 };
static const double MD_GOAL[N] = { 0.4, 0.2, 0.5 };
static const double MD_OUT[N] = { 0.86, -1.45, -2.88 };
static const double MD_KP[N] = { 2.0, 2.0, 2.0 };
static const double MD_KV[N] = { 0.6, 0.6, 0.6 };
static const double MD_TORQUE[N] = { 5.0, 5.0, 5.0 };
static const double MD_REGION_MIN[N] = { -0.8, -0.8, -0.8 };
static const double MD_REGION_MAX[N] = { 1.0, 1.0, 1.0 };
#define MD_SAFETY_DET 1e-3
#define MD_N_SINGULAR 0
static const double MD_SINGULAR[1][N] = { { 0.0, 0.0, 0.0 } };
#define MD_HAS_OUT 1
#elif defined(STEWART_H)
#ifdef STEWART_DT_MIN
#define MD_DT_MIN STEWART_DT_MIN
#endif
/* The 6-UPS Stewart platform, q = leg lengths (m): home (0, 0, 0.9) m, identity, every leg 0.9435000682907598 m
 * (|det psi_q'| = 0.012); OUT: leg 1 2 m longer than the others allow (|B1 - B2| + s2 + |W2 - W1| < 2 m). */
#define SH 0.9435000682907598
static const double MD_HOME[N] = { SH, SH, SH, SH, SH, SH };
static const double MD_START[N] = { SH + 0.02, SH - 0.01, SH + 0.015, SH, SH - 0.02, SH + 0.01 };
static const double MD_GOAL[N] = { SH + 0.03, SH - 0.02, SH + 0.04, SH + 0.01, SH - 0.03, SH + 0.02 };
static const double MD_OUT[N] = { SH + 2.0, SH, SH, SH, SH, SH };
static const double MD_KP[N] = { 5000.0, 5000.0, 5000.0, 5000.0, 5000.0, 5000.0 };
static const double MD_KV[N] = { 1200.0, 1200.0, 1200.0, 1200.0, 1200.0, 1200.0 };
static const double MD_TORQUE[N] = { 3000.0, 3000.0, 3000.0, 3000.0, 3000.0, 3000.0 };   /* > 2 KV: the harness's unsaturated damping */
static const double MD_REGION_MIN[N] = { SH - 0.2, SH - 0.2, SH - 0.2, SH - 0.2, SH - 0.2, SH - 0.2 };
static const double MD_REGION_MAX[N] = { SH + 0.2, SH + 0.2, SH + 0.2, SH + 0.2, SH + 0.2, SH + 0.2 };
#undef SH
#define MD_SAFETY_DET 1e-3
#define MD_N_SINGULAR 0
static const double MD_SINGULAR[1][N] = { { 0.0, 0.0, 0.0, 0.0, 0.0, 0.0 } };
#define MD_HAS_OUT 1
#define MD_Q_PERIODIC 0   /* q are lengths: sigma is not 2 pi periodic in them */
#else
#error "no configuration table for this mechanism in tests/c/common.h"
#endif

/* Whether sigma is 2 pi periodic in every independent coordinate (all of them revolute): the default. */
#ifndef MD_Q_PERIODIC
#define MD_Q_PERIODIC 1
#endif

/* The shortest sample interval the controller accepts: the header's DT_MIN where it
 * defines one, else any dt > 0. */
#ifndef MD_DT_MIN
#define MD_DT_MIN 0.0
#endif
CC_UNUSED static int dt_refused(double dt)
{
    return MD_DT_MIN > 0.0 ? !(dt >= MD_DT_MIN && dt <= LIMIT) : !(dt > 0.0 && dt <= LIMIT);
}

/* A valid controller configuration: PD + simple gravity, exact velocity, 1 kHz. */
CC_UNUSED static ccfg_t good_ccfg(void)
{
    ccfg_t c;
    int i;
    memset(&c, 0, sizeof c);
    c.law = U(LAW_PD_SIMPLE_GRAVITY);
    c.velocity = U(VELOCITY_EXACT);
    c.rate_hz = 1000.0;
    c.filter_cutoff_hz = 50.0;
    c.encoder_counts = 0;
    for (i = 0; i < N; ++i) {
        c.goal[i] = MD_GOAL[i];
        c.kp[i] = MD_KP[i];
        c.kv[i] = MD_KV[i];
        c.coulomb_feedforward[i] = 0.0;
        c.torque_limit[i] = INFINITY;
        c.region_min[i] = -INFINITY;
        c.region_max[i] = INFINITY;
    }
    c.region_hysteresis = 0.0;
    c.safety_det_min = 0.0;
    c.det_hysteresis = 0.0;
    c.safe_action = U(SAFE_ZERO_TORQUE);
    c.max_jitter_s = 1e-4;
    c.watchdog_limit = 0;
    return c;
}

/* A valid plant configuration: 1 ms period, 10 RK4 substeps, the paper's friction. */
CC_UNUSED static pcfg_t good_pcfg(void)
{
    pcfg_t p;
    int i;
    memset(&p, 0, sizeof p);
    p.period_s = 1e-3;
    p.step_s = 1e-4;
    for (i = 0; i < N; ++i) {
        p.viscous[i] = 0.1;
        p.coulomb[i] = 0.05;
        p.static_friction[i] = 0.07;
    }
    p.stribeck_velocity = 0.05;
    p.smoothing_velocity = 0.01;
    return p;
}

#endif /* CCGEN_TESTS_C_COMMON_H */
