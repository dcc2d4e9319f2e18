"""mechanism.py - the mechanism description: frozen dataclasses, loading and validating TOML files."""
from __future__ import annotations

import keyword
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import SpecError
from .toml_schema import Table as _Table, read_toml

BUILTIN_DIR = Path(__file__).resolve().parent / "mechanisms"

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)


@dataclass(frozen=True)
class Link:
    """A rigid planar link.

    mass in kg, length (joint to tip) in m, com (joint to centre of mass, along
    the link) in m, inertia about the centre of mass, normal to the plane, in kg m^2.
    """

    name: str
    mass: float
    length: float
    com: float
    inertia: float


@dataclass(frozen=True)
class Joint:
    """A revolute joint driving `link`; its angle (rad) is measured from the parent's direction.

    parent is "base" (then `position`, in m, places it) or the name of a link (the
    joint then sits at that link's tip). motor_inertia (kg m^2) adds to the joint's
    own diagonal entry of D'.
    """

    name: str
    link: str
    parent: str
    position: tuple[float, float]
    actuated: bool
    motor_inertia: float


@dataclass(frozen=True)
class Loop:
    """A loop closure: the tip of link `a` coincides with the tip of link `b`."""

    a: str
    b: str


@dataclass(frozen=True)
class Mechanism:
    """A closed-chain mechanism: free system (links, joints), loop closures and coordinates.

    The free system's coordinates q' are the joint angles in `joints` order; the
    independent coordinates q are `independent` (by default the actuated joints).
    gravity is the acceleration vector in m/s^2. assembly_sign is the sign of
    det psi_q' in the default assembly mode. singular_det_tol: |det psi_q'| below
    it is reported as near-singular.
    """

    name: str
    description: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    loops: tuple[Loop, ...]
    independent: tuple[str, ...]
    gravity: tuple[float, float]
    assembly_sign: int
    singular_det_tol: float
    source: str = ""

    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the free system's coordinates q', in order."""
        return tuple(j.name for j in self.joints)

    @property
    def passive(self) -> tuple[str, ...]:
        """Names of the dependent coordinates, in q' order."""
        return tuple(c for c in self.coordinates if c not in self.independent)

    def link(self, name: str) -> Link:
        """The link called `name`."""
        return next(link for link in self.links if link.name == name)

    def joint_of(self, link: str) -> Joint:
        """The joint that drives `link`."""
        return next(j for j in self.joints if j.link == link)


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
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise SpecError(f"{spec}: no such mechanism file")
        return path
    builtin = BUILTIN_DIR / f"{spec}.toml"
    if not builtin.is_file():
        raise SpecError(f"unknown mechanism {spec!r}; built-ins: {', '.join(builtin_names())}")
    return builtin


def load(spec: str) -> Mechanism:
    """Load and validate a mechanism: a built-in name or a path to a TOML file."""
    path = resolve(spec)
    return parse(read_toml(path), path.name)


def parse(data: dict[str, Any], where: str) -> Mechanism:
    """Validate a parsed mechanism table; `where` names the file in error messages."""
    top = _Table(data, where)
    name = check_identifier(top.string("name"), f"{where}: name")
    description = top.string("description", "")
    gravity = top.vector("gravity", 2)
    tol = top.number("singular_det_tol", 1e-6, positive=True)

    links = []
    for t in top.tables("link"):
        links.append(Link(
            name=check_identifier(t.string("name"), f"{t.where}.name"),
            mass=t.number("mass", positive=True),
            length=t.number("length", positive=True),
            com=t.number("com"),
            inertia=t.number("inertia", nonneg=True),
        ))
        t.done()
    link_names = [link.name for link in links]

    joints = []
    for t in top.tables("joint"):
        parent = t.string("parent")
        joint = Joint(
            name=check_identifier(t.string("name"), f"{t.where}.name"),
            link=t.string("link"),
            parent=parent,
            position=t.vector("position", 2, (0.0, 0.0)) if parent == "base" else (0.0, 0.0),
            actuated=t.boolean("actuated"),
            motor_inertia=t.number("motor_inertia", 0.0, nonneg=True),
        )
        if joint.link not in link_names:
            raise SpecError(f"{t.where}.link: no link named {joint.link!r}")
        if parent != "base" and parent not in link_names:
            raise SpecError(f"{t.where}.parent: expected 'base' or a link name, got {parent!r}")
        if parent == joint.link:
            raise SpecError(f"{t.where}.parent: a link cannot be its own parent")
        t.done()
        joints.append(joint)

    loops = []
    for t in top.tables("loop"):
        loop = Loop(a=t.string("a"), b=t.string("b"))
        for key, value in (("a", loop.a), ("b", loop.b)):
            if value not in link_names:
                raise SpecError(f"{t.where}.{key}: no link named {value!r}")
        if loop.a == loop.b:
            raise SpecError(f"{t.where}: a loop must join two different links")
        t.done()
        loops.append(loop)

    coords = [j.name for j in joints]
    default_indep = [j.name for j in joints if j.actuated]
    independent = top.raw("independent", default_indep)
    if not isinstance(independent, list) or not all(isinstance(c, str) for c in independent):
        raise SpecError(f"{where}.independent: expected a list of joint names")
    for c in independent:
        if c not in coords:
            raise SpecError(f"{where}.independent: no joint named {c!r}")

    assembly = top.table("assembly")
    sign = assembly.number("det_sign", 1)
    if sign not in (1.0, -1.0):
        raise SpecError(f"{assembly.where}.det_sign: expected 1 or -1, got {sign!r}")
    assembly.done()
    top.done()

    mech = Mechanism(name, description, tuple(links), tuple(joints), tuple(loops), tuple(independent),
                     (gravity[0], gravity[1]), int(sign), tol, where)
    _check_structure(mech)
    return mech


def _check_structure(mech: Mechanism) -> None:
    """Names unique, every link driven by one joint, chains rooted at the base, coordinate counts consistent."""
    where = mech.source
    names = [link.name for link in mech.links] + list(mech.coordinates) + [mech.name]
    seen: set[str] = set()
    for n in names:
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
        raise SpecError(f"{where}.independent: a coordinate is listed twice")
    n_constraints = 2 * len(mech.loops)
    if len(mech.coordinates) - len(mech.independent) != n_constraints:
        raise SpecError(
            f"{where}: {len(mech.coordinates)} coordinates and {n_constraints} loop equations leave "
            f"{len(mech.coordinates) - n_constraints} degrees of freedom, but {len(mech.independent)} "
            "independent coordinates are chosen")
