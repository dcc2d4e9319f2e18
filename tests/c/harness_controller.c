/*
 * harness_controller.c - controller_init's configuration checks (bad and extreme but valid
 * fields, goals the loop cannot close at), and controller_step/step_timed over all
 * 48 variants on edge vectors, edge dt, unreachable points and a random walk.
 */
#include "harness.h"

/* ---- controller: configurations ------------------------------------------ */

void g_controller_config(void)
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

void g_controller_steps(void)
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
