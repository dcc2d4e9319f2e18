"""test_spec_bounds.py - mechanism files with numbers too small to mean anything, a link named base, and
errors that name what the file says."""
from __future__ import annotations

from pathlib import Path

import pytest

from helpers import ROOT

MYLINK = (ROOT / "tests" / "data" / "mylink.toml").read_text()


def _load(tmp_path: Path, old: str, new: str):
    from codegen.spec import mechanism
    assert old in MYLINK
    (tmp_path / "m.toml").write_text(MYLINK.replace(old, new, 1))
    return mechanism.load(str(tmp_path / "m.toml"))


@pytest.mark.parametrize("old,new,key", [
    ("length = 0.15", "length = 1e-300", "link[0].length"),          # D11 was 0 with status 0
    ("length = 0.15", "length = 5e-7", "link[0].length"),
    ("mass = 0.3", "mass = 1e-300", "link[0].mass"),
    ("mass = 0.3", "mass = 1e-12", "link[0].mass"),
    ("length = 0.15", "length = 0.15\ncom = 1e-200", "link[0].com"),
    ("length = 0.15", "length = 0.15\n[link.points]\np2 = [1e-9, 0.0]", "[points].p2"),
])
def test_tiny_numbers_are_refused(tmp_path: Path, old: str, new: str, key: str):
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError, match=r"too small to be meaningful") as exc:
        _load(tmp_path, old, new)
    assert key in str(exc.value)


def test_the_bounds_themselves_are_accepted(tmp_path: Path):
    """A micrometre and a microgram are the smallest accepted non-zero values (the bound is stated, inclusive)."""
    from codegen.spec.mechanism import MIN_LENGTH, MIN_MASS
    mech = _load(tmp_path, "mass = 0.3\nlength = 0.15", f"mass = {MIN_MASS!r}\nlength = {MIN_LENGTH!r}")
    assert mech.links[0].mass == MIN_MASS and mech.links[0].length == MIN_LENGTH


def test_a_link_named_base_is_refused(tmp_path: Path):
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError, match=r"link\[0\]\.name: 'base' is the ground's name"):
        _load(tmp_path, 'name = "crank"', 'name = "base"')


def test_default_inertia_error_names_the_keys_written(tmp_path: Path):
    """The file gives mass and length but no inertia: the error must name mass and length, not inertia."""
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError) as exc:
        _load(tmp_path, "mass = 0.3\nlength = 0.15", "mass = 1e11\nlength = 100.0")
    text = str(exc.value)
    assert "mass" in text and "length" in text and "default inertia" in text
    assert "link[0].inertia" not in text
    # with inertia written, a too-large value names inertia
    with pytest.raises(SpecError, match=r"link\[0\]\.inertia"):
        _load(tmp_path, "length = 0.15", "length = 0.15\ninertia = 1e13")


SPINNER = """
[[link]]
name = "spinner"                 # turns about its own centre of mass and has no inertia: no kinetic energy
mass = 0.1
com = [0.0, 0.0]
inertia = 0.0

[[joint]]
name = "w"
link = "spinner"
parent = "base"
position = [0.0, 0.5]
actuated = true
"""


def test_singular_inertia_is_a_status(tmp_path: Path):
    """A coordinate that moves no mass makes D singular (D22 = 0 exactly): forward dynamics and the plant
    must say so, not answer q̈ = u for it (the LDLᵀ solve used to put 1 for the zero pivot)."""
    from codegen.spec import mechanism
    from codegen.pipeline import library_for
    text = MYLINK.replace("[[joint]]", SPINNER.strip() + "\n\n[[joint]]", 1)
    (tmp_path / "spin.toml").write_text(text.replace('name = "mylink"', 'name = "spin"'))
    mech = mechanism.load(str(tmp_path / "spin.toml"))
    assert mech.independent == ("w", "a")            # the spinner's joint comes first in the file
    lib = library_for(mech, generated=tmp_path / "generated", build=tmp_path / "build")
    q, qd, u = [[0.2, 0.4]], [[0.3, 0.1]], [[0.7, 0.05]]
    res = lib.model(q, qd)
    assert res["status"][0] == 0 and res["D"][0][0, 0] == 0.0 and res["D"][0][1, 1] > 0   # the model itself is fine
    qdd, st = lib.forward_dynamics(q, qd, u)
    assert st[0] == 13 and not qdd.any()            # SINGULAR_INERTIA, zeros
    # the regular case next to it: give the spinner an inertia and the same call succeeds
    text2 = text.replace("inertia = 0.0", "inertia = 1e-3").replace('name = "mylink"', 'name = "spin2"')
    (tmp_path / "spin2.toml").write_text(text2)
    lib2 = library_for(mechanism.load(str(tmp_path / "spin2.toml")), generated=tmp_path / "generated",
                       build=tmp_path / "build")
    qdd2, st2 = lib2.forward_dynamics(q, qd, u)
    assert st2[0] == 0
    assert abs(qdd2[0][0] - 0.7 / 1e-3) < 1e-9 * 700          # the spinner alone: u / I, decoupled
