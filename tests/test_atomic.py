"""test_atomic.py - generation is atomic: a run killed at any moment leaves the old tree or the new one, whole.

`ccgen generate` is SIGKILLed at many moments of its run; a driver that slows
write_tree down is killed inside the write itself (with the renameat2 exchange
and with the two-rename fallback); leftovers are cleaned by the next run; a
failed generation leaves the previous tree alone; output paths stay inside the
output directory.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from codegen.emit import render
from helpers import ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: processes killed at many moments

RPDR_TOML = ROOT / "codegen" / "mechanisms" / "rpdr.toml"
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}

N_CLI_KILLS = 20
N_WRITE_KILLS = 16         # per mode (exchange, fallback)


def tree(path: Path) -> dict[str, bytes] | None:
    """{file name: bytes} of a generated directory, None if it does not exist."""
    if not path.is_dir():
        return None
    return {p.name: p.read_bytes() for p in sorted(path.iterdir())}


def leftovers(root: Path, name: str = "rpdr") -> list[Path]:
    return sorted(root.glob(f".{name}.new-*")) + sorted(root.glob(f".{name}.old-*"))


def generate_cmd(mech: Path | str, out: Path) -> list[str]:
    return [sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--mechanism", str(mech),
            "--output-dir", str(out)]


def modified_rpdr(folder: Path, old: str = "mass = 0.2451", new: str = "mass = 0.25") -> Path:
    """A copy of the RPDR file with one line changed, named rpdr.toml so that it generates generated/rpdr."""
    text = RPDR_TOML.read_text(encoding="utf-8")
    assert old in text
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "rpdr.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def refs(tmp_path_factory):
    """The old tree (the project's generated/rpdr), the new one (a reference generation), its file and run time."""
    base = tmp_path_factory.mktemp("atomic_refs")
    old_gen = base / "old"
    shutil.copytree(ROOT / "generated", old_gen, ignore=shutil.ignore_patterns(".*", "__pycache__"))
    mech = modified_rpdr(base / "mech")
    t0 = time.perf_counter()
    run = subprocess.run(generate_cmd(mech, base / "new"), cwd=ROOT, env=ENV, capture_output=True, text=True)
    runtime = time.perf_counter() - t0
    assert run.returncode == 0, run.stderr
    old, new = tree(old_gen / "rpdr"), tree(base / "new" / "rpdr")
    assert old and new and old != new
    assert set(old) == set(new)
    return {"old_gen": old_gen, "old": old, "new": new, "new_dir": base / "new" / "rpdr", "mech": mech,
            "runtime": runtime}


def fresh_output(tmp_path: Path, refs) -> Path:
    """tmp/gen: a copy of the project's whole generated/ tree (the 'old' version)."""
    gen = tmp_path / "gen"
    shutil.copytree(refs["old_gen"], gen)
    return gen


def reset_to_old(gen: Path, refs) -> None:
    shutil.rmtree(gen / "rpdr", ignore_errors=True)
    shutil.copytree(refs["old_gen"] / "rpdr", gen / "rpdr")


def test_cli_killed_at_many_moments_leaves_old_or_new(tmp_path, refs):
    gen = fresh_output(tmp_path, refs)
    others = {name: tree(gen / name) for name in ("fourbar", "rrr3", "slidercrank") if (gen / name).is_dir()}
    T = refs["runtime"]
    # evenly over the run, and denser near its end, where the tree is written
    delays = np.concatenate([np.linspace(0.05, T, N_CLI_KILLS - 8), T + np.linspace(-0.35, 0.15, 8)])
    outcomes = {"old": 0, "new": 0}
    for delay in delays:
        reset_to_old(gen, refs)
        proc = subprocess.Popen(generate_cmd(refs["mech"], gen), cwd=ROOT, env=ENV,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(float(delay))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        now = tree(gen / "rpdr")
        assert now is not None, f"killed at {delay:.3f} s: generated/rpdr is missing"
        assert now in (refs["old"], refs["new"]), f"killed at {delay:.3f} s: a partial or mixed tree"
        outcomes["old" if now == refs["old"] else "new"] += 1
        for name, before in others.items():
            assert tree(gen / name) == before
    print(f"CLI kills: {len(delays)} at {delays.min():.2f}..{delays.max():.2f} s: {outcomes}")
    assert outcomes["old"] > 0
    # the next, uninterrupted, run cleans whatever the kills left and writes the new tree
    run = subprocess.run(generate_cmd(refs["mech"], gen), cwd=ROOT, env=ENV, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert tree(gen / "rpdr") == refs["new"]
    assert leftovers(gen) == []
    assert sorted(p.name for p in gen.iterdir()) == sorted(p.name for p in refs["old_gen"].iterdir())


# The same kills inside write_tree itself: a driver that slows every file write, copy, rename and the
# exchange by PAUSE seconds, and says "go" just before it calls write_tree.
PAUSE = 0.008
DRIVER = r"""
import os, pathlib, shutil, sys, time
from codegen.emit import render
src, out, mode, pause = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3], float(sys.argv[4])
files = {p.name: p.read_text(encoding="utf-8") for p in sorted(src.iterdir())}

def slowed(f):
    def g(*a, **k):
        r = f(*a, **k)
        time.sleep(pause)
        return r
    return g

pathlib.Path.write_text = slowed(pathlib.Path.write_text)
shutil.copy2 = slowed(shutil.copy2)
os.rename = slowed(os.rename)
os.chmod = slowed(os.chmod)
render._exchange = (lambda a, b: False) if mode == "fallback" else slowed(render._exchange)
t0 = time.perf_counter()
print("go", flush=True)
render.write_tree(out, files)
print("done", time.perf_counter() - t0, flush=True)
"""


@pytest.mark.parametrize("mode", ["exchange", "fallback"])
def test_killed_inside_write_tree(tmp_path, refs, mode):
    gen = fresh_output(tmp_path, refs)

    def start():
        reset_to_old(gen, refs)
        proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(refs["new_dir"]), str(gen / "rpdr"), mode,
                                 str(PAUSE)], cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                text=True)
        assert proc.stdout.readline().strip() == "go"
        return proc

    proc = start()                                 # once uninterrupted: how long the slowed write takes
    window = float(proc.stdout.readline().split()[1])
    assert proc.wait() == 0 and tree(gen / "rpdr") == refs["new"]
    proc.stdout.close()
    delays = np.linspace(0.0, window * 1.5, N_WRITE_KILLS)
    seen = {"old": 0, "new": 0, "moved_away": 0, "leftovers": 0}
    for delay in delays:
        proc = start()
        time.sleep(float(delay))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        now = tree(gen / "rpdr")
        left = leftovers(gen)
        seen["leftovers"] += bool(left)
        if now is None:
            # only the two-rename fallback may leave the tree moved away, whole, for the next run to restore
            assert mode == "fallback", f"killed {delay * 1e3:.1f} ms into write_tree: the tree is missing"
            kept = [tree(p / "rpdr") for p in gen.glob(".rpdr.old-*")]
            assert refs["old"] in kept, "the moved-away tree is not whole"
            seen["moved_away"] += 1
        else:
            assert now in (refs["old"], refs["new"]), f"killed {delay * 1e3:.1f} ms into write_tree: partial tree"
            seen["old" if now == refs["old"] else "new"] += 1
        # what the next run does first: restore or drop what the kill left
        render._recover(gen / "rpdr")
        assert leftovers(gen) == []
        after = tree(gen / "rpdr")
        assert after in (refs["old"], refs["new"])
        if now is None:
            assert after == refs["old"]
    print(f"write_tree kills ({mode}): {len(delays)} over {window * 1e3:.0f} ms: {seen}")
    # some kills landed inside the write (the timing is the machine's, so no more is required)
    assert seen["leftovers"] > 0, seen
    if mode == "exchange":
        assert seen["moved_away"] == 0


def test_next_write_tree_cleans_and_restores_leftovers(tmp_path, refs):
    gen = fresh_output(tmp_path, refs)
    new_files = {n: b.decode("utf-8") for n, b in refs["new"].items()}
    # a partial new tree and a stale old one, beside an intact tree
    (gen / ".rpdr.new-abc123").mkdir()
    (gen / ".rpdr.new-abc123" / "rpdr.h").write_text("/* half", encoding="utf-8")
    (gen / ".rpdr.old-def456").mkdir()
    assert render.write_tree(gen / "rpdr", new_files)
    assert tree(gen / "rpdr") == refs["new"] and leftovers(gen) == []
    # the tree moved away by an interrupted fallback, and nothing else: restored, then left as it is
    (gen / ".rpdr.old-zzz").mkdir()
    os.rename(gen / "rpdr", gen / ".rpdr.old-zzz" / "rpdr")
    assert tree(gen / "rpdr") is None
    assert render.write_tree(gen / "rpdr", new_files) == []       # restored, and already current
    assert tree(gen / "rpdr") == refs["new"] and leftovers(gen) == []


def test_cli_cleans_leftovers_even_when_nothing_changes(tmp_path, refs):
    gen = tmp_path / "gen"
    shutil.copytree(refs["new_dir"], gen / "rpdr")
    (gen / ".rpdr.new-stale").mkdir()
    (gen / ".rpdr.new-stale" / "junk.c").write_text("int junk;\n", encoding="utf-8")
    shutil.copytree(refs["new_dir"], gen / ".rpdr.old-stale" / "rpdr")
    run = subprocess.run(generate_cmd(refs["mech"], gen), cwd=ROOT, env=ENV, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert tree(gen / "rpdr") == refs["new"] and leftovers(gen) == []


def test_failed_generation_leaves_previous_tree_and_exits_2(tmp_path, refs):
    gen = fresh_output(tmp_path, refs)
    before = {p.name: tree(p) for p in gen.iterdir()}
    bad = modified_rpdr(tmp_path / "bad", "position = [0.3048, 0.0]", "position = [5.0, 0.0]")   # cannot close
    run = subprocess.run(generate_cmd(bad, gen), cwd=ROOT, env=ENV, capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert "rpdr.toml" in run.stderr and "cannot close" in run.stderr
    assert "Traceback" not in run.stderr
    assert {p.name: tree(p) for p in gen.iterdir()} == before
    assert leftovers(gen) == []


def all_files(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("name", ["../x", "../../x", "/tmp/x", "x/../../y", "."])
def test_mechanism_name_that_is_a_path_is_rejected_before_writing(tmp_path, name):
    work = tmp_path / "work"
    work.mkdir()
    mech = modified_rpdr(tmp_path / "mech", 'name = "rpdr"', f'name = "{name}"')
    out = work / "out" / "gen"
    before = all_files(tmp_path)
    run = subprocess.run(generate_cmd(mech, out), cwd=ROOT, env=ENV, capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert "rpdr.toml" in run.stderr and "name" in run.stderr and "Traceback" not in run.stderr
    assert all_files(tmp_path) == before          # nothing created, inside or outside the output directory


@pytest.mark.parametrize("bad", ["a/b", "../evil.c", "..", ".", ".hidden.c", "/abs.c", "a\\b.c", "sub/../x.c",
                                 "./x.c"])
def test_write_tree_refuses_names_that_leave_the_directory(tmp_path, bad):
    out = tmp_path / "gen" / "rpdr"
    files = {"rpdr.h": "/* ok */\n", bad: "int evil;\n"}
    with pytest.raises(ValueError, match="leave the output directory"):
        render.write_tree(out, files)
    assert all_files(tmp_path) == []               # not even the output directory
    # an existing tree is left as it was
    out.mkdir(parents=True)
    (out / "rpdr.h").write_text("/* old */\n", encoding="utf-8")
    with pytest.raises(ValueError):
        render.write_tree(out, files)
    assert tree(out) == {"rpdr.h": b"/* old */\n"}
    assert all_files(tmp_path) == ["gen", "gen/rpdr", "gen/rpdr/rpdr.h"]


@pytest.mark.parametrize("bad", ["", "nul\0.c"])
def test_write_tree_unusable_names_fail_without_damage(tmp_path, bad):
    out = tmp_path / "gen" / "rpdr"
    out.mkdir(parents=True)
    (out / "rpdr.h").write_text("/* old */\n", encoding="utf-8")
    with pytest.raises((ValueError, OSError)):
        render.write_tree(out, {"rpdr.h": "/* new */\n", bad: "int evil;\n"})
    assert tree(out) == {"rpdr.h": b"/* old */\n"}
    assert leftovers(tmp_path / "gen") == []
