"""test_memory.py - static memory, proven: struct sizes, no heap in a whole C run, independent controller instances."""
from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest

from helpers import ROOT

GEN = ROOT / "generated" / "rpdr"
STRICT = ["-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
PROGRAM = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "rpdr.h"

static double log_rows[2001 * RPDR_N_LOG], log_chunked[2001 * RPDR_N_LOG];
static int status_rows[2001], status_chunked[2001];

int main(int argc, char **argv)
{
    rpdr_controller_config c;
    rpdr_plant_config p;
    const double q0[2] = {-0.4537856055185257, 2.129301687433082}, qd0[2] = {0.0, 0.0};
    rpdr_simulation s;
    long done = 0, rows = 0;
    int i, st, calls;
    if (argc > 1 && strcmp(argv[1], "sizes") == 0) {
        printf("controller %lu plant %lu controller_config %lu plant_config %lu simulation %lu\n",
               (unsigned long)sizeof(rpdr_controller), (unsigned long)sizeof(rpdr_plant),
               (unsigned long)sizeof(rpdr_controller_config), (unsigned long)sizeof(rpdr_plant_config),
               (unsigned long)sizeof(rpdr_simulation));
        return 0;
    }
    memset(&c, 0, sizeof c);
    memset(&p, 0, sizeof p);
    c.law = RPDR_LAW_PD_SIMPLE_GRAVITY;
    c.velocity = RPDR_VELOCITY_FILTERED;
    c.rate_hz = 1000.0;
    c.filter_cutoff_hz = 50.0;
    c.encoder_counts = 8000;
    c.max_jitter_s = 0.5e-3;
    c.watchdog_limit = 10;
    c.safe_action = RPDR_SAFE_ZERO_TORQUE;
    for (i = 0; i < 2; ++i) {
        c.kp[i] = 10.0;
        c.kv[i] = i ? 0.6 : 0.65;
        c.torque_limit[i] = INFINITY;
        c.region_min[i] = -INFINITY;
        c.region_max[i] = INFINITY;
        c.coulomb_feedforward[i] = 0.05;
        p.viscous[i] = 0.1;
        p.coulomb[i] = 0.05;
        p.static_friction[i] = 0.07;
    }
    c.goal[0] = 0.5235987755982988;
    c.goal[1] = 3.141592653589793;
    p.period_s = 1e-3;
    p.step_s = 1e-4;
    p.stribeck_velocity = 0.05;
    p.smoothing_velocity = 0.01;
    st = rpdr_simulate(&c, &p, q0, qd0, 2001, log_rows, status_rows, &done);
    if (st != 0 || done != 2001) {
        return 1;
    }
    /* the same run resumed in chunks of 7: the same bytes */
    if (rpdr_simulate_init(&s, &c, &p, q0, qd0, 2001) != 0) {
        return 2;
    }
    for (calls = 0; rows < 2001 && calls < 1000; ++calls) {
        if (rpdr_simulate_chunk(&s, 7, log_chunked + rows * RPDR_N_LOG, status_chunked + rows, &done) != 0) {
            return 3;
        }
        rows += done;
    }
    if (rows != 2001 || memcmp(log_rows, log_chunked, sizeof log_rows) != 0
        || memcmp(status_rows, status_chunked, sizeof status_rows) != 0) {
        return 4;
    }
    return 0;
}
"""


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    d = tmp_path_factory.mktemp("mem")
    (d / "main.c").write_text(PROGRAM)
    exe = d / "main"
    srcs = sorted(str(p) for p in GEN.glob("*.c"))
    subprocess.run(["cc", *STRICT, "-g", f"-I{GEN}", "-o", str(exe), str(d / "main.c"), *srcs, "-lm"], check=True)
    return exe


def test_controller_struct_at_most_256_bytes(program, lib):
    import ctypes
    out = subprocess.run([str(program), "sizes"], capture_output=True, text=True, check=True).stdout
    print("\n  sizeof:", out.strip())
    sizes = dict(zip(out.split()[::2], map(int, out.split()[1::2])))
    assert sizes["controller"] <= 256
    m = __import__("sys").modules[type(lib).__module__]
    assert sizes["controller"] == ctypes.sizeof(m.Controller)          # the binding mirrors the C layout
    assert sizes["plant"] == ctypes.sizeof(m.Plant)
    assert sizes["controller_config"] == ctypes.sizeof(m.ControllerConfig)
    assert sizes["simulation"] == ctypes.sizeof(m.Simulation)


def test_run_in_chunks_is_the_whole_run_in_c(program):
    """The paper's run through rpdr_simulate and through rpdr_simulate_chunk, 7 samples a call: memcmp-equal."""
    assert subprocess.run([str(program)]).returncode == 0


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
def test_whole_run_allocates_nothing(program):
    """A whole closed-loop run of the paper's experiment in C, then in chunks: valgrind counts 0 heap allocations."""
    run = subprocess.run(["valgrind", "--error-exitcode=1", str(program)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
    usage = re.search(r"total heap usage: ([\d,]+) allocs", run.stderr)
    assert usage and usage.group(1) == "0", run.stderr[-1000:]


def test_two_controllers_interleaved_do_not_interfere(lib):
    """Two instances stepped alternately give exactly what each gives alone."""
    from codegen.spec import experiment
    from codegen.runtime.simulate import configs
    ca, _ = configs(experiment.load(ROOT / "experiments" / "paper.toml"), lib)
    cb, _ = configs(experiment.load(ROOT / "experiments" / "paper_ideal.toml"), lib)
    rng = np.random.default_rng(5)
    qs = [np.radians([-26.0, 122.0]) + rng.normal(scale=0.01, size=2) for _ in range(300)]
    qds = [rng.normal(size=2) for _ in range(300)]
    a_solo, b_solo = lib.controller(ca), lib.controller(cb)
    ua_solo = [a_solo.step(q, qd)[0] for q, qd in zip(qs, qds)]
    ub_solo = [b_solo.step(q, qd)[0] for q, qd in zip(qs, qds)]
    a, b = lib.controller(ca), lib.controller(cb)
    for k, (q, qd) in enumerate(zip(qs, qds)):
        assert np.array_equal(a.step(q, qd)[0], ua_solo[k])
        assert np.array_equal(b.step(q, qd)[0], ub_solo[k])
