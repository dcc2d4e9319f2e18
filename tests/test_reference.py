"""test_reference.py - the compiled RPDR library against the independent multibody reference data in tests/data/.

rpdr_points.csv holds σ, D, C q̇ and g at fixed (q, q̇); rpdr_paper_ideal.csv is
the paper's experiment (§5 of the model sheet) in its ideal form, sampled at
1 kHz, for the experiment file rpdr_paper_ideal.toml next to it.
"""
import dataclasses
import hashlib
import re

import numpy as np
import pytest

import numeric_rpdr as nr
from helpers import DATA, ROOT, cols, rel
from codegen.spec import experiment
from codegen.runtime import simulate as runtime


@pytest.fixture(scope="module")
def ref_points():
    return np.genfromtxt(DATA / "rpdr_points.csv", delimiter=",", names=True)


@pytest.fixture(scope="module")
def ref_run():
    return np.genfromtxt(DATA / "rpdr_paper_ideal.csv", delimiter=",", names=True)


def test_reference_copies_are_byte_identical_to_the_listed_originals():
    """tests/data/README.md lists the SHA-256 of the originals; the copies must be the same bytes (facts, not outputs)."""
    listed = dict((name, digest) for digest, name in
                  re.findall(r"^([0-9a-f]{64})  (rpdr_\S+)$", (DATA / "README.md").read_text(encoding="utf-8"), re.M))
    assert sorted(listed) == ["rpdr_paper_ideal.csv", "rpdr_paper_ideal.toml", "rpdr_points.csv"]
    for name, digest in listed.items():
        assert hashlib.sha256((DATA / name).read_bytes()).hexdigest() == digest, f"tests/data/{name} was changed"


def test_model_matches_reference_points(lib, ref_points):
    r = ref_points
    q, qd = cols(r, "q1", "q2"), cols(r, "qd1", "qd2")
    m = lib.model(q, qd)
    assert np.all(m["status"] == 0)
    errors = {
        "q1,q2": float(np.max(np.abs(m["qp"][:, :2] - q))),
        "q3,q4": float(np.max(np.abs(nr.wrap_angle(m["qp"][:, 2:] - cols(r, "q3", "q4"))))),
        "D": rel(m["D"], cols(r, "D11", "D12", "D21", "D22").reshape(-1, 2, 2)),
        "Cqd": rel(m["Cqdot"], cols(r, "Cqd1", "Cqd2")),
        "g": rel(m["g"], cols(r, "g1", "g2")),
    }
    print("\n  reference points (%d):" % len(q), ", ".join(f"{k} {v:.3e}" for k, v in errors.items()))
    # The sheet promises ~1e-10 between the two models (Newton-polished σ on the reference side,
    # |C q̇| up to 11 N m near a singularity); 1e-9 leaves a factor 10 for conditioning.
    tol = 1e-9
    assert max(errors.values()) <= tol, errors


def test_reference_experiment_file_is_the_projects_paper_ideal():
    """The reference run's experiment is the same as experiments/paper_ideal.toml (up to comments and spelling)."""
    ref = experiment.load(DATA / "rpdr_paper_ideal.toml")
    ours = experiment.load(ROOT / "experiments" / "paper_ideal.toml")
    assert dataclasses.replace(ours, source=ref.source) == ref


def test_paper_ideal_run_matches_reference(lib, ref_run):
    exp = experiment.load(DATA / "rpdr_paper_ideal.toml")
    run = runtime.simulate(exp, lib)
    r = ref_run
    assert run.run_status == 0
    assert np.all(run.status == 0)
    assert len(run.t) == run.n_expected == len(r) == 2001
    errors = {
        "t": float(np.max(np.abs(run.t - r["t"]))),
        "q": float(np.max(np.abs(run.q - cols(r, "q1", "q2")))),
        "qdot": rel(run.qdot, cols(r, "qd1", "qd2")),
        "u": rel(run.u, cols(r, "u1", "u2")),
    }
    print("\n  paper_ideal run (%d rows):" % len(run.t), ", ".join(f"{k} {v:.3e}" for k, v in errors.items()))
    assert errors["t"] <= 1e-12  # k / 1000 both sides: rounding of the sample times only
    # The sheet's "about 1e-6 rad on the trajectory for an accurate integrator" (RK4 at 1e-4 s over 2 s).
    assert errors["q"] <= 1e-6
    # Same bound for velocity (|q̇| ≤ 7.5 rad/s) and torque (|u| ≤ 10.3 N m), relative to 1 + |ref|.
    assert errors["qdot"] <= 1e-6
    assert errors["u"] <= 1e-6
