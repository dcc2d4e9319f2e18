"""mechanism_forces.py - the generalized forces a mechanism file adds to its links' inertia and gravity: the
joints' springs and dampers (Spring) and the actuators' transmissions and force laws (Actuator), with their
[[joint]] keys and [[actuator]] tables read and checked (planar and spatial files alike).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from codegen.spec.errors import SpecError
from codegen.spec.toml_schema import MAGNITUDE_LIMIT, Table, check_identifier


@dataclass(frozen=True)
class Spring:
    """A joint coordinate's spring and damper, MuJoCo's joint model (its qfrc_spring and qfrc_damper): with
    x = q_i - springref and v = qdot_i on that coordinate q_i of q', the generalized force is

        Q_i = -x (stiffness + s1 x + s2 x^2) - v (damping + d1 |v| + d2 v^2),

    (s1, s2) = stiffnesspoly and (d1, d2) = dampingpoly, MuJoCo 3.17's polynomial terms (zero by default).
    stiffness in N m/rad (N/m for a prismatic coordinate), springref (the spring's rest position) in rad
    or m, damping in N m s/rad (N s/m). A mechanism lists one per coordinate that has any of them non-zero.
    """

    coordinate: str
    stiffness: float = 0.0
    springref: float = 0.0
    damping: float = 0.0
    stiffnesspoly: tuple[float, float] = (0.0, 0.0)
    dampingpoly: tuple[float, float] = (0.0, 0.0)

    @property
    def acts(self) -> bool:
        """Whether it exerts any force (springref alone does not)."""
        return bool(self.stiffness or self.damping or any(self.stiffnesspoly) or any(self.dampingpoly))


SPRING_KEYS = ("stiffness", "springref", "damping")
POLY_KEYS = ("stiffnesspoly", "dampingpoly")


def read_springs(t: Table) -> dict[str, object]:
    """A [[joint]] table's spring keys as given (stiffness, springref, damping: each a number, or a list of
    numbers, one per coordinate of the joint; stiffnesspoly, dampingpoly: two numbers), read before the joint
    itself so that its done() accepts them; joint_springs checks them once the joint's coordinates are known."""
    return {k: t.raw(k) for k in SPRING_KEYS + POLY_KEYS if k in t.data}


def joint_springs(t: Table, raw: dict[str, object], coordinates: Sequence[str]) -> tuple[Spring, ...]:
    """The springs of one joint with the given `coordinates` from `raw` (read_springs): a number applies to
    every coordinate of the joint, a list gives one per coordinate. stiffness and damping must be finite
    and >= 0, springref finite; the polynomial terms (two finite numbers each) are for a one-coordinate joint.
    Only coordinates with a non-zero value are kept."""
    values: dict[str, list[float]] = {}
    polys: dict[str, tuple[float, float]] = {}
    for key, value in raw.items():
        if key in POLY_KEYS:
            if len(coordinates) != 1:
                raise SpecError(f"{t.at(key)}: a polynomial spring or damper is for a joint of one coordinate")
            polys[key] = Table({key: value}, t.where, t.nested).vector(key, 2)
            continue
        items = value if isinstance(value, list) else [value] * len(coordinates)
        if len(items) != len(coordinates):
            raise SpecError(f"{t.at(key)}: expected a number or a list of {len(coordinates)} numbers "
                            f"(one per coordinate {', '.join(coordinates)}), got {value!r}")
        values[key] = [Table({key: x}, t.where, t.nested).number(key, nonneg=key != "springref") for x in items]
    springs = []
    for i, c in enumerate(coordinates):
        k, ref, d = (values[key][i] if key in values else 0.0 for key in SPRING_KEYS)
        sp_, dp_ = (polys.get(key, (0.0, 0.0)) for key in POLY_KEYS)
        if k or ref or d or any(sp_) or any(dp_):
            springs.append(Spring(c, k, ref, d, sp_, dp_))
    return tuple(springs)


@dataclass(frozen=True)
class Actuator:
    """An [[actuator]]: a force f along a transmission, MuJoCo's actuator with a joint or a fixed tendon.

    `tendon` is the transmission as (coordinate, coef) pairs: its length is sum coef_i q'_i (a joint
    transmission, `joint` set, is ((joint, 1.0),)). The actuator's length is L = gear * that, its moment
    arm on coordinate i is b_i = gear * coef_i, and its generalized force on q' is b f. The force law
    (the plant's; MuJoCo's gaintype fixed, biastype affine) is f = gain * ctrl + bias[0] + bias[1] L +
    bias[2] Ldot, with ctrl clamped to `ctrlrange` and then f to `forcerange` where they are given.
    """

    name: str
    tendon: tuple[tuple[str, float], ...]
    gear: float = 1.0
    gain: float = 1.0
    bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ctrlrange: tuple[float, float] | None = None
    forcerange: tuple[float, float] | None = None
    joint: str | None = None

    def moment(self, coordinates: Sequence[str]) -> tuple[float, ...]:
        """b: the moment arm on each coordinate of q' (gear * coef; zero off the transmission)."""
        arms = dict.fromkeys(coordinates, 0.0)
        for c, coef in self.tendon:
            arms[c] += self.gear * coef
        return tuple(arms[c] for c in coordinates)


def _range(t: Table, key: str) -> tuple[float, float] | None:
    """An optional [lo, hi] with lo <= hi."""
    if key not in t.data:
        return None
    lo, hi = t.vector(key, 2)
    if not lo <= hi:
        raise SpecError(f"{t.at(key)}: expected [lo, hi] with lo <= hi, got {[lo, hi]}")
    return (lo, hi)


def parse_actuators(top: Table, coordinates: Sequence[str]) -> tuple[Actuator, ...]:
    """The file's [[actuator]] tables (none: ()), each with a `joint` or a `tendon` over `coordinates`."""
    if "actuator" not in top.data:
        return ()
    out: list[Actuator] = []
    for t in top.tables("actuator"):
        name = check_identifier(t.string("name"), f"{t.where}.name")
        if name in (a.name for a in out):
            raise SpecError(f"{t.where}.name: {name!r} names two actuators")
        if ("joint" in t.data) == ("tendon" in t.data):
            raise SpecError(f"{t.where}: give its transmission as joint = \"name\" or as "
                            "tendon = [[\"joint\", coef], ...], exactly one of them")
        joint = None
        if "joint" in t.data:
            joint = t.string("joint")
            if joint not in coordinates:
                raise SpecError(f"{t.where}.joint: no coordinate named {joint!r}")
            tendon: tuple[tuple[str, float], ...] = ((joint, 1.0),)
        else:
            raw = t.raw("tendon")
            pairs: list[tuple[str, float]] = []
            if not isinstance(raw, list) or not raw:
                raise SpecError(f"{t.where}.tendon: expected a list of [joint, coef] pairs, got {raw!r}")
            for item in raw:
                if (not isinstance(item, list) or len(item) != 2 or not isinstance(item[0], str)
                        or isinstance(item[1], bool) or not isinstance(item[1], (int, float))
                        or not math.isfinite(item[1]) or abs(item[1]) > MAGNITUDE_LIMIT):
                    raise SpecError(f"{t.where}.tendon: expected [joint, coef] pairs (a name and a finite "
                                    f"number), got {item!r}")
                if item[0] not in coordinates:
                    raise SpecError(f"{t.where}.tendon: no coordinate named {item[0]!r}")
                if item[0] in (c for c, _ in pairs):
                    raise SpecError(f"{t.where}.tendon: {item[0]!r} is listed twice")
                pairs.append((item[0], float(item[1])))
            if not any(coef for _, coef in pairs):
                raise SpecError(f"{t.where}.tendon: every coefficient is zero; the actuator moves nothing")
            tendon = tuple(pairs)
        gear = t.number("gear", 1.0)
        if gear == 0.0:
            raise SpecError(f"{t.at('gear')}: a gear of 0 transmits nothing")
        act = Actuator(name, tendon, gear, t.number("gain", 1.0), t.vector("bias", 3, (0.0, 0.0, 0.0)),
                       _range(t, "ctrlrange"), _range(t, "forcerange"), joint)
        t.done()
        out.append(act)
    return tuple(out)
