"""kinematics_planar.py - chains of links to orientations and point positions, symbolically (SymPy)."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import sympy as sp

from codegen.spec.mechanism import PlanarMechanism, PointRef
from codegen.spec.mechanism_common import Coupling
from codegen.derive.symbols import internal_name, lambdify, symbol


# A position as a sum of rotated vectors Σ R(θ) v: each term is (θ, v), θ an absolute angle (rad)
# and v a 2-vector (m) of parameters and prismatic travels. Velocities, Jacobian columns and
# their inner products are formed term by term from this (see jacobian_terms, dot_terms), so
# R(θa)ᵀR(θb) = R(θb − θa) does what simplifying sin² + cos² did, without simplifying anything.
Terms = tuple[tuple[sp.Expr, sp.Matrix], ...]


@dataclass(frozen=True)
class LinkPose:
    """A link's absolute angle (rad) and the position (m) of its frame's origin, its joint."""

    theta: sp.Expr
    origin: sp.Matrix
    rotation: sp.Matrix
    terms: Terms = ()       # origin as Σ R(θ) v


@dataclass(frozen=True)
class Kinematics:
    """The free system's coordinates q', velocities q̇' and the pose of every link in terms of q'."""

    mechanism: PlanarMechanism
    q: sp.Matrix        # q' (n' x 1)
    qdot: sp.Matrix     # q̇' (n' x 1)
    poses: dict[str, LinkPose]
    params: dict[sp.Symbol, float]   # every non-zero physical parameter is a symbol; these are their values
    locals: dict[tuple[str, str], sp.Matrix]   # (link, point) -> the point in the link frame
    # The joint coordinates in terms of q': q' itself, except with link angles (see kinematics())
    # where a dependent revolute joint's angle is its link's angle less its parent's.
    joint: sp.Matrix | None = None
    link_angles: bool = False

    def point(self, ref: PointRef) -> sp.Matrix:
        """The base-frame position of a link point, m."""
        pose = self.poses[ref.link]
        return pose.origin + pose.rotation * self.locals[(ref.link, ref.point)]

    def point_terms(self, ref: PointRef) -> Terms:
        """The base-frame position of a link point as Σ R(θ) v (see Terms), m."""
        pose = self.poses[ref.link]
        return add_terms(pose.terms, ((pose.theta, self.locals[(ref.link, ref.point)]),))


def param(params: dict[sp.Symbol, float], name: str, value: float) -> sp.Expr:
    """A real parameter symbol called `name`, recorded with its value; an exact zero stays 0.

    Keeping every non-zero parameter symbolic lets tests compare the derivation
    with hand-written formulas; folding zeros keeps the expressions small.
    """
    if value == 0.0:
        return sp.Integer(0)
    sym = sp.Symbol(name, real=True)
    params[sym] = float(value)
    return sym


def add_terms(*groups: Terms) -> Terms:
    """The sum of term lists, terms of one angle merged, zero vectors dropped."""
    out: dict[sp.Expr, sp.Matrix] = {}
    for group in groups:
        for theta, v in group:
            out[theta] = out[theta] + v if theta in out else v
    return tuple((theta, v) for theta, v in out.items() if any(x != 0 for x in v))


def terms_value(terms: Terms) -> sp.Matrix:
    """Σ R(θ) v as one 2-vector."""
    return sum((rotation(theta) * v for theta, v in terms), sp.zeros(2, 1))


def jacobian_terms(terms: Terms, x: sp.Symbol) -> Terms:
    """∂/∂x of Σ R(θ) v, again as terms: R(θ)(∂θ/∂x · k×v + ∂v/∂x), k×v = (−v_y, v_x)."""
    out = []
    for theta, v in terms:
        dv = v.diff(x) + theta.diff(x) * sp.Matrix([-v[1], v[0]])
        out.append((theta, dv))
    return add_terms(tuple(out))


def dot_terms(a: Terms, b: Terms) -> dict[sp.Expr, tuple[sp.Expr, sp.Expr]]:
    """(Σ R(θa) va)·(Σ R(θb) vb) as {δ: (c, s)}, the value Σ c cos δ + s sin δ.

    va·R(δ) vb = (va·vb) cos δ − (va × vb) sin δ with δ = θb − θa; δ is kept with
    no extractable minus sign (cos δ even, sin δ odd), so equal angles share one entry.
    """
    out: dict[sp.Expr, list[sp.Expr]] = {}
    for ta, va in a:
        for tb, vb in b:
            delta = sp.expand(tb - ta)
            c = va[0] * vb[0] + va[1] * vb[1]
            s = -(va[0] * vb[1] - va[1] * vb[0])
            if delta.could_extract_minus_sign():
                delta, s = -delta, -s
            acc = out.setdefault(delta, [sp.Integer(0), sp.Integer(0)])
            acc[0] += c
            acc[1] += s
    return {d: (c, s) for d, (c, s) in out.items()}


def trig_sum(parts: dict[sp.Expr, tuple[sp.Expr, sp.Expr]]) -> sp.Expr:
    """Σ c cos δ + s sin δ of a dot_terms result."""
    return sp.Add(*[c * sp.cos(d) + s * sp.sin(d) for d, (c, s) in parts.items()])


def rotation(theta: sp.Expr) -> sp.Matrix:
    """The planar rotation by theta."""
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[c, -s], [s, c]])


def kinematics(mech: PlanarMechanism, link_angles: bool = False) -> Kinematics:
    """Walk every chain from the base: a revolute joint turns its link, a prismatic one slides it.

    With `link_angles`, the coordinate of each dependent revolute joint is its link's
    absolute angle (times the joint's sense) rather than the angle relative to its parent
    (`joint` maps back).
    The reduced model is the same, since the independent coordinates are unchanged;
    the free system is sparser (each inertia coupling is one cosine of an angle
    difference), so its generated code is shorter.
    """
    q = sp.Matrix([sp.Symbol(name, real=True) for name in mech.coordinates])
    qdot = sp.Matrix([symbol("dot", name) for name in mech.coordinates])
    coord = {name: q[i] for i, name in enumerate(mech.coordinates)}
    poses: dict[str, LinkPose] = {}
    params: dict[sp.Symbol, float] = {}
    local = {}
    for link in mech.links:
        for pname in link.point_names:
            x, y = link.point(pname)
            local[(link.name, pname)] = sp.Matrix([param(params, internal_name("pt", link.name, pname, "x"), x),
                                                   param(params, internal_name("pt", link.name, pname, "y"), y)])
    passive = set(mech.passive)
    kin = Kinematics(mech, q, qdot, poses, params, local, None, link_angles)

    def pose(link_name: str) -> LinkPose:
        if link_name in poses:
            return poses[link_name]
        joint = mech.joint_of(link_name)
        if joint.parent == "base":
            parent_theta = sp.Integer(0)
            parent_rot = sp.eye(2)
            at = sp.Matrix([param(params, internal_name("pos", joint.name, "x"), joint.position[0]),
                            param(params, internal_name("pos", joint.name, "y"), joint.position[1])])
            at_terms: Terms = add_terms(((sp.Integer(0), at),))
        else:
            parent = pose(joint.parent)
            parent_theta, parent_rot = parent.theta, parent.rotation
            at = kin.point(PointRef(joint.parent, joint.at))
            at_terms = kin.point_terms(PointRef(joint.parent, joint.at))
        if joint.kind == "revolute":
            # the link turns by sense·q (sense −1: clockwise, a hinge about the opposite axis)
            if link_angles and joint.name in passive:
                # the coordinate is sense·(the link's angle), so that the joint's q = it − sense·θ_parent
                # has coefficient 1 in it (joint_matrix stays unit lower triangular)
                theta = joint.sense * coord[joint.name]
                joint_expr[joint.name] = coord[joint.name] - joint.sense * parent_theta
            else:
                theta = parent_theta + joint.sense * coord[joint.name]
            rot = rotation(theta)
            origin, terms = at, at_terms
        else:
            axis = sp.Matrix([param(params, internal_name("axis", joint.name, "x"), joint.axis[0]),
                              param(params, internal_name("axis", joint.name, "y"), joint.axis[1])])
            theta, rot = parent_theta, parent_rot
            origin = at + parent_rot * axis * coord[joint.name]
            terms = add_terms(at_terms, ((parent_theta, axis * coord[joint.name]),))
        poses[link_name] = LinkPose(theta, origin, rot, terms)
        return poses[link_name]

    joint_expr: dict[str, sp.Expr] = {}
    for link in mech.links:
        pose(link.name)
    joint = sp.Matrix([joint_expr.get(name, q[i]) for i, name in enumerate(mech.coordinates)])
    return Kinematics(mech, q, qdot, poses, params, local, joint, link_angles)


def coupling_residuals(params: dict[sp.Symbol, float], couplings: Sequence[Coupling],
                       coordinate: Callable[[str], sp.Expr]) -> list[sp.Expr]:
    """The φ rows of `[[coupling]]` closures, planar or spatial: joint − ref − P(of − of_ref), P = Σ c_k dx^k,
    with each coordinate as `coordinate(name)` gives it (a joint coordinate in q'). Its q'-derivative and
    velocity product (−P″(dx) ẋ²) follow by differentiation; every non-zero number is a parameter."""
    rows = []
    for k, c in enumerate(couplings):
        name = ("cpl", str(k))
        dx = coordinate(c.of) - param(params, internal_name(*name, "x0"), c.of_ref)
        poly = sp.Add(*[param(params, internal_name(*name, f"c{i}"), ci) * dx ** i
                        for i, ci in enumerate(c.polycoef)])
        rows.append(coordinate(c.joint) - param(params, internal_name(*name, "y0"), c.ref) - poly)
    return rows


def to_link(kin: Kinematics, qprime: list[float]) -> list[float]:
    """Joint coordinates q' (floats) as kin's coordinates: link angles where kin uses them."""
    if not kin.link_angles:
        return list(qprime)
    offset = [lambdify(list(kin.q), e.xreplace(kin.params), "math") for e in kin.q - kin.joint]
    x = list(qprime)
    for _ in range(len(x)):     # offset_i depends on ancestors only: depth iterations reach the fixed point
        x = [qprime[i] + float(offset[i](*x)) for i in range(len(x))]
    return x


def output_exprs(kin: Kinematics) -> list[sp.Expr]:
    """The world poses of the mechanism's `outputs`, flat in their column order (codegen.spec.poses).

    A point gives its base-frame (x, y), m; a link its frame's origin (its joint point)
    and its rotation as a 3x3 matrix, row-major: the planar rotation by the link's
    absolute angle about z, so R33 = 1 and R13 = R23 = R31 = R32 = 0.
    """
    out: list[sp.Expr] = []
    for o in kin.mechanism.outputs:
        pose = kin.poses[o.link]
        pos = pose.origin if o.point is None else kin.point(PointRef(o.link, o.point))
        out += [pos[0], pos[1]]
        if o.point is None:
            c, s = sp.cos(pose.theta), sp.sin(pose.theta)
            zero, one = sp.Integer(0), sp.Integer(1)
            out += [c, -s, zero, s, c, zero, zero, zero, one]
    return out
