"""kinematics.py - chains of links to orientations and point positions, symbolically (SymPy)."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .mechanism import Mechanism, PointRef


@dataclass(frozen=True)
class LinkPose:
    """A link's absolute angle (rad) and the position (m) of its frame's origin, its joint."""

    theta: sp.Expr
    origin: sp.Matrix
    rotation: sp.Matrix


@dataclass(frozen=True)
class Kinematics:
    """The free system's coordinates q', velocities q̇' and the pose of every link in terms of q'."""

    mechanism: Mechanism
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


def rotation(theta: sp.Expr) -> sp.Matrix:
    """The planar rotation by theta."""
    c, s = sp.cos(theta), sp.sin(theta)
    return sp.Matrix([[c, -s], [s, c]])


def kinematics(mech: Mechanism, link_angles: bool = False) -> Kinematics:
    """Walk every chain from the base: a revolute joint turns its link, a prismatic one slides it.

    With `link_angles`, the coordinate of each dependent revolute joint is its link's
    absolute angle rather than the angle relative to its parent (`joint` maps back).
    The reduced model is the same, since the independent coordinates are unchanged;
    the free system is sparser (each inertia coupling is one cosine of an angle
    difference), so its generated code is shorter.
    """
    q = sp.Matrix([sp.Symbol(name, real=True) for name in mech.coordinates])
    qdot = sp.Matrix([sp.Symbol(f"{name}_dot", real=True) for name in mech.coordinates])
    coord = {name: q[i] for i, name in enumerate(mech.coordinates)}
    poses: dict[str, LinkPose] = {}
    params: dict[sp.Symbol, float] = {}
    local = {}
    for link in mech.links:
        for pname in link.point_names:
            x, y = link.point(pname)
            local[(link.name, pname)] = sp.Matrix([param(params, f"{link.name}_{pname}_x", x),
                                                   param(params, f"{link.name}_{pname}_y", y)])
    passive = set(mech.passive)
    kin = Kinematics(mech, q, qdot, poses, params, local, None, link_angles)

    def pose(link_name: str) -> LinkPose:
        if link_name in poses:
            return poses[link_name]
        joint = mech.joint_of(link_name)
        if joint.parent == "base":
            parent_theta = sp.Integer(0)
            parent_rot = sp.eye(2)
            at = sp.Matrix([param(params, f"{joint.name}_x", joint.position[0]),
                            param(params, f"{joint.name}_y", joint.position[1])])
        else:
            parent = pose(joint.parent)
            parent_theta, parent_rot = parent.theta, parent.rotation
            at = kin.point(PointRef(joint.parent, joint.at))
        if joint.kind == "revolute":
            if link_angles and joint.name in passive:
                theta = coord[joint.name]
                joint_expr[joint.name] = theta - parent_theta
            else:
                theta = parent_theta + coord[joint.name]
            rot = rotation(theta)
            origin = at
        else:
            axis = sp.Matrix([param(params, f"{joint.name}_ax", joint.axis[0]),
                              param(params, f"{joint.name}_ay", joint.axis[1])])
            theta, rot = parent_theta, parent_rot
            origin = at + parent_rot * axis * coord[joint.name]
        poses[link_name] = LinkPose(theta, origin, rot)
        return poses[link_name]

    joint_expr: dict[str, sp.Expr] = {}
    for link in mech.links:
        pose(link.name)
    joint = sp.Matrix([joint_expr.get(name, q[i]) for i, name in enumerate(mech.coordinates)])
    return Kinematics(mech, q, qdot, poses, params, local, joint, link_angles)


def to_link(kin: Kinematics, qprime: list[float]) -> list[float]:
    """Joint coordinates q' (floats) as kin's coordinates: link angles where kin uses them."""
    if not kin.link_angles:
        return list(qprime)
    offset = [sp.lambdify(list(kin.q), e.xreplace(kin.params), "math") for e in kin.q - kin.joint]
    x = list(qprime)
    for _ in range(len(x)):     # offset_i depends on ancestors only: depth iterations reach the fixed point
        x = [qprime[i] + float(offset[i](*x)) for i in range(len(x))]
    return x
