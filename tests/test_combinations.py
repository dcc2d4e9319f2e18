"""test_combinations.py - every combination the format allows builds under the strict flags and agrees with
the independent model: revolute or prismatic independent coordinates, closed-form or Newton sigma, one
loop or two."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import DATA, ROOT
import numeric_generic as ng

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: derives and compiles many mechanisms


LINK = '[[link]]\nname = "{0}"\nmass = {1}\n{2}\n'
BASE = '[[joint]]\nname = "{0}"\nlink = "{1}"\nparent = "base"\nposition = [{2}, {3}]\nactuated = {4}\n'
PRISMATIC = ('[[joint]]\nname = "{0}"\nkind = "prismatic"\nlink = "{1}"\nparent = "base"\n'
             'position = [{2}, {3}]\naxis = [1.0, 0.0]\nactuated = {4}\n')
CHILD = '[[joint]]\nname = "{0}"\nlink = "{1}"\nparent = "{2}"\nat = "{3}"\nactuated = false\n'
LOOP = '[[loop]]\na = "{0}"\nb = "{1}"\n'


def _twin_fourbar() -> str:
    """One crank driving two four-bars, one on each side: revolute, closed form, two loops."""
    return "".join([
        'name = "twin"\ngravity = [0.0, -9.81]\nsingular_det_tol = 1e-6\n',
        LINK.format("crank", 0.2, "length = 0.1"), LINK.format("c1", 0.5, "length = 0.35"),
        LINK.format("r1", 0.4, "length = 0.3"), LINK.format("c2", 0.5, "length = 0.35"),
        LINK.format("r2", 0.4, "length = 0.3"),
        BASE.format("a", "crank", 0.0, 0.0, "true"), CHILD.format("b1", "c1", "crank", "tip"),
        BASE.format("e1", "r1", 0.4, 0.0, "false"), CHILD.format("b2", "c2", "crank", "tip"),
        BASE.format("e2", "r2", -0.4, 0.0, "false"),
        LOOP.format("c1.tip", "r1.tip"), LOOP.format("c2.tip", "r2.tip")])


def _slider_pair(independent: str) -> str:
    """A biglide whose first slider also carries a dyad to a base pivot: prismatic, two loops."""
    return "".join([
        'name = "pair"\ngravity = [0.0, -9.81]\nsingular_det_tol = 1e-6\n', f"independent = {independent}\n",
        LINK.format("slider1", 0.5, "com = [0.0, 0.0]"), LINK.format("slider2", 0.5, "com = [0.0, 0.0]"),
        LINK.format("arm1", 0.2, "length = 0.6"), LINK.format("arm2", 0.2, "length = 0.6"),
        LINK.format("k", 0.2, "length = 0.5"), LINK.format("h", 0.2, "length = 0.5"),
        PRISMATIC.format("s1", "slider1", -0.3, 0.0, "true"), PRISMATIC.format("s2", "slider2", 0.3, 0.0, "true"),
        CHILD.format("t1", "arm1", "slider1", "joint"), CHILD.format("t2", "arm2", "slider2", "joint"),
        CHILD.format("tk", "k", "slider1", "joint"), BASE.format("th", "h", 0.0, 0.6, "false"),
        LOOP.format("arm1.tip", "arm2.tip"), LOOP.format("k.tip", "h.tip")])


def _builtin(name: str, independent: str = "") -> str:
    """A built-in's file, with other independent coordinates when given (a top-level key, before any table)."""
    text = (ROOT / "codegen" / "mechanisms" / f"{name}.toml").read_text()
    if independent:
        text = text.replace(f'name = "{name}"', f'name = "{name}_x"\nindependent = {independent}', 1)
    return text


# (id, TOML text without its [assembly] table, q' guess for the reference configuration, or None to keep the
# text's own rule, the expected sigma kind)
CASES = [
    ("revolute-closed-1", _builtin("fourbar"), None, "closed"),
    ("prismatic-closed-1", (DATA / "biglide.toml").read_text().replace(
        'point = "arm1.tip"\naxis = "y"\nsign = 1', "det_sign = 1"), None, "closed"),
    ("revolute-closed-2", _twin_fourbar(), [0.3, 1.0, 2.0, 2.0, 1.0], "closed"),
    ("prismatic-closed-2", _slider_pair('["s1", "s2"]'), [0.0, 0.0, 1.2, 1.9, 0.7, -0.8], "closed"),
    ("revolute-newton-1", _builtin("fourbar", independent='["coupler_angle"]'), [0.5, 1.0, 2.0], "newton"),
    ("prismatic-newton-1", _builtin("slidercrank", independent='["slider_x"]'), [1.0, -1.0, 0.3], "newton"),
    ("revolute-newton-2", _builtin("rrr3"), None, "newton"),
    ("mixed-newton-2", _slider_pair('["s1", "t1"]'), [0.0, 0.0, 1.2, 1.9, 0.7, -0.8], "newton"),
]


def _with_reference(text: str, guess: list[float] | None, tmp: Path):
    """The mechanism, with [assembly] reference = the configuration that closes its loops near `guess`."""
    from codegen.spec import mechanism
    path = tmp / "mech.toml"
    if guess is None:
        path.write_text(text)
        return mechanism.load(str(path))
    head = text.split("[assembly]")[0]
    path.write_text(head)
    free = mechanism.load(str(path))
    idx = [free.coordinates.index(c) for c in free.independent]
    ref = ng.sigma(free, np.asarray(guess)[idx], guess)
    path.write_text(head + "[assembly]\nreference = [" + ", ".join(repr(float(x)) for x in ref) + "]\n")
    return mechanism.load(str(path))


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_combination_builds_strict_and_agrees(case, tmp_path: Path):
    from codegen.runtime.compile import STRICT, CFLAGS
    from codegen.pipeline import library_for
    from codegen.derive.derivation import derivation
    _, text, guess, kind = case
    assert set(STRICT) <= set(CFLAGS) and "-Werror" in STRICT      # the build below is the strict one
    mech = _with_reference(text, guess, tmp_path)
    assert derivation(mech).sig.kind == kind
    lib = library_for(mech, generated=tmp_path / "generated", build=tmp_path / "build")
    idx = [mech.coordinates.index(c) for c in mech.independent]
    if mech.assembly.reference is not None:
        centre = np.asarray(mech.assembly.reference)[idx]
    else:
        centre = np.zeros(len(idx))
    rng = np.random.default_rng(11)
    q = centre + rng.uniform(-0.15, 0.15, (60, len(idx)))
    qd = rng.uniform(-1.0, 1.0, q.shape)
    res = lib.model(q, qd)
    qdd = rng.uniform(-10.0, 10.0, q.shape)
    u, st_u = lib.inverse_dynamics(q, qd, qdd)
    assert np.array_equal(st_u, res["status"])     # inverse dynamics goes through the model's checks
    ok = np.nonzero(res["status"] == 0)[0]
    assert len(ok) >= 30, f"only {len(ok)} of 60 points near the reference evaluate"
    for k in ok:
        qp = res["qp"][k]
        assert np.max(np.abs(ng.phi(mech, qp))) < 1e-10          # the loops close (Newton tol 1e-12 m)
        ref = ng.reduced(mech, q[k], qd[k], qp)
        scale = max(1.0, float(np.max(np.abs(ref["D"]))))
        # independent routes, both rounding-limited; 1e-8 relative allows the conditioning 1/|det psi|
        assert np.allclose(res["D"][k], ref["D"], rtol=1e-8, atol=1e-12 * scale)
        assert np.allclose(res["Cqdot"][k], ref["Cqd"], rtol=1e-8, atol=1e-10)
        assert np.allclose(res["g"][k], ref["g"], rtol=1e-8, atol=1e-10)
        # u = D q̈ + C q̇ + g of the independent model, within the parts' tolerances above propagated
        terms = np.abs(ref["D"]) @ np.abs(qdd[k]) + np.abs(ref["Cqd"]) + np.abs(ref["g"])
        bound = 1e-8 * terms + 1e-12 * scale * np.abs(qdd[k]).sum() + 2e-10
        assert np.all(np.abs(u[k] - (ref["D"] @ qdd[k] + ref["Cqd"] + ref["g"])) <= bound)
