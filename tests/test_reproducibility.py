"""test_reproducibility.py - generation is byte-identical across runs, hash seeds and folders, and matches generated/."""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT

GENERATED = ROOT / "generated"


def _generate(out: Path, cwd: Path, seed: str) -> dict[str, bytes]:
    env = dict(os.environ, PYTHONHASHSEED=seed)
    subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--output-dir", str(out)],
                   cwd=cwd, env=env, check=True)
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    a_dir, b_dir = tmp_path_factory.mktemp("a"), tmp_path_factory.mktemp("b")
    a = _generate(a_dir / "gen", ROOT, "1")
    b = _generate(b_dir / "gen", b_dir, "4242")
    return a, b


def test_byte_identical_across_seeds_and_folders(two_runs):
    a, b = two_runs
    assert a.keys() == b.keys()
    for name in a:
        assert a[name] == b[name], f"{name} differs between runs"


def test_committed_tree_is_current(two_runs):
    """The same check as `make check-generated`: generated/ is what the generator produces today."""
    a, _ = two_runs
    committed = {str(p.relative_to(GENERATED)): p.read_bytes() for p in sorted(GENERATED.rglob("*"))
                 if p.is_file() and p.name != "__init__.py" and "__pycache__" not in p.parts}  # the data package's
    assert committed.keys() == a.keys()
    for name in a:
        assert committed[name] == a[name], f"generated/{name} is stale: run `make generate`"


def test_no_timestamps_or_absolute_paths(two_runs):
    a, _ = two_runs
    for name, data in a.items():
        text = data.decode()
        assert str(ROOT) not in text and "/tmp" not in text and "/home" not in text, name
        assert not re.search(r"\b20\d\d-\d\d-\d\d\b|\d\d:\d\d:\d\d", text), f"{name} has a timestamp"
        if name.endswith("manifest.json"):     # JSON has no comments: the manifest names its generator
            assert '"ccgen": ' in text, name
            continue
        first = text.splitlines()[0]
        assert "ccgen" in first and "do not edit" in first, f"{name}: first line is not the preamble"


def test_interrupted_write_keeps_previous_tree(tmp_path, monkeypatch):
    """A write that fails half-way leaves the previous tree whole and no temporary directory behind."""
    from codegen.emit import render
    out = tmp_path / "rpdr"
    render.write_tree(out, {"a.c": "old a\n", "b.c": "old b\n"})
    calls = []
    real = Path.write_text

    def flaky(self, *args, **kwargs):
        calls.append(self)
        if len(calls) == 2:
            raise OSError("disk full (simulated)")
        return real(self, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", flaky)
    with pytest.raises(OSError):
        render.write_tree(out, {"a.c": "new a\n", "b.c": "new b\n"})
    monkeypatch.undo()
    assert (out / "a.c").read_text() == "old a\n" and (out / "b.c").read_text() == "old b\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rpdr"]


def test_unchanged_files_keep_their_mtime(tmp_path):
    from codegen.emit import render
    out = tmp_path / "m"
    render.write_tree(out, {"a.c": "a\n", "b.c": "b\n"})
    os.utime(out / "a.c", (1_000_000, 1_000_000))
    changed = render.write_tree(out, {"a.c": "a\n", "b.c": "b2\n"})
    assert changed == ["b.c"]
    assert (out / "a.c").stat().st_mtime == 1_000_000
    assert render.write_tree(out, {"a.c": "a\n", "b.c": "b2\n"}) == []
