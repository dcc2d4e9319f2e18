"""test_trajectory_file.py - codegen/files/trajectory_file.py: reading, checking, differentiating and interpolating
a trajectory file (issue 26, item 2), and check_assembly along it.

Expected values are analytic (a sine and a quintic, differentiated by hand) or from the independent numpy RPDR
model (tests/numeric_rpdr.py: σ by Newton, det ψ_q' by numpy), never from ccgen's own output. The files are
written here with Python's own formatting (repr), or by `ccgen excite` (its output must read back).
"""
from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np
import pytest

import numeric_rpdr as nr
from codegen.files.trajectory_file import check_assembly, read_trajectory
from codegen.spec.errors import SpecError

A, F = 0.5, 1.0                 # rad, Hz: the sine's amplitude and frequency
W = 2 * math.pi * F


def write(path: Path, t, q, qd=None, qdd=None, header: str | None = None) -> Path:
    """A trajectory file written by hand: t, q (and qd, qdd) with repr's 17 digits."""
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float).reshape(t.size, -1)
    n = q.shape[1]
    cols = [t, *q.T]
    names = ["t", *(f"q{i + 1}" for i in range(n))]
    if qd is not None:
        cols += [*np.asarray(qd, dtype=float).reshape(t.size, n).T, *np.asarray(qdd, dtype=float).reshape(t.size, n).T]
        names += [*(f"qd{i + 1}" for i in range(n)), *(f"qdd{i + 1}" for i in range(n))]
    lines = [header if header is not None else ",".join(names)]
    lines += [",".join(repr(float(v)) for v in row) for row in zip(*cols)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def sine(t):
    """q = (A sin ωt, A cos ωt) and its two derivatives, analytic."""
    q = np.column_stack([A * np.sin(W * t), A * np.cos(W * t)])
    qd = np.column_stack([A * W * np.cos(W * t), -A * W * np.sin(W * t)])
    return q, qd, -W * W * q


def errors(traj, fine, inner):
    """max |at − analytic| on `fine`, each relative to the peak (A, A ω, A ω²): (ends, inner) per derivative."""
    got, want = traj.at(fine), sine(fine)
    out = []
    for g, w, s in zip(got, want, (A, A * W, A * W * W)):
        e = np.abs(g - w).max(axis=1) / s
        out.append((float(e.max()), float(e[inner].max())))
    return out


# ---- the spline (no qd, qdd columns) ------------------------------------------------

@pytest.mark.parametrize("h", [1e-3, 1e-2])
def test_spline_of_a_sine_differentiates_to_its_stated_error(tmp_path, h):
    t = np.linspace(0.0, 2.0, int(round(2.0 / h)) + 1)
    traj = read_trajectory(write(tmp_path / "s.csv", t, sine(t)[0]), 2)
    assert traj.derived and traj.n == 2 and traj.duration == 2.0
    fine = np.linspace(0.0, 2.0, 10 * (t.size - 1) + 1)     # 10 points an interval: between samples too
    inner = (fine > 0.1) & (fine < 1.9)
    (q_all, q_in), (v_all, v_in), (a_all, a_in) = errors(traj, fine, inner)
    print(f"\n  h = {h}: q {q_all:.1e}/{q_in:.1e}, qd {v_all:.1e}/{v_in:.1e}, qdd {a_all:.1e}/{a_in:.1e}")
    x = W * h
    # Inside, a cubic spline's qdd error on a sine is (ωh)²/12 of its peak (the O(h²) term; measured 3.3e-6
    # at 1 ms, 3.3e-4 at 10 ms): 1.2x covers the discrete grid's max landing near the peak error.
    assert a_in <= 1.2 * x * x / 12
    # qd is O(h³) inside: (ωh)³/24 bounds the interior term with a factor ~10 to spare (measured 2e-9 at 1 ms).
    assert v_in <= x ** 3 / 24 * 10
    assert q_in <= x ** 4 / 24           # O(h⁴): (ωh)⁴/384 is the leading term; 16x spare (measured 4e-12)
    # The not-a-knot ends: measured ~8.5x the interior error in qdd, ~22x in qd; the docstring states
    # 3e-5 and 4e-8 at 1 ms. Bound at 10x and 30x the interior bound: a clamped end (qd = 0 forced) would
    # miss qd by 100% at t = 0, where the sine's q1 has its peak velocity.
    assert a_all <= 10 * 1.2 * x * x / 12
    assert v_all <= 30 * x ** 3 / 24
    # The samples are interpolated: q at t_k is the file's q to rounding
    assert np.max(np.abs(traj.at(t)[0] - sine(t)[0])) <= 1e-15


def test_spline_of_a_line_is_exact(tmp_path):
    """A linear q is reproduced by any cubic spline with not-a-knot ends: qd constant and qdd zero to rounding."""
    t = np.array([0.0, 0.3, 0.5, 1.25, 2.0])              # uneven spacing
    q = np.column_stack([0.1 + 0.7 * t, -0.2 - 0.4 * t])
    traj = read_trajectory(write(tmp_path / "l.csv", t, q), 2)
    fine = np.linspace(0, 2, 101)
    qq, v, a = traj.at(fine)
    assert np.max(np.abs(qq - np.column_stack([0.1 + 0.7 * fine, -0.2 - 0.4 * fine]))) <= 1e-15   # rounding of q
    assert np.max(np.abs(v - [0.7, -0.4])) <= 1e-14        # rounding of q over spacings ~0.2 s
    assert np.max(np.abs(a)) <= 1e-13                       # rounding over spacings squared


# ---- the quintic Hermite (qd, qdd given) -----------------------------------------------

def test_quintic_hermite_reproduces_a_quintic_exactly(tmp_path):
    """A minimum-jerk segment (a quintic in t) lies in each interval's quintic Hermite space: exact to rounding,
    with its analytic derivatives, at samples and between, on an uneven grid of only 4 samples."""
    T, q0, q1 = 1.5, np.array([0.2, 2.0]), np.array([-0.4, 2.6])

    def mj(t):
        s = t / T
        p, dp, ddp = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / T, \
            (60 * s - 180 * s**2 + 120 * s**3) / T**2
        d = q1 - q0
        return q0 + np.outer(p, d), np.outer(dp, d), np.outer(ddp, d)

    t = np.array([0.0, 0.4, 0.9, 1.5])
    traj = read_trajectory(write(tmp_path / "mj.csv", t, *mj(t)), 2)
    assert not traj.derived
    fine = np.linspace(0, T, 301)
    for got, want, scale in zip(traj.at(fine), mj(fine), (1.0, 1.0, 10.0)):
        # Bernstein evaluation of values ≤ 3 (derivatives ≤ 2.3 rad/s², ≤ 6 rad/s² over steps ≥ 0.4 s): rounding
        assert np.max(np.abs(got - want)) <= 1e-13 * scale
    # past the end: the last point held, at rest
    q, qd, qdd = traj.at(T + 0.25)
    # the file's last q exactly (it is q1 to the rounding of q0 + 1 (q1 - q0))
    assert q.shape == (2,) and np.array_equal(q, traj.q[-1]) and not qd.any() and not qdd.any()
    assert np.max(np.abs(q - q1)) <= 1e-15
    q, qd, qdd = traj.at(np.array([T, T + 1e-9, 10.0]))
    assert np.allclose(q, q1, rtol=0, atol=1e-15) and not qd[1:].any() and not qdd[1:].any()


def test_quintic_of_a_sine_meets_the_file_and_its_stated_error(tmp_path):
    h = 1e-2
    t = np.linspace(0.0, 2.0, 201)
    q, qd, qdd = sine(t)
    traj = read_trajectory(write(tmp_path / "h.csv", t, q, qd, qdd), 2)
    got = traj.at(t)
    for d, (g, w) in enumerate(zip(got, (q, qd, qdd))):
        # the file's values at its samples, to rounding: the Bernstein coefficients hold q's rounding (eps A)
        # divided by h^d for the d-th derivative; 100 eps A / h^d (1e-14, 1e-12, 1e-10; measured 5e-12 for qdd)
        assert np.max(np.abs(g - w)) <= 100 * np.finfo(float).eps * A / h**d
    fine = np.linspace(0.0, 2.0, 2001)
    (eq, _), (ev, _), (ea, _) = errors(traj, fine, fine > 0)
    print(f"\n  quintic h = {h}: q {eq:.1e}, qd {ev:.1e}, qdd {ea:.1e}")
    x = W * h
    # Hermite quintic interpolation error: |f⁽⁶⁾| h⁶ / (6! 2⁶) for q (x⁶/46080 of A), and one and two orders
    # lower for qd, qdd; measured 1.3e-12, 7e-11, 8e-9: bounds x⁶/1000, x⁵/100, x⁴/10 have 10-100x to spare.
    assert eq <= x**6 / 1000 and ev <= x**5 / 100 and ea <= x**4 / 10


def test_at_refuses_negative_and_nonfinite_times(tmp_path):
    traj = read_trajectory(write(tmp_path / "a.csv", [0.0, 1.0], [0.0, 1.0]), 1)
    for bad in (-1e-9, math.nan, math.inf, [0.5, -1.0]):
        with pytest.raises(ValueError, match="finite and >= 0"):
            traj.at(bad)


# ---- ccgen excite's output reads back ----------------------------------------------------

@pytest.mark.slow       # ~3 s: the design's SLSQP on the RPDR, and the library build when not cached
def test_an_excite_output_reads_back(tmp_path):
    from codegen.cli import main
    from codegen.pipeline import library_for
    from codegen.spec import experiment as experiment_mod

    exp_path = Path(__file__).resolve().parents[1] / "experiments" / "paper.toml"
    out = tmp_path / "traj.csv"
    with contextlib.redirect_stderr(io.StringIO()) as err:
        assert main(["excite", str(exp_path), "--output", str(out)]) == 0, err.getvalue()
    data = np.loadtxt(out, delimiter=",", skiprows=1)       # numpy's own reader, not ccgen's
    traj = read_trajectory(out, 2)
    assert not traj.derived
    assert np.array_equal(traj.t, data[:, 0]) and np.array_equal(traj.q, data[:, 1:3])
    assert np.array_equal(traj.qd, data[:, 3:5]) and np.array_equal(traj.qdd, data[:, 5:7])
    h = data[1, 0]
    for d, (got, want) in enumerate(zip(traj.at(data[:, 0]), (data[:, 1:3], data[:, 3:5], data[:, 5:7]))):
        # rounding of q (eps |q|, |q| <= pi) over h^d in the d-th derivative, 100x (as for the sine above)
        assert np.max(np.abs(got - want)) <= 100 * np.finfo(float).eps * math.pi / h**d
    exp = experiment_mod.load(exp_path)
    lib = library_for(exp.mech)
    check_assembly(traj, lib, exp.mech.singular_det_tol)   # the excite design keeps |det| above this guard


# ---- check_assembly on the RPDR, against the numpy model ---------------------------------

def _line(tmp_path, q_from, q_to, rows, name):
    """A straight line in joint space over 1 s, qd constant and qdd zero given (so the quintic is the line)."""
    t = np.linspace(0.0, 1.0, rows)
    a, b = np.radians(q_from), np.radians(q_to)
    q = a + np.outer(t, b - a)
    return write(tmp_path / name, t, q, np.tile(b - a, (rows, 1)), np.zeros((rows, 2))), t, q


def _numpy_det(q):
    """|det ψ_q'| by the numpy model, or None where its Newton σ finds no assembly."""
    try:
        return abs(nr.reduced_model(q, np.zeros(2))["det"])
    except ValueError:
        return None


def _first_bad(t, q, guard):
    """(time, 'line k' or 'between lines k and k+1') of the first sample or midpoint failing, by numpy."""
    pts = [(t[k], q[k], f"line {k + 2}") for k in range(len(t))]
    pts += [((t[k] + t[k + 1]) / 2, (q[k] + q[k + 1]) / 2, f"between lines {k + 2} and {k + 3}")
            for k in range(len(t) - 1)]
    for tt, qq, where in sorted(pts, key=lambda p: p[0]):
        d = _numpy_det(qq)
        if d is None or d < guard:
            return where, d
    return None, None


def test_check_assembly_passes_inside_the_workspace(tmp_path, lib):
    path, t, q = _line(tmp_path, [-20.0, 130.0], [25.0, 170.0], 46, "ok.csv")
    assert _first_bad(t, q, 0.03)[0] is None                 # numpy: assembled and |det| >= 0.03 all along
    check_assembly(read_trajectory(path, 2), lib, 0.03)


def test_check_assembly_names_the_row_leaving_the_workspace(tmp_path, lib):
    path, t, q = _line(tmp_path, [90.0, 200.0], [90.0, 300.0], 101, "out.csv")   # exits between 250 and 260 deg
    where, d = _first_bad(t, q, 0.0)
    assert where is not None and d is None                 # numpy: the loop stops closing on the way
    with pytest.raises(SpecError, match="does not|NO_ASSEMBLY") as e:
        check_assembly(read_trajectory(path, 2), lib, 0.0)
    assert str(e.value).startswith(f"{path}: {where} (")
    assert "NO_ASSEMBLY" in str(e.value)


def test_check_assembly_names_the_row_below_the_guard(tmp_path, lib):
    path, t, q = _line(tmp_path, [50.0, 170.0], [50.0, 80.0], 91, "sing.csv")     # |det| dips to ~0.01 near 120
    where, d = _first_bad(t, q, 0.03)
    assert where is not None and d is not None and d < 0.03
    with pytest.raises(SpecError) as e:
        check_assembly(read_trajectory(path, 2), lib, 0.03)
    msg = str(e.value)
    assert msg.startswith(f"{path}: {where} (") and "below the controller's guard 0.03" in msg
    check_assembly(read_trajectory(path, 2), lib, 1e-3)    # numpy's minimum along it is above 1e-3:
    assert min(_numpy_det(x) for x in q) > 1e-3


def test_check_assembly_sees_a_gap_between_two_good_samples(tmp_path, lib):
    """Both samples assemble (q2 = 250 deg and 380 deg = 20 deg), the path between them does not."""
    path, t, q = _line(tmp_path, [90.0, 250.0], [90.0, 380.0], 2, "gap.csv")
    assert _numpy_det(q[0]) and _numpy_det(q[1]) and _numpy_det((q[0] + q[1]) / 2) is None
    with pytest.raises(SpecError, match=r"between lines 2 and 3 \(t = 0.5 s"):
        check_assembly(read_trajectory(path, 2), lib, 0.0)


def test_check_assembly_refuses_a_bad_guard(tmp_path, lib):
    path, _, _ = _line(tmp_path, [0.0, 150.0], [1.0, 151.0], 3, "g.csv")
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="det_guard"):
            check_assembly(read_trajectory(path, 2), lib, bad)


# ---- every refusal names the file (and line) --------------------------------------------------

REFUSALS = [
    # (file text, n, what the message must contain): each is a reason the file cannot drive a run
    ("t,q1\n0,0.1\n", 1, "1 sample(s); a trajectory needs at least 2"),
    ("t,q1\n", 1, "0 sample(s)"),
    ("t,q1\n0.001,0.1\n0.002,0.2\n", 1, "line 2: t starts at 0.001 s"),
    ("t,q1\n0,0.1\n0.5,0.2\n0.5,0.3\n", 1, "line 4: t = 0.5 s does not increase"),
    ("t,q1\n0,0.1\n0.5,0.2\n0.4,0.3\n", 1, "line 4: t = 0.4 s does not increase"),
    ("t,q1\n0,0.1\n0.5,nan\n", 1, "line 3, column q1: nan is not finite"),
    ("t,q1,qd1,qdd1\n0,0.1,0,0\n0.5,0.2,inf,0\n", 1, "line 3, column qd1: inf is not finite"),
    ("t,q1\n0,0.1\n-inf,0.2\n", 1, "line 3, column t: -inf is not finite"),
    ("t,q1\n\n0,0.1\n\n\n0.5,nan\n", 1, "line 6, column q1: nan is not finite"),     # blank lines counted
    ("t,q1\n0,0.1\n\n0.5,0.2\n\n0.5,0.3\n", 1, "line 6: t = 0.5 s does not increase"),
    ("t,q1\n0,0.1\n0.5,\n", 1, "line 3, column q1: expected a number"),
    ("t,q1\n0,0.1\n0.5,abc\n", 1, "line 3, column q1: expected a number"),
    ("t,q1\n0,0.1\n0.5,0.2,0.3\n", 1, "line 3: 3 fields"),
    ("t,q1\n0,0.1\n0.5\n", 1, "line 3: 1 of 2 fields"),
    ("t,q1\n0,0.1\n1,0.2\n", 2, "missing column(s) q2"),
    ("q1,q2\n0,0.1\n1,0.2\n", 2, "missing column(s) t"),
    ("t,q1,q2,q3\n0,0,0,0\n1,0,0,0\n", 2, "column q3 is not one of the mechanism's 2 coordinates"),
    ("t,q1,q2,qdd3\n0,0,0,0\n1,0,0,0\n", 2, "column qdd3 is not one"),
    ("t,q0,q1\n0,0,0\n1,0,0\n", 1, "column q0 is not one"),
    ("t,q1,qd1\n0,0,0\n1,0,0\n", 1, "derivative column(s) qdd1 missing"),
    ("t,q1,q2,qd1,qdd1,qd2\n0,0,0,0,0,0\n1,0,0,0,0,0\n", 2, "derivative column(s) qdd2 missing"),
    ("t,q1,q1\n0,0,0\n1,0,0\n", 1, "column q1 appears more than once"),
]


@pytest.mark.parametrize("text, n, want", REFUSALS, ids=[r[2][:40] for r in REFUSALS])
def test_refusals_name_the_file_and_line(tmp_path, text, n, want):
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpecError) as e:
        read_trajectory(path, n)
    assert str(e.value).startswith(f"{path}: ") and want in str(e.value), str(e.value)


def test_a_missing_file_and_unknown_columns(tmp_path):
    with pytest.raises(SpecError, match="No such file"):
        read_trajectory(tmp_path / "none.csv", 2)
    seen: list[str] = []
    path = tmp_path / "x.csv"
    path.write_text("t,q1,note\n0,0.1,1\n1,0.2,2\n", encoding="utf-8")
    traj = read_trajectory(path, 1, warn=seen.append)
    assert seen and "note" in seen[0] and traj.q[:, 0].tolist() == [0.1, 0.2]
