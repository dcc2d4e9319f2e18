/*
 * harness_controller_safety.c - the controller's documented safety behaviour, step by step:
 * the watchdog, late samples, the law, saturation, the velocity filter, the safe
 * region with hysteresis and its actions, the det guard, full gravity, extreme rates.
 */
#include "harness.h"

/* ---- controller: the documented safety behaviour, step by step ------------ */

void g_controller_safety(void)
{
    ctl_t c;
    ccfg_t cfg = good_ccfg();
    double q[N], qd[N], u[N], u2[N], nanq[N];
    const double T = 1e-3;
    int s, i, ok;

    fill(nanq, N, NAN);
    /* the watchdog: 3 consecutive refused samples */
    cfg.watchdog_limit = 3;
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "watchdog: a good sample is OK");
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    CHECK(s == ST_INPUT, "watchdog: a NaN sample is NONFINITE_INPUT");
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "watchdog: 2 < limit refused samples, then a good one, is OK");
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, nanq, QD0, T, 1, NULL);
    CHECK(s == ST_INPUT && c.safe == ST_WATCHDOG, "watchdog: the limit-th refused sample trips the watchdog");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, u);
    CHECK(s == ST_WATCHDOG && all_zero(u, N), "watchdog: then SAFE_WATCHDOG with zero torque");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_WATCHDOG, "watchdog: it holds on good samples");
    (void)checked_ctl_reset(&c);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "watchdog: reset leaves safe mode");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, NULL);
    CHECK(s == ST_LATE, "watchdog: a late sample is LATE_SAMPLE");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, NULL);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, NULL);
    CHECK(s == ST_WATCHDOG, "watchdog: limit consecutive late samples trip it");
    (void)checked_ctl_reset(&c);

    /* late samples: the law's u, unchanged in exact mode */
    cfg = good_ccfg();
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, u);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 2 * T, 1, u2);
    CHECK(s == ST_LATE && same_bits(u, u2, N), "late: u is the law's (exact velocity)");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T + 0.5 * cfg.max_jitter_s, 1, u2);
    CHECK(s == ST_OK && same_bits(u, u2, N), "late: within the jitter bound is OK");
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, 1e-300, 1, u2);
    CHECK(s == (dt_refused(1e-300) ? ST_INPUT : ST_LATE), "late: dt = 1e-300 is LATE_SAMPLE (or below DT_MIN)");
    if (MD_DT_MIN > 0.0) {
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, MD_DT_MIN, 1, u2);
        CHECK(s == ST_LATE, "late: dt = DT_MIN is accepted, LATE_SAMPLE");
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, nextafter(MD_DT_MIN, 0.0), 1, u2);
        CHECK(s == ST_INPUT, "late: dt just below DT_MIN is refused");
    }

    /* the law itself: u = -Kp (q - q_d) - Kv qdot + g(q_d) */
    ok = 1;
    {
        double gq[N];
        (void)M(gravity)(cfg.goal, gq);
        for (i = 0; i < N; ++i) {
            double want = -cfg.kp[i] * (MD_HOME[i] - cfg.goal[i]) - cfg.kv[i] * QD0[i] + gq[i];
            ok = ok && fabs(u[i] - want) <= 1e-12 * (1.0 + fabs(want));
        }
    }
    CHECK(ok, "law: u = -Kp (q - q_d) - Kv qdot + g(q_d)");

    /* saturation */
    cfg = good_ccfg();
    fill(cfg.torque_limit, N, 1e-3);
    s = checked_ctl_init(&c, &cfg);
    copyv(q, MD_HOME, N);
    q[0] += 1.0;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, u);
    ok = s == ST_OK;
    for (i = 0; i < N; ++i) ok = ok && fabs(u[i]) <= 1e-3;
    CHECK(ok && fabs(u[0]) == 1e-3, "saturation: |u| is clamped to the torque limit");

    /* filtered: v = 0 on the first sample, and again after reset */
    cfg = good_ccfg();
    cfg.velocity = U(VELOCITY_FILTERED);
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, u);
    copyv(q, MD_HOME, N);
    q[0] += 0.01;
    s = checked_ctl_step(&c, &cfg, q, NULL, T, 1, u2);
    CHECK(s == ST_OK && !same_bits(u, u2, N), "filtered: the second sample has a velocity");
    (void)checked_ctl_reset(&c);
    s = checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, u2);
    CHECK(s == ST_OK && same_bits(u, u2, N), "filtered: reset restarts the filter (v = 0)");
    /* a NaN sample keeps the filter: the next sample is as if it had not happened */
    {
        ctl_t c2;
        s = checked_ctl_init(&c, &cfg);
        s = checked_ctl_init(&c2, &cfg);
        s = checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, NULL);
        s = checked_ctl_step(&c2, &cfg, MD_HOME, NULL, T, 1, NULL);
        s = checked_ctl_step(&c, &cfg, nanq, NULL, T, 1, NULL);
        CHECK(s == ST_INPUT, "filtered: a NaN sample is refused");
        s = checked_ctl_step(&c, &cfg, q, NULL, T, 1, u);
        s = checked_ctl_step(&c2, &cfg, q, NULL, T, 1, u2);
        CHECK(same_bits(u, u2, N), "filtered: a refused sample leaves no trace in the filter");
    }

    /* the safe region, with hysteresis */
    cfg = good_ccfg();
    copyv(cfg.region_min, MD_REGION_MIN, N);
    copyv(cfg.region_max, MD_REGION_MAX, N);
    cfg.region_hysteresis = 0.05;
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "region: inside is OK");
    copyv(q, MD_HOME, N);
    q[0] = MD_REGION_MAX[0] + 0.01;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, u);
    CHECK(s == ST_SAFE_REGION && all_zero(u, N), "region: outside is SAFE_OUTSIDE_REGION with zero torque");
    q[0] = MD_REGION_MAX[0] - 0.02;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, NULL);
    CHECK(s == ST_SAFE_REGION, "region: back inside by less than the hysteresis stays safe");
    q[0] = MD_REGION_MAX[0] - 0.1;
    s = checked_ctl_step(&c, &cfg, q, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "region: back inside by more than the hysteresis leaves safe mode");
    /* the damping action: -Kv v, saturated */
    cfg.safe_action = U(SAFE_DAMPING);
    copyv(cfg.torque_limit, MD_TORQUE, N);
    s = checked_ctl_init(&c, &cfg);
    copyv(q, MD_HOME, N);
    q[0] = MD_REGION_MIN[0] - 0.5;
    fill(qd, N, 2.0);
    s = checked_ctl_step(&c, &cfg, q, qd, T, 1, u);
    ok = s == ST_SAFE_REGION;
    for (i = 0; i < N; ++i) ok = ok && u[i] == -cfg.kv[i] * 2.0;
    CHECK(ok, "region: the damping action is -Kv qdot");
    fill(qd, N, 1e6);
    s = checked_ctl_step(&c, &cfg, q, qd, T, 1, u);
    ok = s == ST_SAFE_REGION;
    for (i = 0; i < N; ++i) ok = ok && u[i] == -MD_TORQUE[i];
    CHECK(ok, "region: the damping action saturates");

    /* the singularity guard: sigma online only to check |det| */
    cfg = good_ccfg();
    cfg.safety_det_min = MD_SAFETY_DET;
    cfg.det_hysteresis = MD_SAFETY_DET;
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "det guard: home is clear of the singularities");
    if (MD_N_SINGULAR > 0) {
        s = checked_ctl_step(&c, &cfg, MD_SINGULAR[0], QD0, T, 1, u);
        CHECK(s == ST_SAFE_SING && all_zero(u, N), "det guard: a singular q is SAFE_NEAR_SINGULAR");
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
        CHECK(s == ST_OK, "det guard: back at home is OK");
    }
    if (MD_HAS_OUT) {
        s = checked_ctl_step(&c, &cfg, MD_OUT, QD0, T, 1, u);
        CHECK(s == ST_SAFE_SING && all_zero(u, N), "det guard: a q sigma cannot reach is SAFE_NEAR_SINGULAR");
        s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
        CHECK(s == ST_OK, "det guard: back at home is OK");
    }

    /* full gravity outside the workspace: sigma's error, u = 0 */
    cfg = good_ccfg();
    cfg.law = U(LAW_PD_FULL_GRAVITY);
    s = checked_ctl_init(&c, &cfg);
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "full gravity: home is OK");
    if (MD_HAS_OUT) {
        s = checked_ctl_step(&c, &cfg, MD_OUT, QD0, T, 1, u);
        CHECK(is_error(s) && s != ST_INPUT, "full gravity: outside the workspace is sigma's error");
    }
    for (i = 0; i < MD_N_SINGULAR; ++i) {
        s = checked_ctl_step(&c, &cfg, MD_SINGULAR[i], QD0, T, 1, u);
        CHECK(is_error(s) && s != ST_INPUT, "full gravity: at a singular point it is sigma's error");
    }
    s = checked_ctl_step(&c, &cfg, MD_HOME, QD0, T, 1, NULL);
    CHECK(s == ST_OK, "full gravity: home again is OK");

    /* extreme but accepted rates */
    cfg = good_ccfg();
    cfg.rate_hz = 1e-300;
    ctx_note = "rate_hz = 1e-300";
    if (checked_ctl_init(&c, &cfg) == ST_OK) {
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 0.0, 0, NULL);
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 1.0, 1, NULL);
    }
    cfg.rate_hz = 4.9406564584124654e-324;
    ctx_note = "rate_hz = 4.94e-324 (the smallest subnormal)";
    if (checked_ctl_init(&c, &cfg) == ST_OK) {
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 0.0, 0, NULL);
        (void)checked_ctl_step(&c, &cfg, MD_HOME, QD0, 1.0, 1, NULL);
    }
    ctx_note = NULL;
    /* a jump of 2e6 rad in a subnormal dt: the filter must not produce NaN */
    cfg = good_ccfg();
    cfg.velocity = U(VELOCITY_FILTERED);
    s = checked_ctl_init(&c, &cfg);
    fill(q, N, -LIMIT);
    (void)checked_ctl_step(&c, &cfg, q, NULL, T, 1, NULL);
    fill(q, N, LIMIT);
    (void)checked_ctl_step(&c, &cfg, q, NULL, 4.9406564584124654e-324, 1, NULL);
    (void)checked_ctl_step(&c, &cfg, MD_HOME, NULL, T, 1, NULL);
}
