"""mechanism_common.py - what planar and spatial mechanisms share: the Mechanism protocol, point references,
the assembly rule, σ's options, the `outputs` (world poses), the `[[coupling]]` closures and the checks both
files' readers use.

mechanism_planar.py and mechanism_spatial.py import this module and nothing of each other; mechanism.py,
which loads either, imports all three (no import circle).
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Protocol

from codegen.spec.errors import SpecError
from codegen.spec.mechanism_forces import (POLY_KEYS, SPRING_KEYS, Actuator, Spring, joint_springs,  # noqa: F401
                                           parse_actuators, read_springs)
from codegen.spec.toml_schema import MAGNITUDE_LIMIT, Table, check_identifier  # noqa: F401

POINT_AXES = ("x", "y")
# The smallest non-zero length and mass a file may give: a micrometre and a microgram. Below them the
# reduced inertia m L^2 falls under 1e-21 kg m^2 and a model's terms vanish against the absolute floors of
# its checks (a 1e-300 m crank gave D = 0 with status 0).
MIN_LENGTH = 1e-6      # m
MIN_MASS = 1e-9        # kg
# The world axes a position has: planar today; a spatial mechanism adds "z".
POSITION_AXES = ("x", "y")
# A link's orientation is always given as a 3x3 rotation matrix, row-major (R11 .. R33): planar
# rotations about z are embedded in it, so the columns stay the same when mechanisms go spatial.
ROTATION_DIM = 3

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


@dataclass(frozen=True)
class PointRef:
    """A point of a link: `link.point` in a file, or just `link` for its tip."""

    link: str
    point: str = "tip"

    def __str__(self) -> str:
        return f"{self.link}.{self.point}"


@dataclass(frozen=True)
class Assembly:
    """How the default assembly mode is chosen: exactly one of the three is set.

    det_sign: the sign of det psi_q'. condition: (point, axis, sign), the named sign
    condition that the point's base-frame coordinate has that sign. reference: a
    configuration q' (rad and m) whose branch sigma must follow.
    """

    det_sign: int | None = 1
    condition: tuple[PointRef, str, int] | None = None
    reference: tuple[float, ...] | None = None


@dataclass(frozen=True)
class SigmaOptions:
    """The numerical solve of sigma where no closed form is known (all defaults live here)."""

    newton_tol: float = 1e-12          # m: converged when max |phi| is below this
    max_iterations: int = 30           # Newton iterations per solve, at most
    max_halvings: int = 8              # damping: step halvings per iteration, at most
    continuation_steps: int = 16       # cold start: steps from the reference configuration


@dataclass(frozen=True)
class Output:
    """One entry of `outputs`: a link (its frame's origin, its joint point, and its rotation) or a link point.

    `name` is as written in the file: "platform" for a link, "crank.tip" for a point
    (joint, tip, com or a point of [link.points]); point is None for a link.
    """

    name: str
    link: str
    point: str | None = None

    @property
    def stem(self) -> str:
        """The prefix of its columns: the name with "." written "_"."""
        return self.name.replace(".", "_")

    def columns(self, axes: Sequence[str] = POSITION_AXES) -> tuple[str, ...]:
        """<stem>_x, <stem>_y (m, world frame), then for a link <stem>_R11 .. <stem>_R33 (row-major)."""
        cols = [f"{self.stem}_{a}" for a in axes]
        if self.point is None:
            cols += [f"{self.stem}_R{i + 1}{j + 1}" for i in range(ROTATION_DIM) for j in range(ROTATION_DIM)]
        return tuple(cols)


def has_passive(mech: "Mechanism") -> bool:
    """Whether `mech` has a spring or a damper (a non-zero stiffness or damping): then, and only then, its C has
    the passive kernel and the entry points <m>_passive and <m>_passive_batch."""
    return any(s.acts for s in mech.springs)


def output_columns(outputs: Sequence[Output], axes: Sequence[str] = POSITION_AXES) -> tuple[str, ...]:
    """Every output's columns, in file order."""
    return tuple(c for out in outputs for c in out.columns(axes))


def parse_outputs(raw: object, where: str, points: Mapping[str, Sequence[str]]) -> tuple[Output, ...]:
    """The `outputs` list of a file, validated; `points` maps each link to its point names.

    Refused (SpecError naming `where`): anything but a list of strings, an unknown link or
    point, an entry listed twice, and two entries that would give one column name (a
    link `a_b` and a point `a.b` both give a_b_x).
    """
    if raw is None:
        return ()
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        raise SpecError(f"{where}: expected a list of link names and 'link.point' names, got {raw!r}")
    outs: list[Output] = []
    owner: dict[str, str] = {}      # column -> the entry that gives it
    for text in raw:
        link, dot, point = text.partition(".")
        if link not in points:
            raise SpecError(f"{where}: {text!r}: no link named {link!r} (links: {', '.join(points)})")
        if dot and point not in points[link]:
            raise SpecError(f"{where}: {text!r}: link {link!r} has no point {point!r} "
                            f"(it has {', '.join(points[link])})")
        if any(o.name == text for o in outs):
            raise SpecError(f"{where}: {text!r} is listed twice")
        out = Output(text, link, point if dot else None)
        for col in out.columns():
            if col in owner:
                raise SpecError(f"{where}: {owner[col]!r} and {text!r} would both give the column {col!r}; "
                                "rename one of them")
            owner[col] = text
        outs.append(out)
    return tuple(outs)


POLY_DEGREE = 4     # a coupling's polynomial: MuJoCo's polycoef, 5 coefficients c0 .. c4


@dataclass(frozen=True)
class Coupling:
    """A `[[coupling]]` closure (MuJoCo's joint equality): one equation between two coordinates,

    joint - ref = c0 + c1 (of - of_ref) + c2 (of - of_ref)^2 + c3 (of - of_ref)^3 + c4 (of - of_ref)^4,

    `joint` (MuJoCo's joint1) and `of` (joint2) coordinate names, `polycoef` = (c0, .., c4) in the
    coordinates' units (rad, m), `ref` and `of_ref` the offsets (MuJoCo's qpos0 of each). Which
    coordinates are independent stays the mechanism's `independent` choice.
    """

    joint: str
    of: str
    polycoef: tuple[float, float, float, float, float]
    ref: float = 0.0
    of_ref: float = 0.0

    @property
    def name(self) -> str:
        """How messages name it: `joint(of)`."""
        return f"{self.joint}({self.of})"

    def value(self, x: float) -> float:
        """P(x - of_ref): the joint's offset from `ref` that the coupling asks for at `of` = x."""
        dx = x - self.of_ref
        return sum(c * dx ** k for k, c in enumerate(self.polycoef))

    def slope(self, x: float) -> float:
        """P'(x - of_ref)."""
        dx = x - self.of_ref
        return sum(k * c * dx ** (k - 1) for k, c in enumerate(self.polycoef) if k)

    def curvature(self, x: float) -> float:
        """P''(x - of_ref)."""
        dx = x - self.of_ref
        return sum(k * (k - 1) * c * dx ** (k - 2) for k, c in enumerate(self.polycoef) if k > 1)


def parse_couplings(tables: Sequence[Table], coordinates: Sequence[str]) -> tuple[Coupling, ...]:
    """The `[[coupling]]` tables: `joint`, `of` (coordinate names, different), `polycoef` (5 finite numbers),
    `ref` and `of_ref` (default 0). Refused with a SpecError naming the coupling."""
    out: list[Coupling] = []
    for t in tables:
        names = [t.data.get("joint"), t.data.get("of")]
        what = f"{t.where} ({names[0]!r} of {names[1]!r})"
        for key in ("joint", "of"):
            value = t.string(key)
            if value not in coordinates:
                raise SpecError(f"{what}: {key}: no coordinate named {value!r} (coordinates: "
                                f"{', '.join(coordinates)})")
        joint, of = t.string("joint"), t.string("of")
        if joint == of:
            raise SpecError(f"{what}: joint and of are the same coordinate {joint!r}; a coupling ties two "
                            "different coordinates (to hold one at a constant, remove its joint)")
        try:
            coef = t.vector("polycoef", POLY_DEGREE + 1)
            ref, of_ref = t.number("ref", 0.0), t.number("of_ref", 0.0)
        except SpecError as exc:
            raise SpecError(f"{exc} (the coupling of {joint!r} to {of!r})") from None
        t.done()
        out.append(Coupling(joint, of, (coef[0], coef[1], coef[2], coef[3], coef[4]), ref, of_ref))
    return tuple(out)


def check_actuators(mech: Mechanism, actuators: Sequence[Actuator], given_independent: bool) -> None:
    """With [[actuator]] tables, no joint may be `actuated` (the two inputs would mix), and a tendon's
    mechanism names its independent coordinates (no joint is the actuator's own to default to)."""
    if not actuators:
        return
    flagged = [j.name for j in mech.joints if j.actuated]
    if flagged:
        raise SpecError(f"{mech.source}: joint {flagged[0]!r} is actuated = true, and the file has [[actuator]] "
                        "tables: with actuators every input is an actuator's force; write actuated = false "
                        "and give the joint an [[actuator]] (joint = \"name\")")
    if not given_independent and any(a.joint is None for a in actuators):
        raise SpecError(f"{mech.source}: independent: a mechanism with a tendon actuator must name its "
                        "independent coordinates (independent = [...]); only joint actuators give a default")


class LinkLike(Protocol):
    """What every link offers, planar (mechanism_planar.Link) or spatial (mechanism_spatial.SpatialLink)."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[object]]]

    @property
    def name(self) -> str: ...
    @property
    def mass(self) -> float: ...                       # kg
    @property
    def length(self) -> float: ...                     # m
    @property
    def com(self) -> tuple[float, ...]: ...            # m, link frame
    @property
    def inertia(self) -> float | Mat3: ...             # kg m^2: about the normal (planar) or the tensor
    @property
    def points(self) -> tuple[tuple[str, tuple[float, ...]], ...]: ...     # the named points beyond the built-ins
    @property
    def point_names(self) -> tuple[str, ...]: ...
    def point(self, name: str) -> tuple[float, ...]: ...


class JointLike(Protocol):
    """What every joint offers, planar (mechanism_planar.Joint) or spatial (mechanism_spatial.SpatialJoint)."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[object]]]

    @property
    def name(self) -> str: ...
    @property
    def link(self) -> str: ...
    @property
    def parent(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def position(self) -> tuple[float, ...]: ...
    @property
    def actuated(self) -> bool: ...
    @property
    def motor_inertia(self) -> float: ...


class LoopLike(Protocol):
    """What every loop closure offers: the two points that coincide."""

    @property
    def a(self) -> PointRef: ...
    @property
    def b(self) -> PointRef: ...


class Mechanism(Protocol):
    """What every mechanism offers, planar (mechanism_planar.PlanarMechanism, dimension 2) or spatial
    (mechanism_spatial.SpatialMechanism, dimension 3): the fields and properties code that handles either
    may use. Both are frozen dataclasses (so `dataclasses.replace` applies)."""

    __dataclass_fields__: ClassVar[dict[str, dataclasses.Field[object]]]

    @property
    def name(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def links(self) -> tuple[LinkLike, ...]: ...
    @property
    def joints(self) -> tuple[JointLike, ...]: ...
    @property
    def loops(self) -> tuple[LoopLike, ...]: ...
    @property
    def independent(self) -> tuple[str, ...]: ...
    @property
    def gravity(self) -> tuple[float, ...]: ...                    # m/s^2
    @property
    def assembly(self) -> Assembly: ...
    @property
    def singular_det_tol(self) -> float: ...
    @property
    def sigma(self) -> SigmaOptions: ...
    @property
    def source(self) -> str: ...
    @property
    def outputs(self) -> tuple[Output, ...]: ...
    @property
    def actuators(self) -> tuple[Actuator, ...]: ...
    @property
    def springs(self) -> tuple[Spring, ...]: ...
    @property
    def couplings(self) -> tuple[Coupling, ...]: ...
    @property
    def path(self) -> Path | None: ...
    @property
    def dimension(self) -> int: ...
    @property
    def inputs(self) -> tuple[tuple[str, Path], ...]: ...
    @property
    def coordinates(self) -> tuple[str, ...]: ...
    @property
    def coordinate_kinds(self) -> tuple[str, ...]: ...
    @property
    def passive(self) -> tuple[str, ...]: ...
    @property
    def passive_columns(self) -> tuple[str, ...]: ...
    @property
    def output_columns(self) -> tuple[str, ...]: ...
    def link(self, name: str) -> LinkLike: ...
    def joint_of(self, link: str) -> JointLike: ...


def file_inputs(mech: Mechanism) -> tuple[tuple[str, Path], ...]:
    """(("mechanism", its file),) for a mechanism `load` read (planar or spatial), () for one built in memory."""
    return (("mechanism", mech.path),) if mech.path is not None else ()


def point_ref(text: object, where: str, links: Mapping[str, LinkLike]) -> PointRef:
    """`link` or `link.point`, checked against the links (planar or spatial: anything with `point_names`)."""
    if not isinstance(text, str):
        raise SpecError(f"{where}: expected 'link' or 'link.point', got {text!r}")
    name, _, point = text.partition(".")
    ref = PointRef(name, point or "tip")
    if ref.link not in links:
        raise SpecError(f"{where}: no link named {ref.link!r}")
    if ref.point not in links[ref.link].point_names:
        raise SpecError(f"{where}: link {ref.link!r} has no point {ref.point!r} "
                        f"(it has {', '.join(links[ref.link].point_names)})")
    return ref


def not_tiny(value: float, bound: float, where: str, unit: str) -> None:
    """Refuse a non-zero magnitude below `bound`: it is a typo or a unit slip, and it underflows the model."""
    if 0.0 < abs(value) < bound:
        raise SpecError(f"{where}: {value!r} {unit} is too small to be meaningful (a non-zero value must be at "
                        f"least {bound:g} {unit}; below it the model's terms vanish against its tolerances)")


def assembly_rule(t: Table, links: Mapping[str, LinkLike], n_coords: int,
                  axes: tuple[str, ...] = POINT_AXES) -> Assembly:
    """The [assembly] table: a det ψ sign, a sign condition on a point's coordinate along one of `axes`,
    or a reference configuration."""
    given = [k for k in ("det_sign", "point", "reference") if k in t.data]
    if len(given) > 1:
        raise SpecError(f"{t.where}: give one of det_sign, point (a sign condition) or reference, "
                        f"not {' and '.join(given)}")
    if "point" in t.data:
        ref = point_ref(t.string("point"), f"{t.where}.point", links)
        axis = t.choice("axis", axes)
        sign = t.number("sign")
        if sign not in (1.0, -1.0):
            raise SpecError(f"{t.where}.sign: expected 1 or -1, got {sign!r}")
        t.done()
        return Assembly(det_sign=None, condition=(ref, axis, int(sign)))
    if "reference" in t.data:
        reference = t.vector("reference", n_coords)
        t.done()
        return Assembly(det_sign=None, reference=reference)
    sign = t.number("det_sign", 1)
    if sign not in (1.0, -1.0):
        raise SpecError(f"{t.where}.det_sign: expected 1 or -1, got {sign!r}")
    t.done()
    return Assembly(det_sign=int(sign))


def sigma_options(t: Table) -> SigmaOptions:
    d = SigmaOptions()
    opts = SigmaOptions(
        newton_tol=t.number("newton_tol", d.newton_tol, positive=True),
        max_iterations=t.integer("max_iterations", d.max_iterations, nonneg=True),
        max_halvings=t.integer("max_halvings", d.max_halvings, nonneg=True),   # at most 60, checked below
        continuation_steps=t.integer("continuation_steps", d.continuation_steps, nonneg=True),
    )
    if opts.max_halvings > 60:
        raise SpecError(f"{t.where}.max_halvings: expected at most 60 (2^-60 is below any useful step), "
                        f"got {opts.max_halvings}")
    for key in ("max_iterations", "continuation_steps"):
        if not 1 <= getattr(opts, key) <= 1000:
            raise SpecError(f"{t.where}.{key}: expected an integer from 1 to 1000, got {getattr(opts, key)}")
    t.done()
    return opts


def check_structure(mech: Mechanism, n_equations: int, extra_names: tuple[str, ...] = ()) -> None:
    """Names unique (links, coordinates, `extra_names`, the mechanism's), every link driven by one joint,
    chains rooted at the base, and the coordinates less the loops' `n_equations` equations and one per coupling
    leaving as many degrees of freedom as there are independent coordinates (planar or spatial: `mech` is
    either)."""
    where = mech.source
    seen: set[str] = set()
    for used in [link.name for link in mech.links] + list(mech.coordinates) + list(extra_names) + [mech.name]:
        if used in seen:
            raise SpecError(f"{where}: the name {used!r} is used twice")
        seen.add(used)
    driven = [j.link for j in mech.joints]
    for link in mech.links:
        if driven.count(link.name) != 1:
            raise SpecError(f"{where}: link {link.name!r} must be driven by exactly one joint")
    for j in mech.joints:
        steps, cur = 0, j
        while cur.parent != "base":
            cur = mech.joint_of(cur.parent)
            steps += 1
            if steps > len(mech.joints):
                raise SpecError(f"{where}: joint {j.name!r} is in a cycle of parents; chains must start at the base")
    if len(set(mech.independent)) != len(mech.independent):
        raise SpecError(f"{where}: independent: a coordinate is listed twice")
    n = len(mech.coordinates)
    n_equations += len(mech.couplings)
    if n - len(mech.independent) != n_equations:
        raise SpecError(f"{where}: {n} coordinates and {n_equations} loop equations leave {n - n_equations} "
                        f"degrees of freedom, but {len(mech.independent)} independent coordinates are chosen")
