/*
 * fuzz.c - a libFuzzer target over every C entry point of a generated mechanism.
 *
 *   clang -std=c99 -g -O1 -DMECH=rpdr -DMECHU=RPDR -Igenerated/rpdr -Itests/c \
 *         -fsanitize=fuzzer,address,undefined,float-divide-by-zero -fno-sanitize-recover=all \
 *         tests/c/fuzz.c generated/rpdr/[a-z]*.c -lm -o build/fuzz/rpdr-fuzz
 *   build/fuzz/rpdr-fuzz -max_total_time=60 build/fuzz/corpus-rpdr
 *
 * The first byte picks an entry point (or a sequence: controller steps, plant
 * steps, a closed-loop run); the rest is decoded into doubles, each either raw
 * 8 bytes, an edge value (0, +-1e-300, +-1e6, +-(1e6+1), +-1e300, NaN, +-Inf,
 * ...), a small number, or a point near the workspace (home, goal, the
 * singular points) plus a perturbation, so that both the refusals and the
 * working paths are exercised. The checks are checks.h's, the same as the
 * harness's: a documented status, outputs exactly 0 on 1..7, never a NaN or an
 * Inf; a violated check aborts (libFuzzer saves the input as a crash). The model
 * and batch operations' u is also inverse dynamics' qddot (probe_model, probe_batches).
 * FUZZ_OPS=model,controller,... restricts a session to some operations (default: all).
 * Run lengths are bounded (<= 24 controller steps, <= 12 plant periods of
 * <= 64 substeps), so that one input takes microseconds to milliseconds.
 */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "checks.h"

static void check_hook(int ok, const char *file, int line, const char *what)
{
    if (ok) {
        return;
    }
    fprintf(stderr, "fuzz: check failed: %s (%s:%d)\n", what, file, line);
    ctx_print(stderr);
    abort();
}

/* ---- decoding ------------------------------------------------------------ */

struct reader {
    const uint8_t *d;
    size_t n, i;
};

static unsigned rd_byte(struct reader *r)
{
    return r->i < r->n ? r->d[r->i++] : 0u;
}

static double rd_raw(struct reader *r)
{
    unsigned char b[8];
    double x;
    int k;
    for (k = 0; k < 8; ++k) {
        b[k] = (unsigned char)rd_byte(r);
    }
    memcpy(&x, b, sizeof x);
    return x;
}

static int16_t rd_i16(struct reader *r)
{
    unsigned lo = rd_byte(r), hi = rd_byte(r);
    return (int16_t)(uint16_t)(lo | (hi << 8));
}

#define N_FEDGE 24
static double edge_value(unsigned k)
{
    static const double e[N_FEDGE] = { 0.0, -0.0, 1e-300, -1e-300, 4.9406564584124654e-324, 2.2250738585072014e-308,
                                       1.0, -1.0, 3.141592653589793, -3.141592653589793, 1e6, -1e6,
                                       1000000.0000000001, -1000000.0000000001, 1e6 + 1.0, -(1e6 + 1.0), 1e300,
                                       -1e300, 1.7976931348623157e308, 1e-9, 1e-3, 2e-3, 0.5, 1e9 };
    switch (k % (N_FEDGE + 3)) {
    case N_FEDGE: return NAN;
    case N_FEDGE + 1: return INFINITY;
    case N_FEDGE + 2: return -INFINITY;
    default: return e[k % (N_FEDGE + 3)];
    }
}

/* one scalar: raw bits, an edge value, or a small number */
static double rd_double(struct reader *r)
{
    unsigned tag = rd_byte(r);
    switch (tag % 5) {
    case 0: return rd_raw(r);
    case 1:
    case 2: return edge_value(rd_byte(r));
    case 3: return rd_i16(r) / 1024.0;              /* +-32 */
    default: return ldexp((double)rd_i16(r), (int)(rd_byte(r) % 80) - 60);
    }
}

/* a non-negative scale (gains, friction): mostly sensible, sometimes anything */
static double rd_scale(struct reader *r, double typical)
{
    unsigned tag = rd_byte(r);
    if (tag % 4 == 0) {
        return rd_double(r);
    }
    return typical * (rd_byte(r) / 64.0);
}

static const double *anchor(unsigned k)
{
    switch (k % (3 + MD_N_SINGULAR + MD_HAS_OUT)) {
    case 0: return MD_HOME;
    case 1: return MD_GOAL;
    case 2: return MD_START;
    default:
        if (MD_HAS_OUT && k % (3 + MD_N_SINGULAR + MD_HAS_OUT) == 3) return MD_OUT;
        return MD_SINGULAR[(k % (3 + MD_N_SINGULAR + MD_HAS_OUT) - 3 - MD_HAS_OUT) % (MD_N_SINGULAR ? MD_N_SINGULAR : 1)];
    }
}

/* a q vector: near an anchor point (coarse or fine perturbation), or scalar by scalar */
static void rd_q(struct reader *r, double *q)
{
    unsigned mode = rd_byte(r);
    const double *a = anchor(rd_byte(r));
    int i;
    switch (mode % 4) {
    case 0:
        for (i = 0; i < N; ++i) q[i] = rd_double(r);
        break;
    case 1:
        for (i = 0; i < N; ++i) q[i] = a[i] + rd_i16(r) / 8192.0;         /* +-4 rad */
        break;
    case 2:
        for (i = 0; i < N; ++i) q[i] = a[i] + ldexp((double)rd_i16(r), -(int)(rd_byte(r) % 64) - 15);
        break;
    default:
        for (i = 0; i < N; ++i) q[i] = a[i];
        q[rd_byte(r) % N] = rd_double(r);
        break;
    }
}

/* a velocity or torque vector: small, or scalar by scalar */
static void rd_vec(struct reader *r, double *x, double scale)
{
    unsigned mode = rd_byte(r);
    int i;
    for (i = 0; i < N; ++i) {
        x[i] = mode % 3 == 0 ? rd_double(r) : scale * rd_i16(r) / 32768.0;
    }
}

static void rd_guess(struct reader *r, const double *q, double *g, int *use)
{
    unsigned mode = rd_byte(r);
    int i;
    *use = mode % 4 != 0;
    if (mode % 4 == 1) {
        fill(g, NF, 0.0);
        (void)M(sigma)(anchor(rd_byte(r)), g);
    } else if (mode % 4 == 2) {
        fill(g, NF, 0.0);
        (void)M(sigma)(q, g);
        g[rd_byte(r) % NF] += rd_double(r);
    } else {
        for (i = 0; i < NF; ++i) g[i] = rd_double(r);
    }
}

static ccfg_t rd_ccfg(struct reader *r)
{
    ccfg_t c = good_ccfg();
    unsigned flags = rd_byte(r) | (rd_byte(r) << 8) | (rd_byte(r) << 16);
    int i;
    c.law = (int)(rd_byte(r) % 3 == 2 ? (int)rd_byte(r) - 128 : (int)(rd_byte(r) & 1));
    c.velocity = (int)(rd_byte(r) % 5 == 4 ? (int)rd_byte(r) - 128 : (int)(rd_byte(r) & 1));
    c.safe_action = (int)(rd_byte(r) % 7 == 6 ? (int)rd_byte(r) - 128 : (int)(rd_byte(r) & 1));
    if (flags & 1u) c.rate_hz = rd_double(r);
    if (flags & 2u) c.filter_cutoff_hz = rd_double(r);
    if (flags & 4u) c.encoder_counts = (long)rd_i16(r) * (long)(1 + rd_byte(r));
    if (flags & 8u) rd_q(r, c.goal);
    for (i = 0; i < N; ++i) {
        if (flags & 16u) c.kp[i] = rd_scale(r, MD_KP[i]);
        if (flags & 32u) c.kv[i] = rd_scale(r, MD_KV[i]);
        if (flags & 64u) c.coulomb_feedforward[i] = rd_double(r);
        if (flags & 128u) c.torque_limit[i] = rd_byte(r) % 2 ? MD_TORQUE[i] : rd_double(r);
        if (flags & 256u) {
            c.region_min[i] = MD_REGION_MIN[i];
            c.region_max[i] = MD_REGION_MAX[i];
        }
        if (flags & 512u) c.region_min[i] = rd_double(r);
        if (flags & 1024u) c.region_max[i] = rd_double(r);
    }
    if (flags & 2048u) c.region_hysteresis = rd_double(r);
    if (flags & 4096u) c.safety_det_min = rd_byte(r) % 2 ? MD_SAFETY_DET : rd_double(r);
    if (flags & 8192u) c.det_hysteresis = rd_double(r);
    if (flags & 16384u) c.max_jitter_s = rd_double(r);
    if (flags & 32768u) c.watchdog_limit = (int)(rd_byte(r) % 16) - 1;
    if (flags & 65536u) c.encoder_counts = rd_byte(r) % 2 ? 8000 : 3;
    return c;
}

static pcfg_t rd_pcfg(struct reader *r)
{
    pcfg_t p = good_pcfg();
    unsigned flags = rd_byte(r) | (rd_byte(r) << 8);
    int i;
    if (flags & 1u) p.step_s = p.period_s / (double)(1 + rd_byte(r) % 64);
    if (flags & 2u) p.period_s = rd_double(r);
    if (flags & 4u) p.step_s = rd_double(r);
    for (i = 0; i < N; ++i) {
        if (flags & 8u) p.viscous[i] = rd_scale(r, 0.1);
        if (flags & 16u) p.coulomb[i] = rd_scale(r, 0.05);
        if (flags & 32u) p.static_friction[i] = rd_scale(r, 0.07);
    }
    if (flags & 64u) p.stribeck_velocity = rd_scale(r, 0.05);
    if (flags & 128u) p.smoothing_velocity = rd_scale(r, 0.01);
    if (flags & 256u) fill(p.viscous, N, 0.0), fill(p.coulomb, N, 0.0), fill(p.static_friction, N, 0.0);
    if (flags & 512u) {     /* run-time inertial parameters: the file's, scaled or replaced per entry */
        p.inertial = flags & 1024u ? (int)(rd_byte(r) % 4) - 1 : 1;
        (void)M(plant_params_nominal)(&p.params);
        for (i = 0; i < U(N_LINKS); ++i) {
            if (flags & 2048u) p.params.mass[i] = rd_scale(r, p.params.mass[i]);
            if (flags & 4096u) p.params.inertia[i] = rd_double(r);
        }
        if (flags & 8192u) p.params.com[0] = rd_double(r);
        if (flags & 16384u) p.params.payload_mass = rd_scale(r, 0.5);
        if (flags & 32768u) p.params.payload_link = (int)(rd_byte(r) % (U(N_LINKS) + 2)) - 1;
    }
    return p;
}

/* a plant configuration whose steps stay cheap: invalid (refused at once), or at most
 * 64 substeps a period (plant_init decides, as the entry points will) */
static int cheap_plant(const pcfg_t *p)
{
    plant_t t;
    const double z[N] = { 0.0 };
    return M(plant_init)(&t, p, MD_HOME, z) != ST_OK || t.substeps <= 64;
}

/* ---- the operations ------------------------------------------------------- */

static void op_model(struct reader *r)
{
    double q[N], qd[N], u[N], g[NF];
    int use;
    rd_q(r, q);
    rd_vec(r, qd, 10.0);
    rd_vec(r, u, 5.0);
    rd_guess(r, q, g, &use);
    (void)probe_model(q, qd, u, use ? g : NULL);
}

static void op_batch(struct reader *r)
{
    double q[8 * N], qd[8 * N], u[8 * N], g[8 * NF];
    long n = (long)(rd_byte(r) % 10) - 1, k;
    int use;
    for (k = 0; k < 8; ++k) {
        rd_q(r, q + k * N);
        rd_vec(r, qd + k * N, 10.0);
        rd_vec(r, u + k * N, 5.0);
        rd_guess(r, q + k * N, g + k * NF, &use);
    }
    probe_batches(n > 8 ? 8 : n, q, qd, u, g);
}

static void op_friction(struct reader *r)
{
    pcfg_t p = rd_pcfg(r);
    double qd[N];
    rd_vec(r, qd, 20.0);
    (void)checked_friction(&p, qd);
}

static void op_controller(struct reader *r)
{
    ccfg_t cfg = rd_ccfg(r);
    ctl_t c;
    double q[N], qd[N], base[N];
    int steps = 1 + (int)(rd_byte(r) % 24), k, s;
    s = checked_ctl_init(&c, &cfg);
    if (s != ST_OK) {
        return;
    }
    rd_q(r, base);
    for (k = 0; k < steps && r->i < r->n; ++k) {
        unsigned what = rd_byte(r);
        double dt = 1.0 / cfg.rate_hz;
        int i;
        if (what % 8 == 0) {
            rd_q(r, q);                      /* a jump anywhere */
        } else {
            for (i = 0; i < N; ++i) q[i] = base[i] + rd_i16(r) / 65536.0;
        }
        rd_vec(r, qd, 10.0);
        if (what % 5 == 0) dt = rd_double(r);
        else if (what % 5 == 1) dt *= 1.0 + rd_i16(r) / 16384.0;
        if (what % 16 == 15) {
            (void)checked_ctl_reset(&c);
        } else {
            (void)checked_ctl_step(&c, &cfg, q, (what & 32u) && cfg.velocity == U(VELOCITY_FILTERED) ? NULL : qd, dt,
                                   (what & 64u) != 0, NULL);
        }
    }
}

static void op_plant(struct reader *r)
{
    pcfg_t cfg = rd_pcfg(r);
    plant_t p;
    double q0[N], qd0[N], u[N];
    int steps = (int)(rd_byte(r) % 12), k;
    rd_q(r, q0);
    rd_vec(r, qd0, 5.0);
    if (checked_plant_init(&p, &cfg, q0, qd0) != ST_OK || p.substeps > 64) {
        return;
    }
    for (k = 0; k < steps && r->i < r->n; ++k) {
        rd_vec(r, u, rd_byte(r) % 4 == 0 ? 1e4 : 5.0);
        (void)checked_plant_step(&p, u);
    }
}

static void op_plant_run(struct reader *r)
{
    pcfg_t cfg = rd_pcfg(r);
    double q0[N], qd0[N], u[8 * N];
    long n = (long)(rd_byte(r) % 10) - 1, k;
    rd_q(r, q0);
    rd_vec(r, qd0, 5.0);
    for (k = 0; k < 8; ++k) {
        rd_vec(r, u + k * N, 5.0);
    }
    if (!cheap_plant(&cfg)) {
        return;
    }
    (void)checked_plant_run(&cfg, q0, qd0, n > 8 ? 8 : n, u);
}

static void op_simulate(struct reader *r)
{
    ccfg_t cc = rd_ccfg(r);
    pcfg_t pc = rd_pcfg(r);
    double q0[N], qd0[N];
    long n = (long)(rd_byte(r) % 18) - 1;
    rd_q(r, q0);
    rd_vec(r, qd0, 5.0);
    if (!cheap_plant(&pc)) {
        return;
    }
    (void)checked_simulate(&cc, &pc, q0, qd0, n);
}

/* FUZZ_OPS (environment): a comma-separated subset of the operations to run, for
 * focusing a session; unset or empty means all of them. */
static const char *const OP_NAMES[8] = { "model", "batch", "friction", "controller", "plant", "plant_run",
                                         "simulate", NULL };
static unsigned OPS_ENABLED = 0x7Fu;

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    const char *env = getenv("FUZZ_OPS");
    int k;
    (void)argc;
    (void)argv;
    if (env && *env) {
        OPS_ENABLED = 0;
        for (k = 0; OP_NAMES[k]; ++k) {
            const char *p = strstr(env, OP_NAMES[k]);
            size_t len = strlen(OP_NAMES[k]);
            while (p && !((p == env || p[-1] == ',') && (p[len] == ',' || p[len] == '\0'))) {
                p = strstr(p + 1, OP_NAMES[k]);
            }
            if (p) {
                OPS_ENABLED |= 1u << k;
            }
        }
        fprintf(stderr, "fuzz: FUZZ_OPS=%s\n", env);
    }
    return 0;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    struct reader r;
    unsigned op;
    if (size < 1) {
        return 0;
    }
    r.d = data;
    r.n = size;
    r.i = 1;
    ctx_note = NULL;
    /* byte 0 -> one of 12 slots: model 4, batch 1, friction 1, controller 2, plant 1, plant_run 1, simulate 2 */
    {
        static const int slot_op[12] = { 0, 0, 0, 0, 1, 2, 3, 3, 4, 5, 6, 6 };
        int k;
        op = (unsigned)slot_op[data[0] % 12];
        for (k = 0; k < 7 && !(OPS_ENABLED & (1u << op)); ++k) {
            op = (op + 1) % 7;   /* a disabled operation's inputs go to the next enabled one */
        }
    }
    switch (op) {
    case 0: op_model(&r); break;
    case 1: op_batch(&r); break;
    case 2: op_friction(&r); break;
    case 3: op_controller(&r); break;
    case 4: op_plant(&r); break;
    case 5: op_plant_run(&r); break;
    default: op_simulate(&r); break;
    }
    return 0;
}
