"""test_assembly.py - the mirror assembly mode, generated and compiled end to end, gives the other branch of σ."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np

from conftest import box_points
from helpers import ROOT
import numeric_rpdr


def test_mirror_mode_end_to_end(tmp_path):
    from codegen.runtime.binding import library
    gen = tmp_path / "generated"
    subprocess.run([sys.executable, "-m", "codegen.cli", "generate", "--quiet", "--assembly", "mirror", "--mechanism", "rpdr",
                    "--output-dir", str(gen)], cwd=ROOT, check=True)
    lib = library("rpdr", generated=gen, build=tmp_path / "build")
    q, qd = box_points(200, seed=7)
    res = lib.model(q, qd)
    keep = res["status"] == 0
    assert keep.sum() > 150   # most of box D assembles in the mirror mode too
    qp = res["qp"][keep]
    s = np.sin(qp[:, 0] + qp[:, 2] - qp[:, 1] - qp[:, 3])
    assert (s < 0).all()
    for i in np.nonzero(keep)[0][:50]:
        ref = numeric_rpdr.reduced_model(q[i], qd[i], mode="mirror")
        got = lib.model(q[i], qd[i])
        assert abs(math.remainder(got["qp"][0, 2] - ref["qp"][2], 2 * math.pi)) < 1e-10  # conditioning ~1/|sin|
        assert np.allclose(got["D"][0], ref["D"], rtol=1e-10, atol=1e-12)
        assert np.allclose(got["Cqdot"][0], ref["Cqd"], rtol=1e-9, atol=1e-10)
        assert np.allclose(got["g"][0], ref["g"], rtol=1e-10, atol=1e-12)
