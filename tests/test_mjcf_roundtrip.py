"""test_mjcf_roundtrip.py - export then import (issue 15 §3): every built-in, written as MJCF by `ccgen export` and
read back by `ccgen import`, gives the same reduced model: D, C q̇ and g at 200 points.

Each built-in and its re-imported twin are built once (a session-scoped cache) and compared by batch
evaluation, matching coordinates by name (the import orders joints as MuJoCo's body tree does).
"""
from __future__ import annotations

import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.mjcf import exporter as mjcf_export

pytestmark = pytest.mark.slow      # twelve libraries compiled, two of them spatial Newton solvers

BUILTINS = ("rpdr", "fourbar", "slidercrank", "rrr3", "delta", "stewart")
N = 200
# The bound, relative to each quantity's largest entry over the points.
RTOL = 1e-12
# kg m^2 (and its terms in C q̇): the export floors every zero principal moment of inertia to EPS_INERTIA
# (MuJoCo refuses smaller ones; docs/mjcf.md), and the import keeps what the file says. The Delta has nine
# such moments (six rod axes, the point-mass platform's three); each moves an entry of D by at most about
# EPS_INERTIA through unit-order Jacobians. Measured: 1.5e-12 in the Delta's D. The frames' EPS_MASS is
# below ccgen's mass floor and imports as massless, so g carries no such term.
ATOL_FLOORS = 10 * mjcf_export.EPS_INERTIA
# Sampling half-widths about the export's reference configuration: rad, or m for Stewart's legs (its
# workspace about home is a few cm of stroke).
SPAN = {"stewart": 0.05}


@pytest.fixture(scope="session")
def twins(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mjcf_roundtrip")
    cache: dict[str, tuple] = {}

    def get(name: str):
        if name not in cache:
            mech = cg.load_mechanism(name)
            xml, toml = tmp / f"{name}.xml", tmp / f"{name}.toml"
            assert cli.main(["export", name, "--output", str(xml)]) == 0
            assert cli.main(["import", str(xml), "--output", str(toml), "--keyframe", mjcf_export.KEYFRAME]) == 0
            imp = cg.load_mechanism(toml)
            cache[name] = (mech, cg.build(mech, workdir=tmp), imp, cg.build(imp, workdir=tmp))
        return cache[name]
    return get


@pytest.mark.parametrize("name", BUILTINS)
def test_export_then_import_gives_the_same_reduced_model(twins, name):
    mech, model, imp, twin = twins(name)
    assert imp.dimension == mech.dimension
    assert sorted(imp.coordinates) == sorted(mech.coordinates)     # MuJoCo's joints are ccgen's coordinates
    assert sorted(imp.independent) == sorted(mech.independent)
    perm = [imp.independent.index(c) for c in mech.independent]
    rng = np.random.default_rng(len(name))
    q = mjcf_export.reference_q(mech) + rng.uniform(-1, 1, (N, model.n)) * SPAN.get(name, 0.3)
    qd = rng.uniform(-1.0, 1.0, (N, model.n))
    a = model.eval(q, qd)
    b = twin.eval(np.ascontiguousarray(q[:, perm]), np.ascontiguousarray(qd[:, perm]))
    np.testing.assert_array_equal(a["status"], b["status"])          # both refuse the same configurations
    ok = a["status"] == 0
    assert ok.sum() >= N // 2, ok.sum()
    got = {"D": b["D"][:, perm][:, :, perm], "Cqdot": b["Cqdot"][:, perm], "g": b["g"][:, perm]}
    for key, atol in (("D", ATOL_FLOORS), ("Cqdot", ATOL_FLOORS), ("g", 0.0)):
        want = a[key][ok]
        err = float(np.max(np.abs(got[key][ok] - want)))
        assert err <= RTOL * float(np.max(np.abs(want))) + atol, (key, err)
