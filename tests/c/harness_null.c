/*
 * harness_null.c - each required pointer of every entry point NULL in turn: NULL_POINTER,
 * no crash, and every other output set to 0; the NULLs the header allows.
 */
#include "harness.h"

/* ---- NULL pointers ---------------------------------------------------------- */

/* Each required pointer NULL in turn: NULL_POINTER, no crash, and the other outputs 0. */
void g_null_pointers(void)
{
    double qp[NF], D[NN], Cqd[N], g[N], C[NN], V[1], det[1], qdd[N], res[1], tau[N], u[N];
    const char *zero_msg = "NULL_POINTER: every non-NULL output is set to 0 (header: on any non-zero status)";
    int s, which;
    const double *q = MD_HOME, *qd = QD0, *uu = U0;
    pcfg_t pc = good_pcfg();
    ccfg_t cc = good_ccfg();
    ctl_t c;
    plant_t p;

#define RESET_OUTS() do { fill(qp, NF, NAN); fill(D, NN, NAN); fill(Cqd, N, NAN); fill(g, N, NAN); \
        fill(C, NN, NAN); fill(V, 1, NAN); fill(det, 1, NAN); fill(qdd, N, NAN); fill(res, 1, NAN); \
        fill(tau, N, NAN); fill(u, N, NAN); } while (0)
    static char note[48];
#define EXPECT_NULL(fn) do { ctx_set(fn, NULL, NULL, NULL, NULL); \
        snprintf(note, sizeof note, "argument %d is NULL", which + 1); ctx_note = note; \
        CHECK(s == ST_NULL, fn ": a NULL required pointer is NULL_POINTER"); } while (0)

    for (which = 0; which < 2; ++which) {
        RESET_OUTS();
        s = M(sigma)(which == 0 ? NULL : q, which == 1 ? NULL : qp);
        EXPECT_NULL("sigma");
        if (which != 1) CHECK(all_zero(qp, NF), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(sigma_from)(which == 0 ? NULL : q, NULL, which == 1 ? NULL : qp, which == 2 ? NULL : res);
        EXPECT_NULL("sigma_from");
        if (which != 1) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 2) CHECK(all_zero(res, 1), zero_msg);
    }
    for (which = 0; which < 6; ++which) {
        RESET_OUTS();
        s = M(model)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : qp,
                     which == 3 ? NULL : D, which == 4 ? NULL : Cqd, which == 5 ? NULL : g);
        EXPECT_NULL("model");
        if (which != 2) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 3) CHECK(all_zero(D, NN), zero_msg);
        if (which != 4) CHECK(all_zero(Cqd, N), zero_msg);
        if (which != 5) CHECK(all_zero(g, N), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(coriolis)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : C);
        EXPECT_NULL("coriolis");
        if (which != 2) CHECK(all_zero(C, NN), zero_msg);
    }
    for (which = 0; which < 2; ++which) {
        RESET_OUTS();
        s = M(gravity)(which == 0 ? NULL : q, which == 1 ? NULL : g);
        EXPECT_NULL("gravity");
        if (which != 1) CHECK(all_zero(g, N), zero_msg);
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(gravity_from)(which == 0 ? NULL : q, NULL, which == 1 ? NULL : qp, which == 2 ? NULL : g);
        EXPECT_NULL("gravity_from");
        if (which != 1) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 2) CHECK(all_zero(g, N), zero_msg);
    }
    for (which = 0; which < 2; ++which) {
        RESET_OUTS();
        s = M(potential)(which == 0 ? NULL : q, which == 1 ? NULL : V);
        EXPECT_NULL("potential");
        if (which != 1) CHECK(all_zero(V, 1), zero_msg);
        RESET_OUTS();
        s = M(det)(which == 0 ? NULL : q, which == 1 ? NULL : det);
        EXPECT_NULL("det");
        if (which != 1) CHECK(all_zero(det, 1), zero_msg);
    }
    for (which = 0; which < 4; ++which) {
        RESET_OUTS();
        s = M(forward_dynamics)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : uu,
                                which == 3 ? NULL : qdd);
        EXPECT_NULL("forward_dynamics");
        if (which != 3) CHECK(all_zero(qdd, N), zero_msg);
    }
    for (which = 0; which < 4; ++which) {
        RESET_OUTS();
        s = M(inverse_dynamics)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : qdd,
                                which == 3 ? NULL : u);
        EXPECT_NULL("inverse_dynamics");
        if (which != 3) CHECK(all_zero(u, N), zero_msg);
    }
    for (which = 0; which < 5; ++which) {
        RESET_OUTS();
        s = M(forward_dynamics_from)(which == 0 ? NULL : q, which == 1 ? NULL : qd, which == 2 ? NULL : uu, NULL,
                                     which == 3 ? NULL : qp, which == 4 ? NULL : qdd);
        EXPECT_NULL("forward_dynamics_from");
        if (which != 3) CHECK(all_zero(qp, NF), zero_msg);
        if (which != 4) CHECK(all_zero(qdd, N), zero_msg);
    }
    {   /* run-time inertial parameters */
        double theta[U(N_THETA)];
        M(plant_params) prm;
        CHECK(M(plant_params_nominal)(NULL) == ST_NULL, "plant_params_nominal: NULL is NULL_POINTER");
        CHECK(M(plant_params_nominal)(&prm) == 0, "plant_params_nominal: OK");
        fill(theta, U(N_THETA), NAN);
        which = 0;
        s = M(plant_theta)(NULL, theta);
        EXPECT_NULL("plant_theta");
        CHECK(all_zero(theta, U(N_THETA)), zero_msg);
        which = 1;
        s = M(plant_theta)(&prm, NULL);
        EXPECT_NULL("plant_theta");
        CHECK(M(plant_theta)(&prm, theta) == 0, "plant_theta: the nominal parameters are accepted");
        for (which = 0; which < 5; ++which) {
            RESET_OUTS();
            s = M(forward_dynamics_theta)(which == 0 ? NULL : theta, which == 1 ? NULL : q, which == 2 ? NULL : qd,
                                          which == 3 ? NULL : uu, which == 4 ? NULL : qdd);
            EXPECT_NULL("forward_dynamics_theta");
            if (which != 4) CHECK(all_zero(qdd, N), zero_msg);
        }
        for (which = 0; which < 6; ++which) {
            RESET_OUTS();
            s = M(forward_dynamics_from_theta)(which == 0 ? NULL : theta, which == 1 ? NULL : q,
                                               which == 2 ? NULL : qd, which == 3 ? NULL : uu, NULL,
                                               which == 4 ? NULL : qp, which == 5 ? NULL : qdd);
            EXPECT_NULL("forward_dynamics_from_theta");
            if (which != 4) CHECK(all_zero(qp, NF), zero_msg);
            if (which != 5) CHECK(all_zero(qdd, N), zero_msg);
        }
    }
    for (which = 0; which < 3; ++which) {
        RESET_OUTS();
        s = M(friction)(which == 0 ? NULL : &pc, which == 1 ? NULL : qd, which == 2 ? NULL : tau);
        EXPECT_NULL("friction");
        if (which != 2) CHECK(all_zero(tau, N), zero_msg);
    }
    /* controller */
    which = 0;
    s = M(controller_init)(NULL, &cc);
    EXPECT_NULL("controller_init");
    which = 1;
    s = M(controller_init)(&c, NULL);
    EXPECT_NULL("controller_init");
    which = 0;
    s = M(controller_reset)(NULL);
    EXPECT_NULL("controller_reset");
    ctx_note = NULL;
    CHECK(checked_ctl_init(&c, &cc) == ST_OK, "controller_init: the table's configuration is accepted");
    for (which = 0; which < 4; ++which) {
        RESET_OUTS();
        s = M(controller_step_timed)(which == 0 ? NULL : &c, which == 1 ? NULL : q, which == 2 ? NULL : qd,
                                     1e-3, which == 3 ? NULL : u);
        EXPECT_NULL("controller_step_timed");
        if (which != 3) CHECK(all_zero(u, N), zero_msg);
        RESET_OUTS();
        s = M(controller_step)(which == 0 ? NULL : &c, which == 1 ? NULL : q, which == 2 ? NULL : qd,
                               which == 3 ? NULL : u);
        EXPECT_NULL("controller_step");
        if (which != 3) CHECK(all_zero(u, N), zero_msg);
    }
    ctx_note = NULL;
    /* allowed NULL: qdot in filtered mode */
    cc.velocity = U(VELOCITY_FILTERED);
    CHECK(checked_ctl_init(&c, &cc) == ST_OK, "controller_init: filtered mode accepted");
    s = checked_ctl_step(&c, &cc, q, NULL, 1e-3, 1, NULL);
    CHECK(s == ST_OK, "controller_step_timed: qdot may be NULL in filtered mode");
    s = checked_ctl_step(&c, &cc, q, NULL, 0.0, 0, NULL);
    CHECK(s == ST_OK, "controller_step: qdot may be NULL in filtered mode");
    /* plant */
    for (which = 0; which < 4; ++which) {
        s = M(plant_init)(which == 0 ? NULL : &p, which == 1 ? NULL : &pc, which == 2 ? NULL : q,
                          which == 3 ? NULL : qd);
        EXPECT_NULL("plant_init");
    }
    ctx_note = NULL;
    CHECK(checked_plant_init(&p, &pc, q, qd) == ST_OK, "plant_init: the table's configuration is accepted");
    which = 0;
    s = M(plant_step)(NULL, uu);
    EXPECT_NULL("plant_step");
    which = 1;
    s = M(plant_step)(&p, NULL);
    EXPECT_NULL("plant_step");
    {
        double log[4 * 2 * N], ulog[4 * N];
        long done = 7;
        fill(ulog, 4 * N, 0.0);
        for (which = 0; which < 6; ++which) {
            fill(log, 4 * 2 * N, NAN);
            done = 7;
            s = M(plant_run)(which == 0 ? NULL : &pc, which == 1 ? NULL : q, which == 2 ? NULL : qd, 4,
                             which == 3 ? NULL : ulog, which == 4 ? NULL : log, which == 5 ? NULL : &done);
            EXPECT_NULL("plant_run");
        }
    }
    {
        double log[4 * NLOG];
        int st[4];
        long done = 7;
        cc = good_ccfg();
        for (which = 0; which < 7; ++which) {
            s = M(simulate)(which == 0 ? NULL : &cc, which == 1 ? NULL : &pc, which == 2 ? NULL : q,
                            which == 3 ? NULL : qd, 4, which == 4 ? NULL : log, which == 5 ? NULL : st,
                            which == 6 ? NULL : &done);
            EXPECT_NULL("simulate");
        }
    }
    ctx_note = NULL;
#undef RESET_OUTS
#undef EXPECT_NULL
}
