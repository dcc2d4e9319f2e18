"""`ccgen excite` (issue 25, item 4) on the RPDR (the paper's box D) and the Delta ([-15, 45] deg per motor).

The written file is checked from the outside: its columns, its q inside the box, its q̇ and q̈ against central
differences of its own q, its torques by the independent numpy models (tests/numeric_rpdr.py,
numeric_spatial.py) against the limits the command printed, |det ψ_q'| against the guard (the RPDR's by
numeric_rpdr; the Delta's by the library, its assembly by numeric_spatial), and its base-regressor condition
number, recomputed here from lib.regressor, against a plain Schroeder multi-sine of the same per-joint
amplitude built here.
"""
from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest

import numeric_rpdr
import numeric_spatial
from codegen.certification.certify import default_region
from codegen.cli import main
from codegen.identification.base_params import mechanism_base_parameters
from codegen.pipeline import library_for
from codegen.spec import experiment as experiment_mod

ROOT = Path(__file__).resolve().parents[1]
CASES = {"rpdr": ROOT / "experiments" / "paper.toml", "delta": ROOT / "experiments" / "delta.toml"}
# the Delta with fewer harmonics and samples, to keep its test at ~10 s (33 -> 21 design variables)
FLAGS = {"rpdr": [], "delta": ["--harmonics", "3", "--samples", "120"]}
TIMES: dict[str, float] = {}


def _cond(Y: np.ndarray, K: np.ndarray) -> float:
    """cond of Y K⁺ stacked, each column scaled to unit norm (the identification's measure)."""
    A = (Y @ np.linalg.pinv(K)).reshape(-1, K.shape[0])
    A = A / np.linalg.norm(A, axis=0)
    s = np.linalg.svd(A, compute_uv=False)
    return float(s[0] / s[-1])


def _plain(t: np.ndarray, center: np.ndarray, amp: np.ndarray, harmonics: int, period: float) -> np.ndarray:
    """Per joint K equal sines, Schroeder phases shifted per joint, scaled to peak deviation amp: q (N, n)."""
    n = center.size
    ell = np.arange(1, harmonics + 1)
    q = np.empty((t.size, n))
    for i in range(n):
        phase = -math.pi * ell * (ell - 1) / harmonics + 2 * math.pi * i / n * ell
        x = np.sin(2 * math.pi / period * np.outer(t, ell) + phase).sum(axis=1)
        q[:, i] = center[i] + amp[i] * x / np.max(np.abs(x))
    return q


def _limits(stderr: str) -> tuple[np.ndarray, np.ndarray, float, float, float]:
    """The printed limits and condition numbers: qd_max, torque_max, guard, designed cond, plain cond."""
    qd = np.array(re.search(r"\|qd\| <= \[([^\]]+)\]", stderr).group(1).split(), dtype=float)
    u = np.array(re.search(r"\|u\| <= \[([^\]]+)\]", stderr).group(1).split(), dtype=float)
    guard = float(re.search(r">= ([0-9.e+-]+);", stderr).group(1))
    c, c0 = re.search(r"condition number ([0-9.e+]+) \(the plain multi-sine of the same amplitude: ([0-9.e+]+)\)",
                      stderr).groups()
    return qd, u, guard, float(c), float(c0)


@pytest.fixture(scope="module", params=["rpdr", pytest.param("delta", marks=pytest.mark.slow)])  # Delta: ~16 s
def run(request, tmp_path_factory):
    name = request.param
    out = tmp_path_factory.mktemp(name) / "traj.csv"
    exp = experiment_mod.load(CASES[name])
    lib = library_for(exp.mech)            # built outside the timing
    import contextlib
    import io
    err = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err):
        code = main(["excite", str(CASES[name]), "--output", str(out), *FLAGS[name]])
    TIMES[name] = time.perf_counter() - t0
    assert code == 0, err.getvalue()
    head = out.read_text().splitlines()[0].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    return name, exp, lib, head, data, err.getvalue()


def test_the_file_columns_rate_and_period(run):
    name, exp, lib, head, data, _ = run
    n = len(exp.mech.independent)
    assert head == ["t", *(f"q{i}" for i in range(1, n + 1)), *(f"qd{i}" for i in range(1, n + 1)),
                    *(f"qdd{i}" for i in range(1, n + 1))]
    t = data[:, 0]
    # one period of 10 s at the experiment's 1 kHz, t from 0 in seconds: spacing exact to rounding of i/1000
    assert t[0] == 0.0 and len(t) == 10000
    assert np.allclose(np.diff(t), 1.0 / exp.rate_hz, rtol=0, atol=1e-12)


def test_inside_the_box_and_the_derivatives_are_those_of_q(run):
    name, exp, lib, head, data, _ = run
    n = len(exp.mech.independent)
    q, qd, qdd = data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n], data[:, 1 + 2 * n:]
    box = np.radians(np.array(default_region(exp.mech.name)).reshape(-1, 2))      # degrees in the region: rad
    assert np.all(q >= box[:, 0]) and np.all(q <= box[:, 1])
    h = data[1, 0] - data[0, 0]
    # periodic: the row after the last is the first, so the central differences wrap around
    fd1 = (np.roll(q, -1, 0) - np.roll(q, 1, 0)) / (2 * h)
    fd2 = (np.roll(q, -1, 0) - 2 * q + np.roll(q, 1, 0)) / h ** 2
    # error h²/6 |q'''| (<1e-5 at h = 1 ms, |q'''| < 50) and, for q̈, rounding 17 digits of q / h² (~1e-10): the
    # bounds are 1e-4 of the peaks, while a wrong factor (ω, 2π) or a sign would miss by 100%
    assert np.max(np.abs(fd1 - qd)) < 1e-4 * np.max(np.abs(qd))
    assert np.max(np.abs(fd2 - qdd)) < 1e-4 * np.max(np.abs(qdd))


def test_the_limits_hold_by_the_independent_models(run):
    name, exp, lib, head, data, err = run
    n = len(exp.mech.independent)
    qd_max, u_max, guard, _, _ = _limits(err)
    rows = data[::10]          # every 10 ms: 1000 points, 10x the design's 100-200 samples per period
    q, qd, qdd = rows[:, 1:1 + n], rows[:, 1 + n:1 + 2 * n], rows[:, 1 + 2 * n:]
    # the printed limits are rounded to 4 significant digits: 1e-3 relative slack covers it
    assert np.all(np.abs(qd) <= qd_max * (1 + 1e-3))
    if name == "rpdr":
        u, det = [], []
        for a, b, c in zip(q, qd, qdd):
            m = numeric_rpdr.reduced_model(a, b)
            u.append(m["D"] @ c + m["Cqd"] + m["g"])
            det.append(m["det"])
        assert np.all(np.abs(det) >= guard)
    else:
        model = numeric_spatial.Spatial("delta")
        u = []
        for a, b, c in zip(q[::4], qd[::4], qdd[::4]):          # 250 points: the numpy Delta is slower
            m = model.model(a, b)                                # raises NoAssembly where the loop does not close
            u.append(m["D"] @ c + m["Cqd"] + m["g"])
        det, st = lib.det(np.ascontiguousarray(q))
        assert np.all(st == 0) and np.all(np.abs(det) >= guard)
    assert np.all(np.abs(np.array(u)) <= u_max * (1 + 1e-3))


def test_the_condition_number_is_lower_than_the_plain_multisine(run):
    name, exp, lib, head, data, err = run
    n = len(exp.mech.independent)
    K = mechanism_base_parameters(exp.mech, lib).K
    rows = data[::25]                      # 400 points of the period
    q, qd, qdd = (np.ascontiguousarray(x) for x in (rows[:, 1:1 + n], rows[:, 1 + n:1 + 2 * n], rows[:, 1 + 2 * n:]))
    Y, st = lib.regressor(q, qd, qdd)
    assert np.all(st == 0)
    designed = _cond(Y, K)
    box = np.radians(np.array(default_region(exp.mech.name)).reshape(-1, 2))
    center = box.mean(axis=1)
    amp = np.max(np.abs(data[:, 1:1 + n] - center), axis=0)
    harmonics = 3 if name == "delta" else 5
    t = rows[:, 0]
    dt = 1e-4          # the plain multi-sine's q̇, q̈ by central differences of its q: O(dt²) = 1e-8 relative
    qp = [_plain(t + k * dt, center, amp, harmonics, 10.0) for k in (-1, 0, 1)]
    Yp, stp = lib.regressor(np.ascontiguousarray(qp[1]), (qp[2] - qp[0]) / (2 * dt),
                            (qp[2] - 2 * qp[1] + qp[0]) / dt ** 2)
    assert np.all(stp == 0)
    plain = _cond(Yp, K)
    _, _, _, c, c0 = _limits(err)
    # the design must beat the plain multi-sine clearly (a factor 1.5), and the printed number must be this
    # trajectory's to 10% (the command's 200 samples against 400 here)
    assert designed < plain / 1.5, (designed, plain)
    assert abs(c - designed) < 0.1 * designed
    print(f"{name}: designed {designed:.4g}, plain {plain:.4g} (printed {c:.4g}, {c0:.4g}); "
          f"command {TIMES[name]:.1f} s")


def test_bad_input_is_refused(tmp_path, capsys):
    out = str(tmp_path / "t.csv")
    exp = str(CASES["rpdr"])
    assert main(["excite", exp, "--output", out, "--harmonics", "0"]) == 2
    assert "--harmonics" in capsys.readouterr().err
    assert main(["excite", exp, "--output", out, "--region", "-30,30"]) == 2
    assert "expected 4 numbers" in capsys.readouterr().err
    # a torque limit no multi-sine in the box can meet (gravity alone needs more): no feasible trajectory
    assert main(["excite", exp, "--output", out, "--torque-max", "1e-6"]) == 2
    assert "no multi-sine" in capsys.readouterr().err
    assert not Path(out).exists()
