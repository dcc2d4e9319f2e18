"""render.py - the Jinja environment, the generated files' preamble, and the atomic write-if-changed of a tree."""
from __future__ import annotations

import ctypes
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import jinja2

from codegen.files.locks import folder_lock
from codegen.files.destinations import write_file, writing_into  # noqa: F401  (write_file: the one writer of single files, re-exported for its callers)
from codegen.files.resources import templates
from codegen.spec import contract as rt_loop     # the rt-loop program's part of the contract

if TYPE_CHECKING:
    from codegen.emit.template_context import Contexts

# template -> output name, with {name} the mechanism's name and {sigma} the path of sigma (closed or newton,
# the derivation's): the algorithms of the two paths live in their own templates, so none branches on the path.
# Each template's context is template_context.CONTEXTS' function of the same entry.
TEMPLATE_FILES = (
    ("model.h.j2", "{name}.h"),
    ("model_{sigma}.c.j2", "{name}_model.c"),
    ("controller_{sigma}.c.j2", "{name}_controller.c"),
    ("plant_{sigma}.c.j2", "{name}_plant.c"),
    ("binding.py.j2", "{name}_binding.py"),
    ("rt_loop.c.j2", rt_loop.SOURCE),       # the rt-loop program: not a .c name, so no library build takes it
)


def environment() -> jinja2.Environment:
    """Templates from files only; undefined names are errors; no HTML escaping."""
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(templates())),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
    )


def render(contexts: Contexts) -> dict[str, str]:
    """Every template rendered with its own context, as {file name: text}; the path of sigma picks each file's
    template."""
    env = environment()
    return {out.format(name=contexts.name): env.get_template(tpl.format(sigma=contexts.path))
            .render(contexts.templates[tpl]) for tpl, out in TEMPLATE_FILES}


def with_preamble(preamble: str, files: dict[str, str]) -> dict[str, str]:
    """CasADi's files, each behind one preamble comment line (their own text is untouched)."""
    return {name: f"/* {preamble} */\n{text}" for name, text in files.items()}


# how to generate into another folder, for the message of one that cannot take the tree
ELSEWHERE = ("generate elsewhere: `ccgen generate --output-dir DIR`; the other commands generate a user's mechanism "
             "into ./generated of the current folder, so run them from a folder you can write to (Python: "
             "cg.build(..., workdir=DIR))")

_RENAME_EXCHANGE = 2   # renameat2(2) flag: swap two paths atomically (Linux 3.15+)


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap two directories where the kernel can; False where it cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    return fn(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE) == 0


def _recover(out: Path) -> None:
    """Undo what an interrupted write_tree left: restore a moved-away tree, drop stale temporaries."""
    for old in sorted(out.parent.glob(f".{out.name}.old-*")):
        kept = old / out.name
        if not out.exists() and kept.is_dir():
            os.rename(kept, out)
        shutil.rmtree(old, ignore_errors=True)
    for new in out.parent.glob(f".{out.name}.new-*"):
        shutil.rmtree(new, ignore_errors=True)


def write_tree(out: Path, files: dict[str, str]) -> list[str]:
    """Make directory `out` hold exactly `files`, atomically; return the names whose content changed.

    The new tree is written beside `out` and swapped into place in one atomic
    rename(2) exchange, so a run killed at any instant leaves either the previous
    tree or the new one, whole. (Where the exchange is unavailable, two renames
    are used and the next run restores a tree that was moved away.) Unchanged
    files keep their modification time; if nothing changed, nothing is touched.
    Writers of trees in one folder hold that folder's lock, so concurrent calls
    queue instead of removing each other's temporary folders.

    A folder that cannot take the tree (read-only, full) is a SpecError naming
    it and how to generate elsewhere; the temporary tree is removed first, so
    nothing is left half-written and the previous tree stays whole.
    """
    for name in files:
        if Path(name).name != name or name.startswith(".") or "/" in name or "\\" in name:
            raise ValueError(f"generated file name {name!r} would leave the output directory")
    with writing_into(out, "generated folder", ELSEWHERE):
        with folder_lock(out.parent):      # concurrent writers of one tree queue; none removes another's files
            return _write_tree_locked(out, files)


def _write_tree_locked(out: Path, files: dict[str, str]) -> list[str]:
    _recover(out)
    old = {p.name: p.read_text(encoding="utf-8") for p in out.iterdir() if p.is_file()} if out.is_dir() else {}
    changed = sorted(n for n, text in files.items() if old.get(n) != text)
    if not changed and set(old) == set(files):
        return []
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.new-", dir=out.parent))
    try:
        for name, text in sorted(files.items()):
            if name in changed:
                (tmp / name).write_text(text, encoding="utf-8")
            else:
                shutil.copy2(out / name, tmp / name)
        os.chmod(tmp, 0o755)
        if out.exists():
            if _exchange(tmp, out):
                shutil.rmtree(tmp)      # tmp now holds the previous tree
            else:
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
