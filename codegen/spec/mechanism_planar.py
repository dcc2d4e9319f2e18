"""mechanism_planar.py - the planar mechanism file (`dimension = 2`, the default): frozen dataclasses and
validation."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from codegen.spec.errors import SpecError
from codegen.spec.mechanism_common import Actuator, check_actuators, parse_actuators
from codegen.spec.mechanism_common import (MIN_LENGTH, MIN_MASS, Assembly, Coupling, Output, PointRef, SigmaOptions,
                                           Spring, assembly_rule, check_identifier, check_structure, file_inputs,
                                           joint_springs, not_tiny, output_columns, parse_couplings, parse_outputs,
                                           point_ref, read_springs, sigma_options)
from codegen.spec.toml_schema import MAGNITUDE_LIMIT, Table

JOINT_KINDS = ("revolute", "prismatic")


@dataclass(frozen=True)
class Link:
    """A rigid planar link, described in its own frame: origin at its joint, x along the link.

    mass in kg; length (joint to tip, along x) in m; com, the centre of mass in the
    link frame, in m; inertia about the centre of mass, normal to the plane, in
    kg m^2; points, further named points in the link frame, in m. Every link has
    the points "joint" (0, 0), "tip" (length, 0) and "com".
    """

    name: str
    mass: float
    length: float
    com: tuple[float, float]
    inertia: float
    points: tuple[tuple[str, tuple[float, float]], ...] = ()

    def point(self, name: str) -> tuple[float, float]:
        """The named point in the link frame, m."""
        builtin = {"joint": (0.0, 0.0), "tip": (self.length, 0.0), "com": self.com}
        return builtin[name] if name in builtin else dict(self.points)[name]

    @property
    def point_names(self) -> tuple[str, ...]:
        return ("joint", "tip", "com") + tuple(n for n, _ in self.points)


@dataclass(frozen=True)
class Joint:
    """The joint driving `link`, with one coordinate: an angle (rad) or a travel (m).

    parent is "base" (the joint then sits at `position`, m, in the base frame) or a
    link (the joint sits at that link's point `at`). A revolute joint's angle is
    measured from the parent's x direction, counterclockwise (sense 1) or clockwise
    (sense -1: the link turns by -q, a hinge about the opposite axis); a prismatic joint
    slides its link, without rotating it, along `axis` (a unit vector in the parent frame).
    motor_inertia (kg m^2, or kg for a prismatic joint) adds to the joint's own
    diagonal entry of D'.
    """

    name: str
    link: str
    parent: str
    position: tuple[float, float]
    actuated: bool
    motor_inertia: float
    kind: str = "revolute"
    at: str = "tip"
    axis: tuple[float, float] = (1.0, 0.0)
    # Not in the repr, so that a file without it keeps its digest; digest() adds the senses when one is -1.
    sense: int = dataclasses.field(default=1, repr=False)


@dataclass(frozen=True)
class Loop:
    """A loop closure: point `a` of one chain coincides with point `b` of another."""

    a: PointRef
    b: PointRef


@dataclass(frozen=True)
class PlanarMechanism:
    """A closed-chain mechanism: free system (links, joints), loop closures and coordinates.

    The free system's coordinates q' are the joint coordinates in `joints` order;
    the independent coordinates q are `independent` (by default the actuated
    joints). gravity is the acceleration vector in m/s^2. singular_det_tol:
    |det psi_q'| below it is reported as near-singular.
    """

    name: str
    description: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    loops: tuple[Loop, ...]
    independent: tuple[str, ...]
    gravity: tuple[float, float]
    assembly: Assembly
    singular_det_tol: float
    sigma: SigmaOptions = SigmaOptions()
    source: str = ""
    # `outputs`: the links and points whose world poses the C returns. Not in the repr, so that a file
    # without them keeps its digest; digest() adds them when there are any.
    outputs: tuple[Output, ...] = dataclasses.field(default=(), repr=False)
    # `springs`: the joints' stiffness, springref and damping, per coordinate (mechanism_common.Spring). Not
    # in the repr either (a file without them keeps its digest); digest() adds them when there are any.
    springs: tuple[Spring, ...] = dataclasses.field(default=(), repr=False)
    # the [[actuator]] tables (mechanism_common.Actuator); as outputs, not in the repr: digest() adds them
    actuators: tuple[Actuator, ...] = dataclasses.field(default=(), repr=False)
    # `[[coupling]]` closures (joint equalities), after the loops' rows in φ. Not in the repr (as outputs).
    couplings: tuple[Coupling, ...] = dataclasses.field(default=(), repr=False)
    # the file it was read from (absolute), set by `load`; not part of the description (repr, digest, ==)
    path: Path | None = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def dimension(self) -> int:
        """2: a planar mechanism (spatial ones are mechanism_spatial.SpatialMechanism, dimension 3)."""
        return 2

    @property
    def inputs(self) -> tuple[tuple[str, Path], ...]:
        """The files this mechanism was read from, as (label, path): what no output may overwrite."""
        return file_inputs(self)

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the free system's coordinates q', in order."""
        return tuple(j.name for j in self.joints)

    @property
    def coordinate_kinds(self) -> tuple[str, ...]:
        """Per coordinate of q': its joint's kind, "revolute" (rad) or "prismatic" (m)."""
        return tuple(j.kind for j in self.joints)

    @property
    def passive(self) -> tuple[str, ...]:
        """Names of the dependent coordinates, in q' order."""
        return tuple(c for c in self.coordinates if c not in self.independent)

    @property
    def passive_columns(self) -> tuple[str, ...]:
        """Column names of the dependent coordinates: their own names when q' is named q1..qn', else p1..pm."""
        numbered = self.coordinates == tuple(f"q{i + 1}" for i in range(len(self.coordinates)))
        if numbered and self.coordinates[:len(self.independent)] == self.independent:
            return self.passive
        return tuple(f"p{i + 1}" for i in range(len(self.passive)))

    @property
    def output_columns(self) -> tuple[str, ...]:
        """The columns of the outputs, in order: <name>_x, <name>_y, and a link's <name>_R11 .. _R33."""
        return output_columns(self.outputs)

    def link(self, name: str) -> Link:
        """The link called `name`."""
        return next(link for link in self.links if link.name == name)

    def joint_of(self, link: str) -> Joint:
        """The joint that drives `link`."""
        return next(j for j in self.joints if j.link == link)


def _link(t: Table) -> Link:
    name = check_identifier(t.string("name"), f"{t.where}.name")
    if name == "base":
        raise SpecError(f"{t.where}.name: 'base' is the ground's name; call the link something else")
    mass = t.number("mass", positive=True)
    not_tiny(mass, MIN_MASS, f"{t.where}.mass", "kg")
    length = t.number("length", 0.0, nonneg=True)
    not_tiny(length, MIN_LENGTH, f"{t.where}.length", "m")
    com_raw = t.raw("com", length / 2)
    if isinstance(com_raw, (list, tuple)):
        com = t.vector("com", 2)
    else:
        com = (t.number("com", length / 2), 0.0)
    if "com" in t.data:
        not_tiny(math.hypot(*com), MIN_LENGTH, f"{t.where}.com (its distance from the joint)", "m")
    if "inertia" in t.data:
        inertia = t.number("inertia", nonneg=True)
    else:
        inertia = mass * length**2 / 12
        if inertia > MAGNITUDE_LIMIT:
            raise SpecError(f"{t.where}: mass {mass!r} kg and length {length!r} m give a default inertia "
                            f"m L^2/12 = {inertia:.3g} kg m^2, beyond {MAGNITUDE_LIMIT:g}; check them, or give "
                            "inertia")
    pts = t.table("points")
    points = []
    for pname in pts.data:
        check_identifier(pname, f"{pts.where}.{pname}")
        if pname in ("joint", "tip", "com"):
            raise SpecError(f"{pts.where}.{pname}: '{pname}' is a built-in point of every link")
        points.append((pname, pts.vector(pname, 2)))
        not_tiny(math.hypot(*points[-1][1]), MIN_LENGTH, f"{pts.where}.{pname} (its distance from the joint)",
                  "m")
    pts.done()
    t.done()
    if length == 0.0 and t.data.get("length") is not None:
        raise SpecError(f"{t.where}.length: expected a positive length (omit it for a body with no tip)")
    return Link(name, mass, length, com, inertia, tuple(points))


def _sense(t: Table, kind: str) -> int:
    """The joint's `sense`: 1 (the default) or -1, a revolute joint's only."""
    if "sense" not in t.data:
        return 1
    value = t.raw("sense")
    name = t.data.get("name")
    joint = f" (joint {name!r})" if isinstance(name, str) else ""
    if kind != "revolute":
        raise SpecError(f"{t.at('sense')}{joint}: only a revolute joint has a sense of rotation; a {kind} "
                        "joint's direction is its axis")
    if isinstance(value, bool) or value not in (1, -1) or not isinstance(value, int):
        raise SpecError(f"{t.at('sense')}{joint}: expected 1 (counterclockwise, the default) or -1 (clockwise), "
                        f"got {value!r}")
    return value


def _joint(t: Table, links: dict[str, Link]) -> Joint:
    parent = t.string("parent")
    kind = t.choice("kind", JOINT_KINDS, "revolute")
    joint = Joint(
        name=check_identifier(t.string("name"), f"{t.where}.name"),
        link=t.string("link"),
        parent=parent,
        position=t.vector("position", 2, (0.0, 0.0)) if parent == "base" else (0.0, 0.0),
        actuated=t.boolean("actuated"),
        motor_inertia=t.number("motor_inertia", 0.0, nonneg=True),
        kind=kind,
        at=t.string("at", "tip") if parent != "base" else "joint",
        axis=t.vector("axis", 2, (1.0, 0.0)) if kind == "prismatic" else (1.0, 0.0),
        sense=_sense(t, kind),
    )
    if joint.link not in links:
        raise SpecError(f"{t.where}.link: no link named {joint.link!r}")
    if parent != "base" and parent not in links:
        raise SpecError(f"{t.where}.parent: expected 'base' or a link name, got {parent!r}")
    if parent == joint.link:
        raise SpecError(f"{t.where}.parent: a link cannot be its own parent")
    if parent != "base" and joint.at not in links[parent].point_names:
        raise SpecError(f"{t.where}.at: link {parent!r} has no point {joint.at!r}")
    if kind == "prismatic":
        norm = math.hypot(*joint.axis)
        if not norm > 0:
            raise SpecError(f"{t.where}.axis: expected a non-zero direction, got {list(joint.axis)}")
        joint = Joint(**{**joint.__dict__, "axis": (joint.axis[0] / norm, joint.axis[1] / norm)})
    t.done()
    return joint


def parse(top: Table) -> PlanarMechanism:
    """Validate a planar mechanism table (`dimension` already read); errors name the file and key."""
    where, data = top.where, top.data
    if isinstance(data.get("gravity"), list) and len(data["gravity"]) == 3:
        raise SpecError(f"{where}: gravity: a 3-vector in a planar file; write `dimension = 3` at the top "
                        "for a spatial mechanism")
    name = check_identifier(top.string("name"), f"{where}: name")
    description = top.string("description", "")
    gravity = top.vector("gravity", 2)
    tol = top.number("singular_det_tol", 1e-6, positive=True)
    links = [_link(t) for t in top.tables("link")]
    by_name = {link.name: link for link in links}
    joints: list[Joint] = []
    springs: list[Spring] = []
    for t in top.tables("joint"):
        raw = read_springs(t)       # before _joint, whose done() would refuse the keys
        joints.append(_joint(t, by_name))
        springs += joint_springs(t, raw, (joints[-1].name,))
    loops = []
    # a mechanism closed by couplings alone may have no [[loop]]
    for t in top.tables("loop") if "loop" in data or "coupling" not in data else []:
        loop = Loop(a=point_ref(t.raw("a"), f"{t.where}.a", by_name),
                    b=point_ref(t.raw("b"), f"{t.where}.b", by_name))
        if loop.a.link == loop.b.link:
            raise SpecError(f"{t.where}: a loop must join two different links")
        t.done()
        loops.append(loop)

    coords = [j.name for j in joints]
    actuators = parse_actuators(top, coords)
    given = "independent" in top.data
    independent = top.raw("independent", [j.name for j in joints if j.actuated] if not actuators
                          else list(dict.fromkeys(a.joint for a in actuators if a.joint is not None)))
    if not isinstance(independent, list) or not all(isinstance(c, str) for c in independent):
        raise SpecError(f"{where}: independent: expected a list of joint names")
    for c in independent:
        if c not in coords:
            raise SpecError(f"{where}: independent: no joint named {c!r}")
    assembly = assembly_rule(top.table("assembly"), by_name, len(coords))
    sigma = sigma_options(top.table("sigma"))
    outputs = parse_outputs(top.raw("outputs", None), f"{where}: outputs",
                            {link.name: link.point_names for link in links})
    couplings = parse_couplings(top.tables("coupling") if "coupling" in data else [], coords)
    top.done()
    mech = PlanarMechanism(name, description, tuple(links), tuple(joints), tuple(loops), tuple(independent),
                           (gravity[0], gravity[1]), assembly, tol, sigma, where, outputs, tuple(springs),
                           actuators=actuators, couplings=couplings)
    check_actuators(mech, actuators, given)
    check_structure(mech, 2 * len(mech.loops))     # two equations per planar loop
    return mech
