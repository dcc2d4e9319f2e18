"""test_rebuild.py - same-named rebuilds, parallel runs and modes: each run gets the library it asked for, or a refusal."""
from __future__ import annotations

import csv
import math
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import box_points
from helpers import CCGEN, ROOT
import numeric_rpdr

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: many concurrent CLI processes

PY = sys.executable                 # the Python running the tests (any venv)
MYLINK = (ROOT / "tests" / "data" / "mylink.toml").read_text()
HEAVY = MYLINK.replace("mass = 0.3\nlength = 0.15", "mass = 0.9\nlength = 0.15")
# the RPDR, two degrees of freedom, under the user's name
TWO_DOF = (ROOT / "codegen" / "mechanisms" / "rpdr.toml").read_text().replace('name = "rpdr"', 'name = "mylink"')


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "tests")}
    return subprocess.run([PY, "-c", textwrap.dedent(code)], cwd=cwd, capture_output=True, text=True, env=env)


def test_same_name_rebuild_in_one_process(tmp_path: Path):
    """v1, then a same-named v2 with another mass, then a same-named 2-DOF file, then v1 again, in one process:
    each answer is its own file's (checked against the independent numeric model), and nothing crashes."""
    for name, text in (("v1", MYLINK), ("v2", HEAVY), ("v3", TWO_DOF)):
        (tmp_path / f"{name}.toml").write_text(text)
    run = _python("""
        import numpy as np
        import numeric_generic as ng
        from codegen.spec import mechanism
        from codegen.pipeline import library_for
        for name in ("v1", "v2", "v3", "v1"):
            mech = mechanism.load(name + ".toml")
            lib = library_for(mech)
            n = len(mech.independent)
            q = np.array([[0.3, 2.2][:n]]); qd = np.array([[0.5, -0.4][:n]])
            res = lib.model(q, qd)
            assert res["status"][0] == 0, (name, res["status"])
            ref = ng.reduced(mech, q[0], qd[0], res["qp"][0])
            assert np.max(np.abs(ng.phi(mech, res["qp"][0]))) < 1e-12, name
            assert np.allclose(res["D"][0], ref["D"], rtol=1e-10, atol=1e-14), (name, res["D"][0], ref["D"])
            assert np.allclose(res["g"][0], ref["g"], rtol=1e-10, atol=1e-12), name
            print(name, res["D"][0].ravel()[0])
        """, tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    d11 = {line.split()[0]: float(line.split()[1]) for line in run.stdout.splitlines()[:3]}
    assert d11["v2"] > d11["v1"]      # a heavier crank: the rebuilt library, not the loaded one
    assert len(list((tmp_path / "build").glob("libmylink-*.so"))) == 3


def _eval(cwd: Path, mech: str, out: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([*CCGEN, "eval", mech, "--input", "in.csv", "--output", out, *extra], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_parallel_evals_of_same_named_files(tmp_path: Path):
    """Four parallel evals in one folder over two files that both say name = "mylink": every run answers with
    its own file's numbers, as a serial run in a folder of its own does."""
    points = "q1,qd1\n0.1,0.0\n1.0,2.0\n-2.0,0.5\n"
    refs = {}
    for name, text in (("va", MYLINK), ("vb", HEAVY)):
        alone = tmp_path / f"alone-{name}"
        alone.mkdir()
        (alone / f"{name}.toml").write_text(text)
        (alone / "in.csv").write_text(points)
        p = _eval(alone, f"{name}.toml", "out.csv")
        assert p.wait() == 0, p.stderr.read()
        refs[name] = (alone / "out.csv").read_text()
    assert refs["va"] != refs["vb"]
    shared = tmp_path / "together"   # one folder for both files
    shared.mkdir()
    for name, text in (("va", MYLINK), ("vb", HEAVY)):
        (shared / f"{name}.toml").write_text(text)
    (shared / "in.csv").write_text(points)
    wrong = []
    for rnd in range(6):
        procs = [(name, k, _eval(shared, f"{name}.toml", f"out-{rnd}-{k}.csv"))
                 for k, name in enumerate(("va", "vb", "va", "vb"))]
        for name, k, p in procs:
            assert p.wait() == 0, p.stderr.read()
            if (shared / f"out-{rnd}-{k}.csv").read_text() != refs[name]:
                wrong.append((rnd, k, name))
    assert not wrong, f"runs answered with the other file's numbers: {wrong}"


def test_concurrent_write_tree_keeps_the_tree(tmp_path: Path):
    """Four processes rewriting one tree 100 times each: no write fails, and the tree is never missing."""
    out = tmp_path / "gen" / "m"
    code = f"""
        import sys
        from pathlib import Path
        from codegen.emit.render import write_tree
        k = int(sys.argv[1])
        for i in range(100):
            write_tree(Path({str(out)!r}), {{"a.c": f"/* {{k}} {{i}} */\\n", "b.h": "x" * (i % 7)}})
    """
    from codegen.emit.render import write_tree
    write_tree(out, {"a.c": "start\n"})
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([PY, "-c", textwrap.dedent(code), str(k)], stderr=subprocess.PIPE, text=True, env=env)
             for k in range(4)]
    missing = polls = 0
    while any(p.poll() is None for p in procs):
        polls += 1
        missing += not out.is_dir()
        time.sleep(0.001)
    errors = [p.stderr.read() for p in procs if p.returncode != 0]
    assert not errors, errors[0]
    assert missing == 0, f"the tree was missing at {missing} of {polls} polls"
    assert sorted(p.name for p in out.parent.iterdir()) == ["m"]      # no temporary folder left behind
    assert sorted(p.name for p in out.iterdir()) == ["a.c", "b.h"]


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_eval_honours_the_assembly_mode(tmp_path: Path):
    """`eval --assembly mirror` evaluates the mirror branch and says so; the default is the default branch,
    whatever mode an earlier `generate` left behind."""
    q, qd = box_points(20, seed=5)
    with open(tmp_path / "in.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["q1", "q2", "qd1", "qd2"])
        w.writerows(np.column_stack([q, qd]).tolist())
    for mode in ("mirror", "default"):
        p = _eval(tmp_path, "rpdr", f"{mode}.csv", "--assembly", mode)
        assert p.wait() == 0, p.stderr.read()
        assert f"assembly mode {mode}" in p.stderr.read()
        for k, row in enumerate(_rows(tmp_path / f"{mode}.csv")):
            ref = numeric_rpdr.reduced_model(q[k], qd[k], mode=mode)
            assert row["status"] == "0"
            assert abs(math.remainder(float(row["q3"]) - ref["qp"][2], 2 * math.pi)) < 1e-9
            assert abs(float(row["D11"]) - ref["D"][0, 0]) < 1e-9 * abs(ref["D"][0, 0])
    # a user's file: generate in the mirror mode, then a plain eval must not use it
    (tmp_path / "mylink.toml").write_text(MYLINK)
    (tmp_path / "one.csv").write_text("q1,qd1\n0.4,0.3\n")
    gen = subprocess.run([*CCGEN, "generate", "--quiet", "--assembly", "mirror", "--mechanism", "mylink.toml"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert gen.returncode == 0, gen.stderr
    outs = {}
    for mode in ("default", "mirror", "default"):
        p = subprocess.run([*CCGEN, "eval", "mylink.toml", "--input", "one.csv", "--output", f"my-{mode}.csv",
                            "--assembly", mode], cwd=tmp_path, capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
        outs[mode] = _rows(tmp_path / f"my-{mode}.csv")[0]
    a, b = outs["default"], outs["mirror"]
    assert a["status"] == b["status"] == "0"
    assert abs(float(a["p1"]) - float(b["p1"])) > 0.1      # the two branches differ ...
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    (fresh / "mylink.toml").write_text(MYLINK)
    (fresh / "one.csv").write_text("q1,qd1\n0.4,0.3\n")
    p = subprocess.run([*CCGEN, "eval", "mylink.toml", "--input", "one.csv", "--output", "o.csv"], cwd=fresh,
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert _rows(fresh / "o.csv")[0] == a                  # ... and the default is what a fresh folder gives
