"""plant_params.py - a plant's run-time inertial parameters (issue 14 §1): resolved from sweep values, folded.

The generated plant takes its inertial parameters at run time (the C struct
<name>_plant_params; codegen.runtime.simulate.configs fills it). This module is the
data side: `nominal(mech)` is the mechanism file's values, `resolve(mech, values)` a
sweep's plant values applied to them, and `perturbed(mech, values)` the Mechanism
whose links carry the resolved parameters with the payload folded in, which is what
an analysis of "the plant" (certify) reads.

Per link: mass (kg), com (m, link frame: (x, y) planar, (x, y, z) spatial) and the
inertia about the com (kg m^2: (Izz,) planar; (xx, yy, zz, xy, xz, yz) spatial, link
axes); per joint its motor inertia (kg m^2, or kg on a prismatic joint); a payload:
a point mass (kg) at a point of one link (the link's index and the point in its frame).

The sweep keys (codegen.spec.sweep), applied in this order:
- `link.<name>.mass`, `.com`, `.inertia` set that link's value. A scalar com is the
  distance along the link (as in a planar file: (d, 0)); a scalar inertia is Izz. A
  spatial link's com and inertia are vectors and tensors: a scalar is refused there.
- `motor.<joint>.inertia` sets that joint's motor inertia.
- `scale.mass` multiplies every link mass, `scale.inertia` every link inertia (after the
  per-link values; motor inertias are not scaled).
- `payload.mass` at `payload.point` ("link.point"); the point defaults to the
  mechanism's first output (a point, or a link's com), else the first loop's point a.

Folding the payload (`fold`): a point mass m_p at r on a link of mass m, com c and
inertia I about c is the same rigid body as one of mass M = m + m_p, com
c' = (m c + m_p r) / M and inertia I + m (|d|^2 E - d d^T) + m_p (|e|^2 E - e e^T) about
c', with d = c - c', e = r - c' (the parallel-axis theorem; planar: I + m|d|^2 + m_p|e|^2).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from collections.abc import Mapping

from codegen.spec.errors import SpecError, number
from codegen.spec.mechanism_common import LinkLike, Mechanism

# the spatial inertia's six entries, in the order of the C struct (and of `PlantParams.inertia`)
SPATIAL_INERTIA = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@dataclass(frozen=True)
class PlantParams:
    """A plant's inertial parameters (units in the module docstring), one entry per link or joint, in file order."""

    mass: tuple[float, ...]
    com: tuple[tuple[float, ...], ...]
    inertia: tuple[tuple[float, ...], ...]
    motor_inertia: tuple[float, ...]
    payload_mass: float = 0.0
    payload_link: int = 0
    payload_point: tuple[float, ...] = ()


def dimension(mech: Mechanism) -> int:
    """2 for a planar mechanism, 3 for a spatial one."""
    return getattr(mech, "dimension", 2)


def _inertia(mech: Mechanism, link: LinkLike) -> tuple[float, ...]:
    inertia = link.inertia
    if dimension(mech) == 2:
        assert isinstance(inertia, (int, float)), "a planar link's inertia is one number"
        return (float(inertia),)
    assert not isinstance(inertia, (int, float)), "a spatial link's inertia is a tensor"
    return tuple(float(inertia[r][c]) for r, c in SPATIAL_INERTIA)


def default_payload_point(mech: Mechanism) -> str:
    """"link.point" where a payload sits unless `payload.point` says: see the module docstring."""
    for out in mech.outputs:
        link, point = getattr(out, "link", None), getattr(out, "point", None)
        if link is not None:
            return f"{link}.{point or 'com'}"
    if mech.loops:
        return f"{mech.loops[0].a.link}.{mech.loops[0].a.point}"
    return f"{mech.links[0].name}.tip"


def _point(mech: Mechanism, ref: str, where: str) -> tuple[int, tuple[float, ...]]:
    names = [link.name for link in mech.links]
    link, _, point = ref.partition(".")
    if link not in names or point not in mech.links[names.index(link)].point_names:
        raise SpecError(f"{where}: payload.point {ref!r} is not a point \"link.point\" of {mech.name!r}")
    i = names.index(link)
    return i, tuple(float(x) for x in mech.links[i].point(point))


def nominal(mech: Mechanism) -> PlantParams:
    """The mechanism file's inertial parameters, with no payload (at the default payload point)."""
    link, point = _point(mech, default_payload_point(mech), mech.source or mech.name)
    return PlantParams(tuple(float(k.mass) for k in mech.links), tuple(tuple(float(x) for x in k.com)
                                                                      for k in mech.links),
                       tuple(_inertia(mech, k) for k in mech.links),
                       tuple(float(j.motor_inertia) for j in mech.joints), 0.0, link, point)


def _finite(where: str, key: str, v: object, nonneg: bool = True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (nonneg and v < 0):
        raise SpecError(f"{where}: {key}: expected a finite{' non-negative' if nonneg else ''} number, got {number(v)}")
    return float(v)


def resolve(mech: Mechanism, values: Mapping[str, object], where: str = "plant") -> PlantParams:
    """The nominal parameters with the sweep's plant values applied (module docstring); SpecError naming the key."""
    base = nominal(mech)
    mass, com, inertia = list(base.mass), list(base.com), list(base.inertia)
    motor = list(base.motor_inertia)
    links, joints = [k.name for k in mech.links], [j.name for j in mech.joints]
    spatial = dimension(mech) == 3
    known = {"payload.mass", "payload.point", "scale.mass", "scale.inertia"}
    for key, v in values.items():
        parts = key.split(".")
        if key in known:
            continue
        if len(parts) == 3 and parts[0] == "link" and parts[1] in links and parts[2] in ("mass", "com", "inertia"):
            i = links.index(parts[1])
            if parts[2] == "mass":
                mass[i] = _finite(where, key, v)
            elif spatial:
                raise SpecError(f"{where}: {key}: a spatial link's {parts[2]} is a "
                                f"{'vector' if parts[2] == 'com' else 'tensor'}, not one number (sweep "
                                "scale.inertia, or edit the mechanism file)")
            elif parts[2] == "com":
                com[i] = (_finite(where, key, v, nonneg=False), 0.0)
            else:
                inertia[i] = (_finite(where, key, v),)
        elif len(parts) == 3 and parts[0] == "motor" and parts[1] in joints and parts[2] == "inertia":
            motor[joints.index(parts[1])] = _finite(where, key, v)
        else:
            raise SpecError(f"{where}: unknown plant parameter {key!r} for {mech.name!r}")
    if "scale.mass" in values:
        s = _finite(where, "scale.mass", values["scale.mass"])
        mass = [m * s for m in mass]
    if "scale.inertia" in values:
        s = _finite(where, "scale.inertia", values["scale.inertia"])
        inertia = [tuple(x * s for x in i) for i in inertia]
    link, point = base.payload_link, base.payload_point
    if "payload.point" in values:
        if not isinstance(values["payload.point"], str):
            raise SpecError(f"{where}: payload.point: expected \"link.point\", got {values['payload.point']!r}")
        link, point = _point(mech, values["payload.point"], where)
    payload = _finite(where, "payload.mass", values.get("payload.mass", 0.0))
    return PlantParams(tuple(mass), tuple(com), tuple(inertia), tuple(motor), payload, link, point)


def _tensor(entries: tuple[float, ...]) -> list[list[float]]:
    out = [[0.0] * 3 for _ in range(3)]
    for (r, c), x in zip(SPATIAL_INERTIA, entries):
        out[r][c] = out[c][r] = x
    return out


def fold(pp: PlantParams) -> PlantParams:
    """The same plant with its payload folded into its link (parallel-axis theorem; module docstring); no payload."""
    if pp.payload_mass == 0.0:
        return dataclasses.replace(pp, payload_mass=0.0)
    i, mp, r = pp.payload_link, pp.payload_mass, pp.payload_point
    m, c = pp.mass[i], pp.com[i]
    big = m + mp
    cn = tuple((m * a + mp * b) / big for a, b in zip(c, r))
    d = [a - b for a, b in zip(c, cn)]
    e = [a - b for a, b in zip(r, cn)]
    inertia: tuple[float, ...]
    if len(c) == 2:
        inertia = (pp.inertia[i][0] + m * (d[0] ** 2 + d[1] ** 2) + mp * (e[0] ** 2 + e[1] ** 2),)
    else:
        tensor = _tensor(pp.inertia[i])
        for w, v in ((m, d), (mp, e)):
            n2 = sum(x * x for x in v)
            for a in range(3):
                for b in range(3):
                    tensor[a][b] += w * ((n2 if a == b else 0.0) - v[a] * v[b])
        inertia = tuple(tensor[a][b] for a, b in SPATIAL_INERTIA)
    put = lambda xs, x: xs[:i] + (x,) + xs[i + 1:]  # noqa: E731 - one entry replaced
    return dataclasses.replace(pp, mass=put(pp.mass, big), com=put(pp.com, cn), inertia=put(pp.inertia, inertia),
                               payload_mass=0.0)


def with_params(mech: Mechanism, pp: PlantParams) -> Mechanism:
    """`mech` with its links' and motors' inertial parameters replaced by `pp`'s, the payload folded in first."""
    pp = fold(pp)
    links = []
    for k, m, c, i in zip(mech.links, pp.mass, pp.com, pp.inertia):
        links.append(dataclasses.replace(k, mass=m, com=tuple(c),
                                         inertia=i[0] if dimension(mech) == 2 else
                                         tuple(tuple(row) for row in _tensor(i))))
    joints = tuple(dataclasses.replace(j, motor_inertia=x) for j, x in zip(mech.joints, pp.motor_inertia))
    return dataclasses.replace(mech, links=tuple(links), joints=joints)


def perturbed(mech: Mechanism, values: Mapping[str, object], where: str = "plant") -> Mechanism:
    """The Mechanism of the plant a sweep run simulates: `with_params(mech, resolve(mech, values))`."""
    return with_params(mech, resolve(mech, values, where)) if values else mech
