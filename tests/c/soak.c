/*
 * soak.c - 10^6 controller samples against the plant, with injected faults.
 *
 *   cc -std=c99 -O2 -DMECH=rpdr -DMECHU=RPDR -Igenerated/rpdr -Itests/c \
 *      tests/c/soak.c generated/rpdr/[a-z]*.c -lm -o build/soak/rpdr-soak
 *   build/soak/rpdr-soak build/soak/rpdr.bin [samples=1000000] [substeps=1]
 *
 * The loop: sample the plant's true q, inject the fault of the moment into the
 * measurement, controller_step_timed, hold u over the period(s) until the next
 * sample, plant_step. The faults (one episode every 20 000 samples, the types
 * in turn, none in the last 10 % of the run):
 *   1 nan_short     q = NaN for 5 samples (fewer than the watchdog limit)
 *   2 nan_long      q = NaN for 25 samples (trips the watchdog)
 *   3 jump_small    the encoder jumps by +0.05 rad on one joint for 200 samples
 *   4 jump_big      the encoder jumps by +1.5 rad (out of the safe region) for 100 samples
 *   5 jump_singular the measurement jumps onto a singular configuration for 50
 *                   samples (mechanisms that have one; else a big jump on the last joint)
 *   6 drop          20 isolated missed samples: the plant runs 2 periods, dt = 2T
 *   7 drop_burst    15 consecutive missed samples (trips the watchdog)
 *   8 stuck         the sensor repeats the same q for 300 samples
 * So that the faults hit a moving mechanism, not one at rest, the plant gets a
 * torque kick (10 % of the torque limit, on top of u, for 50 samples) that ends
 * 10 samples before each episode. A supervisor resets the controller when it
 * reports SAFE_WATCHDOG (as the header says it must). Every sample is one record
 * of the binary log:
 *   header: "CCSOAK1\0", int32 n, int32 record size, int64 records, double period,
 *           int32 watchdog limit, int32 singular (1: jump_singular lands on a singular point),
 *           double goal[n]
 *   record: int32 seq, int16 status, int16 fault, int16 plant status, int16 flags
 *           (1: the supervisor reset the controller after this sample, 2: a kick was applied),
 *           float dt (ms), double t, double q[n], double qdot[n], double q_meas[n], double u[n]
 * tests/test_harness.py reads it and checks the statuses and the recovery.
 * Exit status: 0, or 1 if the plant failed (the run stops there) or the file could not be written.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "common.h"

enum {
    F_NONE = 0, F_NAN_SHORT, F_NAN_LONG, F_JUMP_SMALL, F_JUMP_BIG, F_JUMP_SINGULAR, F_DROP, F_DROP_BURST, F_STUCK,
    F_COUNT
};
static const char *const FAULT_NAME[F_COUNT] = { "none", "nan_short", "nan_long", "jump_small", "jump_big",
                                                 "jump_singular", "drop", "drop_burst", "stuck" };

#define CYCLE 20000L        /* samples between fault episodes */
#define FAULT_AT 5000L      /* offset of the episode in its cycle */
#define WATCHDOG 10

#pragma pack(push, 1)
struct record {
    int32_t seq;
    int16_t status;
    int16_t fault;
    int16_t plant;
    int16_t flags;
    float dt_ms;
    double t;
    double q[N];
    double qdot[N];
    double qm[N];
    double u[N];
};
#pragma pack(pop)

/* Whether the plant is kicked at sample k. */
static int kick_at(long k, long n)
{
    long in = k % CYCLE;
    return k < n - n / 10 && k >= CYCLE && in >= FAULT_AT - 60 && in < FAULT_AT - 10;
}

/* The fault at sample k (and its parameters), from the schedule above. */
static int fault_at(long k, long n, long *offset)
{
    long cycle = k / CYCLE, in = k % CYCLE - FAULT_AT;
    int type = 1 + (int)(cycle % (F_COUNT - 1));
    long len;
    *offset = in;
    if (k >= n - n / 10 || cycle == 0 || in < 0) {
        return F_NONE;
    }
    switch (type) {
    case F_NAN_SHORT: len = 5; break;
    case F_NAN_LONG: len = 25; break;
    case F_JUMP_SMALL: len = 200; break;
    case F_JUMP_BIG: len = 100; break;
    case F_JUMP_SINGULAR: len = 50; break;
    case F_DROP: len = 20 * 50; break;      /* every 50th sample of these is missed */
    case F_DROP_BURST: len = 15; break;
    default: len = 300; break;              /* stuck */
    }
    if (in >= len) {
        return F_NONE;
    }
    if (type == F_DROP && in % 50 != 0) {
        return F_NONE;
    }
    return type;
}

int main(int argc, char **argv)
{
    const char *path;
    long n = 1000000L, substeps = 1, k, counts[F_COUNT][ST_COUNT];
    ccfg_t cc = good_ccfg();
    pcfg_t pc = good_pcfg();
    ctl_t c;
    plant_t p;
    FILE *f;
    double u[N], stuck[N], t = 0.0, err = 0.0, verr = 0.0;
    const double T = 1e-3;
    int st, i, j, rc = 0;
    clock_t t0;
    static char buf[1 << 20];

    if (argc < 2) {
        fprintf(stderr, "usage: %s LOG.bin [samples] [substeps]\n", argv[0]);
        return 2;
    }
    path = argv[1];
    if (argc > 2) n = atol(argv[2]);
    if (argc > 3) substeps = atol(argv[3]);
    if (n < 1 || substeps < 1) {
        fprintf(stderr, "soak: bad samples or substeps\n");
        return 2;
    }

    /* the controller: PD + g(q_d), filtered velocity, every safety feature on */
    cc.velocity = U(VELOCITY_FILTERED);
    cc.filter_cutoff_hz = 50.0;
    cc.rate_hz = 1.0 / T;
    copyv(cc.torque_limit, MD_TORQUE, N);
    copyv(cc.region_min, MD_REGION_MIN, N);
    copyv(cc.region_max, MD_REGION_MAX, N);
    cc.region_hysteresis = 0.02;
    cc.safety_det_min = MD_SAFETY_DET;
    cc.det_hysteresis = MD_SAFETY_DET;
    cc.safe_action = U(SAFE_DAMPING);
    cc.max_jitter_s = 1e-4;
    cc.watchdog_limit = WATCHDOG;
    /* the plant: viscous friction only, so that the goal is the exact equilibrium */
    pc.period_s = T;
    pc.step_s = T / (double)substeps;
    fill(pc.coulomb, N, 0.0);
    fill(pc.static_friction, N, 0.0);

    st = M(controller_init)(&c, &cc);
    if (st != ST_OK) {
        fprintf(stderr, "soak: controller_init: status %d\n", st);
        return 1;
    }
    st = M(plant_init)(&p, &pc, MD_START, (const double[N]){ 0.0 });
    if (st != ST_OK) {
        fprintf(stderr, "soak: plant_init: status %d\n", st);
        return 1;
    }
    f = fopen(path, "wb");
    if (!f) {
        perror(path);
        return 1;
    }
    setvbuf(f, buf, _IOFBF, sizeof buf);
    {
        const char magic[8] = { 'C', 'C', 'S', 'O', 'A', 'K', '1', '\0' };
        int32_t nn = N, rs = (int32_t)sizeof(struct record), wd = WATCHDOG, sing = MD_N_SINGULAR > 0;
        int64_t zero = 0;
        fwrite(magic, 1, 8, f);
        fwrite(&nn, sizeof nn, 1, f);
        fwrite(&rs, sizeof rs, 1, f);
        fwrite(&zero, sizeof zero, 1, f);   /* the record count, written at the end */
        fwrite(&T, sizeof T, 1, f);
        fwrite(&wd, sizeof wd, 1, f);
        fwrite(&sing, sizeof sing, 1, f);
        fwrite(cc.goal, sizeof(double), N, f);
    }
    memset(counts, 0, sizeof counts);
    fill(u, N, 0.0);
    fill(stuck, N, 0.0);
    t0 = clock();
    for (k = 0; k < n; ++k) {
        struct record r;
        long off;
        int fault = fault_at(k, n, &off), periods = 1;
        double dt = T;
        memset(&r, 0, sizeof r);
        copyv(r.qm, p.q, N);
        switch (fault) {
        case F_NAN_SHORT:
        case F_NAN_LONG:
            fill(r.qm, N, NAN);
            break;
        case F_JUMP_SMALL:
            r.qm[(k / CYCLE) % N] += 0.05;
            break;
        case F_JUMP_BIG:
            r.qm[0] += 1.5;
            break;
        case F_JUMP_SINGULAR:
            if (MD_N_SINGULAR > 0) {
                copyv(r.qm, MD_SINGULAR[0], N);
            } else {
                r.qm[N - 1] -= 1.5;
            }
            break;
        case F_DROP:
        case F_DROP_BURST:
            dt = 2.0 * T;            /* the previous sample was missed: the plant ran on under the held u */
            periods = 2;
            break;
        case F_STUCK:
            if (off == 0) {
                copyv(stuck, p.q, N);
            }
            copyv(r.qm, stuck, N);
            break;
        default:
            break;
        }
        if (periods == 2) {
            /* the missed sample's period: u held */
            st = M(plant_step)(&p, u);
            t += T;
            if (st != ST_OK) {
                fprintf(stderr, "soak: plant_step failed at sample %ld: status %d\n", k, st);
                rc = 1;
                break;
            }
            copyv(r.qm, p.q, N);
        }
        r.seq = (int32_t)k;
        r.fault = (int16_t)fault;
        r.dt_ms = (float)(dt * 1e3);
        r.t = t;
        copyv(r.q, p.q, N);
        copyv(r.qdot, p.qdot, N);
        st = M(controller_step_timed)(&c, r.qm, NULL, dt, u);
        r.status = (int16_t)st;
        copyv(r.u, u, N);
        if (st >= 0 && st < ST_COUNT) {
            counts[fault][st] += 1;
        }
        if (st == ST_WATCHDOG) {
            (void)M(controller_reset)(&c);
            r.flags |= 1;
        }
        if (kick_at(k, n)) {
            double uk[N];
            for (i = 0; i < N; ++i) {
                uk[i] = u[i] + 0.1 * MD_TORQUE[i] * (i % 2 ? -1.0 : 1.0);
            }
            r.flags |= 2;
            st = M(plant_step)(&p, uk);
        } else {
            st = M(plant_step)(&p, u);
        }
        r.plant = (int16_t)st;
        t += T;
        if (fwrite(&r, sizeof r, 1, f) != 1) {
            perror(path);
            rc = 1;
            break;
        }
        if (st != ST_OK) {
            fprintf(stderr, "soak: plant_step failed at sample %ld: status %d\n", k, st);
            rc = 1;
            k += 1;
            break;
        }
    }
    {
        int64_t written = (int64_t)k;
        if (fseek(f, 16, SEEK_SET) != 0 || fwrite(&written, sizeof written, 1, f) != 1 || fclose(f) != 0) {
            perror(path);
            rc = 1;
        }
    }
    for (i = 0; i < N; ++i) {
        double e = fabs(p.q[i] - cc.goal[i]), v = fabs(p.qdot[i]);
        if (e > err) err = e;
        if (v > verr) verr = v;
    }
    printf("soak %s: %ld samples (%ld substeps a period) in %.2f s CPU, %.3f s simulated\n", MECH_NAME, k, substeps,
           (double)(clock() - t0) / CLOCKS_PER_SEC, t);
    for (i = 0; i < F_COUNT; ++i) {
        printf("  %-14s", FAULT_NAME[i]);
        for (j = 0; j < ST_COUNT; ++j) {
            if (counts[i][j]) printf(" %d:%ld", j, counts[i][j]);
        }
        printf("\n");
    }
    printf("  final: max |q - goal| = %.3g rad, max |qdot| = %.3g rad/s\n", err, verr);
    return rc;
}
