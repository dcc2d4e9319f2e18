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


def scaled(data: dict, s: float, name: str) -> dict:
    """The mechanism file `data` with every length times s, inertias (and rotor inertias) times s², the
    singularity threshold (m^k for k revolute dependent coordinates, each a column of φ_q' in m) times s^k."""
    d = copy.deepcopy(data)
    d["name"] = name
    d.pop("description", None)
    for link in d["link"]:
        for key in ("length", "com"):
            if key in link:
                link[key] = [s * x for x in link[key]] if isinstance(link[key], list) else s * link[key]
        if "inertia" in link:
            link["inertia"] = s * s * link["inertia"]
        if "points" in link:
            link["points"] = {k: [s * x for x in v] for k, v in link["points"].items()}
    for joint in d["joint"]:
        if "position" in joint:
            joint["position"] = [s * x for x in joint["position"]]
        if "motor_inertia" in joint:
            joint["motor_inertia"] = s * s * joint["motor_inertia"]
    k = sum(1 for j in d["joint"] if not j.get("actuated", False) and j.get("kind", "revolute") == "revolute")
    if "singular_det_tol" in d:
        d["singular_det_tol"] = d["singular_det_tol"] * s ** k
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
