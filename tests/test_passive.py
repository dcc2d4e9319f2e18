"""test_passive.py - issue 23 item 3: the joints' springs and dampers (stiffness, springref, damping and MuJoCo's
polynomial terms) as the passive term of D q̈ + C q̇ + g = passive + u, against independent routes.

- planar (the closed-form σ with link angles, with a prismatic joint, and the Newton path): `ccgen eval`'s
  passive1..n against tests/numeric_generic.py, which adds −k(q'−q_s) − d q̇' itself and projects it by its
  own numeric ρ;
- MJCF: an imported four-bar with springs against MuJoCo on the same file, Nᵀ qfrc_passive (mjcf_reference);
- spatial (the Delta's closed form, the 3-RPS's Newton path): against ρ by central differences of the C's own σ,
  and Q' written out here from the file's numbers;
- the plant: a free run conserves T + V + the springs' energy, less what the dampers dissipate.
A mechanism with no spring or damper has zeros in the passive columns and no passive code at all.
"""
from __future__ import annotations

import csv
import dataclasses
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.integrate import cumulative_simpson

import codegen as cg
import numeric_generic as ng
from codegen import cli
from codegen.spec import mechanism as mechanism_mod
from helpers import binding_of, frictionless_plant, write_toml
from mjcf_reference import MujocoReduced

DATA = Path(__file__).parent / "data"
BUILTIN = mechanism_mod.BUILTIN_DIR
SPRING_XML = DATA / "mjcf_fourbar_spring.xml"
# Both sides evaluate ρᵀQ' in double precision; ccgen's q' is σ's (exact to rounding in closed form, to the Newton
# tolerance 1e-12 m on rrr3's path), numeric_generic's is polished to 1e-14 m. Measured: 6e-16 (four-bar),
# 2e-16 (slider-crank), 4e-11 (rrr3: σ's tolerance through ρ). 1e-9 (the issue's bound) still catches a wrong
# sign, springref or coordinate (>= 1e-3 relative).
RTOL = 1e-9

# the springs of each planar case: {joint: keys}, the dependent joints included
PLANAR = {
    "fourbar": {"crank_angle": {"stiffness": 0.8, "springref": 0.5, "damping": 0.05},
                "coupler_angle": {"stiffness": 1.5, "springref": -0.7, "stiffnesspoly": [0.4, 0.2],
                                  "dampingpoly": [0.01, 0.003]},
                "rocker_angle": {"damping": 0.03, "stiffness": 0.2, "springref": 2.0}},
    "slidercrank": None,       # filled from the file: every joint gets a spring (a slide's in N/m)
    "rrr3": None,
}


def _with_springs(name: str, springs: dict | None, tmp: Path, seed: int = 3) -> Path:
    """The built-in `name` as `<name>_spring.toml` in tmp, with `springs` (or random ones on every joint)."""
    data = tomllib.loads((BUILTIN / f"{name}.toml").read_text())
    data["name"] = f"{name}_spring"
    rng = np.random.default_rng(seed)
    for j in data["joint"]:
        keys = springs.get(j["name"], {}) if springs is not None else {
            "stiffness": float(rng.uniform(0.1, 2.0)), "springref": float(rng.uniform(-1.0, 1.0)),
            "damping": float(rng.uniform(0.0, 0.1))}
        j.update(keys)
    return write_toml(data, tmp / f"{name}_spring.toml")


def _eval(path: Path, q: np.ndarray, qd: np.ndarray, tmp: Path) -> dict[str, np.ndarray]:
    """`ccgen eval` of the points: its columns by name."""
    n = q.shape[1]
    inp, out = tmp / f"{path.stem}_in.csv", tmp / f"{path.stem}_out.csv"
    with inp.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)])
        w.writerows(np.hstack([q, qd]).tolist())
    assert cli.main(["eval", str(path), "--input", str(inp), "--output", str(out)]) == 0
    with out.open() as f:
        rows = list(csv.reader(f))
    return {c: np.array([float(r[k]) for r in rows[1:]]) for k, c in enumerate(rows[0])}


def _points(mech, model, n_points: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Points where σ assembles: the built-in's neighbourhood of its reference, velocities random."""
    rng = np.random.default_rng(seed)
    n = len(mech.independent)
    if mech.assembly.reference is not None:
        ref = np.array([mech.assembly.reference[mech.coordinates.index(c)] for c in mech.independent])
    else:
        ref = np.zeros(n)
    qs = []
    while len(qs) < n_points:
        q = ref + rng.uniform(-0.3, 0.3, (4 * n_points, n)) if mech.assembly.reference is not None \
            else rng.uniform(-np.pi, np.pi, (4 * n_points, n))
        if mech.name.startswith("slidercrank"):
            q = rng.uniform(-np.pi, np.pi, (4 * n_points, n))
        ok = model.eval(q, np.zeros_like(q))["status"] == 0
        qs += list(q[ok])
    q = np.array(qs[:n_points])
    return q, rng.uniform(-3.0, 3.0, q.shape)


@pytest.mark.parametrize("name", list(PLANAR))
def test_planar_passive_matches_numeric_generic(tmp_path, name):
    path = _with_springs(name, PLANAR[name], tmp_path)
    mech = cg.load_mechanism(path)
    model = cg.build(mech, workdir=tmp_path)
    q, qd = _points(mech, model, 60, seed=23)
    cols = _eval(path, q, qd, tmp_path)
    n = q.shape[1]
    assert np.all(cols["status"] == 0)
    got = np.column_stack([cols[f"passive{i + 1}"] for i in range(n)])
    qp_c = model.eval(q, qd)["qp"]
    ref = []
    for k in range(len(q)):
        qp = ng.sigma(mech, q[k], qp_c[k])             # polished by numpy's own closure
        assert np.max(np.abs(ng.wrap(qp - qp_c[k])) if hasattr(ng, "wrap") else np.abs(
            np.angle(np.exp(1j * (qp - qp_c[k]))))) < 1e-9
        ref.append(ng.reduced_passive(mech, qd[k], qp))
    ref = np.array(ref)
    scale = float(np.max(np.abs(ref)))
    assert scale > 0.1
    err = float(np.max(np.abs(got - ref)))
    print(f"\n  {name}: passive vs numeric_generic, worst {err / scale:.2e} of max |passive| {scale:.3g}", end="")
    assert err <= RTOL * scale
    # the C's batch and the API give the same numbers as eval's columns (eval prints repr: exact)
    api, st = model.passive(q, qd)
    assert np.all(st == 0) and np.array_equal(api, got)


def test_without_springs_the_columns_are_zero_and_no_code_is_generated(tmp_path):
    mech = cg.load_mechanism("fourbar")
    model = cg.build(mech, workdir=tmp_path)
    q = np.array([[0.3], [1.2], [-2.0]])
    qd = np.array([[0.7], [-0.4], [2.0]])
    cols = _eval(BUILTIN / "fourbar.toml", q, qd, tmp_path)
    assert np.all(cols["status"] == 0)
    assert np.all(cols["passive1"] == 0.0)
    assert list(cols)[-2:] == ["passive1", "status"]           # after the g columns
    assert "passive" not in model.library.binding.BATCHES
    generated = Path(__file__).parent.parent / "generated" / "fourbar"
    for f in generated.iterdir():
        assert "passive_batch" not in f.read_text() and "_k_passive" not in f.read_text(), f


def test_springs_enter_the_digest_only_when_given(tmp_path):
    """A file without spring keys has the digest it always had; springs change it; a zero springref alone is none."""
    plain = cg.load_mechanism("fourbar")
    sprung = cg.load_mechanism(_with_springs("fourbar", PLANAR["fourbar"], tmp_path))
    assert not plain.springs and len(sprung.springs) == 3
    assert "springs" not in repr(plain) and "Spring" not in repr(sprung)     # not in the repr: digest() adds them
    zero = tomllib.loads((BUILTIN / "fourbar.toml").read_text())
    for j in zero["joint"]:
        j.update(stiffness=0.0, damping=0.0, springref=0.0)
    zero_mech = mechanism_mod.load(str(write_toml(zero, tmp_path / "fourbar.toml")))
    assert not zero_mech.springs
    assert mechanism_mod.digest(zero_mech) == mechanism_mod.digest(plain)
    assert mechanism_mod.digest(sprung) != mechanism_mod.digest(dataclasses.replace(sprung, springs=()))


@pytest.mark.parametrize("bad, needle", [
    ({"stiffness": -1.0}, "expected a non-negative number"),
    ({"damping": float("nan")}, "expected a finite number"),
    ({"springref": "up"}, "expected a number"),
    ({"stiffness": [1.0, 2.0]}, "expected a number or a list of 1 numbers"),
    ({"stiffnesspoly": [1.0]}, "expected a list of 2 numbers"),
])
def test_bad_spring_keys_are_refused(tmp_path, bad, needle):
    path = _with_springs("fourbar", {"rocker_angle": bad}, tmp_path)
    with pytest.raises(cg.SpecError, match=needle) as exc:
        cg.load_mechanism(path)
    assert "joint[2]" in str(exc.value) and path.name in str(exc.value)


def test_universal_joint_springs_per_coordinate(tmp_path):
    """A universal joint's keys: one number for both coordinates, or a list of two; no polynomial terms."""
    data = tomllib.loads((BUILTIN / "delta.toml").read_text())
    b1 = next(j for j in data["joint"] if j["name"] == "b1")
    b1.update(stiffness=0.5, springref=[0.1, -0.2])
    mech = cg.load_mechanism(write_toml(data, tmp_path / "d.toml"))
    assert {s.coordinate: (s.stiffness, s.springref) for s in mech.springs} == {"b1_1": (0.5, 0.1),
                                                                                "b1_2": (0.5, -0.2)}
    b1.update(stiffnesspoly=[0.1, 0.2])
    with pytest.raises(cg.SpecError, match="a polynomial spring or damper is for a joint of one coordinate"):
        cg.load_mechanism(write_toml(data, tmp_path / "d.toml"))
    del b1["stiffnesspoly"]
    b1.update(damping=[0.1, 0.2, 0.3])
    with pytest.raises(cg.SpecError, match=r"d.toml: joint\[1\]\.damping: expected a number or a list of 2 numbers"):
        cg.load_mechanism(write_toml(data, tmp_path / "d.toml"))


# ---- MJCF: MuJoCo's own qfrc_passive ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("passive_mjcf")
    out = tmp / "fs.toml"
    assert cli.main(["import", str(SPRING_XML), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    return out, mech, cg.build(mech, workdir=tmp), tmp


def test_import_reads_mujocos_compiled_springs(imported):
    _, mech, _, _ = imported
    m = mujoco.MjModel.from_xml_path(str(SPRING_XML))
    springs = {s.coordinate: s for s in mech.springs}
    for j in range(m.njnt):
        s = springs[m.joint(j).name]
        assert s.stiffness == m.jnt_stiffness[j] and s.damping == m.dof_damping[j]
        assert s.springref == m.qpos_spring[j]                   # qpos_spring, in rad
        assert s.stiffnesspoly == tuple(m.jnt_stiffnesspoly[j]) and s.dampingpoly == tuple(m.dof_dampingpoly[j])
    crank = springs["crank_angle"]
    assert crank.springref == pytest.approx(np.radians(30), rel=1e-15)    # springref, not ref (10 degrees)
    assert m.qpos0[0] == pytest.approx(np.radians(10), rel=1e-15)
    rocker = springs["rocker_angle"]          # springdamper: MuJoCo's compiled stiffness and damping
    assert rocker.stiffness > 0 and rocker.damping > 0


def test_imported_passive_matches_mujoco(imported):
    path, mech, model, tmp = imported
    ref = MujocoReduced(SPRING_XML)
    rng = np.random.default_rng(31)
    q = rng.uniform(-np.pi, np.pi, (20, 1))       # a crank-rocker: the crank turns fully
    qd = rng.uniform(-3.0, 3.0, (20, 1))
    cols = _eval(path, q, qd, tmp)
    assert np.all(cols["status"] == 0)
    qp = model.eval(q, qd)["qp"]
    want = np.array([ref.passive(qp[k], qd[k]) for k in range(len(q))])
    for k in range(len(q)):
        assert ref.residual(qp[k]) < 1e-11       # ccgen's q' closes MuJoCo's loop: the coordinates are qpos
    got = cols["passive1"][:, None]
    scale = float(np.max(np.abs(want)))
    err = float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-3 * scale)))
    print(f"\n  mjcf four-bar: passive vs MuJoCo N^T qfrc_passive, worst relative {err:.2e}", end="")
    # one model in double precision on both sides: measured ~1e-14; the bound is 1e-9 relative
    assert err <= 1e-9


def test_published_cassie_foot_passive_matches_mujoco(tmp_path):
    """Menagerie's Cassie foot four-bar (a cut of the published file, its joints' damping as published)."""
    xml = DATA / "menagerie" / "agility_cassie" / "left_foot.xml"
    out = tmp_path / "foot.toml"
    assert cli.main(["import", str(xml), "--keyframe", "home", "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    m = mujoco.MjModel.from_xml_path(str(xml))
    assert {s.coordinate: s.damping for s in mech.springs} == {
        "left_foot_crank": m.joint("left-foot-crank").damping[0], "left_foot": m.joint("left-foot").damping[0]}
    model = cg.build(mech, workdir=tmp_path)
    ref = MujocoReduced(xml)
    rng = np.random.default_rng(37)
    q0 = mech.assembly.reference[mech.coordinates.index(mech.independent[0])]
    q = q0 + rng.uniform(-0.2, 0.2, (20, 1))      # about the reference, on its branch
    qd = rng.uniform(-3.0, 3.0, (20, 1))
    got, st = model.passive(q, qd)
    assert np.all(st == 0), st
    qp = model.eval(q, qd)["qp"]
    want = np.array([ref.passive(qp[k], qd[k]) for k in range(len(q))])
    assert max(ref.residual(x) for x in qp) < 1e-11
    err = float(np.max(np.abs(got - want) / np.abs(want)))
    print(f"\n  Cassie foot: passive vs MuJoCo N^T qfrc_passive, worst relative {err:.2e}", end="")
    assert err <= 1e-9       # the bound (one model in double precision on both sides)


def test_export_writes_the_springs_back(imported, tmp_path):
    _, mech, _, _ = imported
    xml = tmp_path / "back.xml"
    cg.export_mjcf(mech, xml)
    m, back = mujoco.MjModel.from_xml_path(str(xml)), mujoco.MjModel.from_xml_path(str(SPRING_XML))
    for name in mech.coordinates:
        a, b = m.joint(name), back.joint(name)
        assert a.stiffness[0] == b.stiffness[0] and a.damping[0] == b.damping[0]
        assert m.qpos_spring[a.qposadr[0]] == back.qpos_spring[b.qposadr[0]]
        assert np.array_equal(m.jnt_stiffnesspoly[a.id], back.jnt_stiffnesspoly[b.id])
        assert np.array_equal(m.dof_dampingpoly[a.dofadr[0]], back.dof_dampingpoly[b.dofadr[0]])
    # and imported again, the same springs (the export writes 17 digits)
    out = tmp_path / "again.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    assert cg.load_mechanism(out).springs == mech.springs


# ---- spatial: ρ by central differences of the C's σ -------------------------------------------------------

SPATIAL = {
    "delta": ("codegen/mechanisms/delta.toml",
              {"theta1": {"stiffness": 2.0, "springref": 0.3, "damping": 0.05},
               "b1": {"stiffness": [0.5, 0.9], "springref": [0.1, -0.2], "damping": [0.01, 0.02]},
               "b3": {"damping": 0.04, "stiffness": 0.7}}),
    "rps3": ("tests/data/rps3.toml", None),
}
# rad or m: the five-point central difference of σ. Its truncation, ~h⁴|σ⁽⁵⁾|/30, was measured at 5e-6 of the
# largest entry with h = 1e-3 on the 3-RPS (near-singular points make σ⁽⁵⁾ large) and falls as h⁴: 5e-10 at 1e-4;
# the Newton σ's tolerance (1e-13 m there) adds ~1e-13/h = 1e-9.
FD_H = 1e-4


def _q_prime(mech, qp, qdp):
    """Q' from the mechanism's numbers, written out here: −x(k + s1 x + s2 x²) − v(d + d1|v| + d2 v²)."""
    out = np.zeros(len(qp))
    for s in mech.springs:
        i = mech.coordinates.index(s.coordinate)
        x, v = qp[i] - s.springref, qdp[i]
        out[i] = (-x * (s.stiffness + s.stiffnesspoly[0] * x + s.stiffnesspoly[1] * x * x)
                  - v * (s.damping + s.dampingpoly[0] * abs(v) + s.dampingpoly[1] * v * v))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SPATIAL))
def test_spatial_passive_matches_finite_differences(tmp_path, name):
    rel, springs = SPATIAL[name]
    data = tomllib.loads((Path(__file__).parent.parent / rel).read_text())
    data["name"] = f"{name}_spring"
    rng = np.random.default_rng(5)
    for j in data["joint"]:
        if springs is not None:
            j.update(springs.get(j["name"], {}))
        else:
            j.update(stiffness=float(rng.uniform(0.1, 2.0)), springref=float(rng.uniform(-0.5, 0.5)),
                     damping=float(rng.uniform(0.0, 0.1)))
    path = write_toml(data, tmp_path / f"{name}_spring.toml")
    mech = cg.load_mechanism(path)
    model = cg.build(mech, workdir=tmp_path)
    n = len(mech.independent)
    ref = np.array([mech.assembly.reference[mech.coordinates.index(c)] for c in mech.independent]) \
        if mech.assembly.reference is not None else np.zeros(n)
    qs, rhos = [], []
    for q0 in ref + rng.uniform(-0.1, 0.1, (200, n)):
        qp, s0 = model.sigma(q0[None])
        if s0[0] != 0:                   # where a cold σ assembles
            continue
        # σ at the stencil's points, warm-started from q' at q (the Newton path's continuation; the closed form
        # ignores the guess); a point whose stencil leaves the workspace is skipped
        steps = np.concatenate([np.outer([2, 1, -1, -2], e) for e in FD_H * np.eye(n)])
        stencil, _, st_fd = model.library.sigma_from(q0 + steps, np.tile(qp[0], (len(steps), 1)))
        if np.any(st_fd != 0):
            continue
        s4 = stencil.reshape(n, 4, -1)
        rhos.append(((-s4[:, 0] + 8 * s4[:, 1] - 8 * s4[:, 2] + s4[:, 3]) / (12 * FD_H)).T)
        qs.append((q0, qp[0]))
        if len(qs) == 20:
            break
    assert len(qs) == 20
    q = np.array([x for x, _ in qs])
    qd = rng.uniform(-2.0, 2.0, q.shape)
    got, st = model.passive(q, qd)
    assert np.all(st == 0), st
    want = [rho.T @ _q_prime(mech, qp, rho @ qd[k]) for k, ((_, qp), rho) in enumerate(zip(qs, rhos))]
    want = np.array(want)
    scale = float(np.max(np.abs(want)))
    err = float(np.max(np.abs(got - want)))
    print(f"\n  {name}: passive vs central differences of sigma, worst {err / scale:.2e} of {scale:.3g}", end="")
    assert scale > 0.01
    # FD_H's truncation and the Newton σ's tolerance through the stencil (measured 4e-13 Delta, 5e-10 3-RPS),
    # with a margin; a wrong sign, springref or coordinate is >= 1e-2
    assert err <= 1e-7 * scale


# ---- the plant -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("damped", [False, True])
def test_free_run_energy_balance(tmp_path, damped):
    """u = 0, no friction: T + V + V_spring stays constant, less the dampers' work ∫ Σ d q̇'² dt."""
    springs = {"crank_angle": {"stiffness": 0.08, "springref": 0.5},
               "coupler_angle": {"stiffness": 0.15, "springref": -0.7, "stiffnesspoly": [0.04, 0.02]},
               "rocker_angle": {"stiffness": 0.02, "springref": 2.0}}
    if damped:
        springs["crank_angle"]["damping"] = 0.002
        springs["rocker_angle"]["damping"] = 0.001
    mech = cg.load_mechanism(_with_springs("fourbar", springs, tmp_path))
    model = cg.build(mech, workdir=tmp_path)
    lib = model.library
    binding = binding_of(lib)
    cfg = frictionless_plant(binding)
    cfg.period_s, cfg.step_s = 1e-3, 1e-4
    plant = lib.plant(cfg, [0.3], [4.0])
    qs, qds = [plant.q], [plant.qdot]
    for _ in range(1000):          # 1 s, RK4 at 1e-4 s
        assert plant.step([0.0]) == 0
        qs.append(plant.q), qds.append(plant.qdot)
    q, qd = np.array(qs), np.array(qds)
    m = lib.model(q, qd)
    V, st = lib.potential(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    assert np.ptp(q) > 0.5                       # it moved (rad)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)
    Vs = np.array([ng.spring_energy(mech, x) for x in m["qp"]])
    power = []
    for k in range(len(q)):            # the dampers' dissipation, Σ d q̇'², q̇' by numeric_generic's ρ
        qdp = ng.rho(mech, m["qp"][k]) @ qd[k]
        power.append(sum(s.damping * qdp[mech.coordinates.index(s.coordinate)] ** 2 for s in mech.springs))
    work = cumulative_simpson(np.array(power), dx=1e-3, initial=0.0)
    E = T + V + Vs + work
    drift = float(np.abs(E - E[0]).max() / T.max())
    print(f"\n  free run ({'damped' if damped else 'undamped'}): energy balance drift {drift:.2e} of max T", end="")
    if damped:
        assert work[-1] > 1e-3 * T.max()        # the dampers took a visible share
    # RK4 at h = 1e-4 s: ~1e-12 relative; Simpson's rule on the 1 ms samples of the dissipated power: ~1e-9
    # (h⁴ |P''''| over 1 s); 1e-7 keeps a margin and still catches a missing or doubled term (>= 1e-3)
    assert drift <= 1e-7


@pytest.mark.slow
def test_free_run_energy_newton_path(tmp_path):
    """The same on rrr3, whose plant warm-starts a Newton σ at every RK4 stage (springs on all seven joints)."""
    rng = np.random.default_rng(1)
    springs = {j: {"stiffness": float(rng.uniform(0.002, 0.01)), "springref": float(rng.uniform(-0.2, 0.2))}
               for j in ("q1", "q2", "q3", "distal1_angle", "platform_angle", "distal2_angle", "distal3_angle")}
    mech = cg.load_mechanism(_with_springs("rrr3", springs, tmp_path))
    assert len(mech.springs) == len(mech.coordinates), "every joint has its spring"
    lib = cg.build(mech, workdir=tmp_path).library
    q0 = [mech.assembly.reference[mech.coordinates.index(c)] for c in mech.independent]
    plant = lib.plant(frictionless_plant(binding_of(lib)), q0, [0.5, -0.3, 0.2])
    qs, qds = [plant.q], [plant.qdot]
    for _ in range(200):            # 0.2 s: the springs and gravity take it towards a singularity later
        assert plant.step([0.0] * 3) == 0
        qs.append(plant.q), qds.append(plant.qdot)
    q, qd = np.array(qs), np.array(qds)
    m = lib.model(q, qd)
    V, st = lib.potential(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)
    E = T + V + np.array([ng.spring_energy(mech, x) for x in m["qp"]])
    drift = float(np.abs(E - E[0]).max() / T.max())
    print(f"\n  rrr3 free run: energy balance drift {drift:.2e} of max T", end="")
    assert drift <= 1e-8          # RK4 at 1e-4 s (measured 2e-11); a missing spring term is ~1e-1


def test_certify_refuses_a_sprung_mechanism(tmp_path):
    """Theorem 2.1 (PD with gravity compensation) is for a mechanism without springs: refused, naming the file."""
    mech_path = _with_springs("fourbar", {"crank_angle": {"damping": 0.01}}, tmp_path)
    exp = tmp_path / "exp.toml"
    exp.write_text(f'mechanism = "{mech_path.name}"\n[initial]\nq = [0.3]\n[controller]\nlaw = "pd_simple_gravity"\n'
                   'goal = [1.0]\nkp = [2.0]\nkv = [0.1]\nrate_hz = 1000.0\nvelocity = "exact"\n[plant]\n'
                   'step_s = 1e-4\n[run]\nduration_s = 0.1\n')
    with pytest.raises(cg.SpecError, match="fourbar_spring.toml: joint springs or dampers: Theorem 2.1"):
        cg.certify(cg.load_experiment(exp), (-30.0, 30.0))
