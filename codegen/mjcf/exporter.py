"""exporter.py - `ccgen export`: any ccgen mechanism as a MuJoCo MJCF model, built with MuJoCo's own MjSpec.

    from codegen.mjcf import exporter as mjcf_export
    text = mjcf_export.to_xml(mech)          # the MJCF text (deterministic)
    mjcf_export.export(mech, "model.xml")    # the same, written atomically

The mapping (docs/mjcf.md):

- one body per link, named after it; its parent body is its joint's parent (the world for "base");
  the body frame is the link frame, so masses, centres of mass and inertias are written as they are
  (`<inertial>` explicit, inertiafromgeom="false"; geoms have mass 0 and no contact);
- revolute -> hinge, prismatic -> slide, universal -> two hinges in one body, spherical -> three (MuJoCo composes a
  body's joints in order, each about its axis in the body frame: Rot(a1, q1) Rot(a2, q2) as ccgen's);
  joint names are ccgen's coordinate names; armature = motor_inertia; a spring's stiffness, springref
  and damping are the joint's (stiffnesspoly and dampingpoly their second and third values);
- a planar mechanism lies in MuJoCo's x-z plane: the plane's x is MuJoCo's x, its y MuJoCo's z, its
  normal MuJoCo's -y (each root body turned by +90 degrees about x), so gravity (0, -9.81) is
  MuJoCo's (0, 0, -9.81) and every hinge axis is its body's z (-z for `sense = -1`). A planar link's
  inertia I (about the normal) is completed to diag(I, I, I): the in-plane moments never act in planar
  motion (the angular velocity stays along a principal axis), and I, I, I satisfies the triangle
  inequality strictly;
- MuJoCo refuses a moving body whose mass or any principal moment is below 1e-15 (mjMINVAL), so a
  massless frame gets mass EPS_MASS and a zero principal moment (thin rods, point masses) EPS_INERTIA
  (both 1e-12 in SI units: a change of D of order 1e-12 kg m^2, far under any check here);
- each point loop -> a `connect` equality between two sites named `<link>.<point>` (site semantics),
  solref SOLREF, solimp SOLIMP (stiff: bench/mujoco_rpdr.py, bench/mujoco_spatial.py); frame loops
  (which ccgen does not derive) are refused;
- a motor (gear 1, no limits) per actuated coordinate, named after it; an [[actuator]] table as a <general>
  on its joint or on a fixed tendon `<name>_tendon` of its joints, with its gear, gain, bias and ranges;
- <option>: gravity, timestep TIMESTEP, RK4, the Newton solver, contacts disabled;
- a keyframe "reference": the file's `[assembly] reference` when it closes MuJoCo's loops to KEY_TOL,
  else sigma at the reference's independent coordinates (q = 0 without one) by the generated model.

MuJoCo orders qpos by its body tree (depth first), not ccgen's q' order: find a coordinate's address by
name, `model.joint(name).qposadr`; `qpos_order(model)` gives the order.
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from codegen.files.destinations import write_file
from codegen.spec.errors import SpecError
from codegen.spec.mechanism_common import Coupling

EPS_MASS = 1e-12      # kg: a massless frame's mass (MuJoCo refuses a moving body under 1e-15)
EPS_INERTIA = 1e-12   # kg m^2: the floor of every principal moment (same reason)
SOLREF = (0.0002, 1.0)                      # timeconst 2 timesteps (MuJoCo's floor), damping ratio 1
SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)  # 0.9999: MuJoCo's largest impedance
TIMESTEP = 1e-4       # s: SOLREF's timeconst is 2 of these, so MuJoCo's safety clamp leaves it alone
KEYFRAME = "reference"
# The written text, compiled again, must give the spec's compiled model to this (relative and absolute):
# a few ulps, as MuJoCo normalises axes and quaternions again on every compile.
REWRITE_RTOL = 1e-15
KEY_TOL = 1e-12       # m: a file's reference is the keyframe as written when MuJoCo's loop residual is within this
# The plane of a planar mechanism in MuJoCo's world: columns are the plane's x, y and normal.
PLANE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
PLANE_QUAT = (float(np.sqrt(0.5)), float(np.sqrt(0.5)), 0.0, 0.0)   # +90 degrees about x


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:      # pragma: no cover - a core dependency
        raise SpecError(f"export: MuJoCo is not importable ({exc}); pip install mujoco==3.17.0") from None
    return mujoco


def _quat(R: np.ndarray) -> list[float]:
    mujoco = _mujoco()
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).ravel())
    return [float(v) for v in q]


def _inertia(mass: float, tensor: np.ndarray) -> tuple[float, list[float]]:
    """(mass, fullinertia Ixx Iyy Izz Ixy Ixz Iyz) with MuJoCo's floors (EPS_MASS, EPS_INERTIA)."""
    if mass <= 0.0:
        return EPS_MASS, [EPS_INERTIA] * 3 + [0.0] * 3
    t = np.asarray(tensor, float)
    t = 0.5 * (t + t.T)
    lo = float(np.linalg.eigvalsh(t).min())
    if lo < EPS_INERTIA:             # a rod or a point mass: lift every moment by the shortfall
        t = t + (EPS_INERTIA - lo) * np.eye(3)
    return float(mass), [float(t[0, 0]), float(t[1, 1]), float(t[2, 2]), float(t[0, 1]), float(t[0, 2]),
                         float(t[1, 2])]


class _Frames:
    """Per link: placement in its parent body (pos, 3x3 rotation), its joints (type, name, pos, axis,
    armature), its mass, com, inertia tensor and named points, all in its own frame (3D)."""

    def __init__(self, mech) -> None:
        self.mech = mech
        self.planar = mech.dimension == 2
        self.links = {}
        for link in mech.links:
            self.links[link.name] = self._link(link)

    def _link(self, link) -> dict:
        mech = self.mech
        if self.planar:
            j = mech.joint_of(link.name)
            pos = (j.position if j.parent == "base" else mech.link(j.parent).point(j.at))
            pos3 = np.array([pos[0], pos[1], 0.0])
            axis = (np.array([0.0, 0.0, float(j.sense)]) if j.kind == "revolute"     # sense -1: about -z
                    else np.array([j.axis[0], j.axis[1], 0.0]))
            joints = [("hinge" if j.kind == "revolute" else "slide", j.name, np.zeros(3), axis, j.motor_inertia)]
            R = np.eye(3)
            points = {n: np.array([*link.point(n), 0.0]) for n in link.point_names}
            inertia = np.diag([link.inertia] * 3)
            com = np.array([link.com[0], link.com[1], 0.0])
            parent = j.parent
        else:
            j = mech.joint_of(link.name)
            R = np.array(j.orientation, float)
            cp = np.array(j.child_position, float)
            pos3 = np.array(j.position, float) - R @ cp
            kind = "slide" if j.kind == "prismatic" else "hinge"
            joints = [(kind, c, cp, R.T @ np.array(a, float) / np.linalg.norm(a),
                       j.motor_inertia if j.kind != "universal" else 0.0)
                      for c, a in zip(j.coordinates, j.axes)]
            points = {n: np.array(link.point(n), float) for n in link.point_names}
            inertia = np.array(link.inertia, float) if link.mass > 0 else np.zeros((3, 3))
            com = np.array(link.com, float)
            parent = j.parent
        return {"parent": parent, "pos": pos3, "R": R, "joints": joints, "points": points,
                "mass": float(link.mass), "com": com, "inertia": inertia,
                "actuated": bool(j.actuated), "length": float(link.length)}


def _radius(fr: _Frames) -> float:
    """The capsules' radius: 2 % of the longest link, at least 1 mm."""
    longest = max([abs(v["length"]) for v in fr.links.values()] + [0.0])
    return max(0.02 * longest, 1e-3)


def reference_q(mech) -> np.ndarray:
    """The independent coordinates the keyframe is taken at: the `[assembly] reference`'s, else zeros."""
    ref = mech.assembly.reference
    if ref is None:
        return np.zeros(len(mech.independent))
    idx = [mech.coordinates.index(c) for c in mech.independent]
    return np.array([ref[i] for i in idx], float)


def loop_residual(mech, qpos: Sequence[float]) -> float:
    """MuJoCo's own loop residual (max |efc_pos|, m) of the exported model at q' (ccgen's coordinate order)."""
    mujoco = _mujoco()
    try:
        m = to_spec(mech, qpos).compile()
    except ValueError as exc:
        raise SpecError(f"{mech.name}: MuJoCo refuses the exported model: {exc}") from None
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    return float(np.abs(d.efc_pos).max()) if d.nefc else 0.0


def reference_qpos(mech, workdir: Path | str = Path(".")) -> np.ndarray:
    """The keyframe's q' in ccgen's coordinate order: the file's `[assembly] reference` when MuJoCo finds it
    closes the loops to KEY_TOL; otherwise (no reference, or one written to fewer digits) σ(q_ref) by the
    generated model, built when needed (into workdir/build; Stewart's first build takes about 40 s)."""
    ref = mech.assembly.reference
    if ref is not None and loop_residual(mech, ref) <= KEY_TOL:
        return np.array(ref, float)
    from codegen.pipeline import library_for
    model = library_for(mech, workdir=Path(workdir))
    q = reference_q(mech)
    qp, status = model.sigma(q[None, :])
    if int(status[0]) != 0:
        raise SpecError(f"{mech.name}: cannot assemble the reference configuration q = {q.tolist()} "
                        f"({model.status_text(int(status[0]))}), so there is no keyframe to write")
    return np.asarray(qp[0], float)


def to_spec(mech, qpos: Sequence[float] | np.ndarray | None = None):
    """The MjSpec of `mech`; qpos (q' in ccgen's coordinate order) becomes the keyframe when given."""
    mujoco = _mujoco()
    for loop in mech.loops:
        if getattr(loop, "kind", "point") != "point":
            raise SpecError(f"{mech.name}: loop {loop.a} - {loop.b}: a frame-coincidence loop; ccgen does not "
                            "derive those, so export refuses it rather than write a weld it cannot check")
    fr = _Frames(mech)
    spec = mujoco.MjSpec()
    spec.modelname = mech.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.degree = False
    g = np.zeros(3)
    g[:len(mech.gravity)] = mech.gravity
    spec.option.gravity = (PLANE @ g) if fr.planar else g
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    spec.option.tolerance = 1e-12
    spec.option.iterations = 100
    spec.option.disableflags = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    radius = _radius(fr)
    bodies = {"base": spec.worldbody}
    sites: dict[str, object] = {}
    needed = {str(r) for loop in mech.loops for r in (loop.a, loop.b)}
    springs = {s.coordinate: s for s in mech.springs}

    def add(name: str) -> None:
        info = fr.links[name]
        if info["parent"] not in bodies:
            add(info["parent"])
        root = info["parent"] == "base"
        pos, quat = info["pos"], _quat(info["R"])
        if fr.planar and root:
            pos, quat = PLANE @ pos, list(PLANE_QUAT)
        body = bodies[info["parent"]].add_body(name=name, pos=[float(v) for v in pos], quat=quat)
        bodies[name] = body
        mass, full = _inertia(info["mass"], info["inertia"])
        body.explicitinertial = True
        body.mass = mass
        body.ipos = [float(v) for v in info["com"]]
        body.fullinertia = full
        for kind, jname, jpos, axis, armature in info["joints"]:
            joint = body.add_joint(name=jname, type=getattr(mujoco.mjtJoint, f"mjJNT_{kind.upper()}"),
                                   pos=[float(v) for v in jpos], axis=[float(v) for v in axis],
                                   armature=float(armature))
            spring = springs.get(jname)
            if spring is not None:      # MuJoCo's stiffness and damping: the linear term, then the polynomial's
                joint.stiffness = [spring.stiffness, *spring.stiffnesspoly]
                joint.damping = [spring.damping, *spring.dampingpoly]
                joint.springref = spring.springref
        _geoms(mujoco, body, info, fr, name, radius)
        for pname, p in info["points"].items():
            if f"{name}.{pname}" in needed:
                sites[f"{name}.{pname}"] = body.add_site(name=f"{name}.{pname}", pos=[float(v) for v in p],
                                                         size=[radius * 0.6, 0.0, 0.0])

    for link in mech.links:
        if link.name not in bodies:
            add(link.name)
    for k, loop in enumerate(mech.loops):
        spec.add_equality(name=f"loop{k + 1}", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE,
                          name1=str(loop.a), name2=str(loop.b), solref=list(SOLREF), solimp=list(SOLIMP))
    for k, c in enumerate(getattr(mech, "couplings", ())):
        eq = spec.add_equality(name=f"coupling{k + 1}", type=mujoco.mjtEq.mjEQ_JOINT,
                               objtype=mujoco.mjtObj.mjOBJ_JOINT, name1=c.joint, name2=c.of,
                               solref=list(SOLREF), solimp=list(SOLIMP))
        eq.data = polycoef_at_zero(c) + [0.0] * (len(eq.data) - 5)
    for link in mech.links:
        info = fr.links[link.name]
        if info["actuated"]:
            for _, jname, _, _, _ in info["joints"]:
                act = spec.add_actuator(name=jname, target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
                act.set_to_motor()
                act.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    _actuators(mujoco, spec, mech)
    if qpos is not None:
        try:
            order = qpos_order(spec.compile())
        except ValueError as exc:
            raise SpecError(f"{mech.name}: MuJoCo refuses the exported model: {exc}") from None
        value = dict(zip(mech.coordinates, (float(v) for v in qpos)))
        spec.add_key(name=KEYFRAME, qpos=[value[n] for n in order])
    return spec


def polycoef_at_zero(c: Coupling) -> list[float]:
    """A coupling's polynomial about MuJoCo's qpos0 = 0 (export writes no joint `ref`, so qpos0 is 0 and ccgen's
    coordinates are MuJoCo's qpos): y = ref + Σ_k c_k (x − of_ref)^k re-expanded as Σ_j d_j x^j, exact but for
    rounding, d_j = Σ_(k≥j) C(k, j) c_k (−of_ref)^(k−j), d_0 + ref."""
    from math import comb
    d = [sum(comb(k, j) * c.polycoef[k] * (-c.of_ref) ** (k - j) for k in range(j, 5)) for j in range(5)]
    d[0] += c.ref
    return [float(x) for x in d]


def _actuators(mujoco, spec, mech) -> None:
    """The [[actuator]] tables: a <general> on its joint, or on a fixed tendon <name>_tendon of its joints, with
    its gear, fixed gain, affine bias and ranges (what ccgen import reads back)."""
    for a in mech.actuators:
        target, trn = a.joint, mujoco.mjtTrn.mjTRN_JOINT
        if a.joint is None:
            tendon = spec.add_tendon(name=f"{a.name}_tendon")
            for coord, coef in a.tendon:
                tendon.wrap_joint(coord, coef)
            target, trn = f"{a.name}_tendon", mujoco.mjtTrn.mjTRN_TENDON
        act = spec.add_actuator(name=a.name, target=target, trntype=trn, gear=[a.gear, 0.0, 0.0, 0.0, 0.0, 0.0])
        act.gainprm[0] = a.gain
        if any(a.bias):
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.biasprm[:3] = list(a.bias)
        if a.ctrlrange is not None:
            act.ctrllimited, act.ctrlrange = mujoco.mjtLimited.mjLIMITED_TRUE, list(a.ctrlrange)
        if a.forcerange is not None:
            act.forcelimited, act.forcerange = mujoco.mjtLimited.mjLIMITED_TRUE, list(a.forcerange)


def _geoms(mujoco, body, info: dict, fr: _Frames, name: str, radius: float) -> None:
    """Capsules from the joint point to the tip, the named points and the child joints; massless."""
    origin = info["joints"][0][2]
    ends = [p for n, p in info["points"].items() if n not in ("joint", "com")]
    ends += [c["pos"] for c in fr.links.values() if c["parent"] == name]
    seen: list[np.ndarray] = []
    for p in ends:
        if np.linalg.norm(p - origin) < 1e-9 or any(np.linalg.norm(p - s) < 1e-12 for s in seen):
            continue
        seen.append(p)
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[radius, 0.0, 0.0], mass=0.0, contype=0,
                      conaffinity=0, fromto=[*map(float, origin), *map(float, p)])
    if not seen and info["mass"] > 0:
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[2 * radius, 0.0, 0.0], mass=0.0, contype=0,
                      conaffinity=0, pos=[float(v) for v in info["com"]])


def qpos_order(model) -> list[str]:
    """The joint (= ccgen coordinate) names of a compiled MjModel in its qpos order (its body tree, depth first)."""
    names = [model.joint(i).name for i in range(model.njnt)]
    return [n for _, n in sorted(zip(model.jnt_qposadr.tolist(), names))]


def _xml_precision(mujoco, digits: int | None) -> int:
    """Set MuJoCo's XML writer precision (significant digits); returns the previous one.

    MjSpec.to_xml writes 6 significant digits and the Python binding has no argument for it; the
    library exports the setter as _mjPRIVATE__set_xml_precision (MuJoCo is pinned, 3.17.0). Without
    it, export refuses rather than write a lossy file."""
    import ctypes
    import glob
    import os
    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*"))
                  + glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    try:
        lib = ctypes.CDLL(libs[0])
        get, put = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
    except (IndexError, OSError, AttributeError):
        raise SpecError(f"export: this MuJoCo ({mujoco.__version__}) does not let ccgen set its XML precision; "
                        "its default of 6 digits would lose the model (ccgen pins mujoco==3.17.0)") from None
    get.restype, put.argtypes = ctypes.c_int, [ctypes.c_int]
    old = int(get())
    if digits is not None:
        put(digits)
    return old


def _same_model(a, b) -> str:
    """The first field in which two compiled models differ ('' when they agree exactly)."""
    for field in ("body_parentid", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia",
                  "jnt_type", "jnt_bodyid", "jnt_pos", "jnt_axis", "dof_armature", "site_pos", "site_bodyid",
                  "eq_type", "eq_obj1id", "eq_obj2id", "eq_solref", "eq_solimp", "actuator_trnid",
                  "actuator_gear", "actuator_gainprm", "actuator_biasprm", "key_qpos", "opt.gravity",
                  "opt.timestep"):
        obj_a, obj_b = (a.opt, b.opt) if field.startswith("opt.") else (a, b)
        name = field.split(".")[-1]
        va, vb = np.asarray(getattr(obj_a, name), float), np.asarray(getattr(obj_b, name), float)
        if va.shape != vb.shape or not np.allclose(va, vb, rtol=REWRITE_RTOL, atol=REWRITE_RTOL):
            return f"{field}: {va.ravel().tolist()} against {vb.ravel().tolist()}"
    return ""


def spec_to_xml(spec) -> str:
    """An MjSpec's MJCF text at 17 significant digits, checked: the text, compiled again, must give the
    spec's own compiled model field by field to REWRITE_RTOL (what the file says is what the spec meant).
    SpecError when MuJoCo refuses the spec or the text does not reproduce it."""
    mujoco = _mujoco()
    try:
        meant = spec.compile()
    except ValueError as exc:
        raise SpecError(f"{spec.modelname}: MuJoCo refuses the exported model: {exc}") from None
    old = _xml_precision(mujoco, 17)
    try:
        text = spec.to_xml()
    finally:
        _xml_precision(mujoco, old)
    differs = _same_model(meant, mujoco.MjModel.from_xml_string(text))
    if differs:
        raise SpecError(f"{spec.modelname}: the MJCF text does not reproduce the model MuJoCo compiled "
                        f"({differs}); nothing written")
    return text


def to_xml(mech, qpos: Sequence[float] | np.ndarray | None = None, workdir: Path | str = Path(".")) -> str:
    """The MJCF text of `mech`, with its reference keyframe (qpos given, else σ by the generated model)."""
    return spec_to_xml(to_spec(mech, reference_qpos(mech, workdir) if qpos is None else qpos))


def export(mech, path: Path | str, qpos: Sequence[float] | None = None, workdir: Path | str = Path(".")) -> None:
    """Write `mech`'s MJCF to `path` atomically (codegen.files.destinations.write_file)."""
    write_file(path, to_xml(mech, qpos, workdir), what="--output")
