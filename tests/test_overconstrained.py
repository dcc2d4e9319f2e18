"""test_overconstrained.py - overconstrained loops (issue 23 item 8): a Bennett linkage and a four-bar on turntables
(tests/overconstrained_models.py) imported, their kept rows in the loops' frames, and D, C qd, g against the MuJoCo-only
reference (tests/mjcf_projected.py, which drops dependent rows by lstsq); DROPPED_ROW where the kept rows close and a
dropped one does not; the structural-rank refusal naming the loop; the Cassie foot four-bar in the spatial form."""
from __future__ import annotations

import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.mjcf import importer as mjcf_import
from codegen.spec.errors import SpecError
from mjcf_projected import MujocoProjected, continuation_points
import overconstrained_models as om

FOOT = Path(__file__).parent / "data" / "menagerie" / "agility_cassie" / "left_foot.xml"
# Both sides evaluate the same model in double precision and close the loops to ~1e-13 m; D, C qd and g then agree
# to rounding times the projection's conditioning. Measured (of each quantity's largest entry): Bennett D 1.5e-14,
# C qd 1.8e-12, g 2.7e-13; four-bar 4.4e-14, 2.9e-13, 8.8e-14. 1e-9 (the bound) leaves a margin and still
# catches a wrong row, frame or rate, which would be wrong at first order (>= 1e-6).
RTOL = 1e-9
DROPPED_ROW = 14


def _written(tmp: Path, name: str, xml: str) -> Path:
    path = tmp / f"{name}.xml"
    path.write_text(xml)
    return path


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(xml path, mechanism file's tables, model) of the Bennett linkage and the turntable four-bar."""
    tmp = tmp_path_factory.mktemp("overcon")
    out = {}
    for key, xml in (("bennett", om.bennett_xml()), ("fourbar", om.fourbar_xml())):
        path = _written(tmp, key, xml)
        toml = tmp / f"{key}.toml"
        assert cli.main(["import", str(path), "--output", str(toml)]) == 0
        mech = cg.load_mechanism(toml)
        out[key] = (path, tomllib.loads(toml.read_text()), cg.build(mech, workdir=tmp))
    return out


def _independent(data: dict) -> list[str]:
    """The independent coordinates an imported file names, or (a file of plain motors) its actuated joints."""
    return list(data["independent"]) if "independent" in data else [j["name"] for j in data["joint"] if j["actuated"]]


def test_the_bennett_linkage_moves_with_one_degree_of_freedom_in_mujoco(tmp_path):
    """MuJoCo alone: the connects' 6 rows have rank 2 on the Bennett's three joints at every closed configuration
    the continuation reaches, and j1 moving by 0.5 rad is followed by closed configurations (1 DOF, not rigid)."""
    path = _written(tmp_path, "bennett", om.bennett_xml())
    ref = MujocoProjected(path, ["turn", "j1"])
    pts = continuation_points(ref, n=20, seed=3)
    for x in pts:
        E, phi = ref.rows(x)
        s = np.linalg.svd(E[:, 1:], compute_uv=False)          # dofs j1, j2, j3
        assert np.max(np.abs(phi)) < 1e-10                     # m: closed (the continuation's own bound)
        assert s[1] > 1e-3 * s[0] and s[2] < 1e-9 * s[0]       # rank 2: a third singular value is rounding
    x, res = ref.qpos_of(np.array([0.0, 0.5]))
    assert res < 1e-10 and abs(x[1] - 0.5) < 1e-15
    # Bennett's motion: theta3 = -theta1 (relative to the closed reference here), a known property of the linkage
    assert abs(x[3] + x[1]) < 1e-9


def test_the_import_keeps_rows_in_the_loops_frames(built):
    _, fb, _ = built["fourbar"]
    (loop,) = fb["loop"]
    # the four-bar is planar in the turntable's axes: its z row there is the one identically zero
    assert loop["frame"] == "table" and loop["rows"] == ["x", "y"]
    _, bn, _ = built["bennett"]
    assert [lp["frame"] for lp in bn["loop"]] == ["table", "table"]
    assert sum(len(lp["rows"]) for lp in bn["loop"]) == 2      # rank 2: two rows of six kept


@pytest.mark.parametrize("key", ["bennett", "fourbar"])
def test_imported_dynamics_match_mujocos_projection(built, key):
    path, data, model = built[key]
    ind = _independent(data)
    ref = MujocoProjected(path, ind)
    pts = continuation_points(ref, n=20, seed=5)
    qi = np.array([ref.q_indep(x) for x in pts])
    qd = np.random.default_rng(7).uniform(-2.0, 2.0, qi.shape)
    res = model.eval(qi, qd)
    assert np.all(res["status"] == 0), res["status"]
    got = {"D": [], "Cqdot": [], "g": []}
    for i, x in enumerate(pts):
        # ccgen's coordinates are MuJoCo's qpos: its q' is the reference's closed point
        # rad: both close the loops to ~1e-13 m on links ~0.2 m (measured 6e-13 rad apart at most)
        assert np.max(np.abs(res["qp"][i] - x)) < 1e-10
        P = ref.projected(x, qd[i])
        got["D"].append(P.D.ravel())
        got["Cqdot"].append(P.Cqd)
        got["g"].append(P.g)
    for k, want in got.items():
        want = np.array(want)
        mine = res[k].reshape(want.shape)
        assert float(np.max(np.abs(mine - want))) <= RTOL * float(np.max(np.abs(want))), k


def _gaps(m, d, data: dict, x: np.ndarray) -> np.ndarray:
    """Each connect's anchor gap in its loop's frame (the turntable's axes), rows x, y, z: MuJoCo's kinematics."""
    d.qpos[:] = x
    mujoco.mj_kinematics(m, d)
    table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "table")
    R = d.xmat[table].reshape(3, 3)
    out = []
    for e in range(m.neq):
        b1, b2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        p1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[e, 0:3]
        p2 = d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ m.eq_data[e, 3:6]
        out.append(R.T @ (p1 - p2))
    return np.array(out)


def test_a_point_where_only_the_kept_rows_close_is_dropped_row(built):
    """The Bennett's two kept rows are two equations in j2, j3: besides the linkage's motion they have other
    solutions, where the dropped rows do not vanish. Found by least squares on MuJoCo's gaps and given to
    sigma_from as the guess (its kept rows already closed), none may come back OK; DROPPED_ROW is the status
    where det psi_q' has the generated branch's sign (NOT_CONVERGED, 7, where it has the other)."""
    from scipy.optimize import least_squares
    path, data, model = built["bennett"]
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    kept = [(i, "xyz".index(a)) for i, lp in enumerate(data["loop"]) for a in lp["rows"]]
    dropped = [(i, k) for i in range(len(data["loop"])) for k in range(3) if (i, k) not in kept]
    rng = np.random.default_rng(11)
    statuses = []
    for j1 in np.tile(np.linspace(-3.0, 3.0, 13), 8):   # rad: j1's whole turn (the kept rows' branches vary with it)
        x0 = np.array([0.2, j1, *rng.uniform(-np.pi, np.pi, 2)])

        def kept_rows(p, x0=x0):
            g = _gaps(m, d, data, np.array([x0[0], x0[1], *p]))
            return np.array([g[i, k] for i, k in kept])
        sol = least_squares(kept_rows, x0[2:], xtol=1e-15, ftol=1e-15, gtol=1e-15)
        x = np.array([x0[0], x0[1], *sol.x])
        g = _gaps(m, d, data, x)
        if np.max(np.abs(sol.fun)) < 1e-14 and max(abs(g[i, k]) for i, k in dropped) > 1e-6:
            _, _, st = model.library.sigma_from(x[None, :2], x[None, :])
            statuses.append(int(st[0]))
    assert statuses, "no spurious solution of the kept rows found"
    assert all(s in (DROPPED_ROW, 7) for s in statuses), statuses
    assert DROPPED_ROW in statuses, statuses
    assert "dropped row" in model.status_text(DROPPED_ROW)


def _fivebar(independent: list[str], loop_keys: str = "") -> str:
    """A planar five-bar in a tilted plane (normal TURN_AXIS: every hinge about it) written as a spatial mechanism:
    the crank from P0 (the base), then coupler, middle and rocker joints at P1, P2, P3, the rocker's point `end`
    meeting the crank's point `far` at P4, a pentagon of radius 0.2 m (closed at q' = 0, not singular)."""
    n = np.array(om.TURN_AXIS) / np.linalg.norm(om.TURN_AXIS)
    e1 = np.cross(n, [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    P = [0.2 * (np.cos(t) - 1.0) * e1 + 0.2 * np.sin(t) * e2 for t in np.radians([0.0, 80.0, 150.0, 220.0, 290.0])]
    v = lambda x: "[" + ", ".join(repr(float(c)) for c in x) + "]"       # noqa: E731
    links = "".join(f'[[link]]\nname = "{k}"\nmass = 0.1\nlength = 0.1\nrod = true\n\n'
                    for k in ("crank_link", "coupler_link", "middle_link", "rocker_link"))
    links = links.replace('name = "crank_link"\n', f'name = "crank_link"\npoints = {{ far = {v(P[4] - P[0])} }}\n')
    links = links.replace('name = "rocker_link"\n', f'name = "rocker_link"\npoints = {{ end = {v(P[4] - P[3])} }}\n')
    joints = "".join(f'[[joint]]\nname = "{j}"\nlink = "{j}_link"\nparent = "{p}"\nposition = {v(P[k] - P[k - 1] if k else P[0])}'
                     f'\naxis = {v(n)}\nactuated = {"true" if j in independent else "false"}\n\n'
                     for k, (j, p) in enumerate((("crank", "base"), ("coupler", "crank_link"),
                                                 ("middle", "coupler_link"), ("rocker", "middle_link"))))
    return (f'name = "tilted_fivebar"\ndimension = 3\ngravity = [0.0, 0.0, -9.81]\n\n[sigma]\nnewton_tol = 1e-13\n\n'
            f'{links}{joints}[[loop]]\na = "rocker_link.end"\nb = "crank_link.far"\n{loop_keys}\n'
            '[assembly]\nreference = [0.0, 0.0, 0.0, 0.0]\n')


def test_a_loop_rank_deficient_everywhere_is_refused_naming_it(tmp_path):
    """A planar loop's three rows have rank 2 at every q' (the structural rank). With one independent coordinate
    the count passes (4 coordinates, 3 equations), and before this check every evaluation failed; now generation
    refuses it and names the loop."""
    path = tmp_path / "fivebar.toml"
    path.write_text(_fivebar(["crank"]))
    mech = cg.load_mechanism(path)
    with pytest.raises(SpecError) as err:
        cg.build(mech, workdir=tmp_path)
    msg = str(err.value)
    assert "[[loop]] 1 (rocker_link.end - crank_link.far)" in msg and "structural rank" in msg
    assert "rows" in msg                       # the next step: keep an independent subset of rows


@pytest.mark.slow      # a build of its own (~5 s)
def test_the_same_loop_with_two_rows_kept_moves_with_two_degrees_of_freedom(tmp_path):
    """The five-bar with its x and y rows kept (the tilted plane's normal has a z component, so they are
    independent) and two independent coordinates: it generates, and sigma closes all three rows."""
    path = tmp_path / "fivebar2.toml"
    path.write_text(_fivebar(["crank", "coupler"], 'frame = "base"\nrows = ["x", "y"]\n'))
    mech = cg.load_mechanism(path)
    assert mech.loops[0].equations == 2 and mech.loops[0].dropped == ("z",)
    model = cg.build(mech, workdir=tmp_path)
    qp, st = model.sigma(np.array([[0.1, -0.05], [-0.2, 0.1]]))
    assert np.all(st == 0), st
    assert "dropped row" in model.status_text(DROPPED_ROW)


def test_frame_and_rows_are_checked():
    bad = {'rows = ["x", "w"]': "rows: expected a list of distinct axes", 'frame = "nowhere"': "frame: expected",
           'rows = ["x", "x"]': "rows: expected a list of distinct axes"}
    for keys, needle in bad.items():
        with pytest.raises(SpecError, match=needle):
            _parse(_fivebar(["crank", "coupler"], keys + "\n"))


def _parse(text: str):
    from codegen.spec import mechanism as mechanism_mod
    return mechanism_mod.parse(tomllib.loads(text), "f.toml")


def test_default_loops_keep_their_digest_and_repr():
    """A loop without frame or rows reads as before the keys existed (the digest hashes repr)."""
    mech = _parse(_fivebar(["crank"]))
    assert "frame" not in repr(mech.loops[0]) and "rows" not in repr(mech.loops[0])
    mech2 = _parse(_fivebar(["crank", "coupler"], 'rows = ["x", "y"]\n'))
    assert "rows=('x', 'y')" in repr(mech2.loops[0])


def test_the_cassie_foot_in_the_spatial_form(tmp_path, monkeypatch):
    """Cassie's left foot four-bar (tarsus fixed), forced into the spatial form (the import would choose the planar
    one): its connect's three rows have rank 2, one row is dropped, and D, C qd, g match MuJoCo's projection at 20
    continuation points from the `home` keyframe (qpos0 is a singular pose of this loop)."""
    monkeypatch.setattr(mjcf_import, "_plane", lambda *a: None)
    out = tmp_path / "foot.toml"
    assert cli.main(["import", str(FOOT), "--output", str(out), "--keyframe", "home"]) == 0
    data = tomllib.loads(out.read_text())
    assert data["dimension"] == 3
    (loop,) = data["loop"]
    assert len(loop["rows"]) == 2
    model = cg.build(cg.load_mechanism(out), workdir=tmp_path)
    assert _independent(data) == ["left_foot"]          # MuJoCo's 'left-foot', its one actuated joint
    ref = MujocoProjected(FOOT, ["left-foot"], keyframe="home")
    pts = continuation_points(ref, n=20, seed=5)
    qi = np.array([ref.q_indep(x) for x in pts])
    qd = np.random.default_rng(9).uniform(-2.0, 2.0, qi.shape)
    res = model.eval(qi, qd)
    assert np.all(res["status"] == 0), res["status"]
    for k, attr in (("D", "D"), ("Cqdot", "Cqd"), ("g", "g")):
        want = np.array([getattr(ref.projected(x, qd[i]), attr).ravel() for i, x in enumerate(pts)])
        mine = res[k].reshape(want.shape)
        assert float(np.max(np.abs(mine - want))) <= RTOL * float(np.max(np.abs(want))), k


def test_a_planar_loop_beside_a_spatial_joint_drops_the_row_along_its_hinges(tmp_path):
    """tests/data/mjcf_bad_dependent.xml (refused before item 8): a four-bar whose hinges are along the world's y,
    in the spatial form because of a pendulum turning about x. Its connect joins a body under the crank to one
    under the world, so its frame is the world's, and the row dropped is y."""
    out = tmp_path / "dep.toml"
    assert cli.main(["import", str(Path(__file__).parent / "data" / "mjcf_bad_dependent.xml"),
                     "--output", str(out)]) == 0
    (loop,) = tomllib.loads(out.read_text())["loop"]
    assert loop["frame"] == "base" and loop["rows"] == ["x", "z"]


def test_the_cassie_leg_takes_the_foot_rows_in_the_tarsus_frame(tmp_path):
    """Cassie's left leg (pelvis fixed): the hips turn the tarsus, so the foot four-bar's out-of-plane row is
    identically zero in the tarsus's axes only (docs/plans/issue23.md, item 8: measured in the world it moves from
    (0, -1, 0) to (-0.34, 0.90, 0.28)). Needs ball joints inside loops (issue 23 item 6): skipped until they import."""
    out = tmp_path / "leg.toml"
    try:
        text, _ = mjcf_import.convert(FOOT.parent / "left_leg.xml", keyframe="home", where=str(out))
    except SpecError as exc:
        if "(ball)" in str(exc):
            pytest.skip("ball joints inside loops are not imported yet (issue 23 item 6)")
        raise
    foot = [lp for lp in tomllib.loads(text)["loop"] if lp["a"].startswith("left_plantar_rod")]
    assert len(foot) == 1 and foot[0]["frame"].startswith("left_tarsus") and len(foot[0]["rows"]) == 2
