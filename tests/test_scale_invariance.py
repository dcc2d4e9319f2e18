"""test_scale_invariance.py - one mechanism at every size: the derivation's tolerances are relative to its scale (issue 21 §4).

A mechanism with every length multiplied by s (masses kept, inertias times s²) has the same
angles q' = σ(q), and, for revolute coordinates, D and C q̇ times s² (kg m²) and g times s (N m).
Each member is a user mechanism file generated and compiled from scratch (so the generation-time
branch choice, whose absolute floor refused a four-bar scaled by 0.05, runs at every scale), and
compared with the s = 1 member and with tests/numeric_generic.py at its own scale.
"""
from __future__ import annotations

import copy
import tomllib

import numpy as np
import pytest

import numeric_generic as ng
from codegen.files.resources import mechanisms
from helpers import write_toml

pytestmark = pytest.mark.slow      # ten generations and compilations (about 5 s each on the shared machine)

SCALES = (1e-3, 0.05, 1.0, 100.0, 1e3)


def _times(x, f: float):
    """x (a number, or nested lists of numbers) times f."""
    return [_times(v, f) for v in x] if isinstance(x, list) else f * x


def scaled(data: dict, s: float, name: str) -> dict:
    """The mechanism file `data` (planar or spatial) with every length times s (points, offsets, the
    reference's slides, the Newton tolerance), inertias and rotor inertias times s², and the singularity
    threshold (in the units of det ψ_q', m^k for k revolute dependent coordinates, each a column of φ_q' in
    m; the default 1e-6 where the file gives none) times s^k."""
    d = copy.deepcopy(data)
    d["name"] = name
    d.pop("description", None)
    for link in d["link"]:
        for key in ("length", "com"):
            if key in link:
                link[key] = _times(link[key], s)
        if "inertia" in link:
            link["inertia"] = _times(link["inertia"], s * s)
        if "points" in link:
            link["points"] = {k: _times(v, s) for k, v in link["points"].items()}
    kinds = []
    for joint in d["joint"]:
        for key in ("position", "child_position"):
            if key in joint:
                joint[key] = _times(joint[key], s)
        if "motor_inertia" in joint:
            joint["motor_inertia"] = s * s * joint["motor_inertia"]
        kind = joint.get("kind", "revolute")
        kinds += [("revolute", joint.get("actuated", False))] * 2 if kind == "universal" else [(kind, joint.get("actuated", False))]
    k = sum(1 for kind, actuated in kinds if kind == "revolute" and not actuated)
    d["singular_det_tol"] = d.get("singular_det_tol", 1e-6) * s ** k
    if "newton_tol" in d.get("sigma", {}):
        d["sigma"]["newton_tol"] *= s
    if "reference" in d.get("assembly", {}):
        d["assembly"]["reference"] = [x * s if kind == "prismatic" else x
                                      for x, (kind, _) in zip(d["assembly"]["reference"], kinds)]
    return d


def _builtin(name: str) -> dict:
    return tomllib.loads((mechanisms() / f"{name}.toml").read_text())


@pytest.mark.parametrize("base", ["fourbar", "rpdr"])
def test_planar_mechanism_at_every_scale(base, tmp_path):
    import codegen as cg
    data = _builtin(base)
    rng = np.random.default_rng(21)
    n = len([j for j in data["joint"] if j.get("actuated", False)])
    q = rng.uniform(-np.pi, np.pi, (400, n))
    qd = rng.normal(size=q.shape)
    out = {}
    for s in SCALES:
        name = f"{base}_s{SCALES.index(s)}"
        path = write_toml(scaled(data, s, name), tmp_path / f"{name}.toml")
        mech = cg.load_mechanism(path)
        ev = cg.build(mech, workdir=tmp_path).eval(q, qd)     # generation used to refuse s = 0.05 and 1e-3
        out[s] = (mech, ev)
    mech1, ref = out[1.0]
    ok = ref["status"] == 0
    assert ok.sum() > 100, f"{base}: only {ok.sum()} of {len(q)} points assemble at s = 1"
    # the points well clear of a singularity, where the comparison measures rounding, not conditioning
    dets = np.array([abs(ng.psi_det(mech1, qp)) for qp in ref["qp"]])
    clear = ok & (dets > 100 * mech1.singular_det_tol)
    assert clear.sum() > 50
    for s in SCALES:
        mech, ev = out[s]
        # the same statuses everywhere (the same workspace and the same singular set, in their units)
        assert np.array_equal(ev["status"], ref["status"]), (base, s)
        # rounding only: in exact arithmetic the two are equal; the inputs s·x are rounded (1e-16) and the
        # model's condition at these points (|det| > 100 × the threshold; ρ = −φ_p⁻¹φ_q up to ~1e3 for the
        # RPDR) amplifies that to the measured ≤ 2.3e-13 of the term's size over the sample
        tol = 1e-12
        dq = np.max(np.abs(np.remainder(ev["qp"][clear] - ref["qp"][clear] + np.pi, 2 * np.pi) - np.pi))
        assert dq <= tol, (base, s, dq)
        worst = {}
        for key, power in (("D", 2), ("Cqdot", 2), ("g", 1)):
            got, want = ev[key][clear] / s ** power, ref[key][clear]
            # relative to the term's size over the sample (a single entry can cancel to ~0, e.g. g at a balance)
            worst[key] = float(np.max(np.abs(got - want)) / np.max(np.abs(want)))
            assert worst[key] <= tol, (base, s, key, worst[key])
        print(f"\n  {base} s = {s:g}: {int(ok.sum())} of {len(q)} assemble; vs s = 1 over {int(clear.sum())}: q' {dq:.1e} rad, "
              + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()), end="")
        # and against the independent model at this very scale, at the C's q' (numpy, Lagrange multipliers)
        for i in np.flatnonzero(clear)[:20]:
            qp = ev["qp"][i]
            assert np.max(np.abs(ng.phi(mech, qp))) <= 1e-12 * s, (base, s, i)
            num = ng.reduced(mech, q[i], qd[i], qp)
            for key, nkey in (("D", "D"), ("Cqdot", "Cqd"), ("g", "g")):
                size = np.max(np.abs(num[nkey]))
                assert np.max(np.abs(ev[key][i] - num[nkey])) <= 1e-10 * size, (base, s, key, i)


def test_delta_at_every_scale(tmp_path):
    """The spatial closed form (three spheres, Paden–Kahan, its floors and reference checks) at every scale:
    the same angles, the platform at s times its place, D and C q̇ times s², g times s; at each scale the
    platform also against numeric_spatial's three-sphere σ with the scaled geometry."""
    import codegen as cg
    import numeric_spatial as ns
    data = _builtin("delta")
    rng = np.random.default_rng(22)
    q = rng.uniform(-0.5, 0.5, (200, 3))
    qd = rng.normal(size=q.shape)
    out = {}
    for s in SCALES:
        name = f"delta_s{SCALES.index(s)}"
        model = cg.build(cg.load_mechanism(write_toml(scaled(data, s, name), tmp_path / f"{name}.toml")),
                         workdir=tmp_path)
        out[s] = (model.eval(q, qd), model.outputs(q)[0][:, :3])
    ref, P1 = out[1.0]
    assert np.all(ref["status"] == 0)
    ang = list(range(9))           # θ_i and the universals' angles (then the slides x, y, z)
    for s in SCALES:
        ev, P = out[s]
        assert np.all(ev["status"] == 0), s
        # rounding only, as for the planar mechanisms (θ within 0.5 rad of home: well-conditioned)
        tol = 1e-12
        dq = np.max(np.abs(ev["qp"][:, ang] - ref["qp"][:, ang]))
        worst = {"P": float(np.max(np.abs(P / s - P1)) / np.max(np.abs(P1)))}
        for key, power in (("D", 2), ("Cqdot", 2), ("g", 1)):
            worst[key] = float(np.max(np.abs(ev[key] / s ** power - ref[key])) / np.max(np.abs(ref[key])))
        print(f"\n  delta s = {s:g}: vs s = 1: q' {dq:.1e} rad, " + ", ".join(f"{k} {v:.1e}" for k, v in worst.items()),
              end="")
        assert dq <= tol and max(worst.values()) <= tol, (s, dq, worst)
        p = {**ns.DELTA, **{k: s * ns.DELTA[k] for k in ("R_b", "L_a", "L_f", "r_p")}}
        for i in range(0, len(q), 20):
            assert np.max(np.abs(P[i] - ns.delta_sigma(q[i], p)["P"])) <= 1e-12 * s, (s, i)
