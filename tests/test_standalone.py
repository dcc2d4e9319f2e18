"""test_standalone.py - the suite runs from a bare clone: no ../shared, no absolute machine path in tests or sources."""
from __future__ import annotations

import re
import subprocess

import pytest

from helpers import ROOT

# ../shared (the folder beside the checkout that only some machines have), spelt as a string or
# joined as a path (`ROOT.parent / "shared"`), or a path that names one machine's layout
# (/work/..., /home/<user>/..., /root/..., /Users/...). /tmp and /dev are not.
FORBIDDEN = re.compile(r"\.\./shared\b|/\s*[\"']shared\b|(?<![\w.~-])/(?:work|home|root|Users)/")
PROSE = (".md", ".txt")                 # prose may say what `make contract` reads beside the checkout
CHECKED = ("tests", "codegen", "templates", "experiments", "bench", "embedded")    # what ships, tests and measures it


def tracked_files() -> list[str]:
    """The checkout's files under CHECKED that git tracks, or would (untracked but not ignored)."""
    try:
        out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "--", *CHECKED],
                             cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: nothing to say which files are the project's")
    return [line for line in out.splitlines() if line]


def test_no_file_reads_shared_or_an_absolute_path():
    files = tracked_files()
    assert any(f.startswith("tests/") for f in files) and any(f.startswith("codegen/") for f in files)
    hits = []
    for name in files:
        if name.endswith(PROSE):
            continue
        try:
            text = (ROOT / name).read_text(encoding="utf-8")
        except (UnicodeDecodeError, FileNotFoundError):
            continue                               # binary data, or deleted in the working tree
        for k, line in enumerate(text.splitlines(), 1):
            if name != "tests/test_standalone.py" and FORBIDDEN.search(line):
                hits.append(f"{name}:{k}: {line.strip()[:100]}")
    assert not hits, "a fresh clone has no ../shared and another machine another layout:\n" + "\n".join(hits)
