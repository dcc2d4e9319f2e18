"""test_plant_params.py - run-time plant parameters' data side: resolving sweep values, folding a payload."""
import math

import numpy as np
import pytest

from codegen import api
from codegen.spec import plant_params as pp
from codegen.spec.errors import SpecError


def _about_origin(m, c, inertia):
    """The inertia tensor about the link frame's origin (3x3), from (m, c, I about c): an independent identity."""
    c = np.array(list(c) + [0.0] * (3 - len(c)))
    if len(inertia) == 1:
        tensor = np.diag([0.0, 0.0, inertia[0]])
    else:
        tensor = np.zeros((3, 3))
        for (r, k), x in zip(pp.SPATIAL_INERTIA, inertia):
            tensor[r, k] = tensor[k, r] = x
    return tensor + m * (c @ c * np.eye(3) - np.outer(c, c))


@pytest.mark.parametrize("name, values", [
    ("rpdr", {"payload.mass": 0.3}),
    ("rpdr", {"payload.mass": 0.2, "payload.point": "link1.com", "scale.mass": 1.2}),
    ("delta", {"payload.mass": 0.25, "payload.point": "platform.c2"}),
    ("stewart", {"payload.mass": 1.5, "scale.inertia": 0.8}),
])
def test_fold_keeps_mass_first_moment_and_inertia_about_the_origin(name, values):
    mech = api.load_mechanism(name)
    raw = pp.resolve(mech, values)
    folded = pp.fold(raw)
    i = raw.payload_link
    m, c, mp = raw.mass[i], np.array(raw.com[i]), raw.payload_mass
    r = np.array(raw.payload_point)
    # a point mass adds m_p and m_p r to the zeroth and first moments, and m_p(|r|^2 E - r r^T) about the origin
    assert folded.mass[i] == pytest.approx(m + mp, rel=1e-15)
    np.testing.assert_allclose(folded.mass[i] * np.array(folded.com[i]), m * c + mp * r, rtol=1e-14, atol=1e-16)
    r3 = np.array(list(r) + [0.0] * (3 - len(r)))
    want = _about_origin(m, c, raw.inertia[i]) + mp * (r3 @ r3 * np.eye(3) - np.outer(r3, r3))
    got = _about_origin(folded.mass[i], folded.com[i], folded.inertia[i])
    if len(raw.com[i]) == 2:        # planar: only the inertia normal to the plane is a parameter
        got, want = got[2, 2], want[2, 2]
    # rounding of a few products of values ~1: 1e-14 relative to the largest entry
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-14 * np.abs(want).max())
    others = [k for k in range(len(raw.mass)) if k != i]
    assert [folded.mass[k] for k in others] == [raw.mass[k] for k in others]
    assert folded.payload_mass == 0.0


def test_resolve_order_and_defaults():
    mech = api.load_mechanism("rpdr")
    base = pp.nominal(mech)
    assert base.mass == tuple(k.mass for k in mech.links)
    assert base.payload_mass == 0.0 and base.payload_link == 2 and base.payload_point == (0.3048, 0.0)
    r = pp.resolve(mech, {"link.link1.mass": 0.5, "scale.mass": 2.0, "link.link2.com": 0.1,
                          "motor.q1.inertia": 0.004, "scale.inertia": 0.5})
    assert r.mass[0] == 1.0 and r.mass[1] == 2 * mech.links[1].mass       # set, then scaled
    assert r.com[1] == (0.1, 0.0)
    assert r.inertia[0] == (mech.links[0].inertia * 0.5,)
    assert r.motor_inertia[0] == 0.004 and r.motor_inertia[1] == mech.joints[1].motor_inertia
    assert pp.perturbed(mech, {}) is mech


@pytest.mark.parametrize("name, values, words", [
    ("rpdr", {"payload.point": "link9.tip", "payload.mass": 1.0}, "link9.tip"),
    ("rpdr", {"payload.mass": -1.0}, "payload.mass"),
    ("rpdr", {"scale.mass": math.nan}, "scale.mass"),
    ("rpdr", {"link.nope.mass": 1.0}, "link.nope.mass"),
    ("delta", {"link.platform.com": 0.1}, "vector"),
    ("delta", {"link.platform.inertia": 0.1}, "tensor"),
])
def test_resolve_refuses(name, values, words):
    with pytest.raises(SpecError, match=words.replace(".", r"\.")):
        pp.resolve(api.load_mechanism(name), values)


def test_perturbed_mechanism_carries_the_folded_values():
    mech = api.load_mechanism("rpdr")
    pert = pp.perturbed(mech, {"payload.mass": 0.2, "scale.mass": 1.1})
    folded = pp.fold(pp.resolve(mech, {"payload.mass": 0.2, "scale.mass": 1.1}))
    assert tuple(k.mass for k in pert.links) == folded.mass
    assert tuple(k.com for k in pert.links) == folded.com
    assert tuple((k.inertia,) for k in pert.links) == folded.inertia
    assert [k.length for k in pert.links] == [k.length for k in mech.links]     # lengths stay fixed
