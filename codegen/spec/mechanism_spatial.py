"""mechanism_spatial.py - the mechanism file in 3D (`dimension = 3`): frozen dataclasses and validation."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.spec.errors import SpecError
from codegen.spec.mechanism_common import Actuator, check_actuators, parse_actuators
from codegen.spec.mechanism_common import (MIN_LENGTH, MIN_MASS, Assembly, Coupling, Mat3, Output, PointRef,
                                           SigmaOptions, Spring, Vec3, assembly_rule, check_identifier,
                                           check_structure, file_inputs, joint_springs, not_tiny, output_columns,
                                           parse_couplings, parse_outputs, point_ref, read_springs, sigma_options)
from codegen.spec.toml_schema import Table

SPATIAL_JOINT_KINDS = ("revolute", "prismatic", "universal", "spherical")
# The number of coordinates (and axes) of each kind of joint.
KIND_AXES = {"revolute": 1, "prismatic": 1, "universal": 2, "spherical": 3}
LOOP_KINDS = ("point", "frame")
SPATIAL_AXES = ("x", "y", "z")
IDENTITY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
# An orientation is refused when max |R^T R - 1| or |det R - 1| exceeds this: a rotation written out to 13
# significant digits passes, one rounded to 6 (0.707107) does not; ccgen uses the matrix as written.
ORTHONORMAL_TOL = 1e-12
# An inertia tensor: asymmetry and a negative eigenvalue or triangle-inequality defect are refused beyond
# this, relative to its largest entry (a tensor written out to 13 digits passes).
INERTIA_TOL = 1e-12
# A universal joint's two axes: refused as parallel when |a1 x a2| (unit axes) is below this; a spherical
# joint's three: refused as not orthogonal when some |a_i . a_j| is above it.
PARALLEL_TOL = 1e-6
# An axis: refused when its length is below this (it is normalised otherwise).
MIN_AXIS = 1e-9


@dataclass(frozen=True)
class SpatialLink:
    """A rigid body in 3D, described in its own frame; every quantity in SI units.

    mass in kg (0 for a massless intermediate frame: then no inertia); length in m, the
    point "tip" is (length, 0, 0); com, the centre of mass in the link frame; inertia, the
    3x3 tensor about the centre of mass in link axes, kg m^2 (a thin uniform rod along x:
    m L^2/12 diag(0, 1, 1)); rod: it was given as `rod = true`; points, further named
    points. joint_point is where its joint sits in its frame (its joint's child_position):
    the built-in point "joint".
    """

    name: str
    mass: float
    length: float
    com: Vec3
    inertia: Mat3
    rod: bool = False
    points: tuple[tuple[str, Vec3], ...] = ()
    joint_point: Vec3 = (0.0, 0.0, 0.0)

    def point(self, name: str) -> Vec3:
        """The named point in the link frame, m."""
        builtin = {"joint": self.joint_point, "tip": (self.length, 0.0, 0.0), "com": self.com}
        return builtin[name] if name in builtin else dict(self.points)[name]

    @property
    def point_names(self) -> tuple[str, ...]:
        return ("joint", "tip", "com") + tuple(n for n, _ in self.points)


@dataclass(frozen=True)
class SpatialJoint:
    """The joint driving `link`: its placement in the parent, its kind and its axes (unit, parent frame).

    The child frame is parent * T(position) * M(q) * orientation * T(-child_position), where
    M(q) is the rotation by q about axes[0] (revolute; q in rad), the translation q axes[0]
    (prismatic; q in m) or Rot(axes[0], q1) Rot(axes[1], q2) (universal: two revolutes with
    a massless cross; axes[1] is given at q1 = 0 and turns with the cross) or Rot(axes[0], q1)
    Rot(axes[1], q2) Rot(axes[2], q3) (spherical: intrinsic Euler angles about three orthogonal axes, each
    given at q = 0 and turned by the angles before it; the chart is singular, gimbal lock, at cos q2 = 0).
    The coordinates are `name`, or `<name>_1`, `<name>_2` (universal), `<name>_1` .. `<name>_3` (spherical).
    """

    name: str
    link: str
    parent: str
    kind: str
    position: Vec3
    orientation: Mat3
    axes: tuple[Vec3, ...]
    actuated: bool
    motor_inertia: float = 0.0
    child_position: Vec3 = (0.0, 0.0, 0.0)

    @property
    def coordinates(self) -> tuple[str, ...]:
        k = KIND_AXES[self.kind]
        return tuple(f"{self.name}_{i + 1}" for i in range(k)) if k > 1 else (self.name,)


@dataclass(frozen=True, repr=False)
class SpatialLoop:
    """A loop closure: point `a` coincides with point `b` (3 equations); kind "frame" also makes the frame
    of a's link, turned by `orientation`, equal the frame of b's link (3 more).

    A point loop's residual p_a - p_b is taken in the axes of the link `frame` ("base": the world's), and only
    its `rows` of x, y, z are solved; the others (the dropped rows) are checked after the solve (status
    DROPPED_ROW). A planar sub-loop in the frame of its two sides' common ancestor has an identically zero
    out-of-plane row: dropping it leaves equations of full rank."""

    a: PointRef
    b: PointRef
    kind: str = "point"
    orientation: Mat3 = IDENTITY
    frame: str = "base"
    rows: tuple[str, ...] = SPATIAL_AXES

    @property
    def equations(self) -> int:
        return 6 if self.kind == "frame" else len(self.rows)

    @property
    def dropped(self) -> tuple[str, ...]:
        """The rows of p_a - p_b (in `frame`) left out of the solve, checked after it."""
        return tuple(a for a in SPATIAL_AXES if a not in self.rows)

    @property
    def reduced(self) -> bool:
        """The loop names a frame or drops a row (the defaults leave every existing mechanism as it was)."""
        return self.frame != "base" or self.rows != SPATIAL_AXES

    def __repr__(self) -> str:
        # the digest hashes repr: a loop without frame or rows reads as before those keys existed
        head = f"SpatialLoop(a={self.a!r}, b={self.b!r}, kind={self.kind!r}, orientation={self.orientation!r}"
        return head + (f", frame={self.frame!r}, rows={self.rows!r})" if self.reduced else ")")


@dataclass(frozen=True)
class SpatialMechanism:
    """A spatial closed-chain mechanism: the protocol Mechanism's fields, in 3D. gravity in m/s^2."""

    name: str
    description: str
    links: tuple[SpatialLink, ...]
    joints: tuple[SpatialJoint, ...]
    loops: tuple[SpatialLoop, ...]
    independent: tuple[str, ...]
    gravity: Vec3
    assembly: Assembly
    singular_det_tol: float
    sigma: SigmaOptions = SigmaOptions()
    source: str = ""
    outputs: tuple[Output, ...] = dataclasses.field(default=(), repr=False)
    springs: tuple[Spring, ...] = dataclasses.field(default=(), repr=False)          # as the planar one's
    # the [[actuator]] tables (mechanism_common.Actuator); as outputs, not in the repr: digest() adds them
    actuators: tuple[Actuator, ...] = dataclasses.field(default=(), repr=False)
    couplings: tuple[Coupling, ...] = dataclasses.field(default=(), repr=False)     # as the planar one's
    path: Path | None = dataclasses.field(default=None, repr=False, compare=False)    # as the planar one's

    @property
    def inputs(self) -> tuple[tuple[str, Path], ...]:
        """The files this mechanism was read from, as (label, path): what no output may overwrite."""
        return file_inputs(self)

    @property
    def dimension(self) -> int:
        return 3

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the free system's coordinates q', in joint order (a universal joint gives two)."""
        return tuple(c for j in self.joints for c in j.coordinates)

    @property
    def coordinate_kinds(self) -> tuple[str, ...]:
        """Per coordinate of q': "revolute" (rad; both of a universal joint's, all three of a spherical one's) or "prismatic" (m)."""
        return tuple("prismatic" if j.kind == "prismatic" else "revolute" for j in self.joints for _ in j.coordinates)

    @property
    def passive(self) -> tuple[str, ...]:
        return tuple(c for c in self.coordinates if c not in self.independent)

    @property
    def passive_columns(self) -> tuple[str, ...]:
        return tuple(f"p{i + 1}" for i in range(len(self.passive)))

    @property
    def output_columns(self) -> tuple[str, ...]:
        """<name>_x, _y, _z, and a link's <name>_R11 .. _R33 (row-major)."""
        return output_columns(self.outputs, SPATIAL_AXES)

    def link(self, name: str) -> SpatialLink:
        return next(link for link in self.links if link.name == name)

    def joint_of(self, link: str) -> SpatialJoint:
        return next(j for j in self.joints if j.link == link)


def matrix3(t: Table, key: str, default: Mat3 | None = None) -> Mat3:
    """A 3x3 matrix written as three rows of three finite numbers."""
    raw = t.raw(key, default)
    if not isinstance(raw, (list, tuple)) or len(raw) != 3 or not all(isinstance(r, (list, tuple)) for r in raw):
        raise SpecError(f"{t.where}.{key}: expected a 3x3 matrix (three rows of three numbers), got {raw!r}")
    rows = Table({f"{key}[{i}]": r for i, r in enumerate(raw)}, t.where, t.nested)
    return tuple(rows.vector(f"{key}[{i}]", 3) for i in range(3))  # type: ignore[return-value]


def rotation(t: Table, key: str) -> Mat3:
    """An orientation: a 3x3 rotation matrix (rows; columns are the child axes in the parent), checked."""
    R = matrix3(t, key, IDENTITY)
    a = np.array(R)
    defect = float(np.max(np.abs(a.T @ a - np.eye(3))))
    det = float(np.linalg.det(a))
    if defect > ORTHONORMAL_TOL:
        raise SpecError(f"{t.where}.{key}: not orthonormal (max |R^T R - 1| = {defect:.3g} > {ORTHONORMAL_TOL:g}; "
                        "write the entries to at least 13 significant digits)")
    if abs(det - 1.0) > ORTHONORMAL_TOL:
        raise SpecError(f"{t.where}.{key}: det R = {det:.6g}, expected +1 (a reflection is not a rotation)")
    return R


def _axis(t: Table, key: str, value) -> Vec3:
    v = Table({key: value}, t.where, t.nested).vector(key, 3)
    norm = math.sqrt(sum(x * x for x in v))
    if not norm >= MIN_AXIS:
        raise SpecError(f"{t.where}.{key}: expected a non-zero direction, got {list(v)}")
    return tuple(x / norm for x in v)  # type: ignore[return-value]


def _inertia(t: Table, mass: float) -> Mat3:
    I = matrix3(t, "inertia")
    a = np.array(I)
    scale = max(float(np.max(np.abs(a))), 1e-300)
    if float(np.max(np.abs(a - a.T))) > INERTIA_TOL * scale:
        raise SpecError(f"{t.where}.inertia: not symmetric ({I!r})")
    ev = np.linalg.eigvalsh(0.5 * (a + a.T))
    if ev[0] < -INERTIA_TOL * scale:
        raise SpecError(f"{t.where}.inertia: a negative principal moment ({ev[0]:.6g} kg m^2); an inertia "
                        "tensor is positive semi-definite")
    if ev[0] + ev[1] < ev[2] - INERTIA_TOL * scale:
        raise SpecError(f"{t.where}.inertia: the principal moments {ev.tolist()} break the triangle inequality "
                        "(each must be at most the sum of the other two)")
    if mass == 0.0 and scale > 1e-300:
        raise SpecError(f"{t.where}.inertia: a massless link (mass 0) cannot have an inertia")
    return I


def _link(t: Table) -> SpatialLink:
    name = check_identifier(t.string("name"), f"{t.where}.name")
    if name == "base":
        raise SpecError(f"{t.where}.name: 'base' is the ground's name; call the link something else")
    mass = t.number("mass", nonneg=True)
    not_tiny(mass, MIN_MASS, f"{t.where}.mass", "kg")
    length = t.number("length", 0.0, nonneg=True)
    not_tiny(length, MIN_LENGTH, f"{t.where}.length", "m")
    if length == 0.0 and t.data.get("length") is not None:
        raise SpecError(f"{t.where}.length: expected a positive length (omit it for a body with no tip)")
    rod = t.boolean("rod", False)
    given = [k for k in ("inertia", "rod", "com") if k in t.data]
    if mass == 0.0:
        if given and given != ["inertia"]:
            raise SpecError(f"{t.where}: a massless link (mass 0) has no {given[0]}")
    if rod:
        if "inertia" in t.data or "com" in t.data:
            raise SpecError(f"{t.where}: rod = true gives the inertia and the centre of mass; do not give "
                            f"{'inertia' if 'inertia' in t.data else 'com'} too")
        if length == 0.0:
            raise SpecError(f"{t.where}.rod: a thin rod needs a length")
    com = t.vector("com", 3, (length / 2, 0.0, 0.0))
    if "com" in t.data:
        not_tiny(math.sqrt(sum(x * x for x in com)), MIN_LENGTH, f"{t.where}.com (its distance from the origin)",
                 "m")
    if rod:
        j = mass * length**2 / 12
        inertia: Mat3 = ((0.0, 0.0, 0.0), (0.0, j, 0.0), (0.0, 0.0, j))
    elif "inertia" in t.data:
        inertia = _inertia(t, mass)
    elif mass > 0:
        raise SpecError(f"{t.where}: give inertia (3x3, kg m^2 about the centre of mass) or rod = true")
    else:
        inertia = ((0.0, 0.0, 0.0),) * 3
    pts = t.table("points")
    points = []
    for pname in pts.data:
        check_identifier(pname, f"{pts.where}.{pname}")
        if pname in ("joint", "tip", "com"):
            raise SpecError(f"{pts.where}.{pname}: '{pname}' is a built-in point of every link")
        points.append((pname, pts.vector(pname, 3)))
        not_tiny(math.sqrt(sum(x * x for x in points[-1][1])), MIN_LENGTH,
                 f"{pts.where}.{pname} (its distance from the origin)", "m")
    pts.done()
    t.done()
    return SpatialLink(name, mass, length, com, inertia, rod, tuple(points))


def _joint(t: Table, links: dict[str, SpatialLink]) -> tuple[SpatialJoint, str | None]:
    """The joint, and the parent's point it sits at (None when its position is given as a vector)."""
    name = check_identifier(t.string("name"), f"{t.where}.name")
    link, parent = t.string("link"), t.string("parent")
    kind = t.choice("kind", SPATIAL_JOINT_KINDS, "revolute")
    if link not in links:
        raise SpecError(f"{t.where}.link: no link named {link!r}")
    if parent != "base" and parent not in links:
        raise SpecError(f"{t.where}.parent: expected 'base' or a link name, got {parent!r}")
    if parent == link:
        raise SpecError(f"{t.where}.parent: a link cannot be its own parent")
    if "at" in t.data and "position" in t.data:
        raise SpecError(f"{t.where}: give at (a point of the parent) or position (a 3-vector), not both")
    at = None
    if "at" in t.data:
        if parent == "base":
            raise SpecError(f"{t.where}.at: the base has no named points; give position")
        at = t.string("at")
        if at not in links[parent].point_names:
            raise SpecError(f"{t.where}.at: link {parent!r} has no point {at!r}")
    elif parent != "base" and "position" not in t.data:
        at = "tip"
    position = t.vector("position", 3, (0.0, 0.0, 0.0)) if at is None else (0.0, 0.0, 0.0)
    orientation = rotation(t, "orientation")
    if kind in ("universal", "spherical"):
        k, word = KIND_AXES[kind], {"universal": "two", "spherical": "three"}[kind]
        if "axis" in t.data:
            raise SpecError(f"{t.where}.axis: a {kind} joint has {word} axes: give axes = "
                            f"[{', '.join(['[...]'] * k)}]")
        raw = t.raw("axes")
        if not isinstance(raw, list) or len(raw) != k:
            raise SpecError(f"{t.where}.axes: expected {word} 3-vectors, got {raw!r}")
        axes = tuple(_axis(t, f"axes[{i}]", v) for i, v in enumerate(raw))
        if kind == "universal":
            cross = np.cross(axes[0], axes[1])
            if float(np.linalg.norm(cross)) < PARALLEL_TOL:
                raise SpecError(f"{t.where}.axes: the two axes are parallel; a universal joint needs two "
                                "different directions")
        else:
            dots = [abs(float(np.dot(axes[a], axes[b]))) for a, b in ((0, 1), (1, 2), (0, 2))]
            if max(dots) > PARALLEL_TOL:
                raise SpecError(f"{t.where}.axes: a spherical joint's three axes must be orthogonal (the largest "
                                f"|a_i . a_j| is {max(dots):.3g}, above {PARALLEL_TOL:g})")
        if "motor_inertia" in t.data:
            raise SpecError(f"{t.where}.motor_inertia: a {kind} joint has no motor")
    else:
        if "axes" in t.data:
            raise SpecError(f"{t.where}.axes: a {kind} joint has one axis: give axis = [x, y, z]")
        axes = (_axis(t, "axis", t.raw("axis")),)
    joint = SpatialJoint(name, link, parent, kind, position, orientation, axes,
                         t.boolean("actuated"), t.number("motor_inertia", 0.0, nonneg=True),
                         t.vector("child_position", 3, (0.0, 0.0, 0.0)))
    t.done()
    return joint, at


def _spherical_springs(t: Table, raw: dict[str, object]) -> None:
    """A spherical joint takes `damping` only, one value for its three coordinates: the torque -d omega on its
    relative angular velocity (MuJoCo's ball damping), which the passive kernel forms (kernel_registry)."""
    for key in raw:
        if key != "damping":
            raise SpecError(f"{t.at(key)}: a spherical joint takes damping only (a torque on its angular velocity; "
                            "its chart has no per-angle spring)")
    if "damping" in raw:
        d = raw["damping"]
        values = d if isinstance(d, list) else [d] * 3
        if len(values) != 3 or len({Table({"damping": v}, t.where, t.nested).number("damping") for v in values}) != 1:
            raise SpecError(f"{t.at('damping')}: a spherical joint's damping is one number (it acts on the angular "
                            f"velocity, the same about every axis), got {d!r}")


def _loop(t: Table, links: dict[str, SpatialLink]) -> SpatialLoop:
    kind = t.choice("kind", LOOP_KINDS, "point")
    loop = SpatialLoop(point_ref(t.raw("a"), f"{t.where}.a", links), point_ref(t.raw("b"), f"{t.where}.b", links),
                       kind, IDENTITY)
    if kind == "frame":
        loop = dataclasses.replace(loop, orientation=rotation(t, "orientation"))
    elif "orientation" in t.data:
        raise SpecError(f"{t.where}.orientation: only a frame loop (kind = \"frame\") has an orientation")
    if loop.a.link == loop.b.link:
        raise SpecError(f"{t.where}: a loop must join two different links")
    if "frame" in t.data or "rows" in t.data:
        if kind != "point":
            raise SpecError(f"{t.where}: frame and rows are a point loop's (kind = \"point\")")
        frame = t.string("frame", "base")
        if frame != "base" and frame not in links:
            raise SpecError(f"{t.where}.frame: expected 'base' or a link name, got {frame!r}")
        raw = t.raw("rows", list(SPATIAL_AXES))
        if (not isinstance(raw, list) or not all(isinstance(r, str) and r in SPATIAL_AXES for r in raw)
                or len(set(raw)) != len(raw)):
            raise SpecError(f"{t.where}.rows: expected a list of distinct axes among \"x\", \"y\", \"z\" (the "
                            f"components of p_a - p_b in the frame's axes that the solve keeps; [] checks them all "
                            f"after it), got {raw!r}")
        loop = dataclasses.replace(loop, frame=frame, rows=tuple(a for a in SPATIAL_AXES if a in raw))
    t.done()
    return loop


def parse(top: Table) -> SpatialMechanism:
    """Validate a spatial mechanism table (`dimension = 3` already read); errors name the file and key."""
    where = top.where
    name = check_identifier(top.string("name"), f"{where}: name")
    description = top.string("description", "")
    gravity = top.vector("gravity", 3)
    tol = top.number("singular_det_tol", 1e-6, positive=True)
    links = [_link(t) for t in top.tables("link")]
    by_name = {link.name: link for link in links}
    placed: list[tuple[SpatialJoint, str | None]] = []
    springs: list[Spring] = []
    for t in top.tables("joint"):
        raw = read_springs(t)       # before _joint, whose done() would refuse the keys
        placed.append(_joint(t, by_name))
        if placed[-1][0].kind == "spherical":
            _spherical_springs(t, raw)
        springs += joint_springs(t, raw, placed[-1][0].coordinates)
    for j, _ in placed:    # a link's built-in point "joint" is where its joint sits in its frame
        by_name[j.link] = dataclasses.replace(by_name[j.link], joint_point=j.child_position)
    joints = [j if at is None else dataclasses.replace(j, position=by_name[j.parent].point(at)) for j, at in placed]
    loops = [_loop(t, by_name) for t in (top.tables("loop") if "loop" in top.data or "coupling" not in top.data
                                         else [])]     # closed by couplings alone: no [[loop]]
    coords = [c for j in joints for c in j.coordinates]
    actuators = parse_actuators(top, coords)
    given = "independent" in top.data
    independent = top.raw("independent", [c for j in joints if j.actuated for c in j.coordinates] if not actuators
                          else list(dict.fromkeys(a.joint for a in actuators if a.joint is not None)))
    if not isinstance(independent, list) or not all(isinstance(c, str) for c in independent):
        raise SpecError(f"{where}: independent: expected a list of coordinate names")
    for c in independent:
        if c not in coords:
            raise SpecError(f"{where}: independent: no coordinate named {c!r}")
    assembly = assembly_rule(top.table("assembly"), by_name, len(coords), SPATIAL_AXES)
    sigma = sigma_options(top.table("sigma"))
    outputs = parse_outputs(top.raw("outputs", None), f"{where}: outputs",
                            {link.name: link.point_names for link in links})
    couplings = parse_couplings(top.tables("coupling") if "coupling" in top.data else [], coords)
    top.done()
    mech = SpatialMechanism(name, description, tuple(by_name[link.name] for link in links), tuple(joints),
                            tuple(loops), tuple(independent), gravity, assembly, tol, sigma,
                            where, outputs, tuple(springs), actuators=actuators, couplings=couplings)
    check_actuators(mech, actuators, given)
    check_structure(mech, sum(loop.equations for loop in mech.loops),
                    tuple(j.name for j in mech.joints if j.kind in ("universal", "spherical")))
    return mech
