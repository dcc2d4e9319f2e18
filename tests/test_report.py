"""test_report.py - `ccgen report`: one self-contained HTML page that renders in headless Chromium."""
from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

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
    assert len(srcs) == 3 and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "http://" not in text and "https://" not in text and "<link" not in text   # nothing fetched
    assert "0.2451" in text and "5.70" in text and "about 0.4" in text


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
