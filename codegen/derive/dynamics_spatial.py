"""dynamics_spatial.py - the free spatial system's D', C', g', V and loop Jacobians φ_q', φ̇_q', in Jacobian forms (SymPy).

Nothing here differentiates an expression. Every velocity is geometric: the column of
∂x/∂q'_k for a point x is d_k × (x − c_k) for a revolute coordinate (d_k its world
axis, c_k a point of it) and d_k for a prismatic one, and its time derivative follows
from the axis turning with its carrier (ḋ_k = ω_carrier × d_k) and the points moving.
With ω and J_ω a link's angular velocity and its Jacobian, J_v its centre of mass's and
I_w = R I Rᵀ its inertia in world axes,

    D' = Σ m J_vᵀJ_v + J_ωᵀ I_w J_ω (+ each motor's rotor inertia on its coordinate),
    C' = Σ m J_vᵀJ̇_v + J_ωᵀ I_w J̇_ω + J_ωᵀ [ω]× I_w J_ω,      so that Ḋ' − 2C' is skew,
    g' = −Σ m J_vᵀ g,   V = −Σ m gᵀ p_com.

Each Jacobian column, axis, point and inertia is an intermediate symbol defined once, so
every entry stays a short sum of products however many coordinates the system has: the
form that keeps a 21-coordinate Stewart platform to seconds, where expanding Christoffel
symbols of the substituted D' would not finish.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import sympy as sp

from codegen.derive.dynamics_planar import RUNTIME_COM, inertial_theta, theta_symbols
from codegen.derive.kinematics_planar import coupling_residuals, param
from codegen.derive.kinematics_spatial import AXES, Kinematics3D, cross
from codegen.derive.symbols import internal_name, symbol
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import PointRef

Defs = tuple[tuple[sp.Symbol, sp.Expr], ...]
# theta's six inertia entries per link (dynamics.inertial_theta: xx, yy, zz, xy, xz, yz)
INERTIA_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@dataclass(frozen=True)
class FreeDynamics3D:
    """D'(q') q̈' + C'(q', q̇') q̇' + g'(q') = τ' and the loops' Jacobians, spatial (SI units).

    `defs` are intermediate symbols in q' (and parameters) only, in order, starting with
    the kinematics' own; `rate_defs` also use the free velocities q̇' (kin.qdot), and come
    after them. D', g', V, φ and φ_q' use `defs` only; C' and φ̇_q' use both.
    """

    kin: Kinematics3D
    defs: Defs
    rate_defs: Defs
    D: sp.Matrix          # n' x n', kg m² (and kg, kg m for prismatic entries)
    C: sp.Matrix          # n' x n', linear in q̇'
    g: sp.Matrix          # n' x 1, N m or N
    V: sp.Expr            # J, zero at z = 0 with gravity along -z
    phi: sp.Matrix        # m x 1, m: per loop p_a − p_b (its kept rows in the loop's frame: SpatialLoop.rows)
    phi_q: sp.Matrix      # m x n'
    phi_q_dot: sp.Matrix  # m x n', d/dt φ_q'
    # the same products as vectors, formed without the matrices: C'(q', q̇') q̇' (n' x 1) and φ̇_q' q̇' (m x 1),
    # each body's bias acceleration once (J̇ q̇' = Σ_k J̇_k q̇'_k) rather than n'² entries times q̇'
    Cqd: sp.Matrix | None = None
    phi_bias: sp.Matrix | None = None
    theta: tuple[sp.Symbol, ...] = ()   # run-time inertia: as FreeDynamics.theta (dynamics.inertial_theta)
    # the loops' dropped rows (SpatialLoop.dropped), in loop order, m: zero on the motion, checked after σ's solve
    dropped: sp.Matrix | None = None


class _Builder:
    """Collects the intermediate symbols: each vector once, exact zeros kept as 0."""

    def __init__(self, kin: Kinematics3D) -> None:
        self.kin = kin
        self.defs: list[tuple[sp.Symbol, sp.Expr]] = list(kin.defs)
        self.rate_defs: list[tuple[sp.Symbol, sp.Expr]] = []
        self.memo: dict[tuple, sp.Matrix] = {}
        self.taken = set(kin.params) | {sym for sym, _ in kin.defs}

    def define(self, key: tuple, value: sp.Matrix, rates: bool = False) -> sp.Matrix:
        hit = self.memo.get(key)
        if hit is not None:
            return hit
        out = []
        for i, e in enumerate(value):
            if e == 0 or e.is_Symbol:
                out.append(e)
                continue
            sym = symbol(*key, AXES[i] if value.shape == (3, 1) else str(i))
            if sym in self.taken:       # a clash would make a definition refer to itself or to a parameter
                raise AssertionError(f"dynamics3d: intermediate symbol {sym} is already taken")
            self.taken.add(sym)
            (self.rate_defs if rates else self.defs).append((sym, e))
            out.append(sym)
        m = sp.Matrix(value.shape[0], value.shape[1], out)
        self.memo[key] = m
        return m

    # --- positions and Jacobians (q' only) ---

    def axis(self, k: int) -> sp.Matrix:
        return self.define(("ax", str(k)), self.kin.screws[k].direction)

    def axis_point(self, k: int) -> sp.Matrix:
        return self.define(("ap", str(k)), self.kin.screws[k].point)

    def point(self, ref: PointRef) -> sp.Matrix:
        return self.define(("wp", ref.link, ref.point), self.kin.point(ref))

    def column(self, k: int, x: sp.Matrix, key: tuple) -> sp.Matrix:
        """∂x/∂q'_k for a point x carried by coordinate k."""
        s = self.kin.screws[k]
        if not s.revolute:
            return self.axis(k)
        return self.define(("J", *key, str(k)), cross(self.axis(k), x - self.axis_point(k)))

    def jacobian(self, ref: PointRef) -> list[tuple[int, sp.Matrix]]:
        x = self.point(ref)
        return [(k, self.column(k, x, (ref.link, ref.point))) for k in self.kin.frames[ref.link].chain]

    # --- velocities and their rates (q' and q̇') ---

    def omega(self, chain: tuple[int, ...], key: tuple) -> sp.Matrix:
        qd = self.kin.qdot
        w = sp.zeros(3, 1)
        for k in chain:
            if self.kin.screws[k].revolute:
                w += self.axis(k) * qd[k]
        return self.define(("w", *key), w, rates=True)

    def velocity(self, chain: tuple[int, ...], x: sp.Matrix, key: tuple) -> sp.Matrix:
        """The velocity of the point x rigidly carried by the coordinates `chain`."""
        qd = self.kin.qdot
        v = sp.zeros(3, 1)
        for k in chain:
            v += self.column(k, x, key) * qd[k]
        return self.define(("v", *key), v, rates=True)

    def axis_rate(self, k: int) -> sp.Matrix:
        """ḋ_k = ω_carrier × d_k."""
        carrier = self.kin.screws[k].carrier
        w = self.omega(carrier, ("carrier", str(k)))
        return self.define(("dax", str(k)), cross(w, self.axis(k)), rates=True)

    def column_rate(self, k: int, x: sp.Matrix, xdot: sp.Matrix, key: tuple) -> sp.Matrix:
        s = self.kin.screws[k]
        if not s.revolute:
            return self.axis_rate(k)
        c = self.axis_point(k)
        cdot = self.velocity(s.carrier, c, ("ap", str(k)))
        value = cross(self.axis_rate(k), x - c) + cross(self.axis(k), xdot - cdot)
        return self.define(("Jd", *key, str(k)), value, rates=True)

    def jacobian_rate(self, ref: PointRef) -> list[tuple[int, sp.Matrix]]:
        x = self.point(ref)
        chain = self.kin.frames[ref.link].chain
        xdot = self.velocity(chain, x, (ref.link, ref.point))
        return [(k, self.column_rate(k, x, xdot, (ref.link, ref.point))) for k in chain]


def _dot(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def free_dynamics3d(kin: Kinematics3D, runtime_inertia: bool = False) -> FreeDynamics3D:
    """D', C', g', V, φ, φ_q' and φ̇_q' of a spatial mechanism (see the module docstring).

    `runtime_inertia`: every link's mass, com and inertia and every motor inertia is a symbol
    of FreeDynamics3D.theta, none folded (dynamics.free_dynamics says the same for planar ones).
    """
    mech, q = kin.mechanism, kin.q
    n = len(q)
    p = kin.params
    if any(lp.kind != "point" for lp in mech.loops):
        raise SpecError(f"{mech.source}: a frame-coincidence loop: ccgen derives the dynamics of spatial "
                        "mechanisms closed by point loops (cut spherical joints) only, so far")
    b = _Builder(kin)
    gvec = sp.Matrix([param(p, internal_name("g", a), v) for a, v in zip(AXES, mech.gravity)])
    D = sp.zeros(n, n)
    C = sp.zeros(n, n)
    Cqd = sp.zeros(n, 1)
    qd = kin.qdot
    g = sp.zeros(n, 1)
    V = sp.Integer(0)
    theta = theta_symbols(mech) if runtime_inertia else ()
    per = inertial_theta(mech)[1]
    if runtime_inertia:
        local = dict(kin.locals)
        for li, link in enumerate(mech.links):
            local[(link.name, RUNTIME_COM)] = sp.Matrix(theta[per * li + 1:per * li + 4])
        kin = dataclasses.replace(kin, locals=local)
        b.kin = kin
        b.taken |= set(theta)
    for li, link in enumerate(mech.links):
        if link.mass == 0.0 and not runtime_inertia:
            continue
        m = theta[per * li] if runtime_inertia else param(p, internal_name("m", link.name), link.mass)
        com = PointRef(link.name, RUNTIME_COM if runtime_inertia else "com")
        Jv = b.jacobian(com)
        Jvd = dict(b.jacobian_rate(com))
        for i, ci in Jv:
            g[i] -= m * _dot(ci, gvec)
            for j, cj in Jv:
                if j >= i:
                    D[i, j] += m * _dot(ci, cj)
                C[i, j] += m * _dot(ci, Jvd[j])
        V -= m * _dot(gvec, b.point(com))
        bias = b.define(("acc", link.name), sum((Jvd[j] * qd[j] for j, _ in Jv), sp.zeros(3, 1)), rates=True)
        for i, ci in Jv:
            Cqd[i] += m * _dot(ci, bias)
        if all(x == 0.0 for row in link.inertia for x in row) and not runtime_inertia:
            continue
        frame = kin.frames[link.name]
        R = frame.rotation
        if runtime_inertia:
            Ic = sp.zeros(3, 3)
            for (r, c), x in zip(INERTIA_ENTRIES, theta[per * li + 4:per * li + 10]):
                Ic[r, c] = Ic[c, r] = x
        else:
            Ic = sp.Matrix(3, 3, [param(p, internal_name("I", link.name, f"{r}{c}"), link.inertia[r][c])
                                  for r in range(3) for c in range(3)])
        Iw = b.define(("Iw", link.name), R * Ic * R.T)
        revs = [k for k in frame.chain if kin.screws[k].revolute]
        w = b.omega(frame.chain, (link.name,))
        wIw = b.define(("wI", link.name), sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) * Iw,
                       rates=True)
        IJ = {k: b.define(("IJ", link.name, str(k)), Iw * b.axis(k)) for k in revs}
        for i in revs:
            di = b.axis(i)
            for j in revs:
                if j >= i:
                    D[i, j] += _dot(di, IJ[j])
                C[i, j] += _dot(di, Iw * b.axis_rate(j)) + _dot(di, wIw * b.axis(j))
        # Σ_j (Iw ḋ_j + [ω]× Iw d_j) q̇'_j = Iw α + ω × Iw ω, α = Σ_j ḋ_j q̇'_j (ω = Σ_j d_j q̇'_j)
        alpha = sum((b.axis_rate(j) * qd[j] for j in revs), sp.zeros(3, 1))
        h = b.define(("h", link.name), Iw * alpha + wIw * w, rates=True)
        for i in revs:
            Cqd[i] += _dot(b.axis(i), h)
    for i in range(n):
        for j in range(i):
            D[i, j] = D[j, i]
    for k, jt in enumerate(mech.joints):
        if jt.motor_inertia or runtime_inertia:
            c = mech.coordinates.index(jt.coordinates[0])
            D[c, c] += (theta[len(theta) - len(mech.joints) + k] if runtime_inertia else
                        param(p, internal_name("Im", jt.name), jt.motor_inertia))
    rows, jac, jac_dot, bias_rows, dropped = [], [], [], [], []
    for lp in mech.loops:
        gap = b.point(lp.a) - b.point(lp.b)
        J = sp.zeros(3, n)
        Jd = sp.zeros(3, n)
        for ref, sign in ((lp.a, 1), (lp.b, -1)):
            for k, col in b.jacobian(ref):
                J[:, k] += sign * col
            for k, col in b.jacobian_rate(ref):
                Jd[:, k] += sign * col
        if lp.reduced:
            # in the frame's axes, R^T gap; its kept rows' Jacobian R^T J is exact where the gap closes (the
            # term R^T [gap]x J_w(frame) vanishes there), and R^T Jd differentiates R^T J qdot = 0 along the motion
            # (where all three world rows hold, which the dropped rows' run-time check ensures)
            Rt = sp.eye(3) if lp.frame == "base" else kin.frames[lp.frame].rotation.T
            keep = [AXES.index(a) for a in lp.rows]
            gap, J, Jd = Rt * gap, Rt * J, Rt * Jd
            dropped += [gap[AXES.index(a)] for a in lp.dropped]
            gap, J, Jd = gap.extract(keep, [0]), J.extract(keep, list(range(n))), Jd.extract(keep, list(range(n)))
        rows += list(gap)
        jac.append(J)
        jac_dot.append(Jd)
        bias_rows += list(Jd * qd)
    # `[[coupling]]` rows, after the loops': y − y0 − P(x − x0), its row of φ_q' and of φ̇_q' (−P″ ẋ at x)
    for row in coupling_residuals(p, mech.couplings, lambda c: q[mech.coordinates.index(c)]):
        rows.append(row)
        J = sp.Matrix([[row.diff(q[k]) for k in range(n)]])
        Jd = sp.Matrix([[sum((J[0, k].diff(q[i]) * qd[i] for i in range(n)), sp.Integer(0)) for k in range(n)]])
        jac.append(J)
        jac_dot.append(Jd)
        bias_rows += list(Jd * qd)
    phi = sp.Matrix(rows)
    phi_q = sp.Matrix.vstack(*jac) if jac else sp.zeros(0, n)
    phi_q_dot = sp.Matrix.vstack(*jac_dot) if jac_dot else sp.zeros(0, n)
    return FreeDynamics3D(kin, tuple(b.defs), tuple(b.rate_defs), D, C, g, V, phi, phi_q, phi_q_dot, Cqd,
                          sp.Matrix(bias_rows), theta, sp.Matrix(dropped) if dropped else None)
