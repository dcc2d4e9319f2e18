"""test_api_identification.py - cg.identify_inertial and cg.excite (issue 25, item 5) against their commands.

The API is the library function each command calls, so on the same input it must give the same numbers:
cg.identify_inertial on the oracle's RPDR plant (tests/ident_plants.py: the built-in changed 5-25% with a
payload, its exact log) against the file `ccgen identify --inertial` writes from that log, and cg.excite on
the paper's experiment against `ccgen excite`'s trajectory file. The identified parameters are also judged
from the outside (the independent model's validation error, the issue's 0.05% on an exact log), and the
refusals: an output that is one of the inputs, an output that is a directory, a bad region or limit.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import codegen as cg
import ident_plants as ip
from codegen.spec.errors import SpecError
from helpers import ccgen

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "experiments" / "paper.toml"


@pytest.fixture(scope="module")
def rpdr(tmp_path_factory):
    d = tmp_path_factory.mktemp("api_ident_rpdr")
    plant = ip.make_plant("rpdr", d)
    paths = ip.write_logs(plant, d)
    return {"plant": plant, "dir": d, "paths": paths}


def _numbers(text: str) -> dict[str, float]:
    """Every link's and joint's inertial numbers of a mechanism file, by name."""
    data = tomllib.loads(text)
    out = {}
    for lk in data["link"]:
        out[f"{lk['name']}.mass"] = lk["mass"]
        out[f"{lk['name']}.inertia"] = lk["inertia"]
        com = lk["com"] if isinstance(lk["com"], list) else [lk["com"], 0.0]
        out[f"{lk['name']}.cx"], out[f"{lk['name']}.cy"] = com
    for j in data["joint"]:
        if "motor_inertia" in j:
            out[f"{j['name']}.Im"] = j["motor_inertia"]
    return out


@pytest.mark.slow          # ~15 s: the plant's runs, the identification twice, two compiles of identified files
def test_identify_inertial_equals_the_command(rpdr, tmp_path):
    d, paths, plant = rpdr["dir"], rpdr["paths"], rpdr["plant"]
    exp = cg.load_experiment(paths["experiment"])
    out_api = tmp_path / "api.toml"
    res = cg.identify_inertial(exp, [paths["exact"]], output=out_api)
    out_cli = tmp_path / "cli.toml"
    r = ccgen("identify", paths["experiment"], "--data", paths["exact"], "--inertial", "--output", out_cli,
              cwd=d, timeout=300)
    assert r.returncode == 0, r.stderr
    api_text, cli_text = out_api.read_text(), out_cli.read_text()
    assert api_text == res.text
    # the same route on the same log: the same numbers (the header's comment names the log path as given,
    # which is the same here; compare the numbers too, so a formatting change cannot hide a difference)
    a, c = _numbers(api_text), _numbers(cli_text)
    # to 1e-9, not the bit: in this test worker the last bits may differ from the command's process (see
    # test_excite_equals_the_command); the barrier method's gap is 1e-8 of a chi-square, far coarser than that
    assert a.keys() == c.keys() and all(np.allclose(a[k], c[k], rtol=1e-9, atol=0) for k in a), \
        {k: (a[k], c[k]) for k in a if not np.allclose(a[k], c[k], rtol=1e-9, atol=0)}
    # and the numbers are right, by the independent model: the 0.05% on an exact log (measured 1.4e-6)
    u_true = ip.true_torque(plant)
    err = ip.validation_error(out_api, plant, d, u_true)
    assert err < 5e-4, err
    # the result's statistics are the fit's: 11 base parameters for the RPDR (the oracle's count)
    assert res.fit.beta.size == 11 and res.fit.std.shape == (11,) and len(res.base_text) == 11
    assert np.isfinite(res.fit.condition) and res.fit.relative_rms < 1e-3
    # a Log object is taken as well as a path: the same file
    from codegen.identification.inertial import read_inertial_log
    res2 = cg.identify_inertial(exp, [read_inertial_log(exp, paths["exact"])])
    assert res2.text == res.text


def test_identify_inertial_refusals(tmp_path):
    """Checked before any fit: an output that is an input or a directory; then a log without its u columns."""
    exp = cg.load_experiment(PAPER)
    log = tmp_path / "run.csv"            # the layout's header and rows; without u1, u2 (read: refused)
    rows = [f"{k / 1000!r},0.1,2.5,0,0" for k in range(50)]
    log.write_text("t,q1,q2,qd1,qd2\n" + "\n".join(rows) + "\n")
    before = log.read_bytes()
    with pytest.raises(SpecError, match="same file as the input"):
        cg.identify_inertial(exp, [log], output=log)                      # over the log
    assert log.read_bytes() == before
    with pytest.raises(SpecError, match="same file as the input"):
        cg.identify_inertial(exp, [log], output=PAPER)                    # over the experiment
    with pytest.raises(SpecError, match="same file as the input"):
        cg.identify_inertial(exp, [log], output=exp.mech.path)            # over its mechanism file
    with pytest.raises(SpecError, match="directory"):
        cg.identify_inertial(exp, [log], output=tmp_path)                 # a directory
    with pytest.raises(SpecError, match="single path"):
        cg.identify_inertial(exp, str(log))                                # a path, not a sequence of them
    with pytest.raises(SpecError, match="no logs"):
        cg.identify_inertial(exp, [])
    with pytest.raises(SpecError, match="u1"):
        cg.identify_inertial(exp, [log], output=tmp_path / "x.toml")
    assert not (tmp_path / "x.toml").exists()


@pytest.mark.slow          # ~10 s: two designs
def test_excite_equals_the_command(tmp_path):
    """cg.excite writes the bytes `ccgen excite` writes (in a process of its own), and its result holds what
    it wrote (RPDR: ~2 s each)."""
    out_api, out_cli = tmp_path / "api.csv", tmp_path / "cli.csv"
    exp = cg.load_experiment(PAPER)
    res = cg.excite(exp, output=out_api, harmonics=3, samples=100, maxiter=60)
    r = ccgen("excite", PAPER, "--output", out_cli, "--harmonics", "3", "--samples", "100", "--maxiter", "60",
              cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out_api.read_text() == res.csv()
    # the bytes: cg.excite in a process of its own, as the command runs. In this long-lived test worker the
    # in-process design differed once (the full suite's run, never alone): a last-bit difference, likely a
    # BLAS kernel's result depending on its arrays' memory alignment, that SLSQP's 60 iterations amplify
    import subprocess
    import sys
    out_sub = tmp_path / "sub.csv"
    code = ("import codegen as cg; cg.excite(cg.load_experiment(%r), output=%r, harmonics=3, samples=100, "
            "maxiter=60)" % (str(PAPER), str(out_sub)))
    sub = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert sub.returncode == 0, sub.stderr
    assert out_sub.read_text() == out_cli.read_text()
    data = np.loadtxt(out_api, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, 1:3], np.array([[float(f"{v:.17g}") for v in row] for row in res.q]))
    # the command prints the API's condition numbers (4 significant digits)
    # the command's printed condition number beats the plain multi-sine's it prints beside it
    printed = float(r.stderr.split("condition number ")[1].split()[0])
    plain = float(r.stderr.split("multi-sine of the same amplitude: ")[1].split(")")[0])
    assert printed < plain
    assert res.design.condition <= res.design.baseline_condition
    # the trajectory stays in the default region (the paper's box D, degrees) the API took
    box = np.radians([[-30.0, 30.0], [120.0, 180.0]])      # codegen/certification/certify.py's DEFAULT_REGIONS
    assert np.all(res.q >= box[:, 0]) and np.all(res.q <= box[:, 1])


def test_excite_refusals(tmp_path):
    exp = cg.load_experiment(PAPER)
    with pytest.raises(SpecError, match="same file as the input"):
        cg.excite(exp, output=PAPER)
    with pytest.raises(SpecError, match="region: expected 4 numbers"):
        cg.excite(exp, region=(-30, 30))
    with pytest.raises(SpecError, match="region: expected numbers"):
        cg.excite(exp, region=("a", "b", "c", "d"))
    with pytest.raises(SpecError, match="harmonics"):
        cg.excite(exp, harmonics=0)
    with pytest.raises(SpecError, match="duration"):
        cg.excite(exp, duration=-1.0)
    with pytest.raises(SpecError, match="qd_max"):
        cg.excite(exp, qd_max=[1.0, -2.0])
    with pytest.raises(SpecError, match="box"):       # every max must exceed its min
        cg.excite(exp, region=(30, -30, 120, 180))
    assert not list(tmp_path.iterdir())
