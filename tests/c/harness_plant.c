/*
 * harness_plant.c - plant_init's configuration checks and initial states, plant_step under
 * edge torques and driven hard, plant_run; simulate over configurations, variants and
 * extreme rates.
 */
#include "harness.h"

/* ---- plant --------------------------------------------------------------- */

void g_plant(void)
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

void g_simulate(void)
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
    /* run-time inertial parameters: the file's through theta, a payload, and refused ones */
    p2 = pc;
    p2.inertial = 1;
    CHECK(M(plant_params_nominal)(&p2.params) == ST_OK, "plant_params_nominal: OK");
    s = checked_simulate(&cc, &p2, MD_START, QD0, QUICK ? 40 : 200);
    CHECK(s == ST_OK, "simulate: the nominal parameters at run time are OK");
    p2.params.payload_mass = 0.5;
    (void)checked_simulate(&cc, &p2, MD_START, QD0, QUICK ? 40 : 200);
    p2.params.payload_mass = LIMIT;      /* accepted, and far too heavy: whatever happens stays checked */
    (void)checked_simulate(&cc, &p2, MD_START, QD0, 20);
    p2.params.payload_mass = NAN;
    s = checked_simulate(&cc, &p2, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: a NaN payload mass is BAD_CONFIG");
    p2.params.payload_mass = 0.0;
    p2.params.payload_link = U(N_LINKS);
    s = checked_simulate(&cc, &p2, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: a payload on no link is BAD_CONFIG");
    p2.params.payload_link = 0;
    p2.params.mass[0] = -1.0;
    s = checked_simulate(&cc, &p2, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: a negative mass is BAD_CONFIG");
    p2 = pc;
    p2.inertial = 2;
    s = checked_simulate(&cc, &p2, MD_START, QD0, 10);
    CHECK(s == ST_CONFIG, "simulate: inertial other than 0 or 1 is BAD_CONFIG");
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
