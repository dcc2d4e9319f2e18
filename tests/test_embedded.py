"""test_embedded.py - `make embedded`: the generated code on a Cortex-M4F under QEMU agrees with the host, both builds.

Skipped when the cross toolchain or QEMU is missing, unless $CI is set: in CI
(.ci/run installs gcc-arm-none-eabi, libnewlib-arm-none-eabi and
qemu-system-arm) the test must run, and a missing tool fails it.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest

from helpers import ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: cross-compiles and runs under QEMU

TOOLS = ("arm-none-eabi-gcc", "qemu-system-arm")


@pytest.fixture(scope="module")
def embedded_output() -> str:
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing and not os.environ.get("CI"):
        pytest.skip(f"{' and '.join(missing)} not installed (apt-get install gcc-arm-none-eabi "
                    "libnewlib-arm-none-eabi qemu-system-arm); with CI set this test runs and fails instead")
    run = subprocess.run(["make", "--no-print-directory", "embedded"], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)
    out = run.stdout + run.stderr
    print(out)
    assert run.returncode == 0, f"make embedded failed (status {run.returncode}):\n{out[-6000:]}"
    return out


BUILDS = (("double", "rpdr", "double"), ("float", "rpdr", "float"), ("delta-float", "delta", "float"))


def test_every_build_passes_on_qemu(embedded_output):
    """One `embedded: N passed, 0 failed` line per build (the RPDR in double and float, the Delta in float),
    each after its own QEMU run of the required command."""
    out = embedded_output
    for build, mech, real in BUILDS:
        assert (f"qemu-system-arm -M mps2-an386 -nographic -semihosting -kernel "
                f"build/embedded/{build}/check.elf") in out
        assert f"embedded: {mech} {real} build on Cortex-M4F" in out
        assert f"embedded: {build} build: QEMU exit status 0" in out
    # the Delta's float tolerance is embedded/vectors.py's stated one (the RPDR's, its σ being in closed form)
    assert "embedded: delta float build on Cortex-M4F (newlib libm) against" in out and "tolerance 1e-05" in out
    results = re.findall(r"^embedded: (\d+) passed, (\d+) failed$", out, re.M)
    assert len(results) == 3, results
    for passed, failed in results:
        assert int(passed) > 0 and int(failed) == 0, results


def test_size_table_printed(embedded_output):
    """.text/.data/.bss of the controller alone and of controller plus plant, for both builds."""
    out = embedded_output
    assert re.search(r"^size: generated code on Cortex-M4F", out, re.M)
    for real in ("double", "float", "delta-float"):
        for program in ("controller", "controller+plant"):
            row = re.search(rf"^{real}\s+{re.escape(program)}\s+total generated\s+(\d+)\s+(\d+)\s+(\d+)", out, re.M)
            assert row, f"no size row for {real} {program}"
            assert int(row.group(1)) > 0
            assert int(row.group(2)) == int(row.group(3)) == 0, "the generated code has no mutable globals"


def test_stack_tables_printed(embedded_output):
    """Per-function frames from -fstack-usage, sorted; worst cases of the entry points, static and measured."""
    out = embedded_output
    assert "stack: frame of each function (-fstack-usage" in out
    block = out.split("stack: frame of each function", 1)[1]
    rows = re.findall(r"^(rpdr_\S+)\s+rpdr_\S+\.(?:c|inc)\s+(\d+|-)\s+(\d+|-)\s+-\s+static", block, re.M)
    assert len(rows) >= 10, rows
    largest = [max(int(x) for x in (d, f) if x != "-") for _, d, f in rows]
    assert largest == sorted(largest, reverse=True), "the stack table is not sorted"
    assert "stack: worst case of the public entry points" in out
    for fn in ("rpdr_controller_step", "rpdr_plant_step"):
        row = re.search(rf"^{fn}\s+(\d+)\s+(\d+)\s+(\d+)\s+(\d+)\s", out, re.M)
        assert row, f"no measured stack for {fn}"
    for fn in ("delta_controller_step", "delta_plant_step"):        # one build: static and measured
        assert re.search(rf"^{fn}\s+(\d+)\s+(\d+)\s+{fn}", out, re.M), f"no measured stack for {fn}"


def test_float_build_uses_no_soft_double(embedded_output):
    """The float build pulls no soft-float double routines from libgcc: every real operation is on the FPU."""
    for build, program in ((b, p) for b in ("float", "delta-float") for p in ("controller", "controller+plant")):
        row = re.search(rf"^{build}\s+{re.escape(program)}\s+total generated\s+\d+\s+\d+\s+\d+\s+\|\s+(\d+)\s+(\d+)",
                        embedded_output, re.M)
        assert row and int(row.group(2)) == 0, f"{build} {program}: libgcc code pulled in (a double promotion?)"
