/*
 * rpdr_hand.c - the RPDR reduced model written and optimised by hand (see
 * rpdr_hand.h). The mathematics is the model sheet's
 * (the RPDR model sheet); the parameters are its section 4.
 *
 * Route, in absolute angles p = (q1, q2, theta3, theta4), ci = cos(theta_i),
 * si = sin(theta_i) (theta1 = q1, theta2 = q2), cij = cos(theta_i - theta_j),
 * sij = sin(theta_i - theta_j):
 *
 * 1. sigma by circle intersection, without acos. lam = c + a2 c2 - a1 c1,
 *    mu = a2 s2 - a1 s1, A = 2 a4 lam, B = 2 a4 mu, C = a3^2 - a4^2 - lam^2 - mu^2,
 *    r2 = A^2 + B^2, m = r2 - C^2; the loop closes iff r2 > 0 and m >= 0. The
 *    default mode theta4 = atan2(B, A) - acos(C / sqrt(r2)) has
 *    (c4, s4) = (A C + B sqrt(m), B C - A sqrt(m)) / r2, and
 *    (c3, s3) = (lam + a4 c4, mu + a4 s4) / a3.
 * 2. det psi_q' = a3 a4 s34 = sqrt(m) / 2 exactly: a3 (c3 s4 - s3 c4) =
 *    lam s4 - mu c4 = (C (lam B - mu A) - sqrt(m) (lam A + mu B)) / r2 and
 *    lam B - mu A = 0, lam A + mu B = r2 / (2 a4). So no cancelling product is
 *    needed for it, and 1 / s34 = 2 a3 a4 / sqrt(m).
 * 3. Loop velocity: M w = R qdot, M = [[-a3 s3, a4 s4], [a3 c3, -a4 c4]],
 *    R = [[a1 s1, -a2 s2], [-a1 c1, a2 c2]], det M = a3 a4 s34. By the adjugate,
 *    J = dw/dq = M^-1 R = [[a1 s41 / (a3 s34), -a2 s42 / (a3 s34)],
 *                          [a1 s31 / (a4 s34), -a2 s32 / (a4 s34)]].
 * 4. Velocity-product acceleration of w (qddot = 0): M^-1 v with
 *    v = Rdot qdot - Mdot w = (a1 c1 qd1^2 - a2 c2 qd2^2 + a3 c3 w3^2 - a4 c4 w4^2,
 *                              a1 s1 qd1^2 - a2 s2 qd2^2 + a3 s3 w3^2 - a4 s4 w4^2),
 *    i.e. wb3 = -(c41 P - c42 Q + c34 W3 - W4) / (a3 s34),
 *         wb4 = -(c31 P - c32 Q + W3 - c34 W4) / (a4 s34),
 *    with P = a1 qd1^2, Q = a2 qd2^2, W3 = a3 w3^2, W4 = a4 w4^2.
 * 5. Free system in p: T = 1/2 M11 qd1^2 + 1/2 M33 w3^2 + k3 c31 qd1 w3 (+ the
 *    same for chain 2), M11 = m1 lc1^2 + I1 + Im + m3 a1^2, M33 = m3 lc3^2 + I3,
 *    k3 = m3 a1 lc3; velocity-product force h = (-k3 s31 w3^2, -k4 s42 w4^2,
 *    k3 s31 qd1^2, k4 s42 qd2^2); gravity g_abs = gravity ((m1 lc1 + m3 a1) c1,
 *    (m2 lc2 + m4 a2) c2, m3 lc3 c3, m4 lc4 c4).
 * 6. With Jp = [I; J]: D = Jp^T M_abs Jp, C qdot = Jp^T (M_abs [0; 0; wb] + h),
 *    g = Jp^T g_abs, expanded below with M_abs's zeros dropped.
 *
 * Cost: one sin and one cos of q1 and of q2, one sqrt, two divisions and two
 * atan2 (only for the outputs q3, q4); the rest is about 120 flops.
 */
#include <math.h>

#include "rpdr_hand.h"

/* Section 4 of the model sheet (codegen/mechanisms/rpdr.toml): SI units. */
#define P_M1 0.2451
#define P_M2 0.2352
#define P_M3 0.2611
#define P_M4 0.2611
#define P_A1 0.2794
#define P_A2 0.2794
#define P_A3 0.3048
#define P_A4 0.3048
#define P_LC1 0.1466
#define P_LC2 0.1410
#define P_LC3 0.1581
#define P_LC4 0.1467
#define P_I1 2.779e-3
#define P_I2 2.607e-3
#define P_I3 3.476e-3
#define P_I4 3.476e-3
#define P_IM 3.3263e-3
#define P_C 0.3048
#define P_GRAVITY 9.81

/* geometry */
static const double A1 = P_A1, A2 = P_A2, A3 = P_A3, A4 = P_A4, C_BASE = P_C;
static const double INV_A3 = 1.0 / P_A3;
static const double TWO_A3 = 2.0 * P_A3, TWO_A4 = 2.0 * P_A4;
static const double C0 = P_A3 * P_A3 - P_A4 * P_A4;   /* C = C0 - lam^2 - mu^2 */
/* J = (K00 s41, -K01 s42; K10 s31, -K11 s32) / sqrt(m), from 1 / (a3 s34) = 2 a4 / sqrt(m)
 * and 1 / (a4 s34) = 2 a3 / sqrt(m) */
static const double K00 = 2.0 * P_A1 * P_A4, K01 = 2.0 * P_A2 * P_A4;
static const double K10 = 2.0 * P_A1 * P_A3, K11 = 2.0 * P_A2 * P_A3;
/* inertia of the free system in absolute angles */
static const double M11 = P_M1 * P_LC1 * P_LC1 + P_I1 + P_IM + P_M3 * P_A1 * P_A1;
static const double M22 = P_M2 * P_LC2 * P_LC2 + P_I2 + P_IM + P_M4 * P_A2 * P_A2;
static const double M33 = P_M3 * P_LC3 * P_LC3 + P_I3;
static const double M44 = P_M4 * P_LC4 * P_LC4 + P_I4;
static const double K3 = P_M3 * P_A1 * P_LC3, K4 = P_M4 * P_A2 * P_LC4;
/* gravity */
static const double G1 = P_GRAVITY * (P_M1 * P_LC1 + P_M3 * P_A1);
static const double G2 = P_GRAVITY * (P_M2 * P_LC2 + P_M4 * P_A2);
static const double G3 = P_GRAVITY * P_M3 * P_LC3;
static const double G4 = P_GRAVITY * P_M4 * P_LC4;

static int rpdr_hand_fail(int status, double qp[4], double D[4], double Cqdot[2], double g[2])
{
    qp[0] = qp[1] = qp[2] = qp[3] = 0.0;
    D[0] = D[1] = D[2] = D[3] = 0.0;
    Cqdot[0] = Cqdot[1] = 0.0;
    g[0] = g[1] = 0.0;
    return status;
}

int rpdr_hand_model(const double q[2], const double qdot[2], double qp[4],
        double D[4], double Cqdot[2], double g[2])
{
    const double c1 = cos(q[0]), s1 = sin(q[0]);
    const double c2 = cos(q[1]), s2 = sin(q[1]);
    const double qd1 = qdot[0], qd2 = qdot[1];

    /* 1. circle intersection */
    const double lam = C_BASE + A2 * c2 - A1 * c1;
    const double mu = A2 * s2 - A1 * s1;
    const double A = TWO_A4 * lam, B = TWO_A4 * mu;
    const double C = C0 - (lam * lam + mu * mu);
    const double r2 = A * A + B * B;
    const double m = r2 - C * C;
    double sq, ir2, isq, c3, s3, c4, s4;
    double s31, c31, s42, c42, s41, c41, s32, c32, c34;
    double J00, J01, J10, J11, w3, w4, P, Q, W3, W4, wb3, wb4;
    double k3c31, k4c42, f1, f2, f3, f4, gc3, gc4;

    if (!(r2 > 0.0 && m >= 0.0)) {
        return rpdr_hand_fail(RPDR_HAND_NO_ASSEMBLY, qp, D, Cqdot, g);
    }
    sq = sqrt(m);
    /* 2. det psi_q' = a3 a4 sin(theta3 - theta4) = sqrt(m) / 2 */
    if (!(0.5 * sq >= RPDR_HAND_DET_TOL)) {
        return rpdr_hand_fail(RPDR_HAND_NEAR_SINGULAR, qp, D, Cqdot, g);
    }
    ir2 = 1.0 / r2;   /* independent of sq: overlaps the sqrt */
    isq = 1.0 / sq;
    c4 = (A * C + B * sq) * ir2;
    s4 = (B * C - A * sq) * ir2;
    c3 = (lam + A4 * c4) * INV_A3;
    s3 = (mu + A4 * s4) * INV_A3;

    /* angle differences from the unit vectors */
    s31 = s3 * c1 - c3 * s1;
    c31 = c3 * c1 + s3 * s1;
    s42 = s4 * c2 - c4 * s2;
    c42 = c4 * c2 + s4 * s2;
    s41 = s4 * c1 - c4 * s1;
    c41 = c4 * c1 + s4 * s1;
    s32 = s3 * c2 - c3 * s2;
    c32 = c3 * c2 + s3 * s2;
    c34 = c3 * c4 + s3 * s4;

    qp[0] = q[0];
    qp[1] = q[1];
    qp[2] = atan2(s31, c31);
    qp[3] = atan2(s42, c42);

    /* 3. J = dw/dq */
    J00 = K00 * s41 * isq;
    J01 = -K01 * s42 * isq;
    J10 = K10 * s31 * isq;
    J11 = -K11 * s32 * isq;
    w3 = J00 * qd1 + J01 * qd2;
    w4 = J10 * qd1 + J11 * qd2;

    /* 4. velocity-product acceleration of w */
    P = A1 * qd1 * qd1;
    Q = A2 * qd2 * qd2;
    W3 = A3 * w3 * w3;
    W4 = A4 * w4 * w4;
    wb3 = -TWO_A4 * isq * (c41 * P - c42 * Q + c34 * W3 - W4);
    wb4 = -TWO_A3 * isq * (c31 * P - c32 * Q + W3 - c34 * W4);

    /* 5-6. reduce: D = Jp^T M_abs Jp */
    k3c31 = K3 * c31;
    k4c42 = K4 * c42;
    D[0] = M11 + J00 * (2.0 * k3c31 + M33 * J00) + M44 * J10 * J10;
    D[1] = k3c31 * J01 + k4c42 * J10 + M33 * J00 * J01 + M44 * J10 * J11;
    D[2] = D[1];
    D[3] = M22 + J11 * (2.0 * k4c42 + M44 * J11) + M33 * J01 * J01;

    /* C qdot = Jp^T f, f = M_abs [0; 0; wb] + h */
    f1 = k3c31 * wb3 - K3 * s31 * w3 * w3;
    f2 = k4c42 * wb4 - K4 * s42 * w4 * w4;
    f3 = M33 * wb3 + K3 * s31 * qd1 * qd1;
    f4 = M44 * wb4 + K4 * s42 * qd2 * qd2;
    Cqdot[0] = f1 + J00 * f3 + J10 * f4;
    Cqdot[1] = f2 + J01 * f3 + J11 * f4;

    /* g = Jp^T g_abs */
    gc3 = G3 * c3;
    gc4 = G4 * c4;
    g[0] = G1 * c1 + J00 * gc3 + J10 * gc4;
    g[1] = G2 * c2 + J01 * gc3 + J11 * gc4;
    return RPDR_HAND_OK;
}
