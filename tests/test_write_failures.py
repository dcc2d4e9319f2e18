"""test_write_failures.py - a build or generated folder that cannot take files: read-only, full.

Issue 21 items 5 and 6. A read-only build folder that already held the current
library failed with exit 1 and a raw `[Errno 30]` (compile._link, documented as
best effort, raised on EROFS), though nothing needed building; a full disk during
generation said `[Errno 28] No space left on device` without naming the folder.
Now nothing is written where nothing needs to be, and where something must be,
the message names the folder, the reason and what to do, with nothing left
half-written. Each case is run twice: with os functions monkeypatched to fail
(portable), and on a real read-only bind mount or a tiny tmpfs (root only;
skipped with the reason where mounting is not permitted).
"""
from __future__ import annotations

import errno
import os
import shutil
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest

from codegen.spec.errors import SpecError
from helpers import ROOT, ccgen

POINTS = "q1,q2,qd1,qd2\n-0.4537856055185257,2.129301687433082,0.0,0.0\n"


def _raiser(code: int):
    def refuse(*args, **kwargs):
        raise OSError(code, os.strerror(code), str(args[0]) if args else None)
    return refuse


@contextmanager
def _mounted(target: Path, *commands: list[str]):
    """Run mount commands on `target` (skip the test with mount's reason if refused); unmount at the end."""
    for cmd in commands:
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            subprocess.run(["umount", str(target)], capture_output=True)
            pytest.skip(f"cannot mount here ({' '.join(cmd[:3])}: {r.stderr.strip() or r.returncode})")
    try:
        yield target
    finally:
        subprocess.run(["umount", str(target)], check=True)


def read_only(folder: Path):
    """`folder` as a read-only bind mount of itself (chmod does not stop root)."""
    if shutil.which("mount") is None:
        pytest.skip("no mount(8)")
    return _mounted(folder, ["mount", "--bind", str(folder), str(folder)],
                    ["mount", "-o", "remount,ro,bind", str(folder)])


def tiny_tmpfs(folder: Path, size: str):
    if shutil.which("mount") is None:
        pytest.skip("no mount(8)")
    return _mounted(folder, ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)])


@pytest.fixture
def current_build(lib, tmp_path):
    """tmp_path/build holding a copy of the current RPDR library (content-addressed: its name is its hash)."""
    build = tmp_path / "build"
    build.mkdir()
    shutil.copy2(lib.path, build / lib.path.name)
    return build


def _read_only_calls(monkeypatch):
    """Every call that writes a folder entry fails with EROFS, as on a read-only mount."""
    for name in ("mkdir", "symlink", "replace", "rename", "unlink", "rmdir"):
        monkeypatch.setattr(os, name, _raiser(errno.EROFS))


# ---- item 5: a read-only build folder -------------------------------------------------------

def test_read_only_build_with_the_current_library_loads_it_monkeypatched(current_build, monkeypatch, lib):
    from codegen.pipeline import library_for
    from codegen.spec.mechanism import load
    before = sorted(p.name for p in current_build.iterdir())
    _read_only_calls(monkeypatch)
    got = library_for(load("rpdr"), workdir=current_build.parent)
    monkeypatch.undo()
    assert got.path == current_build / lib.path.name        # loaded where it is; nothing built
    assert sorted(p.name for p in current_build.iterdir()) == before
    assert got.model([[-0.45, 2.13]], [[0.0, 0.0]])["status"][0] == 0


@pytest.mark.parametrize("exists", [True, False], ids=["empty_build_folder", "no_build_folder"])
def test_read_only_build_that_must_build_names_the_folder_monkeypatched(tmp_path, monkeypatch, exists):
    from codegen.pipeline import library_for
    from codegen.spec.mechanism import load
    build = tmp_path / "build"
    if exists:
        build.mkdir()
    _read_only_calls(monkeypatch)
    with pytest.raises(SpecError) as err:
        library_for(load("rpdr"), workdir=tmp_path)
    monkeypatch.undo()
    msg = str(err.value)
    assert f"build folder {build}" in msg and "Read-only file system" in msg, msg
    assert "--build-dir" in msg and "workdir=" in msg and "current folder" in msg, msg
    assert sorted(tmp_path.iterdir()) == ([build] if exists else [])
    assert not exists or list(build.iterdir()) == []


def test_read_only_build_on_a_real_read_only_mount(current_build, tmp_path):
    (tmp_path / "in.csv").write_text(POINTS)
    with read_only(current_build):
        r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", "out.csv", cwd=tmp_path)
        assert r.returncode == 0, r.stderr                    # nothing to build: it just loads
        assert "Errno" not in r.stderr
    assert (tmp_path / "out.csv").read_text().count("\n") == 2
    empty = tmp_path / "other" / "build"
    empty.mkdir(parents=True)
    (empty.parent / "in.csv").write_text(POINTS)
    with read_only(empty):
        r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", "out.csv", cwd=empty.parent)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and f"build folder {empty}:" in line and "Read-only file system" in line, line
    assert "--build-dir" in line and "Errno" not in line, line
    assert not (empty.parent / "out.csv").exists() and list(empty.iterdir()) == []


# ---- item 6: a full disk during generation ----------------------------------------------------

def test_full_disk_during_a_tree_write_names_the_folder_and_keeps_the_old_tree(tmp_path, monkeypatch):
    from codegen.emit import render
    out = tmp_path / "gen" / "m"
    out.parent.mkdir()
    render.write_tree(out, {"a.c": "old a\n", "b.c": "old b\n"})
    real = Path.write_text
    written = []

    def fill_up(self, text, *args, **kwargs):
        if written:                                  # the first file goes in, the second fills the disk
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
        written.append(self)
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", fill_up)
    with pytest.raises(SpecError) as err:
        render.write_tree(out, {"a.c": "new a\n", "b.c": "new b\n", "c.c": "new c\n"})
    monkeypatch.undo()
    msg = str(err.value)
    assert f"generated folder {out}" in msg and "No space left on device" in msg, msg
    assert "free some space" in msg and "--output-dir" in msg and "Errno" not in msg, msg
    assert written, "the write failed before any file: the case did not happen"
    assert {p.name: p.read_text() for p in out.iterdir()} == {"a.c": "old a\n", "b.c": "old b\n"}
    assert sorted(p.name for p in out.parent.iterdir()) == ["m"]      # no temporary tree left


def test_full_disk_during_generate_on_a_tiny_tmpfs(tmp_path):
    shutil.copy2(ROOT / "tests" / "data" / "mylink.toml", tmp_path / "mylink.toml")
    gen = tmp_path / "gen"
    gen.mkdir()
    with tiny_tmpfs(gen, "24k"):          # mylink's tree is about 150 kB: the first large file fills it
        r = ccgen("generate", "--mechanism", "mylink.toml", "--output-dir", "gen", "--quiet", cwd=tmp_path,
                  timeout=300)
        left = sorted(os.listdir(gen))
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line and "generated folder gen/mylink" in line, line
    assert "No space left on device" in line and "free some space" in line and "Errno" not in line, line
    assert left == [], left                   # nothing half-written: no tree, no temporary
