"""test_report.py - `ccgen report`: one self-contained HTML page that renders in headless Chromium."""
from __future__ import annotations

import base64
import io
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

from helpers import CCGEN, ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: a whole report through the CLI

CHROMIUM = shutil.which("chromium")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "report.html"
    run = subprocess.run(CCGEN + ["report", str(ROOT / "experiments" / "paper.toml"), "--output", str(out),
                                  "--trials", "2"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    return out


def test_self_contained_with_every_section(report):
    text = report.read_text(encoding="utf-8")
    for heading in ("Mechanism", "Experiment", "Certification (Theorem 2.1)", "Figures", "Numbers"):
        assert f"<h2>{heading}</h2>" in text
    srcs = re.findall(r"src='([^']*)'", text) + re.findall(r'src="([^"]*)"', text)
    # Figures 6, 7, 8 as PNG, then the run's animation as a GIF (ccgen animate)
    assert len(srcs) == 4 and all(s.startswith("data:image/png;base64,") for s in srcs[:3])
    assert srcs[3].startswith("data:image/gif;base64,")
    gif = base64.b64decode(srcs[3].split(",", 1)[1])
    assert gif[:6] == b"GIF89a" and len(gif) < 300_000        # kept small: the report stays light
    frames = Image.open(io.BytesIO(gif)).n_frames
    assert frames == 41               # rows 0, 51, ..., 1989 and the last, 2000, of the 2 s run at 1 kHz
    assert "http://" not in text and "https://" not in text and "<link" not in text   # nothing fetched
    assert "0.2451" in text and "5.70" in text and "about 0.4" in text


def test_sweep_section_beside_the_existing_ones(tmp_path):
    """`--sweep` adds a section with its table and heat map; every other section stays as it was."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    rows = [{"run": r, "grid_index": r // 2, "sample": r % 2, "controller.kp[1]": kp, "controller.kp[2]": kp,
             "controller.kv": kv, "settled": kp > 5.0, "settle_time_s": 0.5 if kp > 5.0 else None,
             "overshoot_deg": 1.0, "peak_abs_u": 2.0, "final_error_deg": 0.1, "worst_status": 0}
            for r, (kp, kv) in enumerate((kp, kv) for kp in (5.0, 10.0) for kv in (0.3, 0.65) for _ in range(2))]
    pq.write_table(pa.Table.from_pylist(rows), tmp_path / "r.parquet")
    out = tmp_path / "report.html"
    run = subprocess.run(CCGEN + ["report", str(ROOT / "experiments" / "paper.toml"), "--output", str(out),
                                  "--trials", "2", "--sweep", str(tmp_path / "r.parquet")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    text = out.read_text(encoding="utf-8")
    for heading in ("Mechanism", "Experiment", "Certification (Theorem 2.1)", "Figures", "Numbers", "Sweep"):
        assert f"<h2>{heading}</h2>" in text
    assert text.index("<h2>Numbers</h2>") < text.index("<h2>Sweep</h2>")
    assert len(re.findall(r"src='data:image/png;base64,", text)) == 4       # Figures 6, 7, 8 and the heat map
    assert "<td>4 (50.0%)</td>" in text and "over controller.kp and controller.kv" in text   # the defaults


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="chromium not installed (CI installs it)")
def test_renders_in_headless_chromium(report, tmp_path):
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM or "chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--hide-scrollbars", "--window-size=1200,2400",
           f"--screenshot={shot}", report.as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120, check=True)
    import matplotlib.image as mpimg
    img = mpimg.imread(shot)
    assert img.shape[0] == 2400 and img.shape[1] == 1200
    ink = np.mean(img[:, :, :3] < 0.9)          # not a blank page: text, tables and figures drawn
    assert ink > 0.02, ink
    # the figures were decoded: some rows carry many coloured (non-grey) pixels
    rgb = img[:, :, :3]
    coloured = (rgb.max(axis=2) - rgb.min(axis=2)) > 0.25
    assert coloured.sum() > 2000


def _experiment(tmp_path, mechanism: str, n: int, q0: float, goal: float, kp: float, kv: float) -> str:
    """A minimal experiment on a built-in: exact velocity, no friction, 0.5 s."""
    v = lambda x: "[" + ", ".join([repr(x)] * n) + "]"  # noqa: E731
    text = (f'mechanism = "{mechanism}"\n[initial]\nq = {v(q0)}\nqdot = {v(0.0)}\n'
            f'[controller]\nlaw = "pd_simple_gravity"\ngoal = {v(goal)}\nkp = {v(kp)}\nkv = {v(kv)}\n'
            'rate_hz = 1000.0\nvelocity = "exact"\n[plant]\nstep_s = 1e-4\n[run]\nduration_s = 0.5\n')
    path = tmp_path / f"{mechanism}.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


def test_spatial_mechanism_tables_and_refusals(tmp_path):
    """The Delta (revolute q): its 3D links and joints in the tables, certification by the interval route over
    its default box and the 3D singularity map's figure. Stewart (q in m): refused in one line, exit 2,
    nothing written."""
    out = tmp_path / "delta.html"
    run = subprocess.run(CCGEN + ["report", _experiment(tmp_path, "delta", 3, 0.0, 0.3, 2.0, 0.6),
                                  "--output", str(out), "--trials", "1"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    text = out.read_text(encoding="utf-8")
    assert "<td>(0.2, 0, 0)</td>" in text                     # theta1's position A_1 = (R_b, 0, 0)
    assert "Not run:" not in text and "No singularity map:" not in text
    assert "<td>region</td><td>[-15.0, 45.0, -15.0, 45.0, -15.0, 45.0] deg</td>" in text   # the default box
    beta = float(re.search(r"proven upper bound of ‖∂g/∂q‖₂ \(N m/rad\)</td><td>([0-9.]+)<", text).group(1))
    # the independent maximum of |dg/dq|_2 over that box is 1.7313 N m/rad (tests/test_certify_delta.py's
    # finite differences of tests/numeric_spatial.py); a proved bound lies above it and within the 1.25x asked
    assert 1.7313 <= beta <= 1.25 * 1.7313, beta
    assert "alt='The singular sets over the motor angles'" in text and "type-2 points (the fold" in text
    out = tmp_path / "stewart.html"
    run = subprocess.run(CCGEN + ["report", _experiment(tmp_path, "stewart", 6, 0.9435, 0.95, 5000.0, 1200.0),
                                  "--output", str(out)], capture_output=True, text=True)
    assert run.returncode == 2 and not out.exists()
    assert len(run.stderr.strip().splitlines()) == 1 and "independent coordinates are all revolute" in run.stderr
