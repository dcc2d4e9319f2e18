/* size_main.c - minimal programs for the size report: the controller alone, or (-DWITH_PLANT) controller and plant.
 *
 * Linked with --gc-sections, so only what these calls reach of the generated
 * objects is kept; embedded/report.py reads the link map and counts those
 * objects' sections, not this file's, the start-up code's or the libraries'.
 * Built with -DEMB_REAL=float or double and -DMECH=<m> (rpdr by default).
 */
#include <math.h>

#include "emb_names.h"  /* M(x) and the mechanism's header, -DMECH=<m> */

typedef EMB_REAL real;

static M(controller) ctl;
#ifdef WITH_PLANT
static M(plant) plant;
#endif

/* The number of independent coordinates, from the size of the config's goal. */
#define NQ ((int)(sizeof(((M(controller_config) *)0)->goal) / sizeof(real)))

int main(void)
{
    /* the paper's kind of controller: simple gravity, filtered velocity, 8000-count encoders */
    M(controller_config) cfg = { 0 };
    real q[NQ], qdot[NQ], u[NQ];
    int i, st;
    cfg.law = 0;
    cfg.velocity = 1;
    cfg.rate_hz = (real)1000.0;
    cfg.filter_cutoff_hz = (real)50.0;
    cfg.encoder_counts = 8000;
    cfg.region_hysteresis = (real)0.017453292519943295;
    cfg.max_jitter_s = (real)0.0005;
    cfg.watchdog_limit = 10;
    for (i = 0; i < NQ; ++i) {
        cfg.goal[i] = (real)0.1;
        cfg.kp[i] = (real)10.0;
        cfg.kv[i] = (real)0.6;
        cfg.coulomb_feedforward[i] = (real)0.05;
        cfg.torque_limit[i] = INFINITY;
        cfg.region_min[i] = -INFINITY;
        cfg.region_max[i] = INFINITY;
        q[i] = (real)0.05;
        qdot[i] = 0;
    }
    st = M(controller_init)(&ctl, &cfg);
    st |= M(controller_step)(&ctl, q, qdot, u);
#ifdef WITH_PLANT
    {
        M(plant_config) pcfg = { 0 };
        pcfg.period_s = (real)1e-3;
        pcfg.step_s = (real)1e-4;
        pcfg.stribeck_velocity = (real)0.05;
        pcfg.smoothing_velocity = (real)0.01;
        for (i = 0; i < NQ; ++i) {
            pcfg.viscous[i] = (real)0.1;
            pcfg.coulomb[i] = (real)0.05;
            pcfg.static_friction[i] = (real)0.07;
        }
        st |= M(plant_init)(&plant, &pcfg, q, qdot);
        st |= M(plant_step)(&plant, u);
    }
#endif
    return st;
}
