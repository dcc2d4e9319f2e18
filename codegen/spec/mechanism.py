"""mechanism.py - the mechanism description: loading a TOML file (planar or spatial), Options, the digests.

What every mechanism offers is the protocol `Mechanism` (mechanism_common.py, re-exported here); a file is
read into a frozen mechanism_planar.PlanarMechanism (`dimension = 2`, the default) or a
mechanism_spatial.SpatialMechanism (`dimension = 3`). This module imports both; neither imports it.
"""
from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

from codegen.spec import mechanism_planar, mechanism_spatial
from codegen.spec.errors import SpecError
from codegen.spec.mechanism_common import (MIN_LENGTH, MIN_MASS, POINT_AXES, Assembly, JointLike, LinkLike,
                                           LoopLike, Mechanism, PointRef, SigmaOptions, Spring, check_identifier,
                                           file_inputs, has_passive)
from codegen.spec.mechanism_planar import Joint, Link, Loop, PlanarMechanism
from codegen.spec.mechanism_spatial import SpatialMechanism
from codegen.spec.toml_schema import Table, TomlTable, read_toml

__all__ = ["BUILTIN_DIR", "MIN_LENGTH", "MIN_MASS", "POINT_AXES", "AssemblyMode", "Assembly", "Joint", "JointLike",
           "Link", "LinkLike", "Loop", "LoopLike", "Mechanism", "Options", "PlanarMechanism", "PointRef", "Real",
           "SigmaOptions", "SpatialMechanism", "Spring", "build_digest", "builtin_names", "check_identifier", "digest",
           "file_inputs", "has_passive", "is_builtin", "load", "parse", "prismatic_joints", "resolve"]

BUILTIN_DIR = Path(__file__).resolve().parent.parent / "mechanisms"   # package data: codegen/mechanisms

Real = Literal["double", "float"]              # the C real type
AssemblyMode = Literal["default", "mirror"]    # the branch of σ: the file's assembly rule, or its mirror image


@dataclass(frozen=True)
class Options:
    """Generation options; every default lives here, and every value is checked here, once."""

    assembly: AssemblyMode = "default"     # "default" or "mirror"
    real: Real = "double"                  # the C real type: "double", or "float" for single-precision FPUs

    def __post_init__(self) -> None:
        for key, allowed in (("real", get_args(Real)), ("assembly", get_args(AssemblyMode))):
            value = getattr(self, key)
            if value not in allowed:
                raise SpecError(f"{key}: {value!r} is not one of {', '.join(map(repr, allowed))}")


def digest(mech: Mechanism) -> str:
    """A fingerprint of the mechanism description (not the file's name)."""
    text = repr(dataclasses.replace(mech, source=""))
    if isinstance(mech, PlanarMechanism):       # the class was called Mechanism: every digest stays as it was
        text = "Mechanism" + text.removeprefix("PlanarMechanism")
    if mech.outputs:
        text += f"|outputs={mech.outputs!r}"
    if mech.couplings:                          # not in the repr either (mechanism_planar.PlanarMechanism)
        text += f"|couplings={mech.couplings!r}"
    senses = tuple(getattr(j, "sense", 1) for j in mech.joints)
    if any(s != 1 for s in senses):             # a joint's sense is not in its repr (mechanism_planar.Joint)
        text += f"|senses={senses!r}"
    if mech.actuators:
        text += f"|actuators={mech.actuators!r}"
    if mech.springs:
        text += f"|springs={mech.springs!r}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_digest(mech: Mechanism, options: Options) -> str:
    """A fingerprint of everything the generated code depends on: the description, the options, ccgen's version
    and the binding interface (a tree generated for another interface is stale, not reused)."""
    from codegen.version import __version__
    from codegen.spec.contract import BINDING_API
    text = f"{digest(mech)}|{options.assembly}|{options.real}|{__version__}|api{BINDING_API}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def is_builtin(mech: Mechanism) -> bool:
    """Whether `mech` is one of the shipped mechanisms, unchanged."""
    path = BUILTIN_DIR / f"{mech.name}.toml"
    return path.is_file() and mech.source == path.name and digest(load(str(path))) == digest(mech)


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

    A file with `dimension = 3` gives a mechanism_spatial.SpatialMechanism, any other a
    mechanism_planar.PlanarMechanism: both offer the fields and properties of the protocol Mechanism.
    """
    path = resolve(spec)
    return dataclasses.replace(parse(read_toml(path), path.name), path=path.absolute())


def parse(data: TomlTable, where: str) -> Mechanism:
    """Validate a parsed mechanism table, planar or spatial by its `dimension`; `where` names the file in
    error messages."""
    top = Table(data, where)
    dimension = top.raw("dimension", 2)
    if isinstance(dimension, bool) or dimension not in (2, 3) or not isinstance(dimension, int):
        raise SpecError(f"{where}: dimension: expected 2 (planar, the default) or 3 (spatial), got {dimension!r}")
    return mechanism_spatial.parse(top) if dimension == 3 else mechanism_planar.parse(top)


def prismatic_joints(mech: Mechanism) -> tuple[int, ...]:
    """The 1-based independent coordinates of `mech` that are prismatic (drawn in m, not deg)."""
    return tuple(i + 1 for i, c in enumerate(mech.independent)
                 if mech.coordinate_kinds[mech.coordinates.index(c)] == "prismatic")
