"""test_identify_user_file.py - issue 25's acceptance on a user-written mechanism file, not a built-in.

The file (NOMINAL, written by hand here) is a planar five-bar whose geometry is not the RPDR's: base joints
0.22 m apart (the RPDR's 0.3048), arms of 0.25 and 0.30 m, forearms of 0.34 and 0.28 m (the RPDR's are equal
in pairs), other masses, centres of mass, inertias and motor inertias, its own link and joint names. Its test
plant (tests/ident_file_plant.make_file_plant) changes every inertial number 5-25% and folds a 0.35 kg payload
into the tip of fore_a, where the loop closes; the true torques come from the independent generic planar
model (tests/ident_models.FileModel: tests/numeric_generic.py, numpy). The runs and logs are the oracle's
(ident_plants.write_logs: PD + nominal gravity at 1 kHz, ZOH, a 4096-count encoder and 1% torque noise).

Judged as the issue says: the identified file (`ccgen identify --inertial`) compiles and predicts the true
plant's u on a held-out trajectory within 0.05% (exact log) and 0.5% (noisy), under a minute, while the
nominal file misses by more than 20%; and `ccgen excite` on the file designs a trajectory inside the box,
within the printed limits by the independent model, whose condition number, recomputed here, is below a
plain multi-sine's of the same amplitude built here. Measured (2-core VM): nominal 33.5%, exact 1.1e-6,
noisy 2.2e-4, identification 3-4 s each.
"""
from __future__ import annotations

import time
import tomllib

import numpy as np
import pytest

import ident_file_plant as ifp
import ident_models as im
import ident_plants as ip
from helpers import ccgen
from test_excite import _cond, _limits, _plain

pytestmark = pytest.mark.slow      # the module's fixture alone is ~25 s: two runs, the oracle's true torques

NOMINAL = """\
# A user's planar five-bar (issue 25's acceptance test): asymmetric arms and base, two motors. SI units.
name = "userfb"
description = "an asymmetric planar five-bar, two motors"
gravity = [0.0, -9.81]
singular_det_tol = 1e-4

[[link]]
name = "upper_a"
mass = 0.31
length = 0.25
com = 0.11
inertia = 2.1e-3

[[link]]
name = "upper_b"
mass = 0.27
length = 0.30
com = 0.16
inertia = 2.9e-3

[[link]]
name = "fore_a"
mass = 0.22
length = 0.34
com = 0.19
inertia = 2.4e-3

[[link]]
name = "fore_b"
mass = 0.19
length = 0.28
com = 0.12
inertia = 1.6e-3

[[joint]]
name = "qa"
link = "upper_a"
parent = "base"
position = [0.0, 0.0]
actuated = true
motor_inertia = 2.5e-3

[[joint]]
name = "qb"
link = "upper_b"
parent = "base"
position = [0.22, 0.0]
actuated = true
motor_inertia = 4.0e-3

[[joint]]
name = "pa"
link = "fore_a"
parent = "upper_a"
actuated = false

[[joint]]
name = "pb"
link = "fore_b"
parent = "upper_b"
actuated = false

[[loop]]
a = "fore_a"
b = "fore_b"

[assembly]
det_sign = 1
"""
# the box (deg per motor): the file assembles on its det_sign branch everywhere in it, |det psi_q'| >= 0.056
# there on a 41 x 41 grid (the guard is 1e-4)
BOX_DEG = ((-25.0, 30.0), (120.0, 175.0))
REGION = "-25,30,120,175"
GAINS = (20.0, 0.8)          # Kp N m/rad, Kv N m s/rad: the RPDR's, a five-bar of similar size and mass
PAYLOAD = (0.35, "fore_a")   # kg at fore_a's tip: with the 5-25% changes the nominal misses u by 33%
TARGET = {"exact": 5e-4, "noisy": 5e-3}      # the 0.05% and 0.5%
TIME_LIMIT_S = 60.0          # the issue: under a minute (measured 3-4 s, + the nominal's first compile)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("user_file")
    nominal = d / "userfb.toml"
    nominal.write_text(NOMINAL, encoding="utf-8")
    plant = ifp.make_file_plant(nominal, d, BOX_DEG, GAINS, PAYLOAD)
    plant_lib = ip.library(plant.toml, d)
    paths = ip.write_logs(plant, d, plant_lib=plant_lib)
    return {"plant": plant, "dir": d, "paths": paths, "plant_lib": plant_lib, "u_true": ip.true_torque(plant)}


def test_the_plant_file_is_its_independent_model(setup):
    """The runs integrate the compiled plant file; it must be the numpy model's plant: D, C q̇, g and u agree
    at 40 random box states to rounding (1e-12 relative: measured 4e-16 to 1.6e-15; a wrong inertia or
    com would show at the perturbations' 5%)."""
    errs = ip.agreement(setup["plant"], setup["plant_lib"])
    assert errs["status"] == 0 and max(errs[k] for k in ("D", "Cqd", "g", "u")) < 1e-12, errs


@pytest.mark.parametrize("kind", ["exact", "noisy"])
def test_identify_the_user_file(setup, kind):
    plant, d, paths = setup["plant"], setup["dir"], setup["paths"]
    out = d / f"identified_{kind}.toml"
    t0 = time.perf_counter()
    r = ccgen("identify", paths["experiment"], "--data", paths[kind], "--inertial", "--output", out, cwd=d,
              timeout=300)
    seconds = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr
    assert "11 base parameters" in r.stderr, r.stderr      # a five-bar's count, as the RPDR's (the oracle's 11)
    data = tomllib.loads(out.read_text())
    assert data["name"] == "userfb" and {lk["name"] for lk in data["link"]} == {"upper_a", "upper_b", "fore_a",
                                                                               "fore_b"}
    for lk in data["link"]:      # physically consistent: planar pseudo-inertia PD is m > 0 and I about com > 0
        assert lk["mass"] > 0 and lk["inertia"] > 0, lk
    assert all(j["motor_inertia"] > 0 for j in data["joint"] if "motor_inertia" in j)
    # validation_error generates and compiles the identified file (ccgen's library route) and runs its
    # inverse dynamics along the held-out trajectory, against the independent model's torques
    err = ip.validation_error(out, plant, d, setup["u_true"])
    nominal = ip.validation_error(plant.nominal, plant, d, setup["u_true"])
    print(f"\nuserfb {kind}: validation error {err:.3g} (nominal {nominal:.3g}), {seconds:.1f} s\n{r.stderr}")
    assert nominal > 0.2                    # the nominal is far off (measured 33.5%), as the issue asks
    assert err <= TARGET[kind], (err, nominal)
    assert seconds < TIME_LIMIT_S


def test_excite_the_user_file(setup, tmp_path):
    """`ccgen excite` on the user's file (its experiment): in the box, within the printed velocity and torque
    limits by the independent model, above the det guard, and better conditioned than a plain multi-sine of
    the same amplitude, both recomputed here."""
    paths, plant = setup["paths"], setup["plant"]
    out = tmp_path / "traj.csv"
    r = ccgen("excite", paths["experiment"], "--output", out, "--region", REGION, cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    n = 2
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    q, qd, qdd = data[:, 1:1 + n], data[:, 1 + n:1 + 2 * n], data[:, 1 + 2 * n:]
    box = np.radians(np.array(BOX_DEG))
    assert np.all(q >= box[:, 0]) and np.all(q <= box[:, 1])
    qd_max, u_max, guard, c_printed, _ = _limits(r.stderr)
    # the printed limits are rounded to 4 significant digits: 1e-3 relative slack covers it
    assert np.all(np.abs(qd) <= qd_max * (1 + 1e-3))
    model = im.FileModel(plant.nominal)          # the NOMINAL file's independent model: the design's limits
    rows = range(0, len(data), 50)               # 200 points over the period (the design checked 2000)
    u, det = [], []
    for k in rows:
        m = model.model(q[k], qd[k])
        u.append(m["D"] @ qdd[k] + m["Cqd"] + m["g"])
        det.append(m["det"])
    assert np.all(np.abs(np.array(u)) <= u_max * (1 + 1e-3))
    assert np.all(np.abs(det) >= guard)
    # the condition numbers, recomputed: the designed trajectory's and the plain multi-sine's (test_excite's
    # construction: Schroeder phases per joint, the same per-joint amplitude about the box centre)
    from codegen.identification.base_params import mechanism_base_parameters
    from codegen.spec.mechanism import load
    lib = ip.library(plant.nominal, setup["dir"])
    K = mechanism_base_parameters(load(plant.nominal), lib).K
    sub = data[::25]
    Y, st = lib.regressor(*(np.ascontiguousarray(x) for x in (sub[:, 1:3], sub[:, 3:5], sub[:, 5:7])))
    assert np.all(st == 0)
    designed = _cond(Y, K)
    center = box.mean(axis=1)
    amp = np.max(np.abs(q - center), axis=0)
    t = sub[:, 0]
    dt = 1e-4          # the plain multi-sine's q̇, q̈ by central differences of its q: O(dt²) = 1e-8 relative
    qp = [_plain(t + k * dt, center, amp, 5, 10.0) for k in (-1, 0, 1)]
    Yp, stp = lib.regressor(np.ascontiguousarray(qp[1]), (qp[2] - qp[0]) / (2 * dt),
                            (qp[2] - 2 * qp[1] + qp[0]) / dt ** 2)
    assert np.all(stp == 0)
    plain = _cond(Yp, K)
    print(f"\nuserfb excite: designed {designed:.4g}, plain {plain:.4g} (printed {c_printed:.4g})\n{r.stderr}")
    # a clear win (a factor 1.5, as test_excite asks of the built-ins), and the printed number is this
    # trajectory's to 10% (the command's 200 samples against 400 here)
    assert designed < plain / 1.5, (designed, plain)
    assert abs(c_printed - designed) < 0.1 * designed
