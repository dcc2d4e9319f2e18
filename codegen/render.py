"""render.py - the Jinja environment, the generated files' preamble, and the atomic write-if-changed of a tree."""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import jinja2

TEMPLATE_DIR = Path(__file__).resolve().parent.parent / "templates"

# template -> output name, with {name} the mechanism's name.
OUTPUTS = (
    ("model.h.j2", "{name}.h"),
    ("model.c.j2", "{name}_model.c"),
    ("controller.c.j2", "{name}_controller.c"),
    ("plant.c.j2", "{name}_plant.c"),
    ("binding.py.j2", "{name}_binding.py"),
)


def environment() -> jinja2.Environment:
    """Templates from files only; undefined names are errors; no HTML escaping."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render(ctx: dict[str, Any]) -> dict[str, str]:
    """Every template rendered with `ctx`, as {file name: text}."""
    env = environment()
    return {out.format(name=ctx["name"]): env.get_template(tpl).render(ctx) for tpl, out in OUTPUTS}


def with_preamble(preamble: str, files: dict[str, str]) -> dict[str, str]:
    """CasADi's files, each behind one preamble comment line (their own text is untouched)."""
    return {name: f"/* {preamble} */\n{text}" for name, text in files.items()}


def write_tree(out: Path, files: dict[str, str]) -> list[str]:
    """Make directory `out` hold exactly `files`, atomically; return the names whose content changed.

    The new tree is written beside `out` and renamed into place, so an interrupted
    or failed run leaves the previous tree whole. Unchanged files keep their
    modification time; if nothing changed, nothing is touched.
    """
    for name in files:
        if Path(name).name != name or name.startswith("."):
            raise ValueError(f"generated file name {name!r} would leave the output directory")
    old = {p.name: p.read_text(encoding="utf-8") for p in out.iterdir() if p.is_file()} if out.is_dir() else {}
    changed = sorted(n for n, text in files.items() if old.get(n) != text)
    if not changed and set(old) == set(files):
        return []
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    try:
        for name, text in sorted(files.items()):
            if name in changed:
                (tmp / name).write_text(text, encoding="utf-8")
            else:
                shutil.copy2(out / name, tmp / name)
        if out.exists():
            trash = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
            os.rename(out, trash / out.name)
            os.rename(tmp, out)
            shutil.rmtree(trash)
        else:
            os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return changed
