"""sweep.py - the sweep file of issue 14 §2: its schema, validation, the runs it stands for and their draws.

A sweep names a base experiment and the keys to vary: `[grid]` lists values whose
Cartesian product (in file order, the last key fastest) gives the grid points j;
`[random]` draws `samples` runs i at every grid point, uniform in [lo, hi]. Draw i of
grid point j uses its own generator, PCG64(SeedSequence([seed, j, i])), so a run's
values depend only on (seed, j, i): never on which process computes it or in which
chunk. Run r is grid point r // samples, sample r % samples. The settling band is
`settle_deg` (default 1 degree) on a revolute coordinate and `settle_m` (default
0.001 m) on a prismatic one.

Keys are dotted paths. An experiment key must exist in the base experiment file's
own TOML table (a value, not a table; `mechanism` cannot be swept); a key absent
from the base file is refused even where the experiment schema would accept it, so
that every swept key has a base value to take its shape from. A key whose base
value is a list of L numbers (kp, goal_deg, ...) is per joint: a scalar applies
to every joint, a list of L numbers gives one per joint; its columns are
`key[1]`..`key[L]`; in [random], [lo, hi] draws each of its L columns
independently. Every grid value is checked by parsing the base experiment
with that one value applied, as are both ends of every random range.

Plant parameters (`payload.mass`, `payload.point`, `scale.mass`, `scale.inertia`,
`link.<name>.mass`, `link.<name>.com`, `link.<name>.inertia`, `motor.<joint>.inertia`)
are accepted and checked against the mechanism's links and joints, and kept apart
by `apply`; codegen.spec.plant_params says how each applies to the plant (the
run-time parameters of §1; the controller keeps its nominal model). Each is one
number (a mass in kg, a scale factor, the com as in a planar mechanism file: the
distance along the link in m, the inertia about the com in kg m^2 or kg; a spatial
link's com and inertia are refused as scalars), except `payload.point`, a grid-only
string "link.point" naming a point of the mechanism.
"""
from __future__ import annotations

import copy
import dataclasses
import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.spec import experiment as experiment_mod
from codegen.spec import plant_params
from codegen.spec.errors import SpecError
from codegen.spec.mechanism_common import Mechanism
from codegen.spec.toml_schema import MAGNITUDE_LIMIT, Table, TomlTable, TomlValue, read_toml

DEFAULT_SETTLE_DEG = 1.0
DEFAULT_SETTLE_M = 0.001                    # 1 mm: the band of a prismatic coordinate (the Stewart's legs)
SCALE_KEYS = ("scale.mass", "scale.inertia")
LINK_FIELDS = ("mass", "com", "inertia")
# One swept key's value in a run: a number, a string or a bool (as the base value), or one number per joint.
Value = float | int | str | bool | tuple[float, ...]


@dataclass(frozen=True)
class Axis:
    """One swept key: its base shape (width: None for a scalar, L for a list of L) and plant/experiment kind."""

    key: str
    width: int | None
    plant: bool
    values: tuple[Value, ...] = ()          # [grid]: the values, each a scalar or a tuple of `width`
    lo: tuple[float, ...] = ()              # [random]: per column
    hi: tuple[float, ...] = ()

    @property
    def columns(self) -> tuple[str, ...]:
        """The result columns of this key: its dotted name, or `key[1]`..`key[L]` per joint."""
        return (self.key,) if self.width is None else tuple(f"{self.key}[{i + 1}]" for i in range(self.width))


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the base experiment (parsed and as its raw table), settle band and the swept keys."""

    source: str
    experiment_path: Path
    base: TomlTable                         # the base experiment's TOML table, as read
    experiment: experiment_mod.Experiment
    settle_deg: float
    grid: tuple[Axis, ...]
    random: tuple[Axis, ...]
    samples: int                            # 1 without [random]
    seed: int
    settle_m: float = DEFAULT_SETTLE_M      # the settling band of a prismatic coordinate (m)
    path: Path | None = dataclasses.field(default=None, repr=False, compare=False)   # the sweep file, absolute

    @property
    def inputs(self) -> tuple[tuple[str, Path], ...]:
        """Every file the sweep reads, as (label, path): itself, its base experiment and that one's mechanism."""
        own = (("SWEEP.toml", self.path),) if self.path is not None else ()
        return own + tuple((f"{label} of {self.source}" if label == "experiment" else label, p)
                           for label, p in self.experiment.inputs)

    @property
    def grid_size(self) -> int:
        """Grid points: the product of the grid's list lengths (1 without [grid])."""
        return math.prod(len(a.values) for a in self.grid)

    @property
    def n_runs(self) -> int:
        return self.grid_size * self.samples

    @property
    def columns(self) -> tuple[str, ...]:
        """The swept keys' result columns, grid keys then random keys, each in file order."""
        return tuple(c for a in self.grid + self.random for c in a.columns)


@dataclass(frozen=True)
class Point:
    """One run of a sweep: its number, grid point and sample, and the value of every swept key."""

    run: int
    grid_index: int
    sample: int
    values: dict[str, Value]                # key -> scalar, string or tuple (per joint)

    def row(self, sweep: Sweep) -> dict[str, object]:
        """The result row's leading columns: run, grid_index, sample, then one per swept column."""
        out: dict[str, object] = {"run": self.run, "grid_index": self.grid_index, "sample": self.sample}
        for a in sweep.grid + sweep.random:
            v = self.values[a.key]
            out.update(zip(a.columns, v if isinstance(v, tuple) else (v,)))    # a tuple: per joint
        return out


def _flat(data: TomlTable, prefix: str = "") -> list[tuple[str, TomlValue]]:
    """(dotted key, value) of a table whose keys may be quoted dotted names or nested tables, in file order."""
    out: list[tuple[str, TomlValue]] = []
    for k, v in data.items():
        out += _flat(v, f"{prefix}{k}.") if isinstance(v, dict) else [(prefix + k, v)]
    return out


def _lookup(base: TomlTable, key: str) -> tuple[bool, TomlValue]:
    node: TomlValue = base
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return False, None
        node = node[part]
    return True, node


def _plant_key(where: str, key: str, mech: Mechanism) -> bool:
    """Whether `key` is a plant parameter; SpecError if it looks like one but names no link or joint."""
    parts = key.split(".")
    if key in ("payload.mass", "payload.point") or key in SCALE_KEYS:
        return True
    if parts[0] == "link" and len(parts) == 3 and parts[2] in LINK_FIELDS:
        if parts[1] not in [link.name for link in mech.links]:
            raise SpecError(f"{where}: the mechanism {mech.name!r} has no link {parts[1]!r}")
        return True
    if parts[0] == "motor" and len(parts) == 3 and parts[2] == "inertia":
        if parts[1] not in [j.name for j in mech.joints]:
            raise SpecError(f"{where}: the mechanism {mech.name!r} has no joint {parts[1]!r}")
        return True
    return False


def _number(where: str, v: object, allow_inf: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or (
            not allow_inf and not math.isfinite(v)) or (math.isfinite(v) and abs(v) > MAGNITUDE_LIMIT):
        raise SpecError(f"{where}: expected a {'' if allow_inf else 'finite '}number, got {v!r}")
    return float(v)


def _value(where: str, v: TomlValue, width: int | None, like: TomlValue) -> Value:
    """One grid value in the base value's shape: per-joint lists broadcast a scalar; strings and bools kept."""
    if width is not None:
        if isinstance(v, list):
            if len(v) != width:
                raise SpecError(f"{where}: expected a number or a list of {width} numbers, got {v!r}")
            return tuple(_number(where, x, allow_inf=True) for x in v)
        return (_number(where, v, allow_inf=True),) * width
    if isinstance(like, (str, bool, int)) and not isinstance(like, float):
        if type(v) is not type(like):                   # an int key (encoder_counts) takes ints only
            raise SpecError(f"{where}: expected a {type(like).__name__} like the base value {like!r}, got {v!r}")
        return v
    return _number(where, v, allow_inf=True)


def _axis(where: str, key: str, sweep_base: TomlTable, mech: Mechanism) -> tuple[int | None, bool, TomlValue]:
    """(width, plant, base value) of a swept key; SpecError naming it if it is unknown."""
    if key == "mechanism":
        raise SpecError(f"{where}: 'mechanism' cannot be swept (one sweep, one mechanism)")
    if key.split(".")[0] not in sweep_base and _plant_key(where, key, mech):
        return None, True, None
    found, like = _lookup(sweep_base, key)
    if not found:
        raise SpecError(f"{where}: unknown key '{key}': not a key of the base experiment nor a plant parameter")
    if isinstance(like, dict):
        raise SpecError(f"{where}: '{key}' is a table of the base experiment; sweep one of its keys")
    if isinstance(like, list):
        return len(like), False, like
    return None, False, like


def _check(sweep_base: TomlTable, key: str, value: TomlValue, where: str, base_dir: Path) -> None:
    """Parse the base experiment with one value applied: a value the experiment refuses is refused here."""
    table, _ = apply(sweep_base, {key: value})
    try:
        experiment_mod.parse(table, "experiment", base_dir)
    except SpecError as exc:
        raise SpecError(f"{where}: {value!r} makes an invalid experiment: {exc}") from None


def _plant_value(where: str, key: str, v: TomlValue, mech: Mechanism) -> Value:
    if key == "payload.point":
        points = [f"{link.name}.{p}" for link in mech.links for p in link.point_names]
        if not isinstance(v, str) or v not in points:
            raise SpecError(f"{where}: expected a point \"link.point\" of {mech.name!r}, got {v!r}")
        return v
    x = _number(where, v)
    if x < 0 or (key in SCALE_KEYS and x == 0):
        raise SpecError(f"{where}: expected a {'positive' if key in SCALE_KEYS else 'non-negative'} number, "
                        f"got {v!r}")
    plant_params.resolve(mech, {key: x}, where)     # what the plant will be given: refused here, not in a worker
    return x


def load(path: str | Path) -> Sweep:
    """Load and validate a sweep file; every error is a SpecError naming the file and the key (exit 2)."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: no such sweep file")
    where = path.name
    top = Table(read_toml(path), where)
    spec = top.string("experiment")
    candidate = path.parent / spec
    try:
        exp_path = experiment_mod.resolve(candidate if candidate.is_file() else spec)
        base = read_toml(exp_path)
        exp = dataclasses.replace(experiment_mod.parse(copy.deepcopy(base), exp_path.name, exp_path.parent),
                                  path=exp_path.absolute())
    except SpecError as exc:
        raise SpecError(f"{where}: experiment: {exc}") from None
    settle = top.number("settle_deg", DEFAULT_SETTLE_DEG, positive=True)
    settle_m = top.number("settle_m", DEFAULT_SETTLE_M, positive=True)
    mech, base_dir = exp.mech, exp_path.parent

    grid_t = top.table("grid")
    grid = []
    for key, vals in _flat(grid_t.data):
        kw = f"{where}: [grid].{key}"
        width, plant, like = _axis(kw, key, base, mech)
        if not isinstance(vals, list) or not vals:
            raise SpecError(f"{kw}: expected a non-empty list of values, got {vals!r}")
        if plant:
            values = tuple(_plant_value(kw, key, v, mech) for v in vals)
        else:
            values = tuple(_value(kw, v, width, like) for v in vals)
            for v in values:
                _check(base, key, list(v) if isinstance(v, tuple) else v, kw, base_dir)
        grid.append(Axis(key, width, plant, values))
    grid_t.used |= set(grid_t.data)

    rnd_t = top.table("random")
    random, samples, seed = [], 1, 0
    if "random" in top.data:
        samples = rnd_t.integer("samples")
        if samples < 1:
            raise SpecError(f"{where}: [random].samples: expected a positive integer, got {samples!r}")
        seed = rnd_t.integer("seed", nonneg=True)
        for key, rng in _flat({k: v for k, v in rnd_t.data.items() if k not in ("samples", "seed")}):
            kw = f"{where}: [random].{key}"
            if key in [a.key for a in grid]:
                raise SpecError(f"{kw}: '{key}' is already in [grid]")
            if key == "payload.point":
                raise SpecError(f"{kw}: a point cannot be drawn; list its points in [grid]")
            width, plant, like = _axis(kw, key, base, mech)
            if not plant and (isinstance(like, (str, bool, int)) or (width is not None and not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in like))):
                raise SpecError(f"{kw}: only real-valued keys can be drawn, the base value is {like!r}")
            if not isinstance(rng, list) or len(rng) != 2:
                raise SpecError(f"{kw}: expected a range [lo, hi], got {rng!r}")
            lo, hi = _number(kw, rng[0]), _number(kw, rng[1])
            if not lo <= hi:
                raise SpecError(f"{kw}: lo {lo!r} must not be above hi {hi!r}")
            for end in (lo, hi):
                if plant:
                    _plant_value(kw, key, end, mech)
                else:
                    _check(base, key, [end] * width if width is not None else end, kw, base_dir)
            k = 1 if width is None else width
            random.append(Axis(key, width, plant, (), (lo,) * k, (hi,) * k))
        rnd_t.used |= set(rnd_t.data)
    top.done()
    return Sweep(where, exp_path, base, exp, settle, tuple(grid), tuple(random), samples, seed, settle_m,
                 path.absolute())


def generator(seed: int, grid_index: int, sample: int) -> np.random.Generator:
    """The generator of draw `sample` at grid point `grid_index`: PCG64 seeded from (seed, j, i) alone."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, grid_index, sample])))


def point(sweep: Sweep, run: int) -> Point:
    """Run number `run` (0 <= run < n_runs), computed from its number alone."""
    if not 0 <= run < sweep.n_runs:
        raise IndexError(f"run {run} is outside 0..{sweep.n_runs - 1}")
    j, i = divmod(run, sweep.samples)
    values: dict[str, Value] = {}
    rest = j
    for a in reversed(sweep.grid):                 # the last grid key varies fastest, as itertools.product
        rest, k = divmod(rest, len(a.values))
        values[a.key] = a.values[k]
    values = {a.key: values[a.key] for a in sweep.grid}
    if sweep.random:
        width = sum(len(a.lo) for a in sweep.random)
        u = generator(sweep.seed, j, i).random(width)   # one uniform in [0, 1) per column, in column order
        c = 0
        for a in sweep.random:
            x = tuple(lo + (hi - lo) * float(u[c + m]) for m, (lo, hi) in enumerate(zip(a.lo, a.hi)))
            values[a.key] = x if a.width is not None else x[0]
            c += len(a.lo)
    return Point(run, j, i, values)


def points(sweep: Sweep, start: int = 0, stop: int | None = None) -> Iterator[Point]:
    """The runs start..stop-1 (default: all) in order: grid point j over the product in file order, sample i."""
    stop = sweep.n_runs if stop is None else min(stop, sweep.n_runs)
    for run in range(start, stop):
        yield point(sweep, run)


def grid_values(sweep: Sweep) -> list[dict[str, Value]]:
    """The grid points' values in grid_index order, by itertools.product (an independent route for `point`)."""
    keys = [a.key for a in sweep.grid]
    return [dict(zip(keys, combo)) for combo in itertools.product(*(a.values for a in sweep.grid))]


def is_plant_key(key: str) -> bool:
    """Whether a (validated) swept key is a plant parameter rather than an experiment key."""
    parts = key.split(".")
    return key in ("payload.mass", "payload.point") or key in SCALE_KEYS or (
        len(parts) == 3 and ((parts[0] == "link" and parts[2] in LINK_FIELDS)
                             or (parts[0] == "motor" and parts[2] == "inertia")))


def apply(base: TomlTable, values: Mapping[str, Value]) -> tuple[TomlTable, dict[str, Value]]:
    """(the experiment table for one run, its plant parameters): `base` with the experiment keys set.

    `base` is not modified. Per-joint values (tuples) become lists, as in a file.
    A key is a plant parameter unless its first part is a table of `base`.
    """
    table = copy.deepcopy(base)
    plant: dict[str, Value] = {}
    for key, v in values.items():
        parts = key.split(".")
        if parts[0] not in table and is_plant_key(key):
            plant[key] = v
            continue
        node = table
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(v) if isinstance(v, tuple) else v
    return table, plant


def run_inputs(sweep: Sweep, pt: Point) -> tuple[experiment_mod.Experiment, dict[str, Value]]:
    """(the validated experiment of one run, its plant values for `simulate.configs`).

    The base experiment's mechanism is reused, not loaded again: `mechanism` cannot be swept.
    """
    table, plant = apply(sweep.base, pt.values)
    exp = experiment_mod.parse(table, f"{sweep.source} run {pt.run}", sweep.experiment_path.parent,
                               mech=sweep.experiment.mech)
    return exp, plant


def experiment(sweep: Sweep, pt: Point) -> experiment_mod.Experiment:
    """The validated experiment of one run (without its plant values: see `run_inputs`)."""
    return run_inputs(sweep, pt)[0]
