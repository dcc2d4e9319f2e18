"""test_redundant_loops.py - a loop whose equations follow from the others is refused by name (issue 11, item 10).

Each mechanism below has a consistent count (coordinates − 2 × loops = actuated
joints) but loops that do not determine every dependent coordinate. Before the
fix the parallelogram ended in `TypeError: Cannot convert expression to float`
(exit 1) and the others in messages about singular or unclosed references; now
each is one line, exit 2, naming the redundant loop (or the undetermined joint).

The references are built from the geometry here (circle intersections), not from
ccgen, and checked to close with the independent numpy model.
"""
from __future__ import annotations

import copy
import math
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

import numeric_generic as ng
from codegen.spec import mechanism
from codegen.spec.errors import SpecError
from codegen.derive.derivation import derivation
from helpers import CCGEN, ROOT, toml_text

MYLINK = ROOT / "tests" / "data" / "mylink.toml"


def _link(name: str, mass: float, length: float, **extra) -> dict:
    return {"name": name, "mass": mass, "length": length, **extra}


def _joint(name: str, link: str, parent: str, **extra) -> dict:
    out = {"name": name, "link": link, "parent": parent, "actuated": False, **extra}
    if parent == "base":
        out.setdefault("position", [0.0, 0.0])
    return out


def _fourbar_closure(q: float) -> tuple[float, float]:
    """mylink at crank angle q: the coupler's angle relative to the crank and the rocker's angle, rad."""
    a = 0.15 * np.array([math.cos(q), math.sin(q)])
    pivot = np.array([0.45, 0.0])
    d = pivot - a
    dist = float(np.hypot(*d))
    x = (dist**2 + 0.4**2 - 0.35**2) / (2 * dist)
    p = a + x * d / dist + math.sqrt(0.4**2 - x**2) * np.array([-d[1], d[0]]) / dist   # rocker tip above
    coupler = math.atan2(p[1] - a[1], p[0] - a[0])
    return coupler - q, math.atan2(p[1] - pivot[1], p[0] - pivot[0])


def mylink_with_pair(parent_1: str, parent_2: str, reference: bool = True) -> dict:
    """mylink plus links e1 (on parent_1's tip) and e2 (on parent_2's tip), equally long, loop e1.tip = e2.tip.

    When the two parents' tips coincide (coupler and rocker, closed by loop 0) or are
    one point (both the crank), e1 and e2 turn about one point: the second loop only
    fixes the difference of their angles.
    """
    data = tomllib.loads(MYLINK.read_text(encoding="utf-8"))
    data["name"] = "pair"
    data["link"] += [_link("e1", 0.1, 0.2), _link("e2", 0.1, 0.2)]
    data["joint"] += [_joint("e1j", "e1", parent_1), _joint("e2j", "e2", parent_2)]
    data["loop"].append({"a": "e1", "b": "e2"})
    if reference:
        q = 1.0
        b, c = _fourbar_closure(q)
        absolute = {"crank": q, "coupler": q + b, "rocker": c}
        theta = 0.3                         # the pair's common absolute angle, rad
        data["assembly"] = {"reference": [q, b, c, theta - absolute[parent_1], theta - absolute[parent_2]]}
    else:
        data.pop("assembly")
    return data


def parallelogram(reference: bool = True) -> dict:
    """A parallelogram (crank, coupler, rocker of 0.2, 0.3, 0.2 m) with a third crank to the coupler's middle.

    The third crank repeats what the rocker already imposes, so loop 1 is redundant; a
    pendulum on the rocker, in no loop, makes the count consistent.
    """
    data = {
        "name": "parallelogram", "gravity": [0.0, -9.81],
        "link": [_link("crank", 0.3, 0.2), _link("coupler", 0.4, 0.3, points={"mid": [0.15, 0.0]}),
                 _link("rocker", 0.3, 0.2), _link("middle", 0.3, 0.2), _link("pendulum", 0.1, 0.1)],
        "joint": [{**_joint("a", "crank", "base"), "actuated": True}, _joint("b", "coupler", "crank"),
                  _joint("c", "rocker", "base", position=[0.3, 0.0]),
                  _joint("m", "middle", "base", position=[0.15, 0.0]), _joint("p", "pendulum", "rocker")],
        "loop": [{"a": "coupler", "b": "rocker"}, {"a": "coupler.mid", "b": "middle"}],
    }
    if reference:
        data["assembly"] = {"reference": [1.0, -1.0, 1.0, 1.0, 0.3]}   # the coupler level, every crank at 1 rad
    return data


CASES = {
    # name: (file data, the text the one-line message must contain)
    "newton": (mylink_with_pair("coupler", "rocker"), "loop 1 (e1.tip = e2.tip) is redundant"),
    "closed_form": (mylink_with_pair("crank", "crank"), "loop 1 (e1.tip = e2.tip) is redundant"),
    "parallelogram": (parallelogram(), "loop 1 (coupler.mid = middle.tip) is redundant"),
    "closed_form_no_reference": (mylink_with_pair("crank", "crank", reference=False),
                                 "loop 1 (e1.tip = e2.tip) is redundant"),
    "parallelogram_no_reference": (parallelogram(reference=False), "joint 'p' is dependent but in no loop"),
}


def _toml(data: dict) -> str:
    return toml_text(data)


@pytest.mark.parametrize("case", ["newton", "closed_form", "parallelogram"])
def test_the_references_close_and_the_loops_are_rank_deficient_there(case):
    """The premise, from the independent model: φ = 0 at the reference and φ_q' has rank 3 < 4."""
    data, _ = CASES[case]
    mech = mechanism.parse(copy.deepcopy(data), f"{case}.toml")
    qp = np.array(mech.assembly.reference)
    assert np.max(np.abs(ng.phi(mech, qp))) < 1e-12          # rounding of a few trigonometric terms
    assert len(mech.coordinates) - 2 * len(mech.loops) == len(mech.independent)
    assert np.linalg.matrix_rank(ng.phi_jacobian(mech, qp), tol=1e-9) == 3


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_redundant_loop_is_refused_by_name(case):
    data, expected = CASES[case]
    mech = mechanism.parse(copy.deepcopy(data), f"{case}.toml")
    with pytest.raises(SpecError, match=r"^" + f"{case}.toml: ") as info:
        derivation(mech)
    assert expected in str(info.value)


def test_the_cli_says_so_on_one_line_with_exit_2(tmp_path: Path):
    data, expected = CASES["parallelogram"]
    path = tmp_path / "parallelogram.toml"
    path.write_text(_toml(data), encoding="utf-8")
    out = tmp_path / "gen"
    res = subprocess.run([*CCGEN, "generate", "--mechanism", str(path), "--output-dir", str(out), "--quiet"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0] and "Traceback" not in res.stderr
    assert not (out / "parallelogram").exists()          # nothing written
