"""test_identify_inertial.py - `ccgen identify --inertial` end to end on issue 25's oracle plants.

The plants (tests/ident_plants.py) are the built-ins with every inertial parameter changed by 5-25% and a
payload, run under the nominal model's PD + gravity compensation at 1 kHz with zero-order hold; the exact log
and the noisy one (4096-count encoder, 1% torque noise). The identified file is judged by the independent
model (tests/ident_models.py, numpy) on a held-out trajectory: ident_plants.validation_error. The nominal
model's error there is 22% (RPDR), 24% (Delta). Also: the refusals, the ZOH alignment, the massless links.
"""
from __future__ import annotations

import time

import numpy as np
import pytest

import ident_plants as ip
from helpers import ccgen

WHICH = ["rpdr", pytest.param("delta", marks=pytest.mark.slow)]
# the targets: exact log (what is left is the differentiation's error) and noisy log
TARGET = {"exact": 5e-4, "noisy": 5e-3}
# the issue: under a minute each. Measured on this shared 2-core VM: RPDR ~2 s, Delta ~6 s (the regressor
# at the samples, and the consistent fit's barrier method, ~2 s)
TIME_LIMIT_S = {"rpdr": 60.0, "delta": 60.0}


@pytest.fixture(scope="module", params=WHICH)
def setup(request, tmp_path_factory):
    which = request.param
    d = tmp_path_factory.mktemp(f"idinert_{which}")
    plant = ip.make_plant(which, d)
    paths = ip.write_logs(plant, d)
    return {"plant": plant, "dir": d, "paths": paths, "u_true": ip.true_torque(plant), "results": {}}


def _identify(setup, kind: str, *extra):
    d, paths = setup["dir"], setup["paths"]
    out = d / f"identified_{kind}.toml"
    t0 = time.perf_counter()
    r = ccgen("identify", paths["experiment"], "--data", paths[kind], "--inertial", "--output", out, *extra,
              cwd=d, timeout=300)
    return r, out, time.perf_counter() - t0


@pytest.mark.parametrize("kind", ["exact", "noisy"])
def test_identified_file_meets_the_target(setup, kind):
    """The identified file loads, generates (validation_error compiles it) and predicts the true plant's u on
    the held-out trajectory within the issue's target; the run takes under a minute."""
    plant = setup["plant"]
    r, out, seconds = _identify(setup, kind)
    assert r.returncode == 0, r.stderr
    for word in ("condition number", "relative residual", "cutoff", "decimation", "+-"):
        assert word in r.stderr, (word, r.stderr)
    assert "consistent fit stopped" not in r.stderr       # the barrier method reached its gap tolerance
    if plant.which == "delta":      # its translating frames are massless in the file: kept so, not fitted
        import tomllib
        masses = {lk["name"]: lk["mass"] for lk in tomllib.loads(out.read_text())["link"]}
        assert masses["frame_x"] == masses["frame_y"] == 0.0 and "frame_x, frame_y" in r.stderr
    err = ip.validation_error(out, plant, setup["dir"], setup["u_true"])
    setup["results"][kind] = err                    # reused by the ZOH test: the same command on the same log
    nominal = ip.validation_error(plant.nominal, plant, setup["dir"], setup["u_true"])
    print(f"\n{plant.which} {kind}: validation error {err:.3g} (nominal {nominal:.3g}), {seconds:.1f} s\n{r.stderr}")
    assert nominal > 0.15                   # the oracle's baseline: the nominal is 22-24% off
    assert err <= TARGET[kind], (err, nominal)
    assert seconds < TIME_LIMIT_S[plant.which] + 30     # + the first compile of the nominal library, fresh cache


def test_zoh_alignment_matters_on_the_exact_log(setup):
    """Without the half-sample alignment of u the exact log's fit is floored by the ZOH's half-period lag
    (the oracle measured 1.4e-3 for the true plant's residual): the identified file is then worse than with
    it, by at least a factor 3 (with it the floor is 5.4e-6). The alignment is the same code for every
    mechanism: the RPDR shows it."""
    plant = setup["plant"]
    if plant.which != "rpdr":
        pytest.skip("the alignment is the same for every mechanism")
    r, out, _ = _identify(setup, "exact", "--no-zoh")
    assert r.returncode == 0, r.stderr
    err_off = ip.validation_error(out, plant, setup["dir"], setup["u_true"])
    if "exact" in setup["results"]:
        err_on = setup["results"]["exact"]
    else:
        r, out, _ = _identify(setup, "exact")
        err_on = ip.validation_error(out, plant, setup["dir"], setup["u_true"])
    print(f"\n{plant.which} exact: zoh off {err_off:.3g}, on {err_on:.3g}")
    assert err_on * 3 < err_off


def test_refusals(setup, tmp_path):
    """A broken log, a failed run's status rows, a log of another mechanism, an unexciting log: exit 2 with a
    message naming the problem."""
    if setup["plant"].which != "rpdr":
        pytest.skip("the readers are the same for every mechanism")
    d, paths = setup["dir"], setup["paths"]
    exp = paths["experiment"]
    bad = ip.bad_logs(paths["exact"], tmp_path)
    for name, path in bad.items():
        r = ccgen("identify", exp, "--data", path, "--inertial", "--output", tmp_path / "x.toml", cwd=tmp_path)
        assert r.returncode == 2 and "Traceback" not in r.stderr, (name, r.stderr)
    lines = paths["exact"].read_text().splitlines()
    head = lines[0].split(",")
    assert head[-1] == "status"
    st = [lines[0]] + lines[1:200] + [",".join(lines[200].split(",")[:-1] + ["3"])] + lines[201:]
    (tmp_path / "status.csv").write_text("\n".join(st) + "\n")
    r = ccgen("identify", exp, "--data", tmp_path / "status.csv", "--inertial", "--output", tmp_path / "x.toml",
              cwd=tmp_path)
    assert r.returncode == 2 and "non-zero status" in r.stderr and "line 201" in r.stderr, r.stderr
    wide = [",".join(h for h in head) + ",q3"] + [ln + ",0" for ln in lines[1:]]
    (tmp_path / "wide.csv").write_text("\n".join(wide) + "\n")
    r = ccgen("identify", exp, "--data", tmp_path / "wide.csv", "--inertial", "--output", tmp_path / "x.toml",
              cwd=tmp_path)
    assert r.returncode == 2 and "not of this mechanism" in r.stderr, r.stderr
    # a log that holds still (the first row repeated for 3 s; the cutoff given, the automatic one would need
    # a longer log): gravity alone, no base parameter of the velocities and accelerations excited
    rows = [ln.split(",") for ln in lines[1:]]
    still = [lines[0]] + [",".join([repr(k / 1000.0), *rows[0][1:]]) for k in range(3000)]
    (tmp_path / "still.csv").write_text("\n".join(still) + "\n")
    r = ccgen("identify", exp, "--data", tmp_path / "still.csv", "--inertial", "--output", tmp_path / "x.toml",
              "--cutoff", "20", cwd=tmp_path)
    assert r.returncode == 2 and ("condition number" in r.stderr or "excite" in r.stderr), r.stderr
    assert not (tmp_path / "x.toml").exists()


def test_adapter_names_and_status(setup):
    """LibRegressor maps lib.regressor's names to kinds and links, and reports a failed row's status."""
    from codegen.identification.inertial import LibRegressor
    if setup["plant"].which != "rpdr":
        pytest.skip("one mechanism suffices")
    lib = ip.library("rpdr", setup["dir"])
    reg = LibRegressor(lib)
    assert reg.names[:4] == ["m", "mcx", "mcy", "Izz"] and reg.links[0] == reg.links[3]
    from codegen.spec.mechanism import load
    assert reg.names[-1] == "Im" and reg.links[-1] in {j.name for j in load("rpdr").joints}
    q = np.array([[0.9, 2.2], [np.nan, 2.2]])
    Y, st = reg.evaluate(q, np.zeros((2, 2)), np.zeros((2, 2)))
    assert st[0] == 0 and st[1] != 0
