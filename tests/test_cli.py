"""test_cli.py - the `ccgen` command line, run as a subprocess: eval, simulate, plot, exit codes and output safety."""
from __future__ import annotations

import csv
import math
import struct
from pathlib import Path

import numpy as np
import pytest

import numeric_rpdr
from helpers import ROOT, ccgen

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: a CLI process per case

EXPERIMENTS = ROOT / "experiments"

EVAL_HEADER = ["q1", "q2", "qd1", "qd2", "q3", "q4", "D11", "D12", "D21", "D22",
               "Cqd1", "Cqd2", "g1", "g2", "passive1", "passive2", "status"]
TRAJ_HEADER = ["t", "q1", "q2", "qd1", "qd2", "u1", "u2", "status"]
PRECIOUS = "precious,content\n1,2\n"



def _warnings(stderr: str) -> list[str]:
    """eval's stderr less its one summary line (which names the mechanism, the assembly mode and the output)."""
    return [line for line in stderr.splitlines() if not line.startswith("eval: rpdr, assembly mode ")]

def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def write_points(path: Path, rows, header=("q1", "q2", "qd1", "qd2")) -> Path:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        w.writerows([[repr(float(x)) if isinstance(x, float) else x for x in r] for r in rows])
    return path


def _near_singular_q1() -> float:
    """q1 with q2 = 0 putting the elbows (a3 + a4)(1 - 1e-8) apart: links 3, 4 nearly aligned."""
    c2, a1, reach = 0.3048 + 0.2794, 0.2794, (0.3048 + 0.3048) * (1 - 1e-8)
    return math.acos((c2 ** 2 + a1 ** 2 - reach ** 2) / (2 * c2 * a1))


GOOD = [(0.1, 2.5, 0.3, -0.2), (-0.4537856055185257, 2.129301687433082, 0.0, 0.0),
        (math.radians(30.0), math.pi, -1.5, 2.0), (-0.2, 2.0, 4.0, -3.5)]
BAD = [((math.nan, 2.5, 0.0, 0.0), 1), ((0.1, 2.5, math.inf, 0.0), 1), ((0.1, -math.inf, 0.0, 0.0), 1),
       ((math.pi, 0.0, 0.0, 0.0), 2), ((_near_singular_q1(), 0.0, 0.5, 0.5), 3)]


# ---- eval ------------------------------------------------------------------

def test_eval_points(tmp_path, lib):
    rows = [GOOD[0], BAD[0][0], GOOD[1], BAD[3][0], GOOD[2], BAD[1][0], BAD[4][0], GOOD[3], BAD[2][0]]
    want_status = [0, 1, 0, 2, 0, 1, 3, 0, 1]
    inp = write_points(tmp_path / "in.csv", rows)
    r = ccgen("eval", "rpdr", "--input", inp, "--output", "out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    header, body = read_csv(tmp_path / "out.csv")
    assert header == EVAL_HEADER
    assert len(body) == len(rows)
    assert all(len(row) == len(EVAL_HEADER) for row in body)
    assert [int(row[-1]) for row in body] == want_status
    vals = np.array([[float(x) for x in row[:-1]] for row in body])
    # the input columns are echoed
    np.testing.assert_array_equal(vals[:, :4], np.array(rows))
    ref = lib.model(np.ascontiguousarray(np.array(rows)[:, :2]), np.ascontiguousarray(np.array(rows)[:, 2:]))
    for k, (row, st) in enumerate(zip(rows, want_status)):
        out = vals[k, 4:]
        if st:
            # on any error every output is 0, never NaN
            assert list(out) == [0.0] * 12
            assert "nan" not in ",".join(body[k][4:]).lower()
            continue
        # bit for bit what the library returns (the CSV round-trips doubles) ...
        # (the RPDR has no spring or damper: passive1, passive2 are zero, exactly)
        expected = np.r_[ref["qp"][k, 2:], ref["D"][k].ravel(), ref["Cqdot"][k], ref["g"][k], 0.0, 0.0]
        np.testing.assert_array_equal(out, expected)
        # ... and equal to the independent numpy model
        num = numeric_rpdr.reduced_model(np.array(row[:2]), np.array(row[2:]))
        np.testing.assert_allclose(out[:2], num["qp"][2:], rtol=0, atol=1e-10)
        np.testing.assert_allclose(out[2:6], num["D"].ravel(), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(out[6:8], num["Cqd"], rtol=1e-9, atol=1e-10)
        np.testing.assert_allclose(out[8:10], num["g"], rtol=1e-10, atol=1e-12)
    # D is symmetric for the good rows
    good = [k for k, s in enumerate(want_status) if s == 0]
    np.testing.assert_allclose(vals[good, 7], vals[good, 8], rtol=1e-14)


def test_eval_inverse_dynamics_columns(tmp_path, lib):
    """With qdd1..qddn in the input (any order), u1..un follow the status: u = D q̈ + C q̇ + g."""
    qdd = [(1.0, -2.0), (0.5, 0.25), (-3.0, 4.0), (0.0, 0.0), (math.nan, 1.0), (2.0, 1.0)]
    rows = [GOOD[0], GOOD[1], GOOD[2], GOOD[3], GOOD[0], BAD[3][0]]
    want_status = [0, 0, 0, 0, 1, 2]
    inp = write_points(tmp_path / "in.csv", [(b, *r, a) for r, (a, b) in zip(rows, qdd)],
                       header=("qdd2", "q1", "q2", "qd1", "qd2", "qdd1"))
    r = ccgen("eval", "rpdr", "--input", inp, "--output", "out.csv", cwd=tmp_path)
    assert r.returncode == 0 and _warnings(r.stderr) == [
        "eval: 2 of 6 points returned a non-zero status (see the status column)"], r.stderr
    header, body = read_csv(tmp_path / "out.csv")
    assert header == EVAL_HEADER + ["u1", "u2"]
    assert [int(row[len(EVAL_HEADER) - 1]) for row in body] == want_status
    vals = np.array([[float(x) for x in row] for row in body])
    u_lib, _ = lib.inverse_dynamics(np.array(rows)[:, :2].copy(), np.array(rows)[:, 2:].copy(), np.array(qdd))
    for k, st in enumerate(want_status):
        if st:   # a refused q̈ zeroes the whole row, the model's outputs too
            assert list(np.r_[vals[k, 4:16], vals[k, 17:]]) == [0.0] * 14
            continue
        u = vals[k, -2:]
        np.testing.assert_array_equal(u, u_lib[k])    # bit for bit the library's
        num = numeric_rpdr.reduced_model(np.array(rows[k][:2]), np.array(rows[k][2:]))
        # the independent model's parts agree to 1e-10 relative (test_eval_points): so does their sum
        np.testing.assert_allclose(u, num["D"] @ np.array(qdd[k]) + num["Cqd"] + num["g"], rtol=1e-9, atol=1e-10)
    # the columns before u are those of an eval without q̈, bit for bit
    plain = write_points(tmp_path / "plain.csv", rows)
    assert ccgen("eval", "rpdr", "--input", plain, "--output", "plain_out.csv", cwd=tmp_path).returncode == 0
    _, body_plain = read_csv(tmp_path / "plain_out.csv")
    for k in (0, 1, 2, 3, 5):
        assert body[k][:len(EVAL_HEADER)] == body_plain[k]


def test_eval_header_only_input_and_column_order(tmp_path):
    empty = write_points(tmp_path / "empty.csv", [])
    r = ccgen("eval", "rpdr", "--input", empty, "--output", "empty_out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "empty_out.csv").read_text() == ",".join(EVAL_HEADER) + "\n"

    # columns in any order, extra columns ignored; the output order is the contract's
    shuffled = write_points(tmp_path / "shuffled.csv", [(-0.2, "x", 0.1, 0.3, 2.5)],
                            header=("qd2", "note", "q1", "qd1", "q2"))
    r = ccgen("eval", "rpdr", "--input", shuffled, "--output", "shuffled_out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    header, body = read_csv(tmp_path / "shuffled_out.csv")
    assert header == EVAL_HEADER
    assert [float(x) for x in body[0][:4]] == [0.1, 2.5, 0.3, -0.2]
    assert body[0][-1] == "0"
    assert _warnings(r.stderr) == [f"eval: warning: {shuffled}: ignoring column(s) note"]


def test_eval_accepts_a_byte_order_mark(tmp_path):
    """Spreadsheets save UTF-8 CSV with a BOM; the first column is still q1 (it used to be "\ufeffq1", missing)."""
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbfq1,q2,qd1,qd2\n0.1,2.5,0.3,-0.2\n")
    (tmp_path / "plain.csv").write_bytes(b"q1,q2,qd1,qd2\n0.1,2.5,0.3,-0.2\n")
    for name in ("bom", "plain"):
        r = ccgen("eval", "rpdr", "--input", f"{name}.csv", "--output", f"{name}_out.csv", cwd=tmp_path)
        assert r.returncode == 0 and _warnings(r.stderr) == [], r.stderr
    assert (tmp_path / "bom_out.csv").read_bytes() == (tmp_path / "plain_out.csv").read_bytes()


def test_eval_lists_every_unknown_column_once_in_one_warning(tmp_path):
    """An earlier eval's output fed back in: its output columns are ignored, and named."""
    first = write_points(tmp_path / "in.csv", [GOOD[0]])
    assert ccgen("eval", "rpdr", "--input", first, "--output", "out1.csv", cwd=tmp_path).returncode == 0
    r = ccgen("eval", "rpdr", "--input", "out1.csv", "--output", "out2.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert _warnings(r.stderr) == ["eval: warning: out1.csv: ignoring column(s) " + ", ".join(EVAL_HEADER[4:])]
    assert (tmp_path / "out2.csv").read_text() == (tmp_path / "out1.csv").read_text()


def test_eval_non_finite_inputs_are_read_and_get_a_status(tmp_path):
    """nan and inf (as ccgen itself writes them) are read; the C returns STATUS_NONFINITE_INPUT (1), zero outputs."""
    (tmp_path / "in.csv").write_text("q1,q2,qd1,qd2\nnan,2.5,0,0\n0.1,2.5,-inf,0\n0.1,2.5,0,+Infinity\n")
    r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", "out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    _, body = read_csv(tmp_path / "out.csv")
    assert [row[-1] for row in body] == ["1", "1", "1"]
    assert all(float(x) == 0.0 for row in body for x in row[4:-1])


# ---- simulate ------------------------------------------------------------------

@pytest.fixture(scope="module")
def ideal_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    r = ccgen("simulate", "--experiment", EXPERIMENTS / "paper_ideal.toml", "--output", "ideal.csv", cwd=d)
    return r, d / "ideal.csv"


def test_simulate_paper_ideal(ideal_run, lib):
    from codegen.spec import experiment
    from codegen.runtime import simulate as runtime
    r, path = ideal_run
    assert r.returncode == 0, r.stderr
    header, body = read_csv(path)
    assert header == TRAJ_HEADER
    assert len(body) == 2001
    data = np.array([[float(x) for x in row] for row in body])
    np.testing.assert_array_equal(data[:, 0], np.arange(2001) / 1000.0)
    assert set(row[-1] for row in body) == {"0"}
    exp = experiment.load(EXPERIMENTS / "paper_ideal.toml")
    assert list(data[0, 1:5]) == [*exp.q0, 0.0, 0.0]
    # exactly the in-process run
    run = runtime.simulate(exp, lib)
    np.testing.assert_array_equal(data[:, 1:3], run.q)
    np.testing.assert_array_equal(data[:, 3:5], run.qdot)
    np.testing.assert_array_equal(data[:, 5:7], run.u)
    # u is the law applied to the true state at the sample (exact velocity, ideal encoder),
    # with g(q_d) from the independent model
    g_goal = numeric_rpdr.reduced_model(np.array(exp.goal), np.zeros(2))["g"]
    u = -np.array(exp.kp) * (data[:, 1:3] - exp.goal) - np.array(exp.kv) * data[:, 3:5] + g_goal
    np.testing.assert_allclose(data[:, 5:7], u, rtol=1e-12, atol=1e-12)
    # it approaches the goal (§5: in about 0.4 s) and stays there
    late = data[:, 0] >= 1.0
    assert np.max(np.abs(data[late, 1:3] - exp.goal)) < 5e-3
    assert np.max(np.abs(data[-1, 1:3] - exp.goal)) < 1e-4


def test_plot(ideal_run, tmp_path):
    r, traj = ideal_run
    assert r.returncode == 0, r.stderr
    out = tmp_path / "figs" / "fig.png"
    r = ccgen("plot", traj, "--output", out, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    assert width >= 600 and height >= 500
    assert data[-8:-4] == b"IEND"
    assert len(data) > 20_000                 # six panels of curves, not a blank image
    assert [p.name for p in out.parent.iterdir()] == ["fig.png"]   # no temporary left behind


# ---- bad input: exit 2, one line naming the culprit, the output untouched ----------

def _exp_variant(tmp_path: Path, name: str, old: str, new: str) -> Path:
    text = (EXPERIMENTS / "paper_ideal.toml").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new), encoding="utf-8")
    return path


def _setup_bad(tmp_path: Path, case: str):
    """(argv, culprit text expected in the message, output file name) for a bad-input case."""
    def w(name: str, text: str) -> Path:
        (tmp_path / name).write_text(text, encoding="utf-8")
        return tmp_path / name

    good_exp = EXPERIMENTS / "paper_ideal.toml"
    if case == "eval_bad_number":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n0.1,2.5,0,0\n0.1,2.5,0,abc\n"),
                "--output", "out.csv"], "abc", "out.csv"
    if case == "eval_empty_field":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n0.1,,0,0\n"),
                "--output", "out.csv"], "q2", "out.csv"
    if case == "eval_short_row":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n0.1,2.5,0\n"),
                "--output", "out.csv"], "qd2", "out.csv"
    if case == "eval_missing_column":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qdot2\n0.1,2.5,0,0\n"),
                "--output", "out.csv"], "qd2", "out.csv"
    if case == "eval_empty_file":
        return ["eval", "rpdr", "--input", w("in.csv", ""), "--output", "out.csv"], "in.csv", "out.csv"
    if case == "eval_missing_input":
        return ["eval", "rpdr", "--input", "nothere.csv", "--output", "out.csv"], "nothere.csv", "out.csv"
    if case == "eval_unknown_mechanism":
        return ["eval", "scara", "--input", w("in.csv", "q1,q2,qd1,qd2\n0,2,0,0\n"),
                "--output", "out.csv"], "scara", "out.csv"
    if case == "eval_missing_mechanism_file":
        return ["eval", "robot.toml", "--input", w("in.csv", "q1,q2,qd1,qd2\n0,2,0,0\n"),
                "--output", "out.csv"], "robot.toml", "out.csv"
    if case == "eval_duplicate_column":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2,q2\n0.1,2.5,0,0,2.6\n"),
                "--output", "out.csv"], "q2", "out.csv"
    if case == "eval_duplicate_unknown_column":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2,x,x\n0.1,2.5,0,0,1,2\n"),
                "--output", "out.csv"], "x", "out.csv"
    if case == "eval_underscore_number":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n1_0,2.5,0,0\n"),
                "--output", "out.csv"], "1_0", "out.csv"
    if case == "eval_non_ascii_digits":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n0.1,\u0662.5,0,0\n"),
                "--output", "out.csv"], "q2", "out.csv"
    if case == "eval_partial_qdd":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2,qdd2\n0.1,2.5,0,0,1\n"),
                "--output", "out.csv"], "missing column(s) qdd1;", "out.csv"
    if case == "eval_extra_field":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n0.1,2.5,0,0,7\n"),
                "--output", "out.csv"], "line 2", "out.csv"
    if case == "eval_not_utf8":
        (tmp_path / "in.csv").write_bytes(b"q1,q2,qd1,qd2\n0.1,2.5,\xff\xfe,0\n")
        return ["eval", "rpdr", "--input", tmp_path / "in.csv", "--output", "out.csv"], "in.csv", "out.csv"
    if case == "eval_oversized_field":
        return ["eval", "rpdr", "--input", w("in.csv", "q1,q2,qd1,qd2\n" + "1" * 200_000 + ",2,0,0\n"),
                "--output", "out.csv"], "in.csv", "out.csv"
    if case == "simulate_missing_experiment":
        return ["simulate", "--experiment", "nothere.toml", "--output", "out.csv"], "nothere.toml", "out.csv"
    if case == "simulate_toml_syntax":
        return ["simulate", "--experiment", w("syntax.toml", 'mechanism = "rpdr"\n[controller\n'),
                "--output", "out.csv"], "syntax.toml", "out.csv"
    if case == "simulate_unknown_key":
        return ["simulate", "--experiment", _exp_variant(tmp_path, "extra.toml", "[run]", "[run]\nspeed = 2"),
                "--output", "out.csv"], "speed", "out.csv"
    if case == "simulate_wrong_type":
        return ["simulate", "--experiment",
                _exp_variant(tmp_path, "type.toml", "rate_hz = 1000.0", 'rate_hz = "fast"'),
                "--output", "out.csv"], "rate_hz", "out.csv"
    if case == "simulate_step_not_dividing":
        return ["simulate", "--experiment", _exp_variant(tmp_path, "step.toml", "step_s = 1e-4", "step_s = 3e-4"),
                "--output", "out.csv"], "step_s", "out.csv"
    if case == "simulate_unknown_mechanism":
        return ["simulate", "--experiment",
                _exp_variant(tmp_path, "mech.toml", 'mechanism = "rpdr"', 'mechanism = "scara"'),
                "--output", "out.csv"], "scara", "out.csv"
    if case == "simulate_goal_outside_workspace":
        return ["simulate", "--experiment",
                _exp_variant(tmp_path, "goal.toml", "goal_deg = [30.0, 180.0]", "goal_deg = [180.0, 0.0]"),
                "--output", "out.csv"], "goal", "out.csv"
    if case == "simulate_too_many_substeps":
        return ["simulate", "--experiment", _exp_variant(tmp_path, "fine.toml", "step_s = 1e-4", "step_s = 1e-9"),
                "--output", "out.csv"], "step_s", "out.csv"
    if case == "plot_missing_trajectory":
        return ["plot", "nothere.csv", "--output", "fig.png"], "nothere.csv", "fig.png"
    if case == "plot_missing_column":
        return ["plot", w("traj.csv", "t,q1,q2,qd1,qd2,u1\n0,0,2,0,0,0\n"), "--output", "fig.png"], "u2", "fig.png"
    if case == "plot_bad_number":
        return ["plot", w("traj.csv", ",".join(TRAJ_HEADER) + "\n0,0,2,0,0,0,zero,0\n"), "--output", "fig.png"], \
            "zero", "fig.png"
    raise AssertionError(case)


BAD_CASES = ["eval_bad_number", "eval_empty_field", "eval_short_row", "eval_missing_column", "eval_empty_file",
             "eval_missing_input", "eval_unknown_mechanism", "eval_missing_mechanism_file",
             "simulate_missing_experiment", "simulate_toml_syntax", "simulate_unknown_key", "simulate_wrong_type",
             "simulate_step_not_dividing", "simulate_unknown_mechanism",
             "plot_missing_trajectory", "plot_missing_column", "plot_bad_number"]
# Issue 11's rough edge "eval's input CSV is strict": these used to be accepted, silently.
BAD_CASES += ["eval_duplicate_column", "eval_duplicate_unknown_column", "eval_underscore_number",
              "eval_non_ascii_digits", "eval_extra_field", "eval_partial_qdd"]
# These reveal bugs (see the report): today they end in a Python traceback with exit 1, and
# the simulate cases also replace the existing output with a header-only CSV.
BUG_CASES = ["eval_not_utf8", "eval_oversized_field", "simulate_goal_outside_workspace",
             "simulate_too_many_substeps"]


@pytest.mark.parametrize("case", BAD_CASES + BUG_CASES)
def test_bad_input_exits_2_and_leaves_output_intact(tmp_path, case):
    argv, culprit, out_name = _setup_bad(tmp_path, case)
    out = tmp_path / out_name
    out.write_text(PRECIOUS, encoding="utf-8")
    before = sorted(p.name for p in tmp_path.iterdir() if p.name != "build")
    r = ccgen(*argv, cwd=tmp_path)
    lines = r.stderr.splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1, r.stderr
    assert culprit in lines[0], lines[0]
    assert "Traceback" not in r.stderr
    assert r.stdout == ""
    assert out.read_text(encoding="utf-8") == PRECIOUS
    # no temporary file left behind (build/ holds the built-in's compiled library: a product, not a temporary)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == before


def test_output_is_a_directory(tmp_path):
    inp = write_points(tmp_path / "in.csv", [GOOD[0]])
    (tmp_path / "outdir").mkdir()
    r = ccgen("eval", "rpdr", "--input", inp, "--output", "outdir", cwd=tmp_path)
    assert r.returncode == 2
    assert len(r.stderr.splitlines()) == 1 and "outdir" in r.stderr
    assert list((tmp_path / "outdir").iterdir()) == []


def test_successful_eval_replaces_existing_output(tmp_path):
    inp = write_points(tmp_path / "in.csv", [GOOD[0]])
    (tmp_path / "out.csv").write_text(PRECIOUS, encoding="utf-8")
    r = ccgen("eval", "rpdr", "--input", inp, "--output", "out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    header, body = read_csv(tmp_path / "out.csv")
    assert header == EVAL_HEADER and len(body) == 1
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == ["in.csv", "out.csv"]
