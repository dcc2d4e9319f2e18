"""The documented Python API: the README's session as printed, cheap imports, typed results, the manifest."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def readme_session() -> str:
    """The README's Python session: its one ```python block after '## Python'."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("\n## Python\n"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_session_runs_as_printed(tmp_path):
    """Run in a fresh interpreter from an empty folder; then check its results against the paper's numbers."""
    code = readme_session() + (
        "import json\n"
        "print(json.dumps({'status': out['status'].tolist(), 'D': out['D'].tolist(), 'g': out['g'].tolist(),"
        " 'qp': out['qp'].tolist(), 'qddot': qddot.tolist(), 'fd_status': status.tolist(), 'u': u.tolist(),"
        " 'id_status': id_status.tolist(),"
        " 'n': len(run.t), 'q_end': run.q[-1].tolist(), 'run_status': run.status.tolist()[-1]}))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["status"] == [0] and got["fd_status"] == [0]
    D = np.array(got["D"][0])
    assert np.allclose(D, D.T, rtol=0, atol=1e-15) and np.all(np.linalg.eigvalsh(D) > 0)  # an inertia matrix
    # At rest with u = 0 the arms fall: D q̈ = -g, an identity independent of how D and g were computed.
    assert np.allclose(D @ np.array(got["qddot"][0]), -np.array(got["g"][0]), rtol=1e-9, atol=1e-12)
    # and inverse dynamics takes that q̈ back to the u = 0 it came from (|g| ~ 1 N m: rounding of the solve)
    assert got["id_status"] == [0] and np.allclose(got["u"][0], 0.0, rtol=0, atol=1e-12)
    assert got["qp"][0][:2] == pytest.approx(np.radians([30.0, 180.0]).tolist(), abs=1e-15)
    from codegen.spec import experiment
    exp = experiment.load(ROOT / "experiments" / "paper.toml")
    assert got["n"] == exp.n_samples == 2001          # 2 s at 1 kHz, both ends included
    # The paper's run settles at its goal (30, 180) deg within the steady-state error friction leaves (< 2 deg).
    assert np.degrees(got["q_end"]) == pytest.approx([30.0, 180.0], abs=2.0)
    header = (tmp_path / "paper.csv").read_text().splitlines()[0]
    assert header == "t,q1,q2,qd1,qd2,u1,u2,status"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["build", "paper.csv"]


def test_build_is_typed_and_documented():
    import codegen as cg
    assert "derive" in cg.build.__doc__.lower() and "workdir" in cg.build.__doc__
    model = cg.build(cg.load_mechanism("rpdr"))
    assert isinstance(model, cg.Model) and (model.n, model.n_full) == (2, 4)
    out = model.eval(np.zeros((3, 2)) + np.radians([30.0, 180.0]), np.zeros((3, 2)))
    assert {k: v.shape for k, v in out.items()} == {"qp": (3, 4), "D": (3, 2, 2), "Cqdot": (3, 2), "g": (3, 2),
                                                     "status": (3,)}


@pytest.mark.parametrize("bad, message", [({"real": "half"}, "real"), ({"assembly": "left"}, "assembly")])
def test_build_refuses_unknown_options(bad, message):
    import codegen as cg
    with pytest.raises(cg.SpecError, match=message):
        cg.build(cg.load_mechanism("rpdr"), **bad)


def test_unknown_experiment_name_lists_the_shipped_ones():
    import codegen as cg
    with pytest.raises(cg.SpecError, match="paper_ideal"):
        cg.load_experiment("no_such_run")


HEAVY = ("sympy", "casadi")


def test_loading_an_experiment_and_a_built_model_imports_neither_sympy_nor_casadi(tmp_path):
    code = ("import sys, numpy as np, codegen as cg\n"
            "exp = cg.load_experiment('paper')\n"
            "model = cg.build(exp.mech)\n"
            "model.eval(np.radians([[30.0, 180.0]]), np.zeros((1, 2)))\n"
            "run = cg.simulate(exp, model)\n"
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"


def test_a_users_mechanism_is_rebuilt_exactly_when_its_manifest_says(tmp_path):
    """Change nothing: reused. Change a mass, the options, a generated file: regenerated, each for its reason."""
    import codegen as cg
    src = (ROOT / "tests" / "data" / "mylink.toml").read_text()
    path = tmp_path / "mylink.toml"
    path.write_text(src)
    said: list[str] = []
    cg.build(cg.load_mechanism(path), workdir=tmp_path, progress=said.append)
    assert any("generating" in s for s in said)
    said.clear()
    cg.build(cg.load_mechanism(path), workdir=tmp_path, progress=said.append)
    assert not any("generating" in s for s in said)             # current: not derived again
    cg.build(cg.load_mechanism(path), workdir=tmp_path, real="float", progress=said.append)
    assert any("options" in s for s in said)
    said.clear()
    path.write_text(re.sub(r"mass = ([0-9.]+)", lambda m: f"mass = {float(m.group(1)) * 2}", src, count=1))
    cg.build(cg.load_mechanism(path), workdir=tmp_path, progress=said.append)
    assert any("mechanism_digest" in s for s in said)
    said.clear()
    model_c = next((tmp_path / "generated").glob("*/*_model.c"))
    model_c.write_text(model_c.read_text() + "\n/* edited by hand */\n")
    cg.build(cg.load_mechanism(path), workdir=tmp_path, progress=said.append)
    assert any("changed after generation" in s for s in said)
    assert "edited by hand" not in model_c.read_text()


def test_the_cli_runs_a_built_model_without_sympy_or_casadi(tmp_path):
    """`ccgen simulate` and `ccgen eval` of a built-in: every parser is registered, none of them derives."""
    out = tmp_path / "run.csv"
    code = ("import sys\nfrom codegen import cli\n"
            f"rc = cli.main(['simulate', '--experiment', 'paper', '--output', {str(out)!r}])\n"
            f"print(rc, sorted(m for m in {HEAVY!r} if m in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "0 []"
    assert out.read_text().startswith("t,q1,q2,")


def test_every_builtins_generated_folder_ships_as_a_package():
    """pyproject lists codegen.generated.<m> for each built-in (else setuptools warns and may drop it)."""
    import tomllib
    from codegen.spec.mechanism import builtin_names
    packages = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    assert {f"codegen.generated.{m}" for m in builtin_names()} <= set(packages)


def test_a_users_file_evaluated_in_the_checkout_leaves_the_committed_tree_alone(tmp_path):
    """From ccgen's own checkout, ./generated is the built-ins' committed tree: a user's file (and a
    mechanism of a built-in's name that is not the built-in) goes to build/generated instead, and works."""
    import codegen as cg
    src = (ROOT / "tests" / "data" / "mylink.toml").read_text().replace('name = "mylink"', 'name = "rpdr"')
    path = tmp_path / "rpdr.toml"
    path.write_text(src)                         # a 1-DOF "rpdr": same name as the built-in, another mechanism
    before = sorted(p.name for p in (ROOT / "generated").iterdir())
    model = cg.build(cg.load_mechanism(path), workdir=ROOT)
    assert (model.n, model.n_full) == (1, 3)
    assert sorted(p.name for p in (ROOT / "generated").iterdir()) == before
    assert (ROOT / "build" / "generated" / "rpdr" / "manifest.json").is_file()
    assert cg.build(cg.load_mechanism("rpdr"), workdir=ROOT).n == 2      # the built-in is still the built-in


PICKLE_Q = [[-0.4537856055185257, 2.129301687433082], [0.3, 2.5]]       # rad: the paper's start, another point


def _evaluated(model) -> dict:
    q = np.array(PICKLE_Q[: 1] if model.n == 1 else PICKLE_Q)[:, : model.n].copy()
    out = model.eval(q, np.full_like(q, 0.25))
    return {k: v.tolist() for k, v in out.items()}


@pytest.mark.parametrize("spec", ["rpdr", "mylink.toml"])
def test_a_model_pickles_and_evaluates_identically_in_another_process(tmp_path, spec):
    """Issue 21 item 8: pickle.dumps(model) raised "Can't pickle local object 'CDLL...'".

    Unpickled in a fresh interpreter, the model loads the same content-addressed library from its workdir
    and gives bit-identical results (==, no tolerance: the same compiled code on the same inputs)."""
    import pickle

    import codegen as cg
    if spec.endswith(".toml"):       # a user's mechanism: generated into tmp_path/generated
        (tmp_path / spec).write_bytes((ROOT / "tests" / "data" / spec).read_bytes())
        spec = str(tmp_path / spec)
    model = cg.build(cg.load_mechanism(spec), workdir=tmp_path)
    same = pickle.loads(pickle.dumps(model))
    assert same.library.path == model.library.path and _evaluated(same) == _evaluated(model)
    (tmp_path / "model.pickle").write_bytes(pickle.dumps(model))
    code = ("import json, pickle, sys\nsys.path.insert(0, sys.argv[2])\nfrom test_api import _evaluated\n"
            "m = pickle.loads(open(sys.argv[1], 'rb').read())\n"
            "print(json.dumps({'path': str(m.library.path), 'out': _evaluated(m)}))\n")
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path / "model.pickle"), str(ROOT / "tests")],
                       cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert got["path"] == str(model.library.path)             # reloaded, not rebuilt elsewhere
    assert got["out"] == _evaluated(model)


def test_unpickling_a_model_whose_workdir_is_gone_says_so(tmp_path):
    import pickle
    import shutil

    import codegen as cg
    from codegen.spec.errors import SpecError
    work = tmp_path / "w"
    model = cg.build(cg.load_mechanism("rpdr"), workdir=work)
    data = pickle.dumps(model)
    shutil.rmtree(work)
    with pytest.raises(SpecError, match="workdir .* does not exist here"):
        pickle.loads(data)


# ---- the analyses: each API function gives what its command gives ------------------------------------

PAPER = ROOT / "experiments" / "paper.toml"


def _cli(capsys, *args: str) -> str:
    """`ccgen args` in this process (exit 0 asserted); its stdout."""
    from codegen import cli
    capsys.readouterr()
    assert cli.main([str(a) for a in args]) == 0, capsys.readouterr().err
    return capsys.readouterr().out


def test_certify_gives_the_clis_json(capsys):
    """A small region around the paper's goal, two runs: the same report as `ccgen certify --json` (but for
    the time it took)."""
    import codegen as cg
    from codegen.certification.certify import json_report
    assert "Theorem 2.1" in cg.certify.__doc__
    region = (20.0, 40.0, 170.0, 190.0)
    cli_report = json.loads(_cli(capsys, "certify", PAPER, "--region=20,40,170,190", "--trials", "2", "--json"))
    report = cg.certify(cg.load_experiment(PAPER), region, trials=2)
    assert report["certified"] is True
    api_report = json.loads(json_report(report))
    assert cli_report.pop("seconds") >= 0 and api_report.pop("seconds") >= 0
    assert api_report == cli_report


def test_singularities_gives_the_clis_map(capsys, tmp_path):
    import codegen as cg
    _cli(capsys, "singularities", "rpdr", "--output", tmp_path / "cli.json")
    cli_map = json.loads((tmp_path / "cli.json").read_text(encoding="utf-8"))
    result = cg.singularities(cg.load_mechanism("rpdr"), plot=tmp_path / "fig6.png")
    assert (tmp_path / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from codegen.certification.singularities import map_json
    api_map = json.loads(map_json(result))
    assert cli_map.pop("runtime_s") >= 0 and api_map.pop("runtime_s") >= 0
    assert api_map == cli_map and len(api_map["type2_points"]) == 2


def test_export_mjcf_writes_the_clis_bytes(capsys, tmp_path):
    import codegen as cg
    _cli(capsys, "export", "fourbar", "--output", tmp_path / "cli.xml")
    assert cg.export_mjcf(cg.load_mechanism("fourbar"), tmp_path / "api.xml") == tmp_path / "api.xml"
    assert (tmp_path / "api.xml").read_bytes() == (tmp_path / "cli.xml").read_bytes()
    mech = cg.load_mechanism(ROOT / "tests" / "data" / "mylink.toml")
    with pytest.raises(cg.SpecError):               # never over the mechanism's own file
        cg.export_mjcf(mech, ROOT / "tests" / "data" / "mylink.toml")


def test_run_sweep_writes_the_clis_rows(capsys, tmp_path):
    """Two runs in this process, from the file's path and from the loaded sweep: the CLI's CSV, byte for byte."""
    import codegen as cg
    from codegen.spec import sweep as sweep_mod
    path = tmp_path / "s.toml"
    path.write_text(f'experiment = "{PAPER.as_posix()}"\n[grid]\n"controller.kp" = [5.0, 20.0]\n', encoding="utf-8")
    _cli(capsys, "sweep", path, "--output", tmp_path / "cli.csv", "--workers", "1", "--quiet")
    summary = cg.run_sweep(path, tmp_path / "api.csv", workers=1)
    assert (summary.n_runs, summary.resumed) == (2, 0)
    cg.run_sweep(sweep_mod.load(path), tmp_path / "loaded.csv", workers=1)
    expected = (tmp_path / "cli.csv").read_bytes()
    assert (tmp_path / "api.csv").read_bytes() == expected == (tmp_path / "loaded.csv").read_bytes()


def test_identify_friction_writes_the_clis_toml(capsys, tmp_path):
    """The paper's run as a step-response log (a simulate CSV is one), a fit of three evaluations: the TOML
    `ccgen identify` writes, but for the time the fit took."""
    import tomllib

    import codegen as cg
    exp = cg.load_experiment(PAPER)
    log = tmp_path / "run.csv"
    cg.simulate(exp).to_csv(log)
    _cli(capsys, "identify", PAPER, "--data", log, "--output", tmp_path / "cli.toml", "--no-plot", "--max-nfev", "3")
    fit = cg.identify_friction(exp, [log], max_nfev=3, output=tmp_path / "api.toml")

    def timeless(p: Path) -> list[str]:
        return [line for line in p.read_text(encoding="utf-8").splitlines() if not line.startswith("seconds =")]

    assert timeless(tmp_path / "api.toml") == timeless(tmp_path / "cli.toml")
    written = tomllib.loads((tmp_path / "cli.toml").read_text(encoding="utf-8"))["plant"]["friction"]
    assert np.allclose(written["viscous"], fit.viscous, rtol=1e-6, atol=0)


@pytest.mark.parametrize("kwargs,names", [(dict(guess=(0.1, -0.05, 0.07)), "--guess"),
                                          (dict(guess=(0.1, math.nan, 0.07)), "--guess"),
                                          (dict(max_nfev=0), "--max-nfev")])
def test_identify_friction_refuses_a_bad_guess_as_the_cli_does(kwargs, names):
    """The checks of the guess and the evaluation bound are identify()'s, so the API makes them too (they
    were the command's alone), before any log is replayed or any library built."""
    import codegen as cg
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError, match=names):
        cg.identify_friction(cg.load_experiment(PAPER), [], **kwargs)
