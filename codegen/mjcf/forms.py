"""forms.py - the two forms of an imported MJCF model (codegen/mjcf/importer.py): its links' mass
properties and the planar or spatial [[link]] and [[joint]] tables, from MuJoCo's kinematics at qpos = 0."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError

# m: a coordinate of a point or position below this is written as 0 (the frame transforms' rounding is ~1e-17;
# ccgen refuses non-zero lengths below a micrometre, so rounding noise must not survive).
ZERO = 1e-12
# per MuJoCo joint: (stiffness, springref, damping, stiffnesspoly, dampingpoly), as settings.Applied holds them
Springs = tuple[np.ndarray, ...]


@dataclass
class Link:
    """One link of the mechanism file: a MuJoCo body's frame, driven by one of its joints (or two, universal)."""

    name: str
    body: int                     # MuJoCo body id whose frame this link's frame is (at q = 0)
    joints: tuple[int, ...]       # MuJoCo joint ids: one, two for a universal joint, three for a ball's chart
    parent: "Link | None"
    massive: bool                 # carries the body's mass (the last link of its body)
    points: dict[str, np.ndarray] = field(default_factory=dict)   # world positions at q = 0


def owner(m, b: int) -> int:
    """The nearest ancestor-or-self of body b that has joints (0: fixed to the world)."""
    while b and not m.body_jntnum[b]:
        b = int(m.body_parentid[b])
    return b


def clean(v) -> list[float]:
    return [0.0 if abs(float(x)) < ZERO else float(x) for x in v]


def mass_properties(m, d, bodies: list[int], R: np.ndarray, o: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it (link axes R, origin o) of the bodies together, at q = 0."""
    mass = float(sum(m.body_mass[b] for b in bodies))
    if mass == 0.0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
    I = np.zeros((3, 3))
    for b in bodies:
        Rb = d.ximat[b].reshape(3, 3)
        r = d.xipos[b] - c
        I += Rb @ np.diag(m.body_inertia[b]) @ Rb.T + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    I = R.T @ I @ R
    return mass, R.T @ (c - o), 0.5 * (I + I.T)


def members(m, links: list[Link]) -> dict[str, list[int]]:
    """The bodies whose mass each massive link carries: its body and the jointless bodies fixed to it."""
    return {L.name: [c for c in range(1, m.nbody) if owner(m, c) == L.body] for L in links if L.massive}


def rows(R: np.ndarray, tol: float = 1e-15) -> list[list[float]]:
    return [[0.0 if abs(float(x)) < tol else float(x) for x in r] for r in R]


def spring_keys(joints: tuple[int, ...], springs: Springs | None) -> dict[str, float | list]:
    """The [[joint]] keys stiffness, springref, damping (and stiffnesspoly, dampingpoly) of the MuJoCo joints
    `joints` (one, or a universal joint's two: then a list per key) from `springs` (settings.Applied's, per
    joint); a key that is zero for all of them is left out, so that a file without springs is written as before."""
    out: dict[str, float | list] = {}
    if springs is None:
        return out
    for key, values in zip(("stiffness", "springref", "damping", "stiffnesspoly", "dampingpoly"), springs):
        vals = [values[j].tolist() if values.ndim > 1 else float(values[j]) for j in joints]
        if any(np.any(v) for v in vals):
            out[key] = vals if len(vals) > 1 else vals[0]
    return out


def spatial_form(m, d, links: list[Link], actuated, coord, E, points, armature: np.ndarray,
                 springs: Springs | None = None) -> dict:
    """The spatial form: every link frame is its body's frame at q = 0."""
    import mujoco
    carried = members(m, links)
    out_links, out_joints = [], []

    def frame(L):
        return (np.eye(3), np.zeros(3)) if L is None else (d.xmat[L.body].reshape(3, 3), d.xpos[L.body])
    for L in links:
        R, o = frame(L)
        entry: dict = {"name": L.name}
        mass, com, inertia = mass_properties(m, d, carried[L.name], R, o) if L.massive else (0.0, None, None)
        if 0.0 < mass < mechanism_mod.MIN_MASS:
            points.notes.append(f"body {L.name!r}: its mass {mass:.3g} kg is below ccgen's floor "
                                f"({mechanism_mod.MIN_MASS:g} kg): imported as a massless frame")
            mass = 0.0
        entry["mass"] = mass
        if mass:
            assert com is not None and inertia is not None, "a massive link has its mass properties"
            entry.update(com=clean(com), inertia=[[float(x) for x in r] for r in inertia])
        if L.points:
            entry["points"] = {p: clean(R.T @ (x - o)) for p, x in L.points.items()}
        out_links.append(entry)
        Rp, op = frame(L.parent)
        j = L.joints[0]
        joint = {"name": coord[j], "link": L.name, "parent": L.parent.name if L.parent else "base",
                 "position": clean(Rp.T @ (d.xanchor[j] - op)), "orientation": rows(Rp.T @ R),
                 "child_position": clean(m.jnt_pos[j])}
        if len(L.joints) == 3:                  # a ball joint's chart (codegen/mjcf/balls.py): never actuated
            joint.update(kind="spherical", axes=[clean(Rp.T @ d.xaxis[k]) for k in L.joints], actuated=False)
        elif len(L.joints) == 2:
            joint.update(kind="universal", axes=[clean(Rp.T @ d.xaxis[k]) for k in L.joints],
                         actuated=bool(set(L.joints) & set(actuated)))
            if bool(L.joints[0] in actuated) != bool(L.joints[1] in actuated):
                raise SpecError(f"joint {coord[j]!r}: a universal joint is actuated in both coordinates or neither")
        else:
            joint.update(kind="revolute" if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) else "prismatic",
                         axis=clean(Rp.T @ d.xaxis[j]), actuated=j in actuated)
            if armature[m.jnt_dofadr[j]]:
                joint["motor_inertia"] = float(armature[m.jnt_dofadr[j]])
        joint.update(spring_keys(L.joints, springs))
        out_joints.append(joint)
    return {"link": out_links, "joint": out_joints}


def planar_form(m, d, links: list[Link], actuated, coord, E, points, armature: np.ndarray,
                springs: Springs | None = None) -> dict:
    """The planar form in the plane (E[:, 0], E[:, 1]), normal E[:, 2]: at q = 0 every link frame has the base's
    axes, its origin at its joint (a hinge's anchor, a slide body's origin); a hinge about −E[:, 2] has
    `sense = -1`, so its coordinate stays MuJoCo's qpos."""
    import mujoco
    carried = members(m, links)
    origin = {}
    for L in links:
        j = L.joints[0]
        origin[L.name] = d.xanchor[j] if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) else d.xpos[L.body]
    plane = lambda v: clean(E[:, :2].T @ v)   # noqa: E731
    out_links: list[dict] = []
    out_joints = []
    for L in links:
        o = origin[L.name]
        mass, com, inertia = mass_properties(m, d, carried[L.name], E, o)
        out_links.append({"name": L.name, "mass": mass, "com": clean(com[:2]), "inertia": float(inertia[2, 2]),
                          "points": {p: plane(x - o) for p, x in L.points.items()}})
    for L in links:
        j = L.joints[0]
        joint: dict = {"name": coord[j], "link": L.name, "parent": L.parent.name if L.parent else "base"}
        if L.parent is None:
            joint["position"] = plane(origin[L.name])
        else:
            at = points.take(f"{L.name}_joint", "at", "point")
            next(e for e in out_links if e["name"] == L.parent.name)["points"][at] = plane(
                origin[L.name] - origin[L.parent.name])
            joint["at"] = at
        if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE):
            joint.update(kind="prismatic", axis=plane(d.xaxis[j]))
        elif d.xaxis[j] @ E[:, 2] < 0:      # a hinge about −n: its angle turns the link clockwise in the plane
            joint["sense"] = -1
        joint["actuated"] = j in actuated
        if armature[m.jnt_dofadr[j]]:
            joint["motor_inertia"] = float(armature[m.jnt_dofadr[j]])
        joint.update(spring_keys(L.joints, springs))
        out_joints.append(joint)
    for e in out_links:
        if not e["points"]:
            del e["points"]
    return {"link": out_links, "joint": out_joints}
