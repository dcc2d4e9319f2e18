"""test_identify.py - `ccgen identify`: friction recovered from synthetic step responses; bad logs exit 2.

Truth: experiments/paper.toml's friction on the RPDR (b = 0.1 N·m·s/rad, f_c = 0.05 N·m,
f_s = 0.07 N·m on both joints; v_s = 0.05 rad/s and eps = 0.01 rad/s, fixed).

Logs: 8 step responses of 0.4 s at 1 kHz from rest at q0 = (0°, 150°), each holding
u = g(q0) + a step on one joint (the other at its gravity-compensation torque):
+0.065 and +0.085 N·m (just below and just above the break-away f_s = 0.07, so the
static friction shapes the start), +0.2 and -0.3 N·m (fast enough that viscous and
Coulomb friction separate). Simulated with the generated plant (the experiment's
step_s = 1e-4 s), then measured: Gaussian noise of 1e-4 rad, then quantized to an
8000-count encoder (2π/8000 rad) - so the first logged q, the start the fit assumes,
is itself up to half a count off.
"""
from __future__ import annotations

import csv
import math
import re
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, ccgen

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: friction identification runs

PAPER = ROOT / "experiments" / "paper.toml"

TRUTH = {"viscous": 0.1, "coulomb": 0.05, "static": 0.07}
GUESS = (0.05, 0.1, 0.12)                # the fit's start: far from the truth on purpose
Q0_DEG = (0.0, 150.0)
STEPS = [(0.065, 0.0), (0.085, 0.0), (0.2, 0.0), (-0.3, 0.0),
         (0.0, 0.065), (0.0, 0.085), (0.0, -0.2), (0.0, 0.3)]   # N·m on top of g(q0)
DURATION_S = 0.4
NOISE_RAD = 1e-4
QUANTUM_RAD = 2 * math.pi / 8000


def write_log(path: Path, t, q, u, header=("t", "q1", "q2", "u1", "u2")) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for k in range(len(t)):
            row = {"t": t[k], "q1": q[k][0], "q2": q[k][1], "u1": u[k][0], "u2": u[k][1]}
            w.writerow([repr(float(row[h])) for h in header])
    return path


@pytest.fixture(scope="module")
def exp():
    from codegen.spec import experiment
    return experiment.load(PAPER)


@pytest.fixture(scope="module")
def plant(exp, lib):
    from codegen.runtime.simulate import configs
    return configs(exp, lib)[1]


def step_inputs(lib, q0, step, n):
    g, st = lib.gravity(q0)
    assert st[0] == 0
    return np.tile(g[0] + np.asarray(step), (n, 1))


@pytest.fixture(scope="module")
def logs(tmp_path_factory, exp, lib, plant):
    """The 8 synthetic logs (see the module docstring), written as CSV."""
    assert exp.friction.viscous == (0.1, 0.1) and exp.friction.coulomb == (0.05, 0.05)
    assert exp.friction.static == (0.07, 0.07)
    d = tmp_path_factory.mktemp("identify_logs")
    rng = np.random.default_rng(20240611)
    q0 = np.radians(Q0_DEG)
    n = int(round(DURATION_S * exp.rate_hz)) + 1
    t = np.arange(n) * exp.period_s
    paths = []
    for i, step in enumerate(STEPS):
        u = step_inputs(lib, q0, step, n)
        states, status = lib.plant_run(plant, q0, np.zeros(2), u)
        assert status == 0 and states.shape[0] == n, f"step {step} left the workspace"
        moved = np.abs(states[-1, :2] - q0).max()
        assert math.radians(0.1) < moved < math.radians(45), f"step {step} moved {math.degrees(moved):.3g} deg"
        q = states[:, :2] + rng.normal(0.0, NOISE_RAD, (n, 2))
        q = np.round(q / QUANTUM_RAD) * QUANTUM_RAD
        paths.append(write_log(d / f"step{i}.csv", t, q, u))
    return paths


@pytest.fixture(scope="module")
def identified(tmp_path_factory, logs):
    """`ccgen identify` run once on the logs: (completed process, output dir)."""
    out = tmp_path_factory.mktemp("identify_out")
    r = ccgen("identify", PAPER, "--data", *logs, "--output", out / "FRICTION.toml",
              "--guess", *GUESS, cwd=out)
    return r, out


def _errors(table: dict) -> dict[str, np.ndarray]:
    return {k: (np.asarray(table[k]) - v) / v for k, v in TRUTH.items()}


# ---- recovery ----------------------------------------------------------------

def test_recovers_friction_within_5_percent(identified, logs):
    r, out = identified
    assert r.returncode == 0, r.stderr
    data = tomllib.loads((out / "FRICTION.toml").read_text(encoding="utf-8"))
    fr = data["plant"]["friction"]
    for key, err in _errors(fr).items():
        assert np.all(np.abs(err) < 0.05), f"{key}: {fr[key]} vs {TRUTH[key]} ({100 * err} %)"
    assert fr["stribeck_velocity"] == 0.05 and fr["smoothing_velocity"] == 0.01   # fixed, not fitted
    unc = data["uncertainty"]
    for key in TRUTH:
        std = np.asarray(unc[f"{key}_std"])
        assert std.shape == (2,) and np.all(np.isfinite(std)) and np.all(std > 0)
        assert np.all(std < 0.05 * TRUTH[key])
    fit = data["fit"]
    # The misfit is the measurement: noise and quantization (about 2.5e-4 rad rms), not model error.
    assert 1e-4 < fit["rms_position_error"] < 1e-3
    assert fit["rms_position_error_initial"] > 10 * fit["rms_position_error"]
    assert fit["residuals"] == len(STEPS) * 400 * 2 and fit["parameters"] == 6
    assert fit["iterations"] >= 1 and fit["logs"] == [str(p) for p in logs]
    assert fit["at_lower_bound"] == []


def test_summary_table_on_stdout(identified):
    r, out = identified
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("identify: rpdr, 8 log(s)")
    assert re.match(r"joint\s+viscous\s+coulomb\s+static", lines[1])
    for name in ("q1", "q2"):
        row = next(line for line in lines if line.startswith(name))
        values = [float(x) for x in re.findall(r"([0-9.eE+-]+) ± ", row)]
        assert len(values) == 3
        assert all(abs(v - t) < 0.05 * t for v, t in zip(values, TRUTH.values()))
    assert any(line.startswith("rms position error") for line in lines)
    assert "wrote" in r.stderr


def test_fit_start_removes_the_quantization_bias(exp, lib, logs):
    """With each log's start fitted, the encoder's half-count error at t = 0 no longer biases the friction:
    within 1 %, from a zero guess (a frictionless experiment's default, moved off the bound by the fit).

    The standard errors assume white residuals; quantization of the slow, near-break-away logs is not
    white, so they are only checked for their order of magnitude.
    """
    from codegen.identification import identify

    parsed = [identify.read_log(p, 2, exp.period_s) for p in logs]
    f = identify.fit(exp, lib, parsed, (0.0, 0.0, 0.0), fit_start=True)
    assert f.parameters == 6 + 2 * len(logs) and not f.rank_deficient and not f.at_bound
    for key, truth in TRUTH.items():
        value, std = getattr(f, key), getattr(f, f"{key}_std")
        assert np.all(np.abs(value - truth) < 0.01 * truth), (key, value)
        assert np.all((std > 1e-4 * truth) & (std < 1e-2 * truth)), (key, std)
    assert f.start_offsets.shape == (len(logs), 2)
    assert np.max(np.abs(f.start_offsets)) < QUANTUM_RAD    # within a count of the first sample
    assert f.rms < 3e-4 and f.rms_initial > 10 * f.rms


# ---- the output ----------------------------------------------------------------

def test_output_pastes_into_an_experiment(identified, tmp_path):
    """[plant.friction] spliced into a copy of paper.toml loads through codegen.spec.experiment."""
    from codegen.spec import experiment

    r, out = identified
    assert r.returncode == 0, r.stderr
    text = (out / "FRICTION.toml").read_text(encoding="utf-8")
    fitted = tomllib.loads(text)["plant"]["friction"]
    section = re.search(r"^\[plant\.friction\]\n.*?(?=^\[)", text, re.S | re.M).group(0)
    paper = PAPER.read_text(encoding="utf-8")
    spliced = re.sub(r"^\[plant\.friction\]\n.*?(?=^\[run\])", lambda _: section + "\n", paper,
                     flags=re.S | re.M)
    assert spliced != paper
    (tmp_path / "fitted.toml").write_text(spliced, encoding="utf-8")
    exp = experiment.load(tmp_path / "fitted.toml")
    assert exp.friction.viscous == tuple(fitted["viscous"])
    assert exp.friction.coulomb == tuple(fitted["coulomb"])
    assert exp.friction.static == tuple(fitted["static"])
    assert exp.friction.stribeck_velocity == 0.05 and exp.friction.smoothing_velocity == 0.01
    assert all(s >= c for s, c in zip(exp.friction.static, exp.friction.coulomb))


def test_plot_written(identified):
    r, out = identified
    assert r.returncode == 0, r.stderr
    png = out / "FRICTION.png"                 # the default: next to the output
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]   # no temporary files left


def test_plot_option_and_no_plot(logs, tmp_path):
    short = logs[2:4]
    r = ccgen("identify", PAPER, "--data", *short, "--output", tmp_path / "a.toml",
              "--plot", tmp_path / "figs" / "fit.png", "--max-nfev", "3", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "figs" / "fit.png").is_file() and not (tmp_path / "a.png").exists()
    r = ccgen("identify", PAPER, "--data", *short, "--output", tmp_path / "b.toml", "--no-plot",
              "--max-nfev", "3", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "b.toml").is_file() and not (tmp_path / "b.png").exists()


# ---- bad input: exit 2, one line naming the file ---------------------------------------

def _log_arrays(exp, lib, n=101, step=(0.2, 0.0), q0_deg=Q0_DEG):
    q0 = np.radians(q0_deg)
    t = np.arange(n) * exp.period_s
    return t, np.tile(q0, (n, 1)), step_inputs(lib, np.radians(Q0_DEG), step, n)


def _bad(tmp_path, log: Path, *extra) -> subprocess.CompletedProcess:
    out = tmp_path / "FRICTION.toml"
    r = ccgen("identify", PAPER, "--data", log, "--output", out, *extra, cwd=tmp_path)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1 and r.stderr.startswith("ccgen identify: error: ")
    assert not out.exists() and not out.with_suffix(".png").exists()
    return r


def test_missing_column(exp, lib, tmp_path):
    t, q, u = _log_arrays(exp, lib)
    log = write_log(tmp_path / "nou2.csv", t, q, u, header=("t", "q1", "q2", "u1"))
    r = _bad(tmp_path, log)
    assert "nou2.csv" in r.stderr and "u2" in r.stderr


@pytest.mark.parametrize("case", ["skipped_sample", "jitter", "wrong_period"])
def test_non_uniform_time(exp, lib, tmp_path, case):
    t, q, u = _log_arrays(exp, lib)
    if case == "skipped_sample":
        t = t.copy()
        t[50:] += exp.period_s
    elif case == "jitter":
        t = t.copy()
        t[30] += 0.2 * exp.period_s
    else:
        t = 2 * t                          # uniform, but at 500 Hz against the experiment's 1 kHz
    log = write_log(tmp_path / f"{case}.csv", t, q, u)
    r = _bad(tmp_path, log)
    assert f"{case}.csv" in r.stderr and "uniformly spaced" in r.stderr and "0.001" in r.stderr


@pytest.mark.parametrize("case", ["leaves_workspace", "cannot_start"])
def test_log_the_plant_cannot_follow(exp, lib, plant, tmp_path, case):
    if case == "leaves_workspace":
        t, q, u = _log_arrays(exp, lib, n=301, step=(2.0, -2.0))   # 2 N·m: out of the workspace in 0.17 s
        states, status = lib.plant_run(plant, q[0], np.zeros(2), u)
        assert status != 0 and states.shape[0] < 301
    else:
        t, q, u = _log_arrays(exp, lib, q0_deg=(180.0, 0.0))   # the loop cannot close there
    log = write_log(tmp_path / f"{case}.csv", t, q, u)
    r = _bad(tmp_path, log)
    assert f"{case}.csv" in r.stderr
    if case == "leaves_workspace":
        assert "fails" in r.stderr and "line" in r.stderr
    else:
        assert "cannot start" in r.stderr and "NO_ASSEMBLY" in r.stderr


def test_bad_options(exp, lib, tmp_path):
    t, q, u = _log_arrays(exp, lib)
    log = write_log(tmp_path / "ok.csv", t, q, u)
    r = _bad(tmp_path, log, "--guess", "0.1", "-0.05", "0.07")
    assert "--guess" in r.stderr
    r = ccgen("identify", PAPER, "--data", log, "--output", log, cwd=tmp_path)
    assert r.returncode == 2 and "refusing to overwrite" in r.stderr
    assert log.read_text(encoding="utf-8").startswith("t,q1,q2,u1,u2\n")
    r = ccgen("identify", PAPER, "--data", tmp_path / "missing.csv", "--output", tmp_path / "x.toml",
              cwd=tmp_path)
    assert r.returncode == 2 and "missing.csv" in r.stderr
