"""test_sweep_spec.py - the sweep file of issue 14 §2: parsing, every refusal names its key, deterministic draws."""
from __future__ import annotations

import itertools
import math
import random as pyrandom
import shutil
from pathlib import Path

import numpy as np
import pytest

from codegen.spec import sweep
from codegen.spec.errors import SpecError

ROOT = Path(__file__).resolve().parent.parent
PAPER = ROOT / "experiments" / "paper.toml"

EXAMPLE = """\
experiment = "paper.toml"
settle_deg = 1.0

[grid]
"controller.kp" = [5.0, 10.0, 20.0]
"controller.kv" = [0.3, 0.65]

[random]
samples = 4
seed = 7
"payload.mass" = [0.0, 0.2]
"scale.mass" = [0.8, 1.2]
"plant.friction.coulomb" = [0.0, 0.1]
"""


def write(folder: Path, text: str, name: str = "s.toml") -> Path:
    shutil.copy(PAPER, folder / "paper.toml")
    (folder / name).write_text(text, encoding="utf-8")
    return folder / name


@pytest.fixture
def example(tmp_path):
    return sweep.load(write(tmp_path, EXAMPLE))


def test_example_parses(example):
    s = example
    assert s.settle_deg == 1.0 and s.samples == 4 and s.seed == 7
    assert s.grid_size == 6 and s.n_runs == 24
    assert [a.key for a in s.grid] == ["controller.kp", "controller.kv"]
    assert [a.values for a in s.grid] == [((5.0, 5.0), (10.0, 10.0), (20.0, 20.0)), ((0.3, 0.3), (0.65, 0.65))]
    assert [(a.key, a.plant) for a in s.random] == [("payload.mass", True), ("scale.mass", True),
                                                    ("plant.friction.coulomb", False)]
    assert s.columns == ("controller.kp[1]", "controller.kp[2]", "controller.kv[1]", "controller.kv[2]",
                         "payload.mass", "scale.mass", "plant.friction.coulomb[1]", "plant.friction.coulomb[2]")
    assert s.experiment.mechanism == "rpdr" and s.experiment_path.name == "paper.toml"


def test_order_is_the_product_in_file_order(example):
    pts = list(sweep.points(example))
    assert [p.run for p in pts] == list(range(24))
    assert [(p.grid_index, p.sample) for p in pts] == [(j, i) for j in range(6) for i in range(4)]
    combos = list(itertools.product([5.0, 10.0, 20.0], [0.3, 0.65]))   # last key fastest
    for p in pts:
        kp, kv = combos[p.grid_index]
        assert p.values["controller.kp"] == (kp, kp) and p.values["controller.kv"] == (kv, kv)
    assert [g["controller.kp"] for g in sweep.grid_values(example)] == [(kp, kp) for kp, _ in combos]


def test_draws_are_the_seeded_generator(example):
    # independent route: the generator for (seed, j, i), one uniform per column in column order
    for p in sweep.points(example):
        g = np.random.Generator(np.random.PCG64(np.random.SeedSequence([7, p.grid_index, p.sample])))
        u = g.random(4)
        assert p.values["payload.mass"] == 0.0 + 0.2 * u[0]
        assert p.values["scale.mass"] == 0.8 + (1.2 - 0.8) * u[1]   # the formula lo + (hi - lo) u, bit for bit
        assert p.values["plant.friction.coulomb"] == (0.1 * u[2], 0.1 * u[3])
        assert 0.8 <= p.values["scale.mass"] <= 1.2


def test_same_values_in_any_order_and_chunking(example):
    whole = [p.row(example) for p in sweep.points(example)]
    order = list(range(24))
    pyrandom.Random(3).shuffle(order)
    shuffled = {r: sweep.point(example, r).row(example) for r in order}
    assert [shuffled[r] for r in range(24)] == whole
    for size in (1, 5, 7, 24):
        chunked = [pt.row(example) for start in range(0, 24, size)
                   for pt in sweep.points(example, start, start + size)]
        assert chunked == whole


def test_apply_sets_experiment_keys_and_keeps_plant_aside(example):
    p = sweep.point(example, 13)
    table, plant = sweep.apply(example.base, p.values)
    assert set(plant) == {"payload.mass", "scale.mass"}
    assert table["controller"]["kp"] == list(p.values["controller.kp"])
    assert table["plant"]["friction"]["coulomb"] == list(p.values["plant.friction.coulomb"])
    assert example.base["controller"]["kp"] == [10.0, 10.0]          # the base is untouched
    exp = sweep.experiment(example, p)
    assert exp.kp == p.values["controller.kp"] and exp.friction.coulomb == p.values["plant.friction.coulomb"]
    assert exp.kv == p.values["controller.kv"]


def test_per_joint_lists_scalar_strings_and_defaults(tmp_path):
    s = sweep.load(write(tmp_path, 'experiment = "paper.toml"\n[grid]\n"controller.kp" = [[5.0, 6.0], 7]\n'
                         '"controller.law" = ["pd_simple_gravity", "pd_full_gravity"]\n"run.duration_s" = [1.0]\n'
                         '"controller.encoder_counts" = [0, 4000]\n"link.link3.mass" = [0.3]\n'
                         '"motor.q1.inertia" = [0.0]\n"payload.point" = ["link3.tip"]\n'))
    assert s.settle_deg == 1.0 and s.samples == 1 and s.random == () and s.n_runs == 8
    assert s.grid[0].values == ((5.0, 6.0), (7.0, 7.0))
    assert s.columns[:4] == ("controller.kp[1]", "controller.kp[2]", "controller.law", "run.duration_s")
    assert [a.plant for a in s.grid] == [False, False, False, False, True, True, True]
    e = sweep.experiment(s, sweep.point(s, 7))
    assert e.kp == (7.0, 7.0) and e.law == "pd_full_gravity" and e.duration_s == 1.0 and e.encoder_counts == 4000


def test_shipped_experiment_by_name_and_nested_keys(tmp_path):
    (tmp_path / "s.toml").write_text('experiment = "paper"\n[grid.controller]\nkv = [0.5]\n', encoding="utf-8")
    s = sweep.load(tmp_path / "s.toml")
    assert [a.key for a in s.grid] == ["controller.kv"] and s.n_runs == 1


REFUSED = [
    # (sweep body after the experiment line, text the one-line message must contain)
    ('[grid]\n"controller.kq" = [1.0]\n', "controller.kq"),
    ('[grid]\n"controller.torque_limit" = [1.0]\n"controller.nope.x" = [1]\n', "controller.nope.x"),
    ('[grid]\n"link.link9.mass" = [1.0]\n', "link.link9.mass"),
    ('[grid]\n"motor.q9.inertia" = [1.0]\n', "motor.q9.inertia"),
    ('[grid]\n"mechanism" = ["rpdr"]\n', "mechanism"),
    ('[grid]\n"plant.friction" = [1.0]\n', "plant.friction"),
    ('[grid]\n"controller.kp" = [[1.0, 2.0, 3.0]]\n', "controller.kp"),     # wrong per-joint length
    ('[grid]\n"controller.kp" = []\n', "controller.kp"),
    ('[grid]\n"controller.kp" = 5.0\n', "controller.kp"),
    ('[grid]\n"controller.kp" = [-1.0]\n', "controller.kp"),               # the experiment refuses it
    ('[grid]\n"controller.kp" = [nan]\n', "controller.kp"),
    ('[grid]\n"controller.law" = [3]\n', "controller.law"),
    ('[grid]\n"controller.encoder_counts" = [4000.0]\n', "controller.encoder_counts"),
    ('[random]\nsamples = 2\nseed = 1\n"controller.encoder_counts" = [0, 9000]\n', "controller.encoder_counts"),
    ('[grid]\n"payload.point" = ["link3.nowhere"]\n', "payload.point"),
    ('[grid]\n"scale.mass" = [0.0]\n', "scale.mass"),
    ('[random]\nsamples = 2\nseed = 1\n"scale.mass" = [1.2, 0.8]\n', "scale.mass"),        # lo > hi
    ('[random]\nsamples = 2\nseed = 1\n"payload.mass" = [0.0, inf]\n', "payload.mass"),    # non-finite
    ('[random]\nsamples = 2\nseed = 1\n"payload.mass" = [nan, 1.0]\n', "payload.mass"),
    ('[random]\nsamples = 2\nseed = 1\n"payload.mass" = [0.0]\n', "payload.mass"),         # not a range
    ('[random]\nsamples = 2\nseed = 1\n"payload.mass" = [-1.0, 0.0]\n', "payload.mass"),
    ('[random]\nsamples = 2\nseed = 1\n"controller.kv" = [-1.0, 0.5]\n', "controller.kv"),
    ('[random]\nsamples = 2\nseed = 1\n"controller.law" = [0, 1]\n', "controller.law"),
    ('[random]\nsamples = 2\nseed = 1\n"payload.point" = [0, 1]\n', "payload.point"),
    ('[random]\nsamples = 2\nseed = 1\n"plant.nope" = [0, 1]\n', "plant.nope"),
    ('[random]\nsamples = 0\nseed = 1\n', "samples"),
    ('[random]\nsamples = 1.5\nseed = 1\n', "samples"),
    ('[random]\nsamples = 2\n', "seed"),
    ('[random]\nsamples = 2\nseed = -1\n', "seed"),
    ('[grid]\n"controller.kp" = [1.0]\n[random]\nsamples = 2\nseed = 1\n"controller.kp" = [0, 1]\n',
     "controller.kp"),
    ('settle_deg = 0.0\n', "settle_deg"),
    ('settle_deg = inf\n', "settle_deg"),
    ('settle_deg = -1.0\n', "settle_deg"),
    ('colour = "red"\n', "colour"),
]


@pytest.mark.parametrize("body, key", REFUSED, ids=[k for _, k in REFUSED])
def test_refusals_name_the_key(tmp_path, body, key):
    path = write(tmp_path, 'experiment = "paper.toml"\n' + body)
    with pytest.raises(SpecError) as err:
        sweep.load(path)
    msg = str(err.value)
    assert key in msg and "s.toml" in msg and "\n" not in msg, msg


def test_missing_experiment(tmp_path):
    (tmp_path / "s.toml").write_text('experiment = "nowhere.toml"\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"s\.toml: experiment: .*nowhere\.toml"):
        sweep.load(tmp_path / "s.toml")
    (tmp_path / "t.toml").write_text('settle_deg = 1.0\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"t\.toml: missing key 'experiment'"):
        sweep.load(tmp_path / "t.toml")
    with pytest.raises(SpecError, match="no such sweep file"):
        sweep.load(tmp_path / "absent.toml")


def test_bounds_of_point(example):
    with pytest.raises(IndexError):
        sweep.point(example, 24)
    assert math.isclose(sweep.point(example, 23).values["controller.kp"][0], 20.0)


def test_delta_plant_keys(tmp_path):
    # a spatial mechanism: links, joints and points come from its own description
    (tmp_path / "s.toml").write_text(
        'experiment = "delta"\n[grid]\n"controller.kp" = [[20.0, 20.0, 25.0]]\n"payload.point" = ["arm1.tip"]\n'
        '[random]\nsamples = 3\nseed = 0\n"link.forearm2.mass" = [0.05, 0.07]\n"motor.theta1.inertia" = [0, 1e-3]\n',
        encoding="utf-8")
    s = sweep.load(tmp_path / "s.toml")
    assert s.columns == ("controller.kp[1]", "controller.kp[2]", "controller.kp[3]", "payload.point",
                         "link.forearm2.mass", "motor.theta1.inertia")
    table, plant = sweep.apply(s.base, sweep.point(s, 2).values)
    assert table["controller"]["kp"] == [20.0, 20.0, 25.0] and set(plant) == {
        "payload.point", "link.forearm2.mass", "motor.theta1.inertia"}
    (tmp_path / "t.toml").write_text('experiment = "delta"\n[grid]\n"link.link1.mass" = [1.0]\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"t\.toml: \[grid\]\.link\.link1\.mass: .*no link 'link1'"):
        sweep.load(tmp_path / "t.toml")
    # a spatial link's com is a vector and its inertia a tensor: a scalar is refused at load, not in a worker
    for field in ("com", "inertia"):
        (tmp_path / "u.toml").write_text(f'experiment = "delta"\n[grid]\n"link.platform.{field}" = [0.1]\n',
                                         encoding="utf-8")
        with pytest.raises(SpecError, match=rf"u\.toml: \[grid\]\.link\.platform\.{field}: .*not one number"):
            sweep.load(tmp_path / "u.toml")
