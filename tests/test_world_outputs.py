"""test_world_outputs.py - a file's `outputs`: world poses of links and points, against hand geometry and numeric_generic.

The mechanisms are tests/data/mylinkout.toml (a four-bar whose crank is too long to turn
all the way round: a closed-form σ with a no-assembly region) and tests/data/rrr3out.toml
(the 3-RRR: a Newton σ). Expected positions come from hand geometry (the four-bar: crank
tip (L cos q, L sin q), the rocker tip by circle intersection) or from the independent
numpy model tests/numeric_generic.py, never from ccgen's derivation.
"""
from __future__ import annotations

import copy
import csv

import numpy as np
import pytest

import numeric_generic as ng
from helpers import DATA, ROOT, ccgen, toml_of

L1, L2, L3, GROUND = 0.32, 0.4, 0.35, 0.45     # mylinkout: crank, coupler, rocker, rocker pivot (m)
P2 = np.array([0.2, 0.05])                      # coupler.p2 in the coupler frame, m


@pytest.fixture(scope="module")
def four(tmp_path_factory):
    import codegen as cg
    return cg.build(cg.load_mechanism(DATA / "mylinkout.toml"), workdir=tmp_path_factory.mktemp("mylinkout"))


@pytest.fixture(scope="module")
def rrr(tmp_path_factory):
    import codegen as cg
    return cg.build(cg.load_mechanism(DATA / "rrr3out.toml"), workdir=tmp_path_factory.mktemp("rrr3out"))


def _cols(model, out, stem, *suffixes):
    idx = [model.output_columns.index(f"{stem}_{s}") for s in suffixes]
    return out[:, idx]


def _rotation(model, out, stem):
    return _cols(model, out, stem, *[f"R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)]).reshape(-1, 3, 3)


def _rot3(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_columns_in_file_order(four):
    expected = ["crank_x", "crank_y"] + [f"crank_R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)] \
        + ["crank_tip_x", "crank_tip_y", "coupler_x", "coupler_y"] \
        + [f"coupler_R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)] \
        + ["coupler_p2_x", "coupler_p2_y", "rocker_tip_x", "rocker_tip_y", "rocker_com_x", "rocker_com_y"]
    assert list(four.output_columns) == expected
    assert list(four.library.binding.OUTPUT_COLUMNS) == expected
    assert four.library.binding.N_OUTPUTS == len(expected)


def test_header_declares_outputs(four):
    gen = four.library.path.parent.parent / "generated" / "mylinkout" / "mylinkout.h"
    text = gen.read_text()
    assert "#define MYLINKOUT_N_OUTPUTS 30" in text
    assert f'#define MYLINKOUT_OUTPUT_COLUMNS "{",".join(four.output_columns)}"' in text
    assert "int mylinkout_outputs(const double q[1], double out[30]);" in text
    assert "int mylinkout_outputs_batch(long n, const double *q, double *out, int *status);" in text


def _hand_fourbar(q):
    """Crank tip A, and rocker tip B or None where the loop cannot close.

    B is the circle intersection to the left of the line from A to the rocker pivot P: the
    branch of the file's det_sign = -1 (the rocker tip up at small crank angles, checked below).
    """
    a = np.array([L1 * np.cos(q), L1 * np.sin(q)])
    p = np.array([GROUND, 0.0])
    d = np.linalg.norm(p - a)
    if not abs(L2 - L3) < d < L2 + L3:
        return a, None
    # B = A + x e + ±h e⊥ along e = (P − A)/d, with x from the law of cosines
    x = (L2**2 - L3**2 + d**2) / (2 * d)
    h = np.sqrt(L2**2 - x**2)
    e = (p - a) / d
    perp = np.array([-e[1], e[0]])
    return a, a + x * e + h * perp


def test_hand_branch_is_rocker_up():
    for q in (-0.5, 0.0, 0.3, 1.0):
        assert _hand_fourbar(q)[1][1] > 0.1


def test_fourbar_against_hand_geometry(four):
    q = np.linspace(-np.pi, np.pi, 721)[:, None]
    out, st = four.outputs(q)
    qp, st_sigma = four.sigma(q)
    assert np.array_equal(st, st_sigma)          # outputs are refused exactly where σ is
    checked = 0
    for k in range(len(q)):
        a, b = _hand_fourbar(q[k, 0])
        d = np.linalg.norm(np.array([GROUND, 0.0]) - a)
        # a crank angle with the loop well open or well closed (5 mm from the reach limit 0.75 m)
        if d > L2 + L3 + 5e-3:
            assert st[k] == 2, f"q={q[k, 0]}: the loop cannot close (|A - P| = {d:.4f} m) but status {st[k]}"
        if st[k] != 0:
            assert np.all(out[k] == 0.0)
            continue
        assert d <= L2 + L3
        row = out[k:k + 1]
        # positions: the crank's own frame is at the base pivot; its tip and the coupler's origin at A.
        # 1e-12 m: a few roundings of 0.3 m quantities (the crank's frame takes no σ at all)
        assert np.max(np.abs(_cols(four, row, "crank", "x", "y"))) == 0.0
        assert np.max(np.abs(_cols(four, row, "crank_tip", "x", "y")[0] - a)) <= 1e-12
        assert np.max(np.abs(_cols(four, row, "coupler", "x", "y")[0] - a)) <= 1e-12
        assert np.max(np.abs(_rotation(four, row, "crank")[0] - _rot3(q[k, 0]))) <= 1e-15
        if d > L2 + L3 - 5e-3:
            continue
        # B from the other branch formula: rounding amplified by the intersection's conditioning, which
        # is below ~30 once |A - P| is 5 mm from the reach limit; 1e-10 m covers it with room
        theta_c = np.arctan2(b[1] - a[1], b[0] - a[0])
        assert np.max(np.abs(_cols(four, row, "rocker_tip", "x", "y")[0] - b)) <= 1e-10
        assert np.max(np.abs(_cols(four, row, "rocker_com", "x", "y")[0]
                             - (np.array([GROUND, 0.0]) + (b - np.array([GROUND, 0.0])) / 2))) <= 1e-10
        assert np.max(np.abs(_rotation(four, row, "coupler")[0] - _rot3(theta_c))) <= 1e-9   # rad: 1e-10 m / 0.4 m
        p2 = a + np.array([[np.cos(theta_c), -np.sin(theta_c)], [np.sin(theta_c), np.cos(theta_c)]]) @ P2
        assert np.max(np.abs(_cols(four, row, "coupler_p2", "x", "y")[0] - p2)) <= 1e-10
        checked += 1
    assert checked > 300, f"only {checked} of {len(q)} crank angles were compared"
    assert np.count_nonzero(st == 2) > 50      # the crank's dead zone around 180 deg was sampled


def test_rotations_orthonormal(four, rrr):
    rng = np.random.default_rng(13)
    for model, links in ((four, ("crank", "coupler")), (rrr, ("platform",))):
        ref = np.array(model.mechanism.assembly.reference) if model.mechanism.assembly.reference else None
        base = ref[[model.mechanism.coordinates.index(c) for c in model.mechanism.independent]] if ref is not None \
            else np.zeros(model.n)
        q = base + rng.uniform(-0.4, 0.4, size=(300, model.n))
        out, st = model.outputs(q)
        ok = st == 0
        assert np.count_nonzero(ok) > 100
        for link in links:
            R = _rotation(model, out[ok], link)
            # R^T R = I and det R = 1 to rounding (1e-15: products of unit-norm cos/sin pairs)
            assert np.max(np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3))) <= 1e-14
            assert np.max(np.abs(np.linalg.det(R) - 1.0)) <= 1e-14
            assert np.all(R[:, 2, 2] == 1.0) and np.all(R[:, [0, 1, 2, 2], [2, 2, 0, 1]] == 0.0)


def test_newton_mechanism_against_numeric_model(rrr):
    mech = rrr.mechanism
    rng = np.random.default_rng(7)
    ref = np.array(mech.assembly.reference)
    ia = [mech.coordinates.index(c) for c in mech.independent]
    q = ref[ia] + rng.uniform(-0.5, 0.5, size=(200, 3))
    out, st = rrr.outputs(q)
    qp, st_sigma = rrr.sigma(q)
    assert np.array_equal(st, st_sigma)
    assert np.all(out[st != 0] == 0.0)
    ok = np.flatnonzero(st == 0)
    assert len(ok) > 50
    worst_kernel = worst_sigma = 0.0
    for k in ok:
        row = out[k:k + 1]
        # (1) the pose at the C's own q': the kernel against numeric_generic's forward kinematics
        # (2) the pose at numeric_generic's σ (scipy + Newton from the C's q'): σ and kernel together
        exact = ng.sigma(mech, q[k], qp[k])
        # platform.p2 at the C's q' itself, and at the numeric σ as the loop's other side, distal2's tip
        other = {"kernel": ("platform", "p2"), "sigma": ("distal2", "tip")}
        for at, tol, name in ((qp[k], 1e-13, "kernel"), (exact, 1e-10, "sigma")):
            fr = ng.frames(mech, at)
            origin, theta = fr["platform"]
            err = max(np.max(np.abs(_cols(rrr, row, "platform", "x", "y")[0] - origin)),
                      np.max(np.abs(_rotation(rrr, row, "platform")[0] - _rot3(theta))),
                      np.max(np.abs(_cols(rrr, row, "platform_com", "x", "y")[0]
                                    - ng.point_position(mech, at, "platform", "com"))),
                      np.max(np.abs(_cols(rrr, row, "platform_p2", "x", "y")[0]
                                    - ng.point_position(mech, at, *other[name]))),
                      np.max(np.abs(_cols(rrr, row, "distal3_tip", "x", "y")[0]
                                    - ng.point_position(mech, at, "distal3", "tip"))))
            # 1e-13 m: rounding of sums of 0.2 m links; 1e-10 m: the C's Newton stops at max|phi| <= 1e-12 m,
            # and the pose error is that times cond psi, below 1e2 at these points
            assert err <= tol, f"{name}: q={q[k]}: {err:.3g} m"
            if name == "kernel":
                worst_kernel = max(worst_kernel, err)
            else:
                worst_sigma = max(worst_sigma, err)
    print(f"\n  rrr3out outputs: worst {worst_kernel:.2e} m at the C's q', {worst_sigma:.2e} m at the numeric σ")


def test_bad_inputs_give_status_and_zeros(four):
    q = np.array([[np.nan], [np.inf], [1e7], [0.3]])
    out, st = four.outputs(q)
    assert list(st) == [1, 1, 1, 0]
    assert np.all(out[:3] == 0.0) and np.all(np.isfinite(out))


def test_mechanism_without_outputs_refuses(tmp_path):
    import codegen as cg
    model = cg.build(cg.load_mechanism(DATA / "mylink.toml"), workdir=tmp_path)
    assert model.output_columns == ()
    with pytest.raises(ValueError, match="has no outputs"):
        model.outputs(np.zeros((1, 1)))
    assert "outputs" not in model.library.binding.BATCHES
    with pytest.raises(AttributeError):          # no entry point in the library
        model.library.lib.mylink_outputs
    header = (tmp_path / "generated" / "mylink" / "mylink.h").read_text()
    assert "N_OUTPUTS" not in header and "_outputs(" not in header


# ---- validation ---------------------------------------------------------------------------

def _parse(outputs):
    from codegen.spec import mechanism
    data = copy.deepcopy(toml_of(DATA / "mylinkout.toml"))
    data["outputs"] = outputs
    return mechanism.parse(data, "x.toml")


@pytest.mark.parametrize("outputs, message", [
    (["nolink"], r"x\.toml: outputs: 'nolink': no link named 'nolink'"),
    (["crank.nopoint"], r"'crank\.nopoint': link 'crank' has no point 'nopoint'"),
    (["crank.tip", "crank.tip"], r"'crank\.tip' is listed twice"),
    (["crank", "crank"], r"'crank' is listed twice"),
    ("crank", r"expected a list"),
    ([1], r"expected a list"),
    (["base"], r"no link named 'base'"),
])
def test_validation(outputs, message):
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError, match=message):
        _parse(outputs)


def test_column_clash_refused():
    """A link a_b and a point a.b would both give a_b_x."""
    from codegen.spec import mechanism
    from codegen.spec.errors import SpecError
    data = copy.deepcopy(toml_of(DATA / "mylinkout.toml"))
    data["link"][2]["name"] = "crank_tip"
    data["joint"][2]["link"] = "crank_tip"
    data["loop"][0]["b"] = "crank_tip"
    data["outputs"] = ["crank.tip", "crank_tip"]
    with pytest.raises(SpecError, match=r"'crank\.tip' and 'crank_tip' would both give the column 'crank_tip_x'"):
        mechanism.parse(data, "x.toml")
    data["outputs"] = ["crank_tip.tip", "crank_tip"]          # crank_tip_tip_x and crank_tip_x: no clash
    assert len(mechanism.parse(data, "x.toml").output_columns) == 13


def test_digest_counts_outputs_only_when_given():
    """A file without outputs keeps the digest it had before they existed (the committed built-ins' manifests)."""
    import json
    from codegen.spec import mechanism
    for name in mechanism.builtin_names():
        manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        assert mechanism.digest(mechanism.load(name)) == manifest["mechanism_digest"]
    base = _parse([])
    with_one = _parse(["crank"])
    assert mechanism.digest(with_one) != mechanism.digest(base)
    assert mechanism.digest(_parse(["crank", "rocker"])) != mechanism.digest(_parse(["rocker", "crank"]))


# ---- the command line ---------------------------------------------------------------------

def test_eval_gains_output_columns(tmp_path):
    (tmp_path / "in.csv").write_text("q1,qd1\n0.3,0.5\n3.1,0.0\nnan,0.0\n0.3,nan\n")
    res = ccgen("eval", DATA / "mylinkout.toml", "--input", "in.csv", "--output", "out.csv", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    with open(tmp_path / "out.csv", newline="") as f:
        rows = list(csv.reader(f))
    import codegen as cg
    cols = list(cg.load_mechanism(DATA / "mylinkout.toml").output_columns)
    base = ["q1", "qd1", "p1", "p2", "D11", "Cqd1", "g1", "passive1", "status"]
    assert rows[0] == base + cols
    body = [dict(zip(rows[0], r)) for r in rows[1:]]
    assert [int(r["status"]) for r in body] == [0, 2, 1, 1]
    a = (L1 * np.cos(0.3), L1 * np.sin(0.3))
    assert abs(float(body[0]["crank_tip_x"]) - a[0]) <= 1e-12 and abs(float(body[0]["crank_tip_y"]) - a[1]) <= 1e-12
    assert float(body[0]["coupler_R33"]) == 1.0
    for r in body[1:]:        # a refused row has zeros in every computed column, the outputs' included
        assert all(float(r[c]) == 0.0 for c in cols + ["D11", "g1", "p1"])
