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


def kinematics(mech: Mechanism) -> Kinematics:
    """Walk every chain from the base: a revolute joint turns its link, a prismatic one slides it."""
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
    kin = Kinematics(mech, q, qdot, poses, params, local)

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

    for link in mech.links:
        pose(link.name)
    return kin
