"""mechanism.py - the mechanism description: frozen dataclasses, loading and validating TOML files."""
from __future__ import annotations

import dataclasses
import hashlib
import keyword
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from codegen.spec import poses
from codegen.spec.errors import SpecError
from codegen.spec.toml_schema import MAGNITUDE_LIMIT, Table as _Table, read_toml

BUILTIN_DIR = Path(__file__).resolve().parent.parent / "mechanisms"   # package data: codegen/mechanisms

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)


POINT_AXES = ("x", "y")
# The smallest non-zero length and mass a file may give: a micrometre and a microgram. Below them the
# reduced inertia m L^2 falls under 1e-21 kg m^2 and a model's terms vanish against the absolute floors of
# its checks (a 1e-300 m crank gave D = 0 with status 0).
MIN_LENGTH = 1e-6      # m
MIN_MASS = 1e-9        # kg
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
    measured from the parent's x direction; a prismatic joint slides its link,
    without rotating it, along `axis` (a unit vector in the parent frame).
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


@dataclass(frozen=True)
class PointRef:
    """A point of a link: `link.point` in a file, or just `link` for its tip."""

    link: str
    point: str = "tip"

    def __str__(self) -> str:
        return f"{self.link}.{self.point}"


@dataclass(frozen=True)
class Loop:
    """A loop closure: point `a` of one chain coincides with point `b` of another."""

    a: PointRef
    b: PointRef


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
class Mechanism:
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
    outputs: tuple[poses.Output, ...] = dataclasses.field(default=(), repr=False)
    # the file it was read from (absolute), set by `load`; not part of the description (repr, digest, ==)
    path: Path | None = dataclasses.field(default=None, repr=False, compare=False)

    @property
    def dimension(self) -> int:
        """2: a planar mechanism (spatial ones are spatial.SpatialMechanism, dimension 3)."""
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
        return poses.columns(self.outputs)

    def link(self, name: str) -> Link:
        """The link called `name`."""
        return next(link for link in self.links if link.name == name)

    def joint_of(self, link: str) -> Joint:
        """The joint that drives `link`."""
        return next(j for j in self.joints if j.link == link)


@dataclass(frozen=True)
class Options:
    """Generation options; every default lives here."""

    assembly: str = "default"     # "default" or "mirror"
    real: str = "double"          # the C real type: "double", or "float" for single-precision FPUs


def digest(mech: Mechanism) -> str:
    """A fingerprint of the mechanism description (not the file's name)."""
    text = repr(dataclasses.replace(mech, source=""))
    if mech.outputs:
        text += f"|outputs={mech.outputs!r}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_digest(mech: Mechanism, options: Options) -> str:
    """A fingerprint of everything the generated code depends on: the description, the options, ccgen's version
    and the binding interface (a tree generated for another interface is stale, not reused)."""
    from codegen import __version__
    from codegen.spec.contract import BINDING_API
    text = f"{digest(mech)}|{options.assembly}|{options.real}|{__version__}|api{BINDING_API}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def is_builtin(mech: Mechanism) -> bool:
    """Whether `mech` is one of the shipped mechanisms, unchanged."""
    path = BUILTIN_DIR / f"{mech.name}.toml"
    return path.is_file() and mech.source == path.name and digest(load(str(path))) == digest(mech)


def check_identifier(name: Any, where: str) -> str:
    """Return `name` if it is a usable C and Python identifier, else raise SpecError naming `where`."""
    if not isinstance(name, str) or not _IDENT.match(name):
        raise SpecError(f"{where}: {name!r} is not a C identifier (letters, digits, _; not starting with a digit)")
    if name in _C_KEYWORDS or keyword.iskeyword(name) or name.startswith("__"):
        raise SpecError(f"{where}: {name!r} is a reserved word")
    return name




def builtin_names() -> list[str]:
    """Names of the mechanisms shipped with ccgen."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def resolve(spec: str) -> Path:
    """The mechanism file for `spec`: a built-in name, or a path to a TOML file."""
    path = Path(spec)
    try:
        exists = path.exists()
        is_file = path.is_file()
    except (OSError, ValueError) as exc:
        raise SpecError(f"{spec[:80]!r}: not a usable mechanism name or path ({exc.__class__.__name__})") from None
    if path.suffix == ".toml" or exists:
        if not is_file:
            raise SpecError(f"{spec}: no such mechanism file")
        return path
    builtin = BUILTIN_DIR / f"{spec}.toml"
    if not builtin.is_file():
        raise SpecError(f"unknown mechanism {spec!r}; built-ins: {', '.join(builtin_names())}")
    return builtin


def load(spec: str) -> Mechanism:
    """Load and validate a mechanism: a built-in name or a path to a TOML file (kept as `path`).

    A file with `dimension = 3` gives a spatial.SpatialMechanism (same common fields and
    properties; derived by derive/kinematics_spatial.py and dynamics3d.py).
    """
    path = resolve(spec)
    return dataclasses.replace(parse(read_toml(path), path.name), path=path.absolute())


def file_inputs(mech: Any) -> tuple[tuple[str, Path], ...]:
    """(("mechanism", its file),) for a mechanism `load` read (planar or spatial), () for one built in memory."""
    return (("mechanism", mech.path),) if mech.path is not None else ()


def point_ref(text: Any, where: str, links: dict[str, Any]) -> PointRef:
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


def _link(t: _Table) -> Link:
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


def _joint(t: _Table, links: dict[str, Link]) -> Joint:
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


def assembly_rule(t: _Table, links: dict[str, Any], n_coords: int, axes: tuple[str, ...] = POINT_AXES) -> Assembly:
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


def sigma_options(t: _Table) -> SigmaOptions:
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


def parse(data: dict[str, Any], where: str) -> Mechanism:
    """Validate a parsed mechanism table; `where` names the file in error messages."""
    top = _Table(data, where)
    dimension = top.raw("dimension", 2)
    if isinstance(dimension, bool) or dimension not in (2, 3) or not isinstance(dimension, int):
        raise SpecError(f"{where}: dimension: expected 2 (planar, the default) or 3 (spatial), got {dimension!r}")
    if dimension == 3:
        from codegen.spec import mechanism_spatial as spatial        # spatial imports this module's helpers
        return spatial.parse(top)
    if isinstance(data.get("gravity"), list) and len(data["gravity"]) == 3:
        raise SpecError(f"{where}: gravity: a 3-vector in a planar file; write `dimension = 3` at the top "
                        "for a spatial mechanism")
    name = check_identifier(top.string("name"), f"{where}: name")
    description = top.string("description", "")
    gravity = top.vector("gravity", 2)
    tol = top.number("singular_det_tol", 1e-6, positive=True)
    links = [_link(t) for t in top.tables("link")]
    by_name = {link.name: link for link in links}
    joints = [_joint(t, by_name) for t in top.tables("joint")]
    loops = []
    for t in top.tables("loop"):
        loop = Loop(a=point_ref(t.raw("a"), f"{t.where}.a", by_name),
                    b=point_ref(t.raw("b"), f"{t.where}.b", by_name))
        if loop.a.link == loop.b.link:
            raise SpecError(f"{t.where}: a loop must join two different links")
        t.done()
        loops.append(loop)

    coords = [j.name for j in joints]
    independent = top.raw("independent", [j.name for j in joints if j.actuated])
    if not isinstance(independent, list) or not all(isinstance(c, str) for c in independent):
        raise SpecError(f"{where}: independent: expected a list of joint names")
    for c in independent:
        if c not in coords:
            raise SpecError(f"{where}: independent: no joint named {c!r}")
    assembly = assembly_rule(top.table("assembly"), by_name, len(coords))
    sigma = sigma_options(top.table("sigma"))
    outputs = poses.parse(top.raw("outputs", None), f"{where}: outputs",
                          {link.name: link.point_names for link in links})
    top.done()
    mech = Mechanism(name, description, tuple(links), tuple(joints), tuple(loops), tuple(independent),
                     (gravity[0], gravity[1]), assembly, tol, sigma, where, outputs)
    check_structure(mech, 2 * len(mech.loops))     # two equations per planar loop
    return mech


def check_structure(mech: Any, n_equations: int, extra_names: tuple[str, ...] = ()) -> None:
    """Names unique (links, coordinates, `extra_names`, the mechanism's), every link driven by one joint,
    chains rooted at the base, and the coordinates less the loops' `n_equations` equations leaving as many
    degrees of freedom as there are independent coordinates (planar or spatial: `mech` is either)."""
    where = mech.source
    seen: set[str] = set()
    for n in [link.name for link in mech.links] + list(mech.coordinates) + list(extra_names) + [mech.name]:
        if n in seen:
            raise SpecError(f"{where}: the name {n!r} is used twice")
        seen.add(n)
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
    if n - len(mech.independent) != n_equations:
        raise SpecError(f"{where}: {n} coordinates and {n_equations} loop equations leave {n - n_equations} "
                        f"degrees of freedom, but {len(mech.independent)} independent coordinates are chosen")


def prismatic_joints(mech: Any) -> tuple[int, ...]:
    """The 1-based independent coordinates of `mech` that are prismatic (drawn in m, not deg)."""
    return tuple(i + 1 for i, c in enumerate(mech.independent)
                 if mech.coordinate_kinds[mech.coordinates.index(c)] == "prismatic")
