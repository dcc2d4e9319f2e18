"""test_mjcf_export.py - `ccgen export` (issue 15 §2): every built-in's MJCF, loaded and measured by MuJoCo itself.

Expected values come from the mechanism files (masses, centres of mass, inertias, motor inertias), from
MuJoCo's own constraint residual (efc_pos), and from ccgen's generated model for the reduced dynamics,
which MuJoCo's rigid-body algorithms (mj_fullM, RNE's qfrc_bias, site Jacobians and their time
derivatives) compute independently from the exported file.
"""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

import mujoco  # noqa: E402  (a core dependency: a missing MuJoCo is a broken install, not a skip)

from codegen import api  # noqa: E402
from codegen.mjcf import exporter as mx  # noqa: E402
from codegen.spec.errors import SpecError  # noqa: E402
from helpers import ROOT  # noqa: E402

NAMES = ["rpdr", "fourbar", "slidercrank", "rrr3", "delta", "stewart"]
N_POINTS = 20


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """name -> (mechanism, path of its exported MJCF, the compiled generated model)."""
    d = tmp_path_factory.mktemp("mjcf")
    out = {}
    for name in NAMES:
        mech = api.load_mechanism(name)
        path = d / f"{name}.xml"
        mx.export(mech, path)
        out[name] = (mech, path, api.build(mech))
    return out


def _tensor(m, b: int) -> np.ndarray:
    """Body b's inertia tensor about its centre of mass, in the body frame, from MuJoCo's principal form."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, m.body_iquat[b])
    R = R.reshape(3, 3)
    return R @ np.diag(m.body_inertia[b]) @ R.T


def _expected_inertia(mech, link) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, com, tensor) that the file promises: the link's, with docs/mjcf.md's completions."""
    if mech.dimension == 2:    # diag(I, I, I), every moment at least EPS_INERTIA (the slider's I = 0)
        return link.mass, np.array([*link.com, 0.0]), np.eye(3) * max(link.inertia, mx.EPS_INERTIA)
    if link.mass == 0.0:
        return mx.EPS_MASS, np.array(link.com, float), np.eye(3) * mx.EPS_INERTIA
    t = np.array(link.inertia, float)
    lo = np.linalg.eigvalsh(t).min()
    return link.mass, np.array(link.com, float), t + max(mx.EPS_INERTIA - lo, 0.0) * np.eye(3)


@pytest.mark.parametrize("name", NAMES)
def test_masses_inertias_armature_and_names(exported, name):
    mech, path, _ = exported[name]
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nbody == len(mech.links) + 1 and m.nq == m.nv == len(mech.coordinates)
    assert sorted(m.joint(i).name for i in range(m.njnt)) == sorted(mech.coordinates)
    for link in mech.links:
        b = m.body(link.name).id
        mass, com, tensor = _expected_inertia(mech, link)
        # 1e-15: the file's 17 digits round there; 1e-14 of the tensor: MuJoCo stores it as principal
        # moments and a quaternion (its own eigen-decomposition, normalised to ~1e-15)
        assert abs(m.body_mass[b] - mass) <= 1e-15 * max(mass, 1.0)
        assert np.allclose(m.body_ipos[b], com, rtol=0, atol=1e-15)
        assert np.allclose(_tensor(m, b), tensor, rtol=0, atol=1e-14 * max(np.abs(tensor).max(), 1e-12))
    for j in mech.joints:
        if mech.dimension == 2 or j.kind != "universal":
            assert m.dof_armature[m.joint(j.name).dofadr[0]] == j.motor_inertia
    actuated = [c for j in mech.joints if j.actuated for c in (j.coordinates if mech.dimension == 3 else (j.name,))]
    assert sorted(m.actuator(i).name for i in range(m.nu)) == sorted(actuated)
    for c in actuated:
        a = m.actuator(c)
        assert m.joint(int(a.trnid[0])).name == c and a.gear[0] == 1.0 and a.gainprm[0] == 1.0
        assert not a.biasprm.any()
    g = np.zeros(3)
    g[:len(mech.gravity)] = mech.gravity
    assert np.array_equal(m.opt.gravity, mx.PLANE @ g if mech.dimension == 2 else g)
    assert m.neq == len(mech.loops) and all(m.eq_type == mujoco.mjtEq.mjEQ_CONNECT)
    # the geoms weigh nothing: the compiled masses are the <inertial> ones checked above
    assert m.ngeom > 0 and not m.geom_contype.any()


@pytest.mark.parametrize("name", NAMES)
def test_keyframe_closes_the_loops_and_maps_by_name(exported, name):
    mech, path, model = exported[name]
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(mx.KEYFRAME).id)
    mujoco.mj_forward(m, d)
    # MuJoCo's own loop residual at the keyframe: σ is closed to 1e-13 m and rounding adds ~1e-16
    assert d.nefc == 3 * len(mech.loops) and np.abs(d.efc_pos).max() <= 1e-12
    # the keyframe, read back by name: the file's reference as written, else σ at q = 0; either way the
    # generated σ at its independent coordinates (σ's Newton tolerance 1e-13 m: 1e-9 in the coordinates)
    qp, st = model.sigma(mx.reference_q(mech)[None, :])
    assert st[0] == 0
    got = [d.qpos[m.joint(c).qposadr[0]] for c in mech.coordinates]
    if mech.assembly.reference is not None:
        assert got == list(mech.assembly.reference)
        assert np.abs(np.subtract(got, qp[0])).max() <= 1e-9
    else:
        assert np.array_equal(got, qp[0])
    # the documented order: MuJoCo's qpos follows its body tree, and qpos_order names it
    order = mx.qpos_order(m)
    assert sorted(order) == sorted(mech.coordinates)
    assert [int(m.joint(c).qposadr[0]) for c in order] == list(range(m.nq))


def test_export_is_deterministic_and_atomic(exported, tmp_path):
    mech, path, _ = exported["stewart"]
    again = tmp_path / "again.xml"
    mx.export(mech, again)
    assert again.read_bytes() == path.read_bytes()
    assert mx.to_xml(mech) == path.read_text()
    assert not [p for p in tmp_path.iterdir() if p.name != "again.xml"]    # no temporary left behind


def _reduced(m, d, mech, qp, qd):
    """MuJoCo's reduced D, C q̇, g at q' (loops closed), q̇: ρ from the connect sites' Jacobians,
    ρ̇ q̇ from their time derivatives (mj_jacDot), D = ρᵀMρ, g = ρᵀ bias(q̇' = 0),
    C q̇ = ρᵀ(bias(ρ q̇) − bias(0)) + ρᵀ M ρ̇ q̇."""
    nv = m.nv
    dof = np.array([int(m.joint(c).dofadr[0]) for c in mech.coordinates])
    ind = dof[[mech.coordinates.index(c) for c in mech.independent]]
    dep = np.array([k for k in range(nv) if k not in set(ind)])
    sites = [(m.site(str(lp.a)).id, m.site(str(lp.b)).id) for lp in mech.loops]

    def set_state(qvel):
        d.qpos[:] = 0.0
        d.qpos[dof] = qp
        d.qvel[:] = qvel
        mujoco.mj_forward(m, d)

    set_state(0.0)
    bias0 = d.qfrc_bias.copy()
    rows = []
    for a, b in sites:
        ja, jb = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, ja, None, a)
        mujoco.mj_jacSite(m, d, jb, None, b)
        rows.append(ja - jb)
    Phi = np.vstack(rows)
    rho = np.zeros((nv, len(ind)))
    rho[ind] = np.eye(len(ind))
    rho[dep] = -np.linalg.lstsq(Phi[:, dep], Phi[:, ind], rcond=None)[0]
    assert np.abs(Phi @ rho).max() <= 1e-12     # the planar out-of-plane rows are zero: lstsq is exact
    M = np.zeros((nv, nv))
    mujoco.mj_fullM(m, d, M)
    set_state(rho @ qd)
    jdot = []
    for a, b in sites:
        da, db = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacDot(m, d, da, None, d.site_xpos[a], m.site_bodyid[a])
        mujoco.mj_jacDot(m, d, db, None, d.site_xpos[b], m.site_bodyid[b])
        jdot.append((da - db) @ d.qvel)
    rhodot_qd = np.zeros(nv)
    rhodot_qd[dep] = -np.linalg.lstsq(Phi[:, dep], np.concatenate(jdot), rcond=None)[0]
    D = rho.T @ M @ rho
    cqd = rho.T @ (d.qfrc_bias - bias0) + rho.T @ M @ rhodot_qd
    return D, cqd, rho.T @ bias0, rho


@pytest.mark.parametrize("name", NAMES)
def test_reduced_dynamics_match_ccgen(exported, name):
    # MuJoCo's reduced D, C q̇, g of the exported file against ccgen's generated model at N_POINTS
    # configurations near the reference. Tolerance 1e-9 relative to each quantity's largest entry:
    # the file differs from the mechanism by the EPS_MASS / EPS_INERTIA floors (1e-12 kg, kg m²; at most
    # ~1e-10 of D for the Delta, whose D is ~1e-2 kg m²), and the two routes' rounding (ρ solved from a
    # Jacobian of condition ~1e2..1e3) stays ~1e-13; a wrong frame, axis or inertia shows at 1e-3 or more.
    mech, path, model = exported[name]
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(15)
    q0 = mx.reference_q(mech)
    kinds = [mech.coordinate_kinds[mech.coordinates.index(c)] for c in mech.independent]
    span = np.array([0.03 if k == "prismatic" else 0.3 for k in kinds])
    worst = {"D": 0.0, "Cqd": 0.0, "g": 0.0}
    done = 0
    while done < N_POINTS:
        q = q0 + rng.uniform(-1, 1, q0.size) * span
        qd = rng.normal(size=q0.size)
        ev = model.eval(q[None, :], qd[None, :])
        if ev["status"][0] != 0:
            continue
        done += 1
        D, cqd, g, _ = _reduced(m, d, mech, ev["qp"][0], qd)
        assert np.abs(d.efc_pos).max() <= 1e-12       # the configuration closes MuJoCo's loops
        for key, ours, theirs in (("D", ev["D"][0], D), ("Cqd", ev["Cqdot"][0], cqd), ("g", ev["g"][0], g)):
            scale = max(np.abs(ours).max(), 1e-3 if key == "g" else 1e-12)
            worst[key] = max(worst[key], float(np.abs(ours - theirs).max() / scale))
    print(f"{name}: worst relative D {worst['D']:.1e}, C qd {worst['Cqd']:.1e}, g {worst['g']:.1e}")
    assert max(worst.values()) <= 1e-9, worst


def test_refusals(tmp_path):
    r = subprocess.run([sys.executable, "-m", "codegen.cli", "export", "nosuch", "--output", str(tmp_path / "x.xml")],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "unknown mechanism 'nosuch'" in r.stderr and not (tmp_path / "x.xml").exists()
    r = subprocess.run([sys.executable, "-m", "codegen.cli", "export", "rpdr", "--output", str(tmp_path)],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "--output" in r.stderr and r.stderr.count("\n") == 1
    delta = api.load_mechanism("delta")
    framed = dataclasses.replace(delta, loops=(dataclasses.replace(delta.loops[0], kind="frame"),) + delta.loops[1:])
    with pytest.raises(SpecError, match="frame-coincidence loop"):
        mx.to_spec(framed)
    # a mechanism whose reference configuration does not assemble has no keyframe: refused, not guessed
    rpdr = api.load_mechanism("rpdr")
    # (joint 2 at 0.9 m: at q = 0 the tips are 0.9 m apart, beyond the 0.61 m that links 3 and 4 reach)
    far = dataclasses.replace(rpdr.joints[1], position=(0.9, 0.0))
    broken = dataclasses.replace(rpdr, name="rpdrfar", source="",
                                 joints=tuple(far if j.name == "q2" else j for j in rpdr.joints))
    with pytest.raises(SpecError, match="cannot assemble the reference configuration"):
        mx.reference_qpos(broken, workdir=tmp_path)


def test_cli_writes_the_file(tmp_path):
    out = tmp_path / "rpdr.xml"
    r = subprocess.run([sys.executable, "-m", "codegen.cli", "export", "rpdr", "--output", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nkey == 1 and m.nu == 2


def _mujoco_closed_loop(exp, model, substeps: int = 10) -> np.ndarray:
    """The experiment in MuJoCo on the exported model: the generated controller (through the binding) at
    its rate, u held over MuJoCo's substeps (RK4, the exported stiff connect); the plant's joint friction
    (viscous + Coulomb/Stribeck, codegen's formula) as a passive force, so RK4 evaluates it at every stage.
    Returns q (N, n) at the control instants, as `ccgen simulate` logs them."""
    from codegen.runtime import simulate as runs
    mech = exp.mech
    m = mujoco.MjModel.from_xml_string(mx.to_xml(mech))
    m.opt.timestep = exp.period_s / substeps
    d = mujoco.MjData(m)
    ind = [mech.coordinates.index(c) for c in mech.independent]
    qadr = np.array([int(m.joint(c).qposadr[0]) for c in mech.coordinates])
    qa, va = qadr[ind], np.array([int(m.joint(c).dofadr[0]) for c in mech.independent])
    act = np.array([m.actuator(c).id for c in mech.independent])
    f = exp.friction
    b, fc, fs = (np.asarray(x, float) for x in (f.viscous, f.coulomb, f.static))

    def friction(m_, d_):
        v = d_.qvel[va]
        r = v / f.stribeck_velocity
        d_.qfrc_passive[va] -= b * v + (fc + (fs - fc) * np.exp(-r * r)) * np.tanh(v / f.smoothing_velocity)

    qp0, st = model.sigma(np.asarray(exp.q0, float)[None, :])
    assert st[0] == 0 and not np.any(exp.qdot0)      # at rest: qvel = ρ q̇ = 0
    d.qpos[qadr] = qp0[0]
    ctrl = model.library.controller(runs.configs(exp, model.library)[0])
    n = int(round(exp.duration_s / exp.period_s)) + 1
    out = np.zeros((n, len(ind)))
    mujoco.set_mjcb_passive(friction)
    try:
        for i in range(n):
            out[i] = d.qpos[qa]
            if i == n - 1:
                break
            u, status = ctrl.step(d.qpos[qa].copy(), d.qvel[va].copy())
            assert status == 0
            d.ctrl[act] = u
            for _ in range(substeps):
                mujoco.mj_step(m, d)
    finally:
        mujoco.set_mjcb_passive(None)
    return out


def test_mujoco_runs_the_paper_experiment_like_ccgen_simulate():
    # experiments/paper.toml (filtered velocity from an 8000-count encoder, Coulomb feed-forward, Stribeck
    # friction in the plant) in MuJoCo on the exported RPDR against `ccgen simulate`'s run. The issue's bound
    # is 1e-3 rad; measured 1.1e-8 rad (2026-12-15): MuJoCo's stiff connect (solref 0.0002 1, impedance
    # 0.9999) and its RK4 at 1e-4 s follow the rigid reduced model to that level over the 2 s.
    exp = api.load_experiment(ROOT / "experiments" / "paper.toml")
    model = api.build(exp.mech)
    ref = api.simulate(exp, model)
    q = _mujoco_closed_loop(exp, model)
    assert q.shape == ref.q.shape
    err = float(np.abs(q - ref.q).max())
    print(f"paper.toml: MuJoCo on the exported RPDR vs ccgen simulate, max |dq| = {err:.2e} rad")
    assert err <= 1e-3
    # and the run did something: it moved from q0 to within 0.5 deg of the goal
    assert np.abs(q[-1] - np.asarray(exp.goal)).max() < np.radians(0.5) < np.abs(q[0] - np.asarray(exp.goal)).max()


def test_a_rounded_reference_is_replaced_by_sigma(tmp_path):
    # a reference written to 10 decimals closes the loops to ~1e-11 m only (ccgen accepts up to 1e-9 m):
    # the keyframe is then σ at its independent coordinates by the generated model, closed to 1e-12 m
    rrr3 = api.load_mechanism("rrr3")
    rounded = tuple(round(v, 10) for v in rrr3.assembly.reference)
    mech = dataclasses.replace(rrr3, name="rrr3rounded", source="",
                               assembly=dataclasses.replace(rrr3.assembly, reference=rounded))
    assert 1e-12 < mx.loop_residual(mech, rounded) < 1e-9
    qp = mx.reference_qpos(mech, workdir=tmp_path)
    assert mx.loop_residual(mech, qp) <= 1e-12
    assert np.abs(qp - np.array(rounded)).max() < 1e-8
