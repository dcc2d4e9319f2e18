/*
 * harness_friction.c - friction over valid (some extreme) parameters on edge velocities, odd in
 * qdot and 0 at rest; invalid parameters, each in its own process.
 */
#include "harness.h"

/* ---- friction --------------------------------------------------------------- */

void g_friction(void)
{
    pcfg_t pc = good_pcfg();
    double qd[N], tau[N], tau_neg[N];
    int e, i, s, s2, variant;
    for (variant = 0; variant < 7; ++variant) {
        pc = good_pcfg();
        /* valid configurations (plant_init accepts every one), some extreme */
        switch (variant) {
        case 1: fill(pc.viscous, N, 0.0); fill(pc.coulomb, N, 0.0); fill(pc.static_friction, N, 0.0); break;
        case 2: pc.stribeck_velocity = 1e-300; pc.smoothing_velocity = 1e-300; break;
        case 3: pc.stribeck_velocity = 4.9406564584124654e-324; pc.smoothing_velocity = 4.9406564584124654e-324; break;
        case 4: pc.stribeck_velocity = 1e300; pc.smoothing_velocity = 1e300; break;
        case 5: fill(pc.viscous, N, 1e300); fill(pc.coulomb, N, 1e300); fill(pc.static_friction, N, 1e300); break;
        case 6: fill(pc.viscous, N, DBL_MAX); break;
        default: break;
        }
        {
            static const char *notes[7] = { "the paper's friction", "no friction", "v_s = eps = 1e-300",
                                            "v_s = eps = 4.94e-324", "v_s = eps = 1e300",
                                            "b = f_c = f_s = 1e300", "b = DBL_MAX" };
            plant_t p;
            ctx_note = notes[variant];
            ctx_set("plant_init", MD_HOME, QD0, NULL, NULL);
            /* variants 4-6 put a parameter beyond INPUT_LIMIT: both plant_init and friction refuse them */
            CHECK(M(plant_init)(&p, &pc, MD_HOME, QD0) == (variant <= 3 ? ST_OK : U(STATUS_BAD_CONFIG)),
                  "friction: plant_init accepts the test configuration iff its parameters are within INPUT_LIMIT");
        }
        for (e = 0; e < N_EDGE; ++e) {
            for (i = 0; i < N; ++i) {
                copyv(qd, QD0, N);
                qd[i] = EDGE[e];
                (void)checked_friction(&pc, qd);
            }
            fill(qd, N, EDGE[e]);
            s = checked_friction(&pc, qd);
            if (usable(qd, N) && s == ST_OK) {
                /* odd in qdot, and 0 at rest */
                for (i = 0; i < N; ++i) {
                    qd[i] = -qd[i];
                }
                fill(tau, N, NAN);
                fill(tau_neg, N, NAN);
                s = M(friction)(&pc, qd, tau_neg);
                for (i = 0; i < N; ++i) {
                    qd[i] = -qd[i];
                }
                s2 = M(friction)(&pc, qd, tau);
                if (s == ST_OK && s2 == ST_OK) {
                    int odd = 1;
                    for (i = 0; i < N; ++i) {
                        odd = odd && tau_neg[i] == -tau[i];
                    }
                    CHECK(odd, "friction: odd in qdot");
                }
            }
        }
        fill(qd, N, 0.0);
        fill(tau, N, NAN);
        ctx_set("friction", NULL, qd, NULL, NULL);
        s = M(friction)(&pc, qd, tau);
        CHECK((variant <= 3 ? s == ST_OK : s == U(STATUS_BAD_CONFIG)) && all_zero(tau, N), "friction: 0 at rest");
    }
    ctx_note = NULL;
}

/* Invalid friction parameters, each in its own process: whatever friction does with
 * them, it must not divide by zero, return NaN or Inf, or crash. */
struct bad_friction {
    const char *what;
    pcfg_t cfg;
};
static struct bad_friction BAD_FRICTION[16];
static int N_BAD_FRICTION;

static void one_bad_friction(void *arg)
{
    const struct bad_friction *b = (const struct bad_friction *)arg;
    const double speeds[3] = { 0.0, 0.3, -2.0 };
    double qd[N];
    int k;
    ctx_note = b->what;
    if (VERBOSE) {
        printf("  %s/%s: %s\n", MECH_NAME, GROUP, b->what);
        fflush(stdout);
    }
    for (k = 0; k < 3; ++k) {
        fill(qd, N, speeds[k]);
        (void)checked_friction(&b->cfg, qd);
    }
}

void g_friction_bad_config(void)
{
    int k;
    pcfg_t base = good_pcfg();
#define BAD(desc, stmt) do { pcfg_t cfg_ = base; stmt; BAD_FRICTION[N_BAD_FRICTION].what = desc; \
        BAD_FRICTION[N_BAD_FRICTION].cfg = cfg_; ++N_BAD_FRICTION; } while (0)
    N_BAD_FRICTION = 0;
    BAD("stribeck_velocity = 0", cfg_.stribeck_velocity = 0.0);
    BAD("smoothing_velocity = 0", cfg_.smoothing_velocity = 0.0);
    BAD("stribeck_velocity = NaN", cfg_.stribeck_velocity = NAN);
    BAD("smoothing_velocity = -1", cfg_.smoothing_velocity = -1.0);
    BAD("viscous = NaN", fill(cfg_.viscous, N, NAN));
    BAD("coulomb = Inf", fill(cfg_.coulomb, N, INFINITY));
    BAD("static_friction = -Inf", fill(cfg_.static_friction, N, -INFINITY));
    BAD("viscous = -1", fill(cfg_.viscous, N, -1.0));
#undef BAD
    for (k = 0; k < N_BAD_FRICTION; ++k) {
        plant_t p;
        ctx_set("plant_init", MD_HOME, QD0, NULL, NULL);
        CHECK(M(plant_init)(&p, &BAD_FRICTION[k].cfg, MD_HOME, QD0) == ST_CONFIG,
              "plant_init: the invalid friction parameter is BAD_CONFIG");
        isolate(BAD_FRICTION[k].what, one_bad_friction, &BAD_FRICTION[k]);
    }
}
