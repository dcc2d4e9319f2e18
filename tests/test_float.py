"""test_float.py - the single-precision build (`--real float`): strict C, and its error against double over D."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import box_points
from helpers import ROOT


@pytest.fixture(scope="module")
def float_lib(tmp_path_factory):
    from codegen.runtime.binding import library
    root = tmp_path_factory.mktemp("float")
    subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--real", "float",
                    "--mechanism", "rpdr", "--output-dir", str(root / "gen")], cwd=ROOT, check=True)
    return root, library("rpdr", root / "gen", root / "build")


@pytest.mark.parametrize("compiler", ["cc", "clang"])
def test_float_build_is_strict_c99(float_lib, compiler, tmp_path):
    import shutil
    if not shutil.which(compiler):
        pytest.skip(f"{compiler} not installed")
    root, _ = float_lib
    srcs = sorted(str(p) for p in (root / "gen" / "rpdr").glob("*.c"))
    run = subprocess.run([compiler, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", *srcs],
                         cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0 and run.stderr == "", run.stderr
    header = (root / "gen" / "rpdr" / "rpdr.h").read_text()
    assert "int rpdr_sigma(const float q[2], float qp[4]);" in header


def test_float_model_error_over_box_d(float_lib, lib):
    """σ, D, Cq̇, g in float against double at 2000 points of D: relative errors near float's 6e-8 epsilon."""
    _, flib = float_lib
    q, qd = box_points(2000, seed=11)
    a = lib.model(q, qd)
    b = flib.model(q.astype(np.float32), qd.astype(np.float32))
    assert (a["status"] == 0).all() and (b["status"] == 0).all()
    errors = {}
    for key in ("qp", "D", "Cqdot", "g"):
        errors[key] = float(np.max(np.abs(a[key] - b[key])) / np.max(np.abs(a[key])))
    print("\n  float vs double over D (max abs error / max magnitude):",
          ", ".join(f"{k} {v:.2e}" for k, v in errors.items()))
    # float rounding (6e-8) amplified by the conditioning of σ and ρ (|det| ≥ 0.038 on D): well under 1e-5
    assert all(v < 1e-5 for v in errors.values()), errors


@pytest.mark.parametrize("experiment", ["paper", "paper_ideal"])
def test_float_closed_loop_within_0_05_deg(float_lib, lib, experiment):
    from codegen.spec import experiment as experiment_mod
    from codegen.runtime.simulate import simulate
    _, flib = float_lib
    exp = experiment_mod.load(ROOT / "experiments" / f"{experiment}.toml")
    a, b = simulate(exp, lib), simulate(exp, flib)
    assert a.run_status == b.run_status == 0 and len(a.t) == len(b.t) == exp.n_samples
    worst = float(np.degrees(np.max(np.abs(a.q - b.q))))
    print(f"\n  {experiment}: float vs double, max |dq| = {worst:.4f} deg")
    assert worst < 0.05          # the bound for the paper's experiment
