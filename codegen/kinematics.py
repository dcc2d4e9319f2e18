"""kinematics.py - chains of links to positions and orientations, symbolically (SymPy)."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .mechanism import Mechanism


@dataclass(frozen=True)
class LinkPose:
    """A link's absolute angle (rad), and the positions (m) of its joint, centre of mass and tip."""

    theta: sp.Expr
    joint: sp.Matrix
    com: sp.Matrix
    tip: sp.Matrix


@dataclass(frozen=True)
class Kinematics:
    """The free system's coordinates q', velocities q̇' and the pose of every link in terms of q'."""

    mechanism: Mechanism
    q: sp.Matrix        # q' (n' x 1)
    qdot: sp.Matrix     # q̇' (n' x 1)
    poses: dict[str, LinkPose]
    params: dict[sp.Symbol, float]   # every physical parameter is a symbol; these are their values


def param(params: dict[sp.Symbol, float], name: str, value: float) -> sp.Symbol:
    """A positive-real parameter symbol called `name`, recorded with its value."""
    sym = sp.Symbol(name, real=True)
    params[sym] = float(value)
    return sym


def _unit(theta: sp.Expr) -> sp.Matrix:
    return sp.Matrix([sp.cos(theta), sp.sin(theta)])


def kinematics(mech: Mechanism) -> Kinematics:
    """Walk every chain from the base: each joint adds its angle to its parent's direction."""
    q = sp.Matrix([sp.Symbol(name, real=True) for name in mech.coordinates])
    qdot = sp.Matrix([sp.Symbol(f"{name}_dot", real=True) for name in mech.coordinates])
    angle = {name: q[i] for i, name in enumerate(mech.coordinates)}
    poses: dict[str, LinkPose] = {}
    params: dict[sp.Symbol, float] = {}

    def pose(link_name: str) -> LinkPose:
        if link_name in poses:
            return poses[link_name]
        joint = mech.joint_of(link_name)
        link = mech.link(link_name)
        if joint.parent == "base":
            theta = angle[joint.name]
            origin = sp.Matrix([param(params, f"x_{joint.name}", joint.position[0]),
                                param(params, f"y_{joint.name}", joint.position[1])])
        else:
            parent = pose(joint.parent)
            theta = parent.theta + angle[joint.name]
            origin = parent.tip
        e = _unit(theta)
        com = param(params, f"lc_{link.name}", link.com)
        length = param(params, f"a_{link.name}", link.length)
        poses[link_name] = LinkPose(theta, origin, origin + com * e, origin + length * e)
        return poses[link_name]

    for link in mech.links:
        pose(link.name)
    return Kinematics(mech, q, qdot, poses, params)
