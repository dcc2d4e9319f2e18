"""test_reproducibility.py - generation is byte-identical across runs, hash seeds and folders, and matches generated/.

One regeneration, done once for the whole suite (`make test` runs no separate check-generated):
from a foreign folder, with a hash seed of its own, into a temporary tree. generated/ was made
by another run (`ccgen generate` from the checkout, a random seed), so equality with it shows
both that generated/ is current and that the output depends on neither the seed nor the folder.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT

GENERATED = ROOT / "generated"


def _tree(root: Path) -> dict[str, bytes]:
    """{relative path: bytes} of every generated file below root (not the data package's __init__.py)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != "__init__.py" and "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory) -> dict[str, bytes]:
    """Every built-in generated anew, from an empty folder outside the checkout, PYTHONHASHSEED=4242."""
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    env = dict(os.environ, PYTHONHASHSEED="4242")
    subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--output-dir", str(elsewhere / "gen")],
                   cwd=elsewhere, env=env, check=True)
    return _tree(elsewhere / "gen")


def test_committed_tree_is_current_and_independent_of_seed_and_folder(regenerated):
    """What `make check-generated` checks, from another folder and with another seed."""
    committed = _tree(GENERATED)
    assert committed.keys() == regenerated.keys()
    for name in regenerated:
        assert committed[name] == regenerated[name], f"generated/{name} is stale or not reproducible: run `make generate`"


def _numeric_variants() -> list[tuple[str, dict[str, str]]]:
    """Environments under which NumPy's and OpenBLAS's floating point takes other routes on this machine.

    NumPy dispatches its loops by CPU (NPY_DISABLE_CPU_FEATURES takes its dispatch targets away, leaving the
    baseline); OpenBLAS picks a kernel per CPU (OPENBLAS_CORETYPE forces one: only kernels the CPU can run);
    its threads split sums differently. A derivation whose constants came from either would show here: one
    did (issue 21 item 14: the Delta's closed form took np.linalg.inv and BLAS dot products, and its text
    changed with OPENBLAS_CORETYPE=SkylakeX against Haswell).
    """
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__     # what this CPU has
    cores = [core for core, need in (("Prescott", ("SSE3",)), ("Sandybridge", ("AVX",)), ("Haswell", ("AVX2", "FMA3")),
                                     ("SkylakeX", ("AVX512F", "AVX512BW", "AVX512VL")))
             if all(__cpu_features__.get(f) for f in need)]     # the oldest and the newest kernel this CPU runs
    out = [("numpy-baseline-blas-1-thread", {"NPY_DISABLE_CPU_FEATURES": " ".join(__cpu_dispatch__),
                                              "OPENBLAS_NUM_THREADS": "1"})]
    out += [(f"openblas-{core}-2-threads", {"OPENBLAS_CORETYPE": core, "OPENBLAS_NUM_THREADS": "2"})
            for core in dict.fromkeys(cores[:1] + cores[-1:])]
    return [pytest.param(label, env, id=label) for label, env in out]


@pytest.mark.slow
@pytest.mark.parametrize("label, env", _numeric_variants())
def test_generation_is_the_same_on_other_numeric_routes(label, env, tmp_path):
    """The text is made by exact arithmetic, not by the machine's NumPy or BLAS (docs/pipeline.md): regenerated
    with other SIMD dispatch, another BLAS kernel and other BLAS threads, every file equals generated/'s."""
    run_env = {k: v for k, v in os.environ.items() if not k.startswith(("OPENBLAS_", "NPY_"))}
    run_env.update(env)
    subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--output-dir", str(tmp_path / "gen")],
                   cwd=tmp_path, env=run_env, check=True)
    committed, again = _tree(GENERATED), _tree(tmp_path / "gen")
    assert committed.keys() == again.keys()
    differ = [name for name in again if committed[name] != again[name]]
    assert not differ, f"{label}: {differ} differ from generated/"


def test_no_timestamps_or_absolute_paths(regenerated):
    for name, data in regenerated.items():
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


def test_generate_check_compares_the_whole_tree(tmp_path):
    """`ccgen generate --check` is current on the committed tree (its manifest included: it once compared the
    manifest with nothing, and called every tree STALE), and STALE with a diff naming the file that changed."""
    from helpers import ccgen
    ok = ccgen("generate", "--check", "--quiet", "--mechanism", "fourbar", "--output-dir", str(GENERATED), cwd=tmp_path)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "fourbar: current" in ok.stderr and ok.stdout == ""
    copy = tmp_path / "gen" / "fourbar"
    copy.mkdir(parents=True)
    for name, data in _tree(GENERATED / "fourbar").items():
        (copy / name).write_bytes(data)
    edited = copy / "fourbar_model.c"
    edited.write_bytes(edited.read_bytes().replace(b"\n", b"\n/* edited */\n", 1))
    stale = ccgen("generate", "--check", "--quiet", "--mechanism", "fourbar", "--output-dir", str(tmp_path / "gen"),
                  cwd=tmp_path)
    assert stale.returncode == 1 and "fourbar: STALE" in stale.stderr
    assert "committed/fourbar/fourbar_model.c" in stale.stdout and "-/* edited */" in stale.stdout
    assert "manifest.json" not in stale.stdout        # the manifest records the generator's files, not the copy's
