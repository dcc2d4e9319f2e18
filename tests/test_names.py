"""test_names.py - hostile names and descriptions never reach the generated C or Python; runs are deterministic.

Names that are not plain C and Python identifiers (comment terminators, shell
fragments, paths, non-ASCII, keywords, dunders, newlines, the empty string),
in every place a file names something, are SpecErrors naming the file and the
key before anything is written; so are name collisions. A hostile description
still gives C that compiles under the strict flags. The same inputs give the
same bytes in separate processes.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from codegen import cli

from codegen.spec import mechanism
from codegen.runtime.compile import STRICT, compiler
from codegen.spec.errors import SpecError
from helpers import CCGEN, ROOT, toml_text

RPDR_TOML = ROOT / "codegen" / "mechanisms" / "rpdr.toml"
PAPER = ROOT / "experiments" / "paper.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}

HOSTILE = ["*/", "; system(x)", "../x", "é", "日本", "int", "class", "while", "None", "__init__", "a\nb", "",
           "/*", "x y", "1x", "a-b", "a.b", "\t", "_Bool", "return", "lambda", "$x", "x\0"]


def rpdr_data() -> dict:
    return tomllib.loads(RPDR_TOML.read_text(encoding="utf-8"))


def test_writer_round_trips():
    data = rpdr_data()
    data["link"][0]["points"] = {"grip": [0.1, 0.02]}
    assert tomllib.loads(toml_text(data)) == data


def set_name(data: dict, where: str, name: str) -> str:
    """Put `name` in the mechanism at `where`; return the key the error must name."""
    if where == "mechanism":
        data["name"] = name
        return "name"
    if where == "link":
        data["link"][2]["name"] = name          # the name check comes before any reference check
        return "link[2].name"
    if where == "joint":
        data["joint"][2]["name"] = name
        return "joint[2].name"
    if where == "point":
        data["link"][0]["points"] = {name: [0.1, 0.02]}
        return "points"
    if where == "link_reference":               # a joint's link, renamed consistently everywhere
        data["link"][3]["name"] = name
        data["joint"][3]["link"] = name
        data["loop"][0]["b"] = name
        return "link[3].name"
    raise ValueError(where)


WHERES = ["mechanism", "link", "joint", "point", "link_reference"]


@pytest.mark.parametrize("where", WHERES)
@pytest.mark.parametrize("name", HOSTILE, ids=[repr(n) for n in HOSTILE])
def test_hostile_names_are_rejected_before_anything_is_written(tmp_path, where, name):
    data = rpdr_data()
    key = set_name(data, where, name)
    path = tmp_path / "hostile.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    assert tomllib.loads(path.read_text(encoding="utf-8")) == data     # the file says what we meant
    with pytest.raises(SpecError) as exc:
        mechanism.load(str(path))
    msg = str(exc.value)
    assert msg.startswith("hostile.toml") and key in msg, msg
    # the command line: exit 2, no output directory, nothing else created
    before = sorted(p.name for p in tmp_path.iterdir())
    assert cli.main(["generate", "--quiet", "--mechanism", str(path), "--output-dir", str(tmp_path / "gen")]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.slow   # separate processes
@pytest.mark.parametrize("name", ["*/", "../x", "a\nb", "日本"], ids=repr)
def test_hostile_mechanism_name_through_a_separate_process(tmp_path, name):
    data = rpdr_data()
    set_name(data, "mechanism", name)
    path = tmp_path / "hostile.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    run = subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--mechanism", str(path),
                          "--output-dir", str(tmp_path / "gen")], cwd=tmp_path, env=ENV, capture_output=True,
                         text=True)
    assert run.returncode == 2, run.stderr
    assert "hostile.toml" in run.stderr and "Traceback" not in run.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hostile.toml"]


def _collide_joint_and_link(d):
    d["joint"][3]["name"] = "link1"


def _mechanism_like_link(d):
    d["name"] = "link2"


def _mechanism_like_joint(d):
    d["name"] = "q3"


def _two_links_one_name(d):
    d["link"][1]["name"] = "link1"
    d["joint"][1]["link"] = "link1"
    d["joint"][3]["parent"] = "link1"


def _two_joints_one_name(d):
    d["joint"][1]["name"] = "q1"


COLLISIONS = {
    "joint_named_like_a_link": (_collide_joint_and_link, "'link1'"),
    "mechanism_named_like_a_link": (_mechanism_like_link, "'link2'"),
    "mechanism_named_like_a_joint": (_mechanism_like_joint, "'q3'"),
    "two_links_one_name": (_two_links_one_name, "'link1'"),
    "two_joints_one_name": (_two_joints_one_name, "'q1'"),
}


@pytest.mark.parametrize("case", sorted(COLLISIONS))
def test_name_collisions_are_rejected(tmp_path, case):
    mutate, key = COLLISIONS[case]
    data = rpdr_data()
    mutate(data)
    path = tmp_path / "collide.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    with pytest.raises(SpecError) as exc:
        mechanism.load(str(path))
    assert str(exc.value).startswith("collide.toml") and key in str(exc.value), str(exc.value)
    assert cli.main(["generate", "--quiet", "--mechanism", str(path), "--output-dir", str(tmp_path / "gen")]) == 2
    assert not (tmp_path / "gen").exists()


@pytest.mark.parametrize("builtin", ["joint", "tip", "com"])
def test_point_named_like_a_builtin_point_is_rejected(tmp_path, builtin):
    data = rpdr_data()
    data["link"][0]["points"] = {builtin: [0.1, 0.0]}
    with pytest.raises(SpecError) as exc:
        mechanism.parse(data, "pts.toml")
    assert str(exc.value).startswith("pts.toml") and builtin in str(exc.value) and "points" in str(exc.value)


def test_two_points_with_one_name_are_rejected(tmp_path):
    """A duplicate key cannot reach the schema: the TOML reader refuses it, naming the file."""
    text = RPDR_TOML.read_text(encoding="utf-8")
    text = text.replace("inertia = 2.779e-3", "inertia = 2.779e-3\npoints = { grip = [0.1, 0.0], grip = [0.2, 0.0] }",
                        1)
    path = tmp_path / "dup_points.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SpecError, match=r"dup_points\.toml"):
        mechanism.load(str(path))
    text2 = RPDR_TOML.read_text(encoding="utf-8").replace(
        "inertia = 2.779e-3", "inertia = 2.779e-3\n[link.points]\ngrip = [0.1, 0.0]\ngrip = [0.2, 0.0]", 1)
    (tmp_path / "dup2.toml").write_text(text2, encoding="utf-8")
    with pytest.raises(SpecError, match=r"dup2\.toml"):
        mechanism.load(str(tmp_path / "dup2.toml"))


def test_same_point_name_on_two_links_is_fine():
    data = rpdr_data()
    data["link"][0]["points"] = {"grip": [0.1, 0.0]}
    data["link"][1]["points"] = {"grip": [0.2, 0.0]}
    mech = mechanism.parse(data, "x.toml")
    assert mech.link("link1").point("grip") == (0.1, 0.0) and mech.link("link2").point("grip") == (0.2, 0.0)


@pytest.mark.parametrize("field, value", [("link", "link9"), ("parent", "*/"), ("at", "nope")])
def test_dangling_references_are_rejected(field, value):
    data = rpdr_data()
    data["joint"][2][field] = value
    with pytest.raises(SpecError) as exc:
        mechanism.parse(data, "x.toml")
    assert str(exc.value).startswith("x.toml") and field in str(exc.value)


# ---- a hostile description, the generated C, and determinism of generation ------------------

EVIL = "*/ int evil; /*\nsecond line */ #include <stdio.h>\r\n\t\"quoted\" back\\slash \x1b[2J é 日本 // end"
TRIGRAPH = "a description ending in a trigraph ??/"


def write_mech(folder: Path, description: str) -> Path:
    data = rpdr_data()
    data["description"] = description
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "rpdr.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    assert mechanism.load(str(path)).description == description
    return path


def strict_compile(src_dir: Path) -> list[str]:
    """Compile every .c with the strict flags; the failures' messages."""
    failures = []
    for c_file in sorted(src_dir.glob("*.c")):
        run = subprocess.run([*compiler(), *STRICT, "-c", c_file.name, "-o", c_file.stem + ".o"], cwd=src_dir,
                             capture_output=True, text=True)
        if run.returncode != 0:
            failures.append(f"{c_file.name}: {run.stderr.strip()}")
    return failures


@pytest.fixture(scope="module")
def hostile_generations(tmp_path_factory):
    """Three generations run side by side: the hostile description twice (different hash seeds), the trigraph."""
    base = tmp_path_factory.mktemp("names_gen")
    jobs = {"evil_a": (EVIL, "1"), "evil_b": (EVIL, "12345"), "trigraph": (TRIGRAPH, "0")}
    procs = {}
    for key, (desc, seed) in jobs.items():
        mech = write_mech(base / key / "mech", desc)
        procs[key] = subprocess.Popen(
            [sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--mechanism", str(mech), "--output-dir",
             str(base / key / "gen")], cwd=ROOT, env={**ENV, "PYTHONHASHSEED": seed},
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for key, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, f"{key}: {err}"
    return {key: base / key / "gen" / "rpdr" for key in jobs}


@pytest.mark.slow   # separate processes
def test_hostile_description_cannot_escape_the_comment(hostile_generations):
    out = hostile_generations["evil_a"]
    header = (out / "rpdr.h").read_text(encoding="utf-8")
    assert "*/ int evil" not in header and "int evil;" not in header.replace("/*", "\0").split("\0")[0]
    for f in out.iterdir():
        text = f.read_text(encoding="utf-8")
        # the rt-loop program includes <stdio.h> itself: no more such lines than the committed RPDR's file has
        committed = ROOT / "generated" / "rpdr" / f.name
        includes = committed.read_text(encoding="utf-8").count("#include <stdio.h>\n") if committed.is_file() else 0
        assert "*/ int evil" not in text and text.count("#include <stdio.h>\n") == includes, f.name
        assert "\x1b" not in text, f.name
        assert text.isascii() or f.suffix == ".py", f.name
    # the description is there, defused, on one line of the header's opening comment
    line = next(x for x in header.splitlines() if x.startswith(" * rpdr: "))
    assert "int evil;" in line and "second line" in line
    # the comment structure: every comment the header opens is closed where the generator closed it
    stripped, i = [], 0
    while True:
        j = header.find("/*", i)
        if j < 0:
            stripped.append(header[i:])
            break
        stripped.append(header[i:j])
        k = header.find("*/", j + 2)
        assert k > 0
        i = k + 2
    code = "".join(stripped)
    assert "evil" not in code and "stdio" not in code
    # and the Python binding is valid Python that says which mechanism it is
    compile((out / "rpdr_binding.py").read_text(encoding="utf-8"), "rpdr_binding.py", "exec")


def test_hostile_description_compiles_under_strict_flags(hostile_generations):
    assert strict_compile(hostile_generations["evil_a"]) == []


def test_trigraph_in_description_compiles_under_strict_flags(hostile_generations):
    """-std=c99 honours trigraphs: '??/' at the end of the comment line is a line splice, an error with -Werror."""
    assert strict_compile(hostile_generations["trigraph"]) == []


def test_generation_is_deterministic_across_processes(hostile_generations):
    a, b = hostile_generations["evil_a"], hostile_generations["evil_b"]
    files_a = {p.name: p.read_bytes() for p in sorted(a.iterdir()) if p.suffix != ".o"}
    files_b = {p.name: p.read_bytes() for p in sorted(b.iterdir()) if p.suffix != ".o"}
    assert files_a.keys() == files_b.keys() and files_a == files_b


# ---- determinism of runs ---------------------------------------------------------------------

def run_twice(tmp_path: Path, make_args) -> tuple[bytes, bytes]:
    procs = []
    for i, seed in enumerate(("0", "4242")):
        out = tmp_path / f"out{i}.csv"
        procs.append((out, subprocess.Popen([*CCGEN, *make_args(out)], cwd=tmp_path, env={**ENV, "PYTHONHASHSEED": seed},
                                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)))
    results = []
    for out, proc in procs:
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
        results.append(out.read_bytes())
    return results[0], results[1]


@pytest.mark.slow   # separate processes
def test_simulate_is_bitwise_deterministic_across_processes(tmp_path):
    a, b = run_twice(tmp_path, lambda out: ("simulate", "--experiment", str(PAPER), "--output", str(out)))
    assert a == b
    lines = a.decode().splitlines()
    assert lines[0] == "t,q1,q2,qd1,qd2,u1,u2,status" and len(lines) == 2002


@pytest.mark.slow   # separate processes
def test_eval_is_bitwise_deterministic_across_processes(tmp_path):
    rows = ["q1,q2,qd1,qd2", "-0.45378560551852565,2.129301687433082,0.0,0.0", "0.1,2.5,0.3,-0.2",
            "0.5,3.0,-1.5,2.0", "3.141592653589793,0.0,0.0,0.0", "nan,1.0,0.0,0.0", "inf,2.0,1.0,1.0",
            "1e300,2.0,0.0,0.0", "0.99386,2.14774,5.0,-5.0", "-0.0,2.5,5e-324,-0.0"]
    (tmp_path / "points.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    a, b = run_twice(tmp_path, lambda out: ("eval", "rpdr", "--input", str(tmp_path / "points.csv"),
                                            "--output", str(out)))
    assert a == b
    lines = a.decode().splitlines()
    assert len(lines) == len(rows)
    statuses = [int(line.rsplit(",", 1)[1]) for line in lines[1:]]
    assert statuses[:3] == [0, 0, 0] and statuses[4] == 1 and statuses[3] != 0
