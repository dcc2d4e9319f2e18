"""kernels_spatial.py - the kernels of a spatial mechanism: the Newton path's registry, with ρ and ρ̇ solved numerically.

The same kernels, with the same inputs and outputs, as a planar mechanism whose σ is a
Newton solve (kernels_planar), so the same templates emit its C. What differs is the
reduced model: φ_p is 9 x 9 for the Delta and 15 x 15 for Stewart, so instead of an
adjugate the kernels factor it once per call (a Householder QR, unrolled) and solve

    φ_p ρ_p = −φ_q           ρ = [I; ρ_p] in (q, passive) rows, q̇' = ρ q̇,
    φ_p ρ̇_p = −φ̇_q' ρ        ρ̇ = [0; ρ̇_p],

then D = ρᵀD'ρ, C = ρᵀC'ρ + ρᵀD'ρ̇ (so Ḋ − 2C is skew with Ḋ' − 2C'), g = ρᵀg'.
det ψ_q' = sign · det φ_p comes from the same factorization.
"""
from __future__ import annotations

import casadi as ca
import sympy as sp

from codegen.derive.derivation import Derivation
from codegen.derive.kinematics_spatial import output_exprs
from codegen.derive.sigma_spatial_closed import platform_legs
from codegen.derive.sigma_spatial import det_psi_sign
from codegen.derive.symbols import permutation_sign
from codegen.emit.kernel_registry import (SPHERE_CLOSURE, KernelSpec, Registry, actuation_kernels, build, closed_sigma,
                                          fused_kernels, passive_force, regressor_kernel, sigma_kernel, spec,
                                          with_theta)
from codegen.emit.linalg import HouseholderQR, LegPlatformSolve, row_major, sparse_order, spd_solve
from codegen.emit.to_casadi import Translator
from codegen.spec.mechanism_common import has_passive


def _matrix(t: Translator, M: sp.Matrix) -> ca.SX:
    """M (SymPy, any shape) as an SX matrix of the same shape."""
    if M.rows == 0 or M.cols == 0:
        return ca.SX(M.rows, M.cols)
    return ca.reshape(t.matrix(list(M)), M.cols, M.rows).T


def register_spatial(der: Derivation) -> Registry:
    """The registry of a spatial derivation: the closed path's kernels (as kernels_planar's) where σ has a
    closed form, else pose, newton_step, model, coriolis, gravity, potential, dynamics (and outputs)."""
    (kin, free), mech = der.spatial, der.mech
    names = list(mech.coordinates)
    indep = [names.index(c) for c in mech.independent]
    passive = [names.index(c) for c in mech.passive]
    n, n_full = len(indep), len(names)
    revolute = [k == "revolute" for k in mech.coordinate_kinds]
    prefix = f"{mech.name}_k_"
    qp = ca.SX.sym("qp", n_full)
    cs = ca.SX.sym("cs", 2 * n_full)
    qd = ca.SX.sym("qdot", n)
    tau = ca.SX.sym("tau", n)
    defs = free.defs + free.rate_defs
    theta = ca.SX.sym("theta", len(free.theta))

    def translator(trig: bool) -> Translator:
        pairs = {s: (cs[2 * i], cs[2 * i + 1]) for i, s in enumerate(kin.q) if revolute[i]} if trig else None
        inputs = {s: qp[i] for i, s in enumerate(kin.q)}
        inputs.update({s: theta[i] for i, s in enumerate(free.theta)})
        return Translator(inputs, kin.params, defs, pairs)

    sign = det_psi_sign(mech)
    # the order of φ_p's rows and columns that keeps its QR sparse (linalg.sparse_order), and its sign
    pattern = [[free.phi_q[r, c] != 0 for c in passive] for r in range(free.phi_q.rows)]
    row_order, col_order = sparse_order(pattern)
    order_sign = permutation_sign(row_order) * permutation_sign(col_order)
    place = [col_order.index(k) for k in range(len(passive))]     # unknown k is entry place[k] of the solve

    class Loops:
        """φ_p factored once by Householder QR in the sparse order: solve(B) gives X with φ_p X = B; det is det φ_p."""

        def __init__(self, Jp: ca.SX) -> None:
            self.qr = HouseholderQR(Jp[row_order, col_order])
            self.det = order_sign * self.qr.det

        def solve(self, B: ca.SX) -> ca.SX:
            return self.qr.solve(B[row_order, :])[place, :]

    def reduced(t: Translator, blocks=None):
        """ρ, q̇' = ρ q̇, ρ̇, det ψ_q', and the reduced D, C, C q̇, g; binds q̇' in t.

        φ_p is factored by Householder QR in the sparse order, or with `blocks` (a platform on three legs)
        solved by them."""
        Jq = _matrix(t, free.phi_q)
        Jp = Jq[:, passive]
        qr = Loops(Jp) if blocks is None else LegPlatformSolve(Jp, *blocks)
        rho_p = qr.solve(-Jq[:, indep])
        rho = ca.SX(n_full, n)
        for r, i in enumerate(indep):
            rho[i, r] = 1
        for r, i in enumerate(passive):
            rho[i, :] = rho_p[r, :]
        qdp = ca.mtimes(rho, qd)
        for i, s in enumerate(kin.qdot):
            t.memo[s] = qdp[i]
        rho_dot_p = qr.solve(-ca.mtimes(_matrix(t, free.phi_q_dot), rho))
        rho_dot = ca.SX(n_full, n)
        for r, i in enumerate(passive):
            rho_dot[i, :] = rho_dot_p[r, :]
        Dp = _matrix(t, free.D)
        D = ca.mtimes([rho.T, Dp, rho])
        C = ca.mtimes([rho.T, _matrix(t, free.C), rho]) + ca.mtimes([rho.T, Dp, rho_dot])
        g = ca.mtimes(rho.T, _matrix(t, free.g))
        # C q̇ = ρᵀ (C' q̇' + D' ρ̇ q̇), ρ̇_p q̇ = φ_p⁻¹ (−φ̇_q' q̇'): one right side, not C's n columns
        assert free.phi_bias is not None and free.Cqd is not None      # the spatial free system has both
        rho_dot_qd = ca.SX(n_full, 1)
        rho_dot_qd[passive, 0] = qr.solve(-t.matrix(free.phi_bias))
        Cqd = ca.mtimes(rho.T, t.matrix(free.Cqd) + ca.mtimes(Dp, rho_dot_qd))
        return D, C, Cqd, g, sign * qr.det, rho

    t_model = translator(trig=True)
    D, C, Cqd, g, det, rho = reduced(t_model, _blocks(free, passive) if der.sig.kind == "closed" else None)
    qdd, pivots = spd_solve(D, tau - Cqd - g)
    poses = t_model.matrix(output_exprs(kin)) if mech.outputs else ca.SX(0, 1)
    tail = [
        ("coriolis", "C(q, qdot) (row-major), with Ddot - 2C skew",
         [("qp", qp), ("cs", cs), ("qdot", qd)], [("C", row_major(C))]),
        ("potential", "V(q'), J, zero at z = 0",
         [("qp", qp), ("cs", cs)], [("V", t_model(free.V))]),
    ]
    if mech.outputs:
        tail.append(("outputs", "the world positions of the outputs' points and links (m) and each link's rotation "
                     "matrix (row-major), in the order of the output columns",
                     [("qp", qp), ("cs", cs)], [("out", poses)]))
    g0 = ca.substitute(g, qd, ca.DM.zeros(n))
    state = [("qp", qp), ("cs", cs)]
    # the springs' kernel only for a mechanism with a spring or damper (q' is joint coordinates here)
    springs = ([spec("passive_force", state + [("qdot", qd)], [("passive", passive_force(mech, qp, rho, qd))])]
               if has_passive(mech) else [])
    common = (spec("coriolis", state + [("qdot", qd)], [("C", row_major(C))]),
              spec("potential", state, [("V", t_model(free.V))], datum="at z = 0"),
              ([spec("outputs", state, [("out", poses)])] if mech.outputs else []) + springs
              + actuation_kernels(mech, rho, qp, state))     # B(q), L: only with [[actuator]] tables
    if der.sig.kind == "closed":
        specs, model_angles = _closed_kernels(der, revolute, qp, cs, qd, tau, theta, t_model, common,
                                              [row_major(D), Cqd, g0, qdd, pivots, det],
                                              ca.vertcat(row_major(D), Cqd, g, det, row_major(C), t_model(free.V),
                                                         poses))
    else:
        model_angles = True
        dynamics = spec("dynamics", state + [("qdot", qd), ("tau", tau)],
                        [("qddot", qdd), ("det", det), ("pivots", pivots)])
        if free.theta:      # run-time inertia: the plant's kernel only (as kernels_planar's)
            specs = [with_theta(dynamics, theta)]
        else:
            units = [(ca.cos(qp[i]), ca.sin(qp[i])) if revolute[i] else (ca.SX(0), ca.SX(0))
                     for i in range(n_full)]
            t_step = translator(trig=False)
            phi_step = t_step.matrix(free.phi)
            step = Loops(_matrix(t_step, free.phi_q)[:, passive])
            coriolis, potential, outputs = common
            specs = [
                spec("pose", [("qp", qp)], [("cs", ca.vertcat(*[x for pair in units for x in pair]))], and_det=""),
                spec("newton_step", [("qp", qp)],
                     [("phi", phi_step), ("dx", step.solve(-phi_step)), ("det", sign * step.det)]),
                spec("model", state + [("qdot", qd)],
                     [("D", row_major(D)), ("Cqdot", Cqd), ("g", g), ("det", det)]),
                coriolis,
                spec("gravity", state, [("g", g0), ("det", det)]),
                potential, dynamics, *outputs]
            if free.dropped is not None:        # the loops' dropped rows, checked after the solve (DROPPED_ROW)
                specs.append(spec("dropped", [("qp", qp)], [("drop", t_step.matrix(free.dropped))]))
    if free.theta:      # run-time inertia: the regressor, differentiated in theta (kernel_registry)
        specs.append(regressor_kernel(mech, state, qd, D, Cqd, g, theta))
    return Registry(mech.name, n, n_full, len(mech.loops), build(prefix, specs), poses.numel(),
                    model_angles=model_angles, n_theta=theta.numel(), n_actuators=len(mech.actuators))


def _closed_kernels(der: Derivation, revolute, qp, cs, qd, tau, theta, t_model: Translator, common: tuple,
                    model: list, model_outputs: ca.SX) -> tuple[list[KernelSpec], bool]:
    """The closed path's kernels (as kernels_planar's for a planar closed σ): sigma, residual, `common`
    (coriolis, potential, outputs), then σ fused with the model; with run-time inertia (free.theta)
    sigma_dynamics_theta only. And whether a model kernel reads an angle."""
    (kin, free), mech, sig = der.spatial, der.mech, der.sig
    names = list(mech.coordinates)
    n_full = len(names)
    passive = [names.index(c) for c in mech.passive]
    cl = closed_sigma(sig, list(kin.q), revolute, kin.params, (sig.rule[0],) if sig.rule is not None else ())
    zero = (ca.SX(0), ca.SX(0))
    cs_units = ca.vertcat(*[x for i in range(n_full) for x in (cl.units[i] if revolute[i] else zero)])
    # joint coordinates: each dependent joint's own (cos, sin) is its coordinate's
    rc = ca.vertcat(*[x for i in range(n_full) for x in (cl.units[i] if revolute[i] and i in passive else zero)])
    model_angles = any(ca.depends_on(model_outputs, qp[i]) for i in passive if revolute[i])
    into = ca.vertcat(*cl.qp_full) if model_angles else cl.qp_out
    D, Cqd, g, qdd, pivots, det = ca.substitute(model, [qp, cs], [into, cs_units])
    # The assembly rule (spatial_closed: the platform and the sphere centres' normal on the reference's
    # vertical side), in σ's terms; without one, det psi_q''s sign at the reference
    side = sig.rule[1] * cl.extra[0] if sig.rule is not None else sig.det_sign * det
    if free.theta:
        return fused_kernels(cl, rc, det, side, qd, tau, (D, Cqd, g, qdd, pivots), theta), model_angles
    Jp = _matrix(t_model, free.phi_q)[:, passive]
    coriolis, potential, outputs = common
    specs = [sigma_kernel(cl, cs_units, rc, det, side, SPHERE_CLOSURE),
             spec("residual", [("qp", qp), ("cs", cs)], [("phi", t_model.matrix(free.phi)), ("J", row_major(Jp))]),
             coriolis, potential, *outputs]
    return specs + fused_kernels(cl, rc, det, side, qd, tau, (D, Cqd, g, qdd, pivots)), model_angles


def _blocks(free, passive: list[int]):
    """(legs, platform) as columns of φ_p for LegPlatformSolve, or None (then QR) unless each leg's columns
    are structurally zero outside its loop's three rows."""
    found = platform_legs(free)
    if found is None:
        return None
    legs, slides = found
    col = {j: k for k, j in enumerate(passive)}
    for i, pair in enumerate(legs):
        for j in pair:
            if any(free.phi_q[r, j] != 0 for r in range(free.phi_q.rows) if r // 3 != i):
                return None
    return [tuple(col[j] for j in pair) for pair in legs], tuple(col[j] for j in slides)
