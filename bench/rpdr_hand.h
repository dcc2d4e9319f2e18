/*
 * rpdr_hand.h - a hand-written, hand-optimised RPDR reduced model: the speed
 * yardstick the generated rpdr_model is benchmarked against.
 *
 * It computes what generated/rpdr/rpdr_model computes, for the default
 * assembly mode (sin(theta3 - theta4) > 0): q' = sigma(q) = (q1, q2, q3, q4)
 * with q3, q4 the relative angles wrapped to [-pi, pi], D(q) (2x2,
 * row-major), C(q, qdot) qdot and g(q) of D qddot + C qdot + g = u.
 * SI units; angles in rad. C99, no allocation, no mutable state.
 *
 * A yardstick, not production code: no NULL, NaN or range checks. On a
 * non-zero status every output is set to 0, as the generated code does.
 */
#ifndef RPDR_HAND_H
#define RPDR_HAND_H

#ifdef __cplusplus
extern "C" {
#endif

/* Near-singular when |det psi_q'| < this: the generated RPDR_DET_TOL of rpdr.h
 * (singular_det_tol in codegen/mechanisms/rpdr.toml), m^2. */
#define RPDR_HAND_DET_TOL 0.0001

#define RPDR_HAND_OK 0            /* success */
#define RPDR_HAND_NO_ASSEMBLY 2   /* the loop cannot close at q */
#define RPDR_HAND_NEAR_SINGULAR 3 /* |det psi_q'| < RPDR_HAND_DET_TOL */

/* Returns 0 on success; 2 when the loop cannot close at q; 3 when
 * |det psi_q'| < RPDR_HAND_DET_TOL. */
int rpdr_hand_model(const double q[2], const double qdot[2], double qp[4],
        double D[4], double Cqdot[2], double g[2]);

#ifdef __cplusplus
}
#endif

#endif /* RPDR_HAND_H */
