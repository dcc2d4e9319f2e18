"""test_bench_hand.py - the hand-written RPDR yardstick bench/rpdr_hand.c computes what the generated rpdr_model computes.

A small C driver evaluates rpdr_hand_model and the generated rpdr_model (with
rpdr_det for the singularity measure) at the same (q, q̇) and writes both
through a binary file. Compared: the status, q' = σ(q), D, C q̇ and g, over
2000 random points of the paper's box D and a wide range (2000 random points
plus points aimed at the type-2 singularities and the type-1 workspace edge,
so that every status 0, 2, 3 occurs). The hand model is also checked without
the generated code: the model sheet's check values and the reference points.
The worst errors are printed (visible with `pytest -s`).

Rounding budget. eps = 2^-52. κ = 1/|sin(θ3 − θ4)| = a3 a4 / |det ψ_q'| ≥ 1
measures how near a singularity a point is: ρ = ψ_q'⁻¹ [0; I] grows like κ. The
generated route's status (rpdr_det) forms det ψ_q' as the cancelling product
a3 a4 (s3 c4 − c3 s4) (absolute rounding ~eps, so relative ~eps κ), while the hand
route has it as √m / 2; since issue 14 the generated model also divides by √m / 2
(codegen/emit/dyad_det.py), so the budgets below, written for the product, are upper bounds. Both routes take σ from the same closed form (the loop-closure test
r2 > 0, m ≥ 0 is even the same floating-point expression), then use different
formulas with a few dozen roundings each.
"""
from __future__ import annotations

import math
import subprocess

import numpy as np
import pytest

from helpers import DATA, ROOT
import numeric_rpdr as nr

GEN = ROOT / "generated" / "rpdr"
BENCH = ROOT / "bench"
STRICT = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
EPS = 2.0 ** -52

# Section 4 of the model sheet: the geometry the test needs to aim at the singular sets.
A1, A2, A3, A4, C_BASE = 0.2794, 0.2794, 0.3048, 0.3048, 0.3048

# Status disagreement is accepted only this close (relative) to the det threshold or to the
# closure boundary, where the two routes' last-bit differences can fall on either side.
BOUNDARY_REL = 1e-9

DRIVER = r"""
#include <stdio.h>
#include <string.h>
#include "rpdr.h"
#include "rpdr_hand.h"

/* drv tol: print both det thresholds. drv in.bin out.bin: rows (q1, q2, qd1, qd2) in,
 * rows of 27 doubles out: status_gen, status_hand, det_gen (rpdr_det, reported even below
 * the threshold), then qp[4], D[4], Cqdot[2], g[2] of rpdr_model, then those of rpdr_hand_model. */
int main(int argc, char **argv)
{
    double in[4], out[27];
    FILE *fi, *fo;
    if (argc == 2 && strcmp(argv[1], "tol") == 0) {
        printf("%.17g %.17g\n", (double)RPDR_DET_TOL, (double)RPDR_HAND_DET_TOL);
        return 0;
    }
    if (argc != 3 || !(fi = fopen(argv[1], "rb")) || !(fo = fopen(argv[2], "wb"))) {
        return 1;
    }
    while (fread(in, sizeof(double), 4, fi) == 4) {
        out[0] = (double)rpdr_model(in, in + 2, out + 3, out + 7, out + 11, out + 13);
        out[1] = (double)rpdr_hand_model(in, in + 2, out + 15, out + 19, out + 23, out + 25);
        (void)rpdr_det(in, out + 2);
        if (fwrite(out, sizeof(double), 27, fo) != 27) {
            return 1;
        }
    }
    fclose(fi);
    return fclose(fo) != 0;
}
"""


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    """The driver, built with the strict flags from bench/rpdr_hand.c and generated/rpdr/rpdr_model.c."""
    tmp = tmp_path_factory.mktemp("bench_hand")
    src = tmp / "driver.c"
    src.write_text(DRIVER)
    exe = tmp / "driver"
    run = subprocess.run(["cc", *STRICT, f"-I{GEN}", f"-I{BENCH}", "-o", str(exe), str(src),
                          str(BENCH / "rpdr_hand.c"), str(GEN / "rpdr_model.c"), "-lm"],
                         capture_output=True, text=True)
    assert run.returncode == 0 and run.stderr == "", run.stderr
    return exe


def _evaluate(driver, q, qd):
    """Both models at the rows of (q, q̇): statuses, det_gen and each model's (qp, D, Cqd, g)."""
    q, qd = np.atleast_2d(q), np.atleast_2d(qd)
    tmp = driver.parent
    np.column_stack([q, qd]).astype(np.float64).tofile(tmp / "in.bin")
    subprocess.run([str(driver), str(tmp / "in.bin"), str(tmp / "out.bin")], check=True)
    out = np.fromfile(tmp / "out.bin", dtype=np.float64).reshape(-1, 27)
    assert len(out) == len(q)

    def split(block):
        return {"qp": block[:, 0:4], "D": block[:, 4:8], "Cqd": block[:, 8:10], "g": block[:, 10:12]}
    return {"st_gen": out[:, 0].astype(int), "st_hand": out[:, 1].astype(int), "det": out[:, 2],
            "gen": split(out[:, 3:15]), "hand": split(out[:, 15:27])}


def _margin(q):
    """The closure margin m / r2 ∈ [0, 1] of the sheet's circle intersection (negative: no assembly)."""
    lam = C_BASE + A2 * np.cos(q[:, 1]) - A1 * np.cos(q[:, 0])
    mu = A2 * np.sin(q[:, 1]) - A1 * np.sin(q[:, 0])
    a, b, c = 2 * A4 * lam, 2 * A4 * mu, A3 ** 2 - A4 ** 2 - lam ** 2 - mu ** 2
    r2 = a * a + b * b
    return (r2 - c * c) / r2


# ---- tolerances: each a multiple of eps with the scaling of its rounding error ----------------

# Angles: both routes evaluate the same closed form for the unit vectors of links 3, 4 up to
# reassociation (a few ulps), then one atan2 each (about 1 ulp); no κ factor, since neither
# route divides by det to get σ. Measured: at most 4 eps over 5e5 points.
TOL_ANGLE = 32 * EPS                  # rad, |wrapped difference|
# D = ρᵀ D' ρ: relative error ~eps κ (ρ's det, see the module docstring) times a few dozen
# roundings of O(1) each. Measured: max |ΔD| / (max |D| κ) ≤ 5.6 eps over 5e5 points.
TOL_D = 64 * EPS                      # max |ΔD| / (max |D| κ), per point
# g = ρᵀ g' has size ≲ κ N m (ρ ∝ κ, |g'| ~ 1 N m) and relative error ~eps κ, so |Δg| ~ eps κ².
# Measured: ≤ 3.7 eps κ² N m over 5e5 points.
TOL_G = 64 * EPS                      # max |Δg| / κ², N m, per point
# C q̇ = Jpᵀ (M' [0; ẇ_bias] + h) in absolute angles: J ∝ κ, w = J q̇ ∝ κ |q̇|, ẇ_bias ∝ κ w² ∝
# κ³ |q̇|², so its terms are ≲ κ⁴ |q̇|² (coefficients ~1e-2 N m s²), each with relative error
# ~eps κ: |ΔC q̇| ~ eps κ⁵ |q̇|². An absolute bound: near the type-2 points the terms cancel and
# C q̇ can be far smaller than they are. Measured: ≤ 0.27 eps κ⁵ |q̇|²∞ in box D (κ ≤ 2.4), and up
# to 169 eps at |det| = 1.07e-4, just above the threshold (κ ≈ 870), where |C q̇| ≈ 2.4e8 N m and
# the generated and hand routes are off a 50-digit SymPy evaluation by 9e-13 and 2.4e-13 of it.
TOL_C = 512 * EPS                     # max |ΔC q̇| / (κ⁵ max|q̇|²), N m s², per point


def _errors(res, qd):
    """Per-point normalized errors of the hand model against the generated one, where both are OK."""
    ok = (res["st_gen"] == 0) & (res["st_hand"] == 0)
    g, h = ({k: v[ok] for k, v in res[w].items()} for w in ("gen", "hand"))
    kappa = A3 * A4 / np.abs(res["det"][ok])
    v2 = np.max(qd[ok] ** 2, axis=1)
    return {
        "q1,q2": np.max(np.abs(h["qp"][:, :2] - g["qp"][:, :2]), axis=1),
        "q3,q4": np.max(np.abs(nr.wrap_angle(h["qp"][:, 2:] - g["qp"][:, 2:])), axis=1),
        "D": np.max(np.abs(h["D"] - g["D"]), axis=1) / (np.max(np.abs(g["D"]), axis=1) * kappa),
        "g": np.max(np.abs(h["g"] - g["g"]), axis=1) / kappa ** 2,
        "Cqd": np.max(np.abs(h["Cqd"] - g["Cqd"]), axis=1) / (kappa ** 5 * v2),
        "kappa": kappa,
    }, {"D": g["D"], "g": g["g"], "Cqd": g["Cqd"], "hand": h}


def _check(name, errs, raw):
    """Print the worst errors (normalized and raw), then assert each against its tolerance."""
    tols = {"q1,q2": 0.0, "q3,q4": TOL_ANGLE, "D": TOL_D, "g": TOL_G, "Cqd": TOL_C}
    h = raw["hand"]
    raw_err = {"q3,q4": f"{np.max(errs['q3,q4']):.3e} rad"}
    for k in ("D", "g", "Cqd"):
        diff = np.max(np.abs(h[k] - raw[k]), axis=1)
        rel = diff / np.max(np.abs(raw[k]), axis=1)
        raw_err[k] = f"{np.max(diff):.3e} abs, {np.max(rel):.3e} rel"
    print(f"\n  {name}: {len(errs['kappa'])} points, max κ {np.max(errs['kappa']):.1f}")
    for k, tol in tols.items():
        worst = float(np.max(errs[k]))
        extra = f"   raw worst {raw_err[k]}" if k in raw_err else ""
        print(f"    {k:<6} worst {worst / EPS:7.2f} eps   (tol {tol / EPS:.0f} eps){extra}")
    bad = {k: float(np.max(errs[k])) for k, tol in tols.items() if not np.max(errs[k]) <= tol}
    assert not bad, f"{name}: worst normalized errors above tolerance: {bad}"


def _boundary_points(rng, n_lines, per_line):
    """Points within ±1e-6 rad in q2 of the type-1 workspace edge, where 0, 2 and 3 all occur.

    For random q1, the edge (m = 0 with the elbows a3 + a4 apart) is found by a sign change of
    the margin on a q2 grid and bisection; |det| < 1e-4 there is a band about 3e-7 rad wide.
    """
    rows = []
    grid = np.linspace(0.0, 2 * math.pi, 721)
    while len(rows) < n_lines * per_line:
        q1 = rng.uniform(-math.pi, math.pi)
        m = _margin(np.column_stack([np.full_like(grid, q1), grid]))
        cross = np.nonzero(np.sign(m[:-1]) != np.sign(m[1:]))[0]
        if len(cross) == 0:
            continue
        lo, hi = grid[cross[0]], grid[cross[0] + 1]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            same = np.sign(_margin(np.array([[q1, mid]]))[0]) == np.sign(_margin(np.array([[q1, lo]]))[0])
            lo, hi = (mid, hi) if same else (lo, mid)
        for d in rng.uniform(-1e-6, 1e-6, per_line):
            rows.append([q1, lo + d])
    return np.array(rows)


def _type2_points(rng, n):
    """Points within ±0.15° of the two type-2 singularities, |det| < 1e-4 within about 0.07°.

    With a1 = a2 the elbows coincide at q1 = ±φ, q2 = π ∓ φ, cos φ = c / (2 a1)
    (the sheet's (56.94°, 123.06°) and (−56.94°, 236.94°)).
    """
    phi = math.acos(C_BASE / (2 * A1))
    centres = np.array([[phi, math.pi - phi], [-phi, math.pi + phi]])
    pts = [c + rng.uniform(-math.radians(0.15), math.radians(0.15), (n // 2, 2)) for c in centres]
    return np.vstack(pts)


# ---- tests --------------------------------------------------------------------------------------

def test_hand_model_compiles_warning_free(tmp_path):
    """bench/rpdr_hand.c alone under `cc -O2 -std=c99 -Wall -Wextra -Werror -pedantic`."""
    run = subprocess.run(["cc", *STRICT, "-c", str(BENCH / "rpdr_hand.c"), "-o", str(tmp_path / "h.o")],
                         capture_output=True, text=True)
    assert run.returncode == 0 and run.stderr == "", run.stderr


def test_det_threshold_is_the_generated_one(driver):
    out = subprocess.run([str(driver), "tol"], capture_output=True, text=True, check=True).stdout.split()
    assert float(out[0]) == float(out[1]), out


def test_sheet_check_values(driver):
    """Independent of the generated code: q = (−26°, 122°) gives q3 ≈ 78.2737°, q4 ≈ −144.8472° (sheet §3)."""
    r = _evaluate(driver, np.radians([[-26.0, 122.0]]), np.zeros((1, 2)))
    assert r["st_hand"][0] == 0
    q3, q4 = np.degrees(r["hand"]["qp"][0, 2:])
    print(f"\n  sheet check: q3 {q3:.6f} deg (78.2737), q4 {q4:.6f} deg (-144.8472)")
    assert abs(q3 - 78.2737) <= 1e-4 and abs(q4 - (-144.8472)) <= 1e-4


def test_reference_points(driver):
    """Independent of the generated code: the multibody reference points of tests/data/."""
    r = np.genfromtxt(DATA / "rpdr_points.csv", delimiter=",", names=True)
    q = np.column_stack([r["q1"], r["q2"]])
    res = _evaluate(driver, q, np.column_stack([r["qd1"], r["qd2"]]))
    h = res["hand"]
    assert np.all(res["st_hand"] == 0)

    def rel(a, b):
        return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))
    errors = {
        "q3,q4": float(np.max(np.abs(nr.wrap_angle(h["qp"][:, 2:] - np.column_stack([r["q3"], r["q4"]]))))),
        "D": rel(h["D"], np.column_stack([r["D11"], r["D12"], r["D21"], r["D22"]])),
        "Cqd": rel(h["Cqd"], np.column_stack([r["Cqd1"], r["Cqd2"]])),
        "g": rel(h["g"], np.column_stack([r["g1"], r["g2"]])),
    }
    print(f"\n  reference points ({len(q)}):", ", ".join(f"{k} {v:.3e}" for k, v in errors.items()))
    # The sheet promises ~1e-10 between its reference and an exact model (Newton-polished σ there,
    # |C q̇| up to 11 N m near a singularity); 1e-9 as in test_reference.py.
    assert max(errors.values()) <= 1e-9, errors


def test_box_D_agrees_with_generated(driver):
    """2000 random points of box D (q1 ∈ [−30°, 30°], q2 ∈ [120°, 180°], |q̇| ≤ 5 rad/s): all OK, all agree."""
    rng = np.random.default_rng(11)
    n = 2000
    q = np.radians(np.column_stack([rng.uniform(-30, 30, n), rng.uniform(120, 180, n)]))
    qd = rng.uniform(-5.0, 5.0, (n, 2))
    res = _evaluate(driver, q, qd)
    assert np.all(res["st_gen"] == 0) and np.all(res["st_hand"] == 0)
    _check("box D", *_errors(res, qd))


def test_wide_range_agrees_with_generated(driver):
    """2000 random points (q1 ∈ [−180°, 180°], q2 ∈ [0°, 360°]) plus 400 aimed at the singular sets.

    The statuses must agree (0 / 2 / 3); a disagreement is accepted only within 1e-9 relative
    of the det threshold or of the closure boundary. Where both are OK every output must agree.
    Where a status is non-zero the hand model's outputs must be zero, as the generated ones are.
    """
    rng = np.random.default_rng(12)
    n = 2000
    q = np.vstack([np.radians(np.column_stack([rng.uniform(-180, 180, n), rng.uniform(0, 360, n)])),
                   _type2_points(rng, 200), _boundary_points(rng, 20, 10)])
    qd = rng.uniform(-5.0, 5.0, (len(q), 2))
    res = _evaluate(driver, q, qd)
    sg, sh = res["st_gen"], res["st_hand"]

    counts = {s: (int(np.sum(sg == s)), int(np.sum(sh == s))) for s in (0, 2, 3)}
    differ = np.nonzero(sg != sh)[0]
    tol = 1e-4
    near = (np.abs(res["det"] - tol) <= BOUNDARY_REL * tol) | (np.abs(_margin(q)) <= BOUNDARY_REL)
    print(f"\n  wide range: statuses (generated, hand) {counts}, {len(differ)} disagree"
          f" ({int(np.sum(near[differ]))} of them at a boundary)")
    assert set(np.unique(sg)) == {0, 2, 3}, "the aimed points should exercise every status"
    assert np.all(np.isin(sh, (0, 2, 3)))
    assert np.all(near[differ]), f"status disagreements away from the boundaries at rows {differ[~near[differ]]}"

    bad = sh != 0
    for k, v in res["hand"].items():
        assert np.all(v[bad] == 0.0), f"hand {k} not zeroed on a non-zero status"

    _check("wide range", *_errors(res, qd))
