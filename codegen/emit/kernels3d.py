"""kernels3d.py - the kernels of a spatial mechanism: the Newton path's registry, with ρ and ρ̇ solved numerically.

The same kernels, with the same inputs and outputs, as a planar mechanism whose σ is a
Newton solve (kernels.register), so the same templates emit its C. What differs is the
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
from codegen.derive.kinematics3d import output_exprs
from codegen.derive.spatial_sigma import det_psi_sign, permutation_sign
from codegen.emit.linalg import HouseholderQR, sparse_order, spd_solve
from codegen.emit.to_casadi import Translator


def _matrix(t: Translator, M: sp.Matrix) -> ca.SX:
    """M (SymPy, any shape) as an SX matrix of the same shape."""
    if M.rows == 0 or M.cols == 0:
        return ca.SX(M.rows, M.cols)
    return ca.reshape(t.matrix(list(M)), M.cols, M.rows).T


def _row_major(m: ca.SX) -> ca.SX:
    return ca.reshape(m.T, m.numel(), 1)


def register_spatial(der: Derivation):
    """The registry of a spatial derivation: pose, residual, model, coriolis, gravity, potential, dynamics, outputs."""
    from codegen.emit.kernels import Kernel, Registry     # kernels imports this module at its top

    free, kin, mech = der.free, der.kin, der.mech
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

    def translator(trig: bool) -> Translator:
        pairs = {s: (cs[2 * i], cs[2 * i + 1]) for i, s in enumerate(kin.q) if revolute[i]} if trig else None
        return Translator({s: qp[i] for i, s in enumerate(kin.q)}, kin.params, defs, pairs)

    sign = det_psi_sign(mech)

    # the order of φ_p's rows and columns that keeps the QR sparse (linalg.sparse_order), and its sign
    pattern = [[free.phi_q[r, c] != 0 for c in passive] for r in range(free.phi_q.rows)]
    row_order, col_order = sparse_order(pattern)
    order_sign = permutation_sign(row_order) * permutation_sign(col_order)
    place = [col_order.index(k) for k in range(len(passive))]     # unknown k is entry place[k] of the solve

    class Loops:
        """φ_p factored once, in the sparse order: solves φ_p X = B and det ψ_q'."""

        def __init__(self, Jp: ca.SX) -> None:
            self.qr = HouseholderQR(Jp[row_order, col_order])
            self.det = sign * order_sign * self.qr.det

        def solve(self, B: ca.SX) -> ca.SX:
            return self.qr.solve(B[row_order, :])[place, :]

    def reduced(t: Translator):
        """ρ, q̇' = ρ q̇, ρ̇, det ψ_q', and the reduced D, C q̇ (vector forms), g, C (matrix forms); binds q̇' in t."""
        Jq = _matrix(t, free.phi_q)
        loops = Loops(Jq[:, passive])
        rho_p = loops.solve(-Jq[:, indep])
        rho = ca.SX(n_full, n)
        for r, i in enumerate(indep):
            rho[i, r] = 1
        for r, i in enumerate(passive):
            rho[i, :] = rho_p[r, :]
        qdp = ca.mtimes(rho, qd)
        for i, s in enumerate(kin.qdot):
            t.memo[s] = qdp[i]
        # q̈'-free accelerations of the passive coordinates: φ_p (ρ̇ q̇)_p = −φ̇_q' q̇' (the loop points' biases)
        acc_p = loops.solve(-t.matrix(free.loop_bias))
        acc = [ca.SX(0)] * n_full
        for r, i in enumerate(passive):
            acc[i] = acc_p[r]
        # C q̇ = ρᵀ (h + D' ρ̇ q̇) with h = C' q̇' as velocity products per body: J_vᵀ m J̇_v q̇' + J_ωᵀ (I J̇_ω q̇' + ω × I ω)
        h = [ca.SX(0)] * n_full
        for body in free.bodies:
            m_ = t(body.mass)
            f = m_ * t.matrix(list(body.bias_v))
            for k, col in body.Jv.items():
                h[k] += ca.dot(t.matrix(list(col)), f)
            if body.Iw is None:
                continue
            Iw = _matrix(t, body.Iw)
            w = t.matrix(list(body.omega))
            tq = ca.mtimes(Iw, t.matrix(list(body.bias_w))) + ca.cross(w, ca.mtimes(Iw, w))
            for k, col in body.Jw.items():
                h[k] += ca.dot(t.matrix(list(col)), tq)
        Dp = _matrix(t, free.D)
        D = ca.mtimes([rho.T, Dp, rho])
        Cqd = ca.mtimes(rho.T, ca.vertcat(*h) + ca.mtimes(Dp, ca.vertcat(*acc)))
        g = ca.mtimes(rho.T, _matrix(t, free.g))
        Jq_dot = _matrix(t, free.phi_q_dot)
        Cp = _matrix(t, free.C)
        rho_dot_p = loops.solve(-ca.mtimes(Jq_dot, rho))
        rho_dot = ca.SX(n_full, n)
        for r, i in enumerate(passive):
            rho_dot[i, :] = rho_dot_p[r, :]
        C = ca.mtimes([rho.T, Cp, rho]) + ca.mtimes([rho.T, Dp, rho_dot])
        return D, C, Cqd, g, loops.det

    t_model = translator(trig=True)
    D, C, Cqd, g, det = reduced(t_model)
    qdd, pivots = spd_solve(D, tau - Cqd - g)
    units = [(ca.cos(qp[i]), ca.sin(qp[i])) if revolute[i] else (ca.SX(0), ca.SX(0)) for i in range(n_full)]
    pose_det = ca.substitute(det, cs, ca.vertcat(*[x for pair in units for x in pair]))
    t_step = translator(trig=False)
    Jq_step = _matrix(t_step, free.phi_q)
    phi_step = t_step.matrix(free.phi)
    step_loops = Loops(Jq_step[:, passive])
    specs = [
        ("pose", "(cos, sin) of every angle of q' (zero for a prismatic coordinate) and det psi_q' at q'",
         [("qp", qp)], [("cs", ca.vertcat(*[x for pair in units for x in pair])), ("det", pose_det)]),
        ("newton_step", "phi(q'), the Newton step dx solving phi_p dx = -phi, and det psi_q'",
         [("qp", qp)], [("phi", phi_step), ("dx", step_loops.solve(-phi_step)), ("det", step_loops.det)]),
        ("model", "D (row-major), C(q, qdot) qdot, g and det psi_q' at q'",
         [("qp", qp), ("cs", cs), ("qdot", qd)], [("D", _row_major(D)), ("Cqdot", Cqd), ("g", g), ("det", det)]),
        ("coriolis", "C(q, qdot) (row-major), with Ddot - 2C skew",
         [("qp", qp), ("cs", cs), ("qdot", qd)], [("C", _row_major(C))]),
        ("gravity", "g(q) and det psi_q' at q'",
         [("qp", qp), ("cs", cs)], [("g", ca.substitute(g, qd, ca.DM.zeros(n))), ("det", det)]),
        ("potential", "V(q'), J, zero at z = 0",
         [("qp", qp), ("cs", cs)], [("V", t_model(free.V))]),
        ("dynamics", "qddot solving D qddot = tau - C qdot - g, det psi_q', and the LDL^T pivots over D's diagonal",
         [("qp", qp), ("cs", cs), ("qdot", qd), ("tau", tau)], [("qddot", qdd), ("det", det), ("pivots", pivots)]),
    ]
    poses = t_model.matrix(output_exprs(kin)) if mech.outputs else ca.SX(0, 1)
    if mech.outputs:
        specs.append(("outputs", "the world positions of the outputs' points and links (m) and each link's rotation "
                      "matrix (row-major), in the order of the output columns",
                      [("qp", qp), ("cs", cs)], [("out", poses)]))
    kernels = []
    for name, doc, ins, outs in specs:
        fn = ca.Function(prefix + name, [x for _, x in ins], [y for _, y in outs],
                         [a for a, _ in ins], [b for b, _ in outs], {"cse": True})
        if fn.has_free():
            raise AssertionError(f"kernel {name}: free variables {fn.get_free()}")
        kernels.append(Kernel(name, doc, fn, tuple((a, x.numel()) for a, x in ins),
                              tuple((b, y.numel()) for b, y in outs)))
    return Registry(mech.name, n, n_full, len(mech.loops), tuple(kernels), poses.numel(), True)
