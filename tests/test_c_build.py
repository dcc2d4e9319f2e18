"""test_c_build.py - the emitted C builds under the strict flags, links with -lm only, and holds no mutable state."""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from helpers import ROOT
import numeric_rpdr

GEN = ROOT / "generated" / "rpdr"
STRICT = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
LIBM = {"acos", "asin", "atan", "atan2", "ceil", "cos", "exp", "fabs", "floor", "fmax", "fmin", "log",
        "pow", "sin", "sincos", "sqrt", "tan", "tanh"}
COMPILERS = [c for c in ("cc", "gcc", "clang") if shutil.which(c)]


@pytest.mark.parametrize("compiler", COMPILERS)
def test_strict_flags_compile(compiler, tmp_path):
    """`cc -O2 -std=c99 -Wall -Wextra -Werror -pedantic -c generated/rpdr/*.c` with no other flag."""
    srcs = sorted(str(p) for p in GEN.glob("*.c"))
    run = subprocess.run([compiler, *STRICT, "-c", *srcs], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr   # warning-free, not merely error-free


def _objects(tmp_path: Path) -> list[Path]:
    srcs = sorted(str(p) for p in GEN.glob("*.c"))
    subprocess.run(["cc", *STRICT, "-c", *srcs], cwd=tmp_path, check=True)
    return sorted(tmp_path.glob("*.o"))


def test_no_mutable_globals_and_no_allocation(tmp_path):
    """nm shows no data/bss symbols (no mutable globals) and no reference outside libm and rpdr_*."""
    for obj in _objects(tmp_path):
        out = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            parts = line.split()
            kind, sym = parts[-2], parts[-1]
            assert kind not in "DdBbCGgSs", f"{obj.name}: mutable global {sym} ({kind})"
            if kind == "U":
                assert sym in LIBM or sym.startswith("rpdr_"), f"{obj.name}: calls {sym}"


def test_links_with_libm_only(tmp_path):
    """A program using the public header links with -lm alone and agrees with the independent model."""
    prog = tmp_path / "main.c"
    prog.write_text(
        '#include <stdio.h>\n#include "rpdr.h"\n'
        "int main(void) {\n"
        "    const double q[2] = {-0.45378560551852565, 2.1293016874330819};\n"
        "    double qp[4];\n"
        "    int st = rpdr_sigma(q, qp);\n"
        '    printf("%d %.17g %.17g\\n", st, qp[2], qp[3]);\n'
        "    return st;\n}\n")
    exe = tmp_path / "main"
    srcs = sorted(str(p) for p in GEN.glob("*.c"))
    subprocess.run(["cc", *STRICT, f"-I{GEN}", "-o", str(exe), str(prog), *srcs, "-lm"], check=True)
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    ref = numeric_rpdr.sigma_newton([-0.45378560551852565, 2.1293016874330819])
    assert out[0] == "0"
    assert abs(float(out[1]) - ref[2]) < 1e-12 and abs(float(out[2]) - ref[3]) < 1e-12  # Newton polished to 1e-14


def test_no_forbidden_constructs():
    """No allocation, I/O or goto in the emitted C (recursion and loops are reviewed in the templates)."""
    for path in list(GEN.glob("*.c")) + list(GEN.glob("*.h")) + list(GEN.glob("*.inc")):
        text = path.read_text()
        assert text.isascii(), f"{path.name} is not plain ASCII (cross compilers and old toolchains)"
        for word in ("malloc(", "calloc(", "realloc(", "free(", "printf(", "fopen(", "goto "):
            assert word not in text, f"{path.name} contains {word}"
