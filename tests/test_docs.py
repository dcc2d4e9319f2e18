"""test_docs.py - the README and docs/ stay readable and linked: short table cells, no dead relative link.

README's tables are an index: a cell a person can read (at most 200 characters), the details on the
docs page it links. Every relative link of README.md and docs/*.md names a file that exists, and a
`#anchor` one of that page's headings (GitHub's anchors: lower case, punctuation dropped, spaces as
hyphens, a repeated heading numbered -1, -2, ...).
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
MAX_CELL = 200
LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^\s*(```|~~~)")


def prose(text: str) -> list[tuple[int, str]]:
    """(line number, line) of the text outside fenced code blocks, inline code spans blanked."""
    out, fenced = [], False
    for i, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((i, re.sub(r"`[^`]*`", lambda m: " " * len(m.group()), line)))
    return out


def anchor(heading: str) -> str:
    """GitHub's anchor of a heading's text."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).replace("`", "").strip().lower()
    return "".join(c for c in text if c.isalnum() or c in "-_ ").replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_raw(page):
        m = re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if m:
            base = anchor(m.group(2))
            k = seen.get(base, 0)
            seen[base] = k + 1
            out.add(base if k == 0 else f"{base}-{k}")
    return out


def prose_raw(page: Path) -> list[tuple[int, str]]:
    """Like prose(), but with code spans kept (a heading's `code` is part of its anchor)."""
    out, fenced = [], False
    for i, line in enumerate(page.read_text(encoding="utf-8").splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
        elif not fenced:
            out.append((i, line))
    return out


def cells(line: str) -> list[str]:
    """The cells of a Markdown table row (`\\|` is a pipe inside a cell)."""
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]


def test_the_pages_exist():
    assert (ROOT / "docs" / "pipeline.md").is_file() and (ROOT / "docs" / "extending.md").is_file()
    assert len(PAGES) > 10


def test_readme_table_cells_are_short():
    long = []
    for i, line in prose_raw(ROOT / "README.md"):
        if line.lstrip().startswith("|"):
            long += [f"README.md:{i}: {len(c)} characters: {c[:60]}..." for c in cells(line) if len(c) > MAX_CELL]
    assert not long, "\n".join(long)


def test_readme_tables_are_found():
    rows = [line for _, line in prose_raw(ROOT / "README.md") if line.lstrip().startswith("|")]
    assert any("`ccgen generate" in r for r in rows) and any("`make test-fast`" in r for r in rows)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_relative_links_resolve(page):
    bad = []
    for i, line in prose(page.read_text(encoding="utf-8")):
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target):       # http:, https:, mailto:: not a file
                continue
            path, _, frag = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            where = f"{page.relative_to(ROOT)}:{i}: {target}"
            if not dest.exists():
                bad.append(f"{where}: no such file")
            elif frag and dest.suffix == ".md" and frag not in anchors(dest):
                bad.append(f"{where}: no heading with that anchor in {dest.relative_to(ROOT)}")
    assert not bad, "\n".join(bad)


def test_the_anchor_rule():
    assert anchor("Real time (`ccgen rt-loop`)") == "real-time-ccgen-rt-loop"
    assert anchor("--certify: beta and certified") == "--certify-beta-and-certified"
    assert anchor("Theorem 2.1 for the Delta") == "theorem-21-for-the-delta"
    assert anchor("The report's sweep section") == "the-reports-sweep-section"
