"""kinematics_spatial.py - spatial chains to world rotations, origins, points, velocities and loop residuals (SymPy)."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from codegen.derive.kinematics_planar import coupling_residuals, param
from codegen.derive.symbols import internal_name, symbol
from codegen.spec.mechanism import PointRef
from codegen.spec.mechanism_spatial import IDENTITY, SpatialJoint, SpatialLoop, SpatialMechanism

AXES = ("x", "y", "z")
ENTRIES = tuple(f"{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
# The orientation part of a frame loop's residual: with E = (R_a O)ᵀ R_b (identity when closed),
# the 3 entries ½ (E32 − E23, E13 − E31, E21 − E12), the axis-angle vector's sin(angle) axis. Locally
# independent (its derivative at E = 1 is the identity in the relative angular velocity), it also
# vanishes at a half turn: a solver must stay on the branch near the closed configuration.
ORIENTATION_RESIDUAL = "vee(skew((R_a O)^T R_b)) = (E32-E23, E13-E31, E21-E12)/2"


@dataclass(frozen=True)
class Screw:
    """The motion of one coordinate q'_k in the world frame: a unit `direction` (a revolute turns about
    the line through `point`, a prismatic joint slides along it), as expressions in q'."""

    index: int
    revolute: bool
    direction: sp.Matrix      # 3 x 1
    point: sp.Matrix          # 3 x 1, a point of the axis (the joint's world position)
    # the coordinates whose motion moves this axis and its point (the parent's chain, and for a
    # universal joint's second axis the first one too), in q' order
    carrier: tuple[int, ...] = ()


@dataclass(frozen=True)
class Frame3:
    """A link's world rotation R (columns: its axes), its origin (m), its angular velocity ω (rad/s,
    world frame: ω̂ = Ṙ Rᵀ), and the coordinates that move it (its chain from the base), in q' order."""

    rotation: sp.Matrix
    origin: sp.Matrix
    omega: sp.Matrix
    chain: tuple[int, ...]


@dataclass(frozen=True)
class Kinematics3D:
    """The free system of a spatial mechanism: q', q̇', every link's frame, every coordinate's screw.

    Every non-zero number of the file is a real symbol (params holds the values), so one derivation
    serves any values with the same zero pattern; an identity orientation is left out of the products.

    Each link's world rotation and origin are intermediate symbols `R:<link>:11`..`33`, `o:<link>:x`..`z`,
    defined in `defs` (in order; each in terms of q', parameters and its parent's symbols): the product
    along a chain is formed once per link, and every expression here stays a few operations deep (fully
    substituted, Stewart's ∂φ/∂q' is a 500,000-operation tree). An intermediate symbol does not know it
    depends on q': differentiate only expand(expr), or better use the geometric forms. Velocities are
    geometric, not differentiated: the column of ∂p/∂q'_k is d_k × (p − c_k) for a revolute (d_k its
    world axis, c_k a point of it) and d_k for a prismatic coordinate, and ω is the sum of the revolute
    axes times their rates along the chain.
    """

    mechanism: SpatialMechanism
    q: sp.Matrix
    qdot: sp.Matrix
    frames: dict[str, Frame3]
    screws: tuple[Screw, ...]
    params: dict[sp.Symbol, float]
    locals: dict[tuple[str, str], sp.Matrix]
    loop_rotations: tuple[sp.Matrix | None, ...]
    defs: tuple[tuple[sp.Symbol, sp.Expr], ...] = ()

    def expand(self, expr):
        """expr with every intermediate symbol replaced by its definition: in q' and parameters only."""
        full: dict[sp.Symbol, sp.Expr] = {}
        for sym, e in self.defs:
            full[sym] = e.xreplace(full)
        return expr.xreplace(full)

    def point(self, ref: PointRef) -> sp.Matrix:
        """The world position of a link point, m."""
        f = self.frames[ref.link]
        return f.origin + f.rotation * self.locals[(ref.link, ref.point)]

    def point_jacobian(self, ref: PointRef) -> sp.Matrix:
        """∂p/∂q' (3 x n'): the point's velocity is this times q̇'."""
        p = self.point(ref)
        J = sp.zeros(3, len(self.q))
        for k in self.frames[ref.link].chain:
            s = self.screws[k]
            J[:, k] = cross(s.direction, p - s.point) if s.revolute else s.direction
        return J

    def angular_jacobian(self, link: str) -> sp.Matrix:
        """∂ω/∂q̇' (3 x n'), ω the link's world angular velocity."""
        J = sp.zeros(3, len(self.q))
        for k in self.frames[link].chain:
            if self.screws[k].revolute:
                J[:, k] = self.screws[k].direction
        return J

    def point_velocity(self, ref: PointRef) -> sp.Matrix:
        return self.point_jacobian(ref) * self.qdot

    def residual(self) -> sp.Matrix:
        """φ(q'): per loop, p_a − p_b (m; its kept rows in its frame: SpatialLoop.rows), and for a frame loop then
        ORIENTATION_RESIDUAL (3 entries); then per `[[coupling]]` joint − ref − P(of − of_ref) (rad or m)."""
        rows: list[sp.Expr] = []
        for lp, E in zip(self.mechanism.loops, self._loop_errors()):
            rows += list(self._kept(lp, self.point(lp.a) - self.point(lp.b)))
            if E is not None:
                rows += list(vee_skew(E))
        return sp.Matrix(rows + self._coupling_rows())

    def _coupling_rows(self) -> list[sp.Expr]:
        names = self.mechanism.coordinates
        return coupling_residuals(self.params, self.mechanism.couplings, lambda c: self.q[names.index(c)])

    def residual_rows(self) -> tuple[str, ...]:
        """What each row of residual() is: `<a>-<b>:x` ... and `<a>~<b>:rx` ... for the orientation part."""
        out: list[str] = []
        for lp in self.mechanism.loops:
            name = f"{lp.a.link}.{lp.a.point}-{lp.b.link}.{lp.b.point}"
            out += [f"{name}:{a}" for a in lp.rows] if lp.kind == "point" else [f"{name}:{a}" for a in AXES]
            if lp.kind == "frame":
                out += [f"{lp.a.link}~{lp.b.link}:r{a}" for a in AXES]
        return tuple(out) + tuple(f"coupling:{c.name}" for c in self.mechanism.couplings)

    def residual_jacobian(self) -> sp.Matrix:
        """∂φ/∂q' (rows as residual()): point rows J_a − J_b; orientation rows ½ (tr E 1 − E) (R_a O)ᵀ (J_ωb − J_ωa),
        from Ė = ŵ E with w = (R_a O)ᵀ (ω_b − ω_a) and vee(ŵE + Eᵀŵ) = (tr E 1 − E) w."""
        blocks = []
        for lp, E, O in zip(self.mechanism.loops, self._loop_errors(), self.loop_rotations):
            blocks.append(self._kept(lp, self.point_jacobian(lp.a) - self.point_jacobian(lp.b)))
            if E is not None:
                RaO = self.frames[lp.a.link].rotation * O
                Jw = self.angular_jacobian(lp.b.link) - self.angular_jacobian(lp.a.link)
                blocks.append((E.trace() * sp.eye(3) - E) * (RaO.T * Jw) / 2)
        for row in self._coupling_rows():
            blocks.append(sp.Matrix([[row.diff(x) for x in self.q]]))
        return sp.Matrix.vstack(*blocks) if blocks else sp.zeros(0, len(self.q))

    def _kept(self, lp: SpatialLoop, M: sp.Matrix) -> sp.Matrix:
        """A point loop's 3 world rows M in its frame's axes (R_frame^T M), its kept rows only (SpatialLoop.rows);
        at a closed configuration the Jacobian rows are exactly the kept rows' (dynamics_spatial says why)."""
        if not lp.reduced:
            return M
        R = sp.eye(3) if lp.frame == "base" else self.frames[lp.frame].rotation
        return (R.T * M).extract([AXES.index(a) for a in lp.rows], list(range(M.cols)))

    def _loop_errors(self) -> list[sp.Matrix | None]:
        out: list[sp.Matrix | None] = []
        for lp, O in zip(self.mechanism.loops, self.loop_rotations):
            if O is None:
                out.append(None)
            else:
                out.append((self.frames[lp.a.link].rotation * O).T * self.frames[lp.b.link].rotation)
        return out


def cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def vee_skew(E: sp.Matrix) -> sp.Matrix:
    """½ vee(E − Eᵀ) = ½ (E32 − E23, E13 − E31, E21 − E12)."""
    return sp.Matrix([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]]) / 2


def rodrigues(k: sp.Matrix, q: sp.Expr) -> sp.Matrix:
    """The rotation by q about the unit axis k: cos q 1 + sin q k̂ + (1 − cos q) k kᵀ (|k| = 1 used)."""
    c, s = sp.cos(q), sp.sin(q)
    K = sp.Matrix([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return c * sp.eye(3) + s * K + (1 - c) * (k * k.T)


def _vector(params: dict[sp.Symbol, float], value, *name: str) -> sp.Matrix:
    return sp.Matrix([param(params, internal_name(*name, a), v) for a, v in zip(AXES, value)])


def _matrix(params: dict[sp.Symbol, float], value, *name: str) -> sp.Matrix | None:
    """A rotation as symbols, or None for an exact identity (left out of the products)."""
    if tuple(map(tuple, value)) == IDENTITY:
        return None
    flat = [v for row in value for v in row]
    return sp.Matrix(3, 3, [param(params, internal_name(*name, e), v) for e, v in zip(ENTRIES, flat)])


def kinematics3d(mech: SpatialMechanism) -> Kinematics3D:
    """Walk every chain from the base by the format's rule: child = parent T(position) M(q) O T(−child_position)."""
    q = sp.Matrix([sp.Symbol(c, real=True) for c in mech.coordinates])
    qdot = sp.Matrix([symbol("dot", c) for c in mech.coordinates])
    index = {c: i for i, c in enumerate(mech.coordinates)}
    params: dict[sp.Symbol, float] = {}
    local = {(link.name, p): _vector(params, link.point(p), "pt", link.name, p)
             for link in mech.links for p in link.point_names}
    frames: dict[str, Frame3] = {}
    screws: dict[int, Screw] = {}
    defs: list[tuple[sp.Symbol, sp.Expr]] = []
    base = Frame3(sp.eye(3), sp.zeros(3, 1), sp.zeros(3, 1), ())

    def frame(link: str) -> Frame3:
        if link in frames:
            return frames[link]
        j = mech.joint_of(link)
        parent = base if j.parent == "base" else frame(j.parent)
        frames[link] = _child(j, parent, params, q, qdot, index, screws, parent is base, defs)
        return frames[link]

    for link in mech.links:
        frame(link.name)
    loop_rot = tuple(None if lp.kind != "frame" else
                     (_matrix(params, lp.orientation, "looprot", str(i)) or sp.eye(3))
                     for i, lp in enumerate(mech.loops))
    return Kinematics3D(mech, q, qdot, frames, tuple(screws[i] for i in range(len(q))), params, local, loop_rot,
                        tuple(defs))


def _child(j: SpatialJoint, parent: Frame3, params, q, qdot, index, screws: dict[int, Screw],
           at_base: bool, defs: list[tuple[sp.Symbol, sp.Expr]]) -> Frame3:
    """One joint's child frame from its parent's: R = R_p M O, origin = o_p + R_p (position [+ a q]) − R c."""
    Rp = parent.rotation
    rot = (lambda v: v) if at_base else (lambda v: Rp * v)      # R_p v, skipping a product by the identity
    pos = _vector(params, j.position, "pos", j.name)
    at = parent.origin + rot(pos)
    names = j.coordinates
    if j.kind in ("universal", "spherical"):
        # Rot(a1, q1) Rot(a2, q2) [Rot(a3, q3)]: axis k (given at q = 0) turned by the rotations before it
        M, dirs = None, []
        for k, (c, axis) in enumerate(zip(names, j.axes)):
            a = _vector(params, axis, "axis", j.name, str(k + 1))
            dirs.append(rot(a if M is None else M * a))
            Rk = rodrigues(a, q[index[c]])
            M = Rk if M is None else M * Rk
    else:
        a = _vector(params, j.axes[0], "axis", j.name)
        M = rodrigues(a, q[index[names[0]]]) if j.kind == "revolute" else None
        dirs = [rot(a)]
        if j.kind == "prismatic":
            at = at + dirs[0] * q[index[names[0]]]
    O = _matrix(params, j.orientation, "rot", j.name)
    local = M if O is None else (O if M is None else M * O)
    R = Rp if local is None else _define(defs, local if at_base else Rp * local, "R", j.link, ENTRIES)
    cpos = _vector(params, j.child_position, "cpos", j.name)
    origin = _define(defs, at - R * cpos if any(x != 0 for x in cpos) else at, "o", j.link, AXES)
    omega = parent.omega
    carrier = parent.chain
    for name, d in zip(names, dirs):
        k = index[name]
        screws[k] = Screw(k, j.kind != "prismatic", d, at, carrier)
        carrier = tuple(sorted(carrier + (k,)))
        if j.kind != "prismatic":
            omega = omega + d * qdot[k]
    chain = tuple(sorted(parent.chain + tuple(index[n] for n in names)))
    return Frame3(sp.Matrix(R), origin, omega, chain)


def _define(defs: list[tuple[sp.Symbol, sp.Expr]], value: sp.Matrix, kind: str, link: str,
            names: tuple[str, ...]) -> sp.Matrix:
    """value as a matrix of intermediate symbols kind:link:name (an exact 0 stays 0), defined in defs."""
    out = []
    for name, e in zip(names, value):
        if e == 0:
            out.append(sp.Integer(0))
        else:
            sym = symbol(kind, link, name)
            defs.append((sym, e))
            out.append(sym)
    return sp.Matrix(value.shape[0], value.shape[1], out)


def output_exprs(kin: Kinematics3D) -> list[sp.Expr]:
    """The world poses of the mechanism's `outputs`, flat in their column order (codegen.spec.poses):
    a point's (x, y, z), m; a link's origin, then its rotation R11 .. R33, row-major."""
    out: list[sp.Expr] = []
    for o in kin.mechanism.outputs:
        f = kin.frames[o.link]
        out += list(f.origin if o.point is None else kin.point(PointRef(o.link, o.point)))
        if o.point is None:
            out += [f.rotation[i, j] for i in range(3) for j in range(3)]
    return out
