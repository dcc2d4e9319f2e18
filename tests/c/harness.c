/*
 * harness.c - every C entry point of a generated mechanism on edge-case vectors: the runner.
 *
 *   clang -std=c99 -DMECH=rpdr -DMECHU=RPDR -Igenerated/rpdr -Itests/c \
 *         -fsanitize=address,undefined,float-divide-by-zero -fno-sanitize-recover=all \
 *         tests/c/harness*.c generated/rpdr/[a-z]*.c -lm -o build/harness/rpdr-asan
 *   build/harness/rpdr-asan [--no-fork] [--quick] [--verbose] [--group NAME] [--list]
 *
 * The groups of cases are in harness_*.c (listed in harness.h), the checks in checks.h
 * (shared with the fuzz target). Each group runs in a forked child (a sanitizer abort, a
 * crash or a hang then counts as one failure of that group and the other groups still
 * run); --no-fork runs everything in one process (used under valgrind, with --quick:
 * fewer random cases and a quarter of the controller variants). The counters live in
 * shared memory, so a child's checks are counted even when it dies. The last line is
 * `harness: N passed, N failed`; the exit status is 1 when anything failed.
 */
#include "harness.h"

#include <signal.h>
#include <stdarg.h>
#include <sys/mman.h>
#include <sys/wait.h>
#include <unistd.h>

unsigned long long harness_rng_state = CC_RNG_SEED;   /* common.h's generator, one for all units */

/* ---- counting ------------------------------------------------------------ */

struct shared_counts {
    long passed;
    long failed;
};
static struct shared_counts *SH;
static struct shared_counts LOCAL_COUNTS;
const char *GROUP = "";
int FORK = 1, VERBOSE = 0, QUICK = 0;

/* the first few failures of each kind are printed, then only counted */
#define MAX_KINDS 256
#define PRINT_PER_KIND 3
static const char *kind_what[MAX_KINDS];
static long kind_count[MAX_KINDS];
static int n_kinds;

static const char *base_name(const char *path)
{
    const char *s = strrchr(path, '/');
    return s ? s + 1 : path;
}

int harness_count(int ok, const char *file, int line, const char *what)
{
    int k;
    if (ok) {
        SH->passed += 1;
        return 0;
    }
    SH->failed += 1;
    for (k = 0; k < n_kinds; ++k) {
        if (strcmp(kind_what[k], what) == 0) {   /* the same text from another unit is the same kind */
            break;
        }
    }
    if (k == n_kinds && n_kinds < MAX_KINDS) {
        kind_what[n_kinds] = what;
        kind_count[n_kinds] = 0;
        ++n_kinds;
    }
    if (k < MAX_KINDS) {
        kind_count[k] += 1;
        if (kind_count[k] > PRINT_PER_KIND) {
            return 0;
        }
    }
    fprintf(stderr, "FAIL [%s/%s] %s (%s:%d)\n", MECH_NAME, GROUP, what, base_name(file), line);
    return 1;   /* the calling unit prints its context */
}

static void kinds_summary(void)
{
    int k;
    for (k = 0; k < n_kinds; ++k) {
        if (kind_count[k] > PRINT_PER_KIND) {
            fprintf(stderr, "FAIL [%s/%s] ... %ld failures in all of: %s\n", MECH_NAME, GROUP, kind_count[k],
                    kind_what[k]);
        }
    }
    n_kinds = 0;
    fflush(stderr);
}

void isolate(const char *name, void (*fn)(void *), void *arg)
{
    pid_t pid;
    int wst = 0;
    if (!FORK) {
        fn(arg);
        return;
    }
    fflush(stdout);
    fflush(stderr);
    pid = fork();
    if (pid < 0) {
        perror("fork");
        SH->failed += 1;
        return;
    }
    if (pid == 0) {
        fn(arg);
        kinds_summary();
        fflush(stdout);
        fflush(stderr);
        exit(0);   /* exit, not _exit: LeakSanitizer runs in the child too */
    }
    if (waitpid(pid, &wst, 0) < 0) {
        perror("waitpid");
        SH->failed += 1;
        return;
    }
    if (!(WIFEXITED(wst) && WEXITSTATUS(wst) == 0)) {
        SH->failed += 1;
        if (WIFSIGNALED(wst)) {
            fprintf(stderr, "FAIL [%s/%s] %s: the child died of signal %d (report above)\n", MECH_NAME, GROUP,
                    name, WTERMSIG(wst));
        } else {
            fprintf(stderr, "FAIL [%s/%s] %s: the child exited with status %d (sanitizer report above)\n",
                    MECH_NAME, GROUP, name, WEXITSTATUS(wst));
        }
    }
}

struct group {
    const char *name;
    void (*fn)(void);
};

static void group_trampoline(void *arg)
{
    const struct group *g = (const struct group *)arg;
    GROUP = g->name;
    g->fn();
    if (!FORK) {
        kinds_summary();
    }
}

/* ---- edge values ----------------------------------------------------------- */

double EDGE[N_EDGE];

static void init_edges(void)
{
    int k = 0;
    EDGE[k++] = 0.0;
    EDGE[k++] = -0.0;
    EDGE[k++] = 1e-300;
    EDGE[k++] = -1e-300;
    EDGE[k++] = 4.9406564584124654e-324;   /* the smallest subnormal */
    EDGE[k++] = -4.9406564584124654e-324;
    EDGE[k++] = DBL_MIN;
    EDGE[k++] = 1.0;
    EDGE[k++] = -1.0;
    EDGE[k++] = 3.141592653589793;
    EDGE[k++] = -3.141592653589793;
    EDGE[k++] = 6.283185307179586;
    EDGE[k++] = LIMIT;                      /* 1e6: the INPUT_LIMIT, still accepted */
    EDGE[k++] = -LIMIT;
    EDGE[k++] = nextafter(LIMIT, INFINITY); /* the first refused value */
    EDGE[k++] = nextafter(-LIMIT, -INFINITY);
    EDGE[k++] = LIMIT + 1.0;
    EDGE[k++] = -(LIMIT + 1.0);
    EDGE[k++] = 1e300;
    EDGE[k++] = -1e300;
    EDGE[k++] = DBL_MAX;
    EDGE[k++] = -DBL_MAX;
    EDGE[k++] = NAN;
    EDGE[k++] = -NAN;
    EDGE[k++] = INFINITY;
    EDGE[k++] = -INFINITY;
}

static const double QD0_VALUES[3] = { 0.4, -0.3, 0.2 };
static const double U0_VALUES[3] = { 0.1, -0.2, 0.05 };
double QD0[N], U0[N], QP_HOME[NF];

static void init_defaults(void)
{
    int i;
    for (i = 0; i < N; ++i) {
        QD0[i] = QD0_VALUES[i % 3];
        U0[i] = U0_VALUES[i % 3];
    }
    fill(QP_HOME, NF, 0.0);
    (void)M(sigma)(MD_HOME, QP_HOME);
}

/* ---- main ------------------------------------------------------------------- */

static const struct group GROUPS[] = {
    { "model_edges", g_model_edges },
    { "model_points", g_model_points },
    { "model_boundaries", g_model_boundaries },
    { "batches", g_batches },
    { "null_pointers", g_null_pointers },
    { "friction", g_friction },
    { "friction_bad_config", g_friction_bad_config },
    { "controller_config", g_controller_config },
    { "controller_steps", g_controller_steps },
    { "controller_safety", g_controller_safety },
    { "plant", g_plant },
    { "simulate", g_simulate },
};

int main(int argc, char **argv)
{
    const char *only = NULL;
    size_t g;
    int a;
    for (a = 1; a < argc; ++a) {
        if (strcmp(argv[a], "--no-fork") == 0) {
            FORK = 0;
        } else if (strcmp(argv[a], "--quick") == 0) {
            QUICK = 1;
        } else if (strcmp(argv[a], "--verbose") == 0) {
            VERBOSE = 1;
        } else if (strcmp(argv[a], "--group") == 0 && a + 1 < argc) {
            only = argv[++a];
        } else if (strcmp(argv[a], "--list") == 0) {
            for (g = 0; g < sizeof GROUPS / sizeof GROUPS[0]; ++g) {
                printf("%s\n", GROUPS[g].name);
            }
            return 0;
        } else {
            fprintf(stderr, "usage: %s [--no-fork] [--quick] [--verbose] [--group NAME] [--list]\n", argv[0]);
            return 2;
        }
    }
    if (FORK) {
        SH = (struct shared_counts *)mmap(NULL, sizeof *SH, PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS,
                                          -1, 0);
        if (SH == MAP_FAILED) {
            perror("mmap");
            return 2;
        }
        SH->passed = 0;
        SH->failed = 0;
    } else {
        SH = &LOCAL_COUNTS;
    }
    init_edges();
    init_defaults();
    for (g = 0; g < sizeof GROUPS / sizeof GROUPS[0]; ++g) {
        long p0 = SH->passed, f0 = SH->failed;
        if (only && strcmp(only, GROUPS[g].name) != 0) {
            continue;
        }
        GROUP = GROUPS[g].name;
        isolate(GROUPS[g].name, group_trampoline, (void *)&GROUPS[g]);
        GROUP = GROUPS[g].name;
        printf("%s %-20s %7ld passed, %ld failed\n", MECH_NAME, GROUPS[g].name, SH->passed - p0, SH->failed - f0);
        fflush(stdout);
    }
    printf("harness: %ld passed, %ld failed\n", SH->passed, SH->failed);
    return SH->failed ? 1 : 0;
}
