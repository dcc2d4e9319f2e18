/*
 * harness_boundaries.c - the model at its status transitions: segments from home to the
 * outside, past the singular points, along each axis and at random, sampled; wherever
 * sigma's status changes it is bisected to adjacent doubles and both sides probed.
 */
#include "harness.h"

/* ---- the model: status transitions along segments, bisected to the ulp ---- */

static void seg_point(const double *a, const double *b, double t, double *q)
{
    int i;
    for (i = 0; i < N; ++i) {
        q[i] = a[i] + t * (b[i] - a[i]);
    }
}

static long N_TRANSITIONS;

static void probe_transition(const double *qa, const double *qb)
{
    double guess[NF], q[N];
    int i;
    if (VERBOSE) {
        double da[1] = { 0.0 }, db[1] = { 0.0 };
        int sa = sigma_status(qa), sb = sigma_status(qb), ta = M(det)(qa, da), tb = M(det)(qb, db);
        printf("  %s/%s: sigma %d -> %d between", MECH_NAME, GROUP, sa, sb);
        for (i = 0; i < N; ++i) printf(" %.17g", qa[i]);
        printf(" and the next double; det %d:%.3g -> %d:%.3g\n", ta, da[0], tb, db[0]);
    }
    (void)probe(qa, QD0, U0, NULL);
    (void)probe(qb, QD0, U0, NULL);
    fill(guess, NF, 0.0);
    if (M(sigma)(qa, guess) == ST_OK) {
        (void)probe(qb, QD0, U0, guess);
    }
    /* one ulp further on each side, component by component */
    for (i = 0; i < N; ++i) {
        copyv(q, qb, N);
        q[i] = nextafter(qb[i], qb[i] + (qb[i] - qa[i]));
        (void)probe(q, QD0, U0, NULL);
        copyv(q, qa, N);
        q[i] = nextafter(qa[i], qa[i] - (qb[i] - qa[i]));
        (void)probe(q, QD0, U0, NULL);
    }
    ++N_TRANSITIONS;
}

/* On a -> b between t = lo (status s_lo) and t = hi (another status): shrink [lo, hi] to
 * adjacent points, ql keeping s_lo and qh not. */
static void bisect_status(const double *a, const double *b, double lo, double hi, int s_lo, double *ql,
        double *qh)
{
    double qm[N];
    int it;
    seg_point(a, b, lo, ql);
    seg_point(a, b, hi, qh);
    for (it = 0; it < 200; ++it) {
        double mid = 0.5 * (lo + hi);
        if (!(mid > lo && mid < hi)) {
            break;
        }
        seg_point(a, b, mid, qm);
        if (same_bits(qm, ql, N) || same_bits(qm, qh, N)) {
            break;
        }
        if (sigma_status(qm) == s_lo) {
            lo = mid;
            copyv(ql, qm, N);
        } else {
            hi = mid;
            copyv(qh, qm, N);
        }
    }
}

/* Sample a -> b; wherever sigma's status changes, bisect to adjacent doubles and probe
 * both sides, and go on bisecting inside the interval until every change in it (e.g.
 * OK -> NEAR_SINGULAR -> NO_ASSEMBLY across a narrow band) has been found. */
static void scan_segment(const double *a, const double *b, int samples)
{
    double qb[N], ql[N], qh[N];
    int k, sa, sb;
    seg_point(a, b, 0.0, qb);
    sa = sigma_status(qb);
    for (k = 1; k <= samples; ++k) {
        double lo = (double)(k - 1) / samples, hi = (double)k / samples;
        seg_point(a, b, hi, qb);
        sb = sigma_status(qb);
        if (sb != sa) {
            int s_cur = sa, guard;
            for (guard = 0; guard < 8 && s_cur != sb; ++guard) {
                double t_l, t_h;
                bisect_status(a, b, lo, hi, s_cur, ql, qh);
                probe_transition(ql, qh);
                s_cur = sigma_status(qh);
                /* continue from qh's parameter: recover t from the largest component step */
                {
                    int i, best = 0;
                    for (i = 1; i < N; ++i) {
                        if (fabs(b[i] - a[i]) > fabs(b[best] - a[best])) best = i;
                    }
                    t_l = (qh[best] - a[best]) / (b[best] - a[best]);
                    t_h = hi;
                }
                if (!(t_l >= lo && t_l < t_h)) {
                    break;
                }
                lo = t_l;
            }
        }
        sa = sb;
    }
}

void g_model_boundaries(void)
{
    double b[N];
    int i, k;
    if (MD_HAS_OUT) {
        scan_segment(MD_HOME, MD_OUT, 96);
        scan_segment(MD_START, MD_OUT, 96);
    }
    for (k = 0; k < MD_N_SINGULAR; ++k) {
        for (i = 0; i < N; ++i) {
            b[i] = MD_HOME[i] + 1.5 * (MD_SINGULAR[k][i] - MD_HOME[i]);
        }
        scan_segment(MD_HOME, b, 96);
    }
    for (i = 0; i < N; ++i) {
        copyv(b, MD_HOME, N);
        b[i] += 3.2;
        scan_segment(MD_HOME, b, 96);
        copyv(b, MD_HOME, N);
        b[i] -= 3.2;
        scan_segment(MD_HOME, b, 96);
    }
    for (k = 0; k < (QUICK ? 6 : 16); ++k) {
        for (i = 0; i < N; ++i) {
            b[i] = MD_HOME[i] + rng_uniform(-4.0, 4.0);
        }
        scan_segment(MD_HOME, b, 64);
    }
    if (VERBOSE) {
        printf("  %s/%s: %ld status transitions bisected to the ulp\n", MECH_NAME, GROUP, N_TRANSITIONS);
    }
    if (MD_HAS_OUT || MD_N_SINGULAR > 0) {
        CHECK(N_TRANSITIONS > 0, "boundaries: the scans found the workspace boundary");
    } else {
        CHECK(N_TRANSITIONS == 0, "boundaries: no boundary, sigma OK at every sampled point (full rotation)");
    }
}
