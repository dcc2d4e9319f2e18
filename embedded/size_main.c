/* size_main.c - minimal programs for the size report: the controller alone, or (-DWITH_PLANT) controller and plant.
 *
 * Linked with --gc-sections, so only what these calls reach of the generated
 * objects is kept; embedded/report.py reads the link map and counts those
 * objects' sections, not this file's, the start-up code's or the libraries'.
 * Built with -DEMB_REAL=float or double.
 */
#include <math.h>

#include "rpdr.h"

typedef EMB_REAL real;

static rpdr_controller ctl;
#ifdef WITH_PLANT
static rpdr_plant plant;
#endif

int main(void)
{
    rpdr_controller_config cfg = {
        .law = RPDR_LAW_PD_SIMPLE_GRAVITY, .velocity = RPDR_VELOCITY_FILTERED, .rate_hz = (real)1000.0,
        .filter_cutoff_hz = (real)50.0, .encoder_counts = 8000, .goal = { (real)0.5235987755982988, (real)3.141592653589793 },
        .kp = { (real)10.0, (real)10.0 }, .kv = { (real)0.65, (real)0.6 }, .coulomb_feedforward = { (real)0.05, (real)0.05 },
        .torque_limit = { INFINITY, INFINITY }, .region_min = { -INFINITY, -INFINITY },
        .region_max = { INFINITY, INFINITY }, .region_hysteresis = (real)0.017453292519943295,
        .max_jitter_s = (real)0.0005, .watchdog_limit = 10 };
    real q[2] = { (real)-0.4537856055185257, (real)2.129301687433082 }, qdot[2] = { 0, 0 }, u[2];
    int st = rpdr_controller_init(&ctl, &cfg);
    st |= rpdr_controller_step(&ctl, q, qdot, u);
#ifdef WITH_PLANT
    {
        rpdr_plant_config pcfg = {
            .period_s = (real)1e-3, .step_s = (real)1e-4, .viscous = { (real)0.1, (real)0.1 },
            .coulomb = { (real)0.05, (real)0.05 }, .static_friction = { (real)0.07, (real)0.07 },
            .stribeck_velocity = (real)0.05, .smoothing_velocity = (real)0.01 };
        st |= rpdr_plant_init(&plant, &pcfg, q, qdot);
        st |= rpdr_plant_step(&plant, u);
    }
#endif
    return st;
}
