"""destinations.py - where ccgen writes: destinations checked up front, atomic or streamed writes that never replace a node, strict JSON.

Every file ccgen writes goes through `open_output` (a stream) or `write_file`
(bytes or text at once). A regular file, or a new name, is written to a
temporary file in the destination's folder and renamed over it when complete,
so a reader never sees half a file and a failure leaves the previous file
whole. A symlink is resolved first and its target is what is written, the
link itself is kept. A FIFO or a character device (a terminal, a private
/dev/null) is opened and written in place, with no rename. Anything else that
already exists there (a directory, a socket, a block device) is refused. No
node is ever replaced. The commands call `check_output` and `check_output_dir`
on every destination before any work, so a bad path is one line and exit 2
before anything is computed or half-written.
"""
from __future__ import annotations

import errno
import json
import math
import os
import stat
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Literal, overload

from codegen.spec.errors import SpecError, shown

PathLike = str | os.PathLike[str]
# A JSON object as json_text writes it (a report, a manifest): its values are of any JSON type, as the json
# module types them (Any).
JsonObject = dict[str, Any]


@dataclass(frozen=True)
class Destination:
    """Where the bytes for one output path go."""

    path: Path          # as the user gave it
    target: Path        # the file written: symlinks resolved
    direct: bool        # a FIFO or character device, written in place (no temporary, no rename)
    device: bool = False    # a character device (a terminal, a null device)
    mode: int | None = None     # the permission bits of the regular file it replaces, if any


_KINDS = ((stat.S_ISDIR, "a directory"), (stat.S_ISSOCK, "a socket"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISREG, "a file"))


def _kind(mode: int) -> str:
    """What a node is, for a message: "a socket", "a block device", ..."""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _stat(path: Path, label: str) -> os.stat_result | None:
    """os.stat through symlinks; None where nothing is there (yet)."""
    try:
        return os.stat(path)
    except (FileNotFoundError, NotADirectoryError):
        return None
    except OSError as exc:      # a symlink loop, a name too long, a folder not searchable
        raise SpecError(f"{label}: {exc.strerror}") from None


def _probe(folder: Path, label: str) -> None:
    """Refuse a folder (or, for one still to be made, its nearest existing ancestor) that cannot take a new entry.

    The probe creates and removes an empty directory: that is what the write
    needs (a temporary entry beside the target), and it catches what access(2)
    misses as root: /proc and /sys, immutable folders, read-only mounts.
    """
    here = folder
    while not os.path.lexists(here) and here != here.parent:
        here = here.parent
    if not here.is_dir():
        raise SpecError(f"{label}: {shown(here)} is not a directory")
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".ccgen-probe-", dir=here))
    except OSError as exc:
        raise SpecError(f"{label}: cannot create files in {shown(here)}: {exc.strerror}") from None


def destination(path: PathLike, what: str = "output") -> Destination:
    """Check where `path` would be written (SpecError naming `what` and the path where it cannot be)."""
    if os.fspath(path) == "":
        raise SpecError(f"{what}: an empty file name")
    p = Path(path)
    label = f"{what} {shown(p)}"
    if "\0" in os.fspath(path):
        raise SpecError(f"{label}: a file name cannot contain a NUL character")
    if os.fspath(path).endswith(os.sep):
        raise SpecError(f"{label}{os.sep}: ends in {os.sep}, so names a directory; expected a file name")
    st = _stat(p, label)
    if st is not None:
        if stat.S_ISFIFO(st.st_mode) or stat.S_ISCHR(st.st_mode):
            return Destination(p, p, True, stat.S_ISCHR(st.st_mode))
        if stat.S_ISDIR(st.st_mode):
            raise SpecError(f"{label}: is a directory, expected a file name")
        if not stat.S_ISREG(st.st_mode):
            raise SpecError(f"{label}: is {_kind(st.st_mode)}; ccgen writes regular files, FIFOs and "
                            f"character devices only")
    target = Path(os.path.realpath(p))
    _probe(target.parent, label)
    return Destination(p, target, False, mode=None if st is None else stat.S_IMODE(st.st_mode))


def _same(a: Path, b: Path) -> bool:
    """The same file: one resolved path, or one inode (a hard link)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output(outputs: Sequence[tuple[str, PathLike | None]],
                 inputs: Sequence[tuple[str, PathLike | None]] = ()) -> list[Destination]:
    """Check every (option, path) output up front: writable, not a directory, distinct from the others and the inputs.

    Character devices are exempt from the distinctness check (two outputs may
    both go to a null device). None entries (an option not given) are skipped,
    and so are inputs that do not exist (a built-in name, or a missing file the
    command will report).
    """
    dests = [(what, destination(p, what)) for what, p in outputs if p is not None]
    for k, (what, d) in enumerate(dests):
        if d.device:
            continue
        for other, e in dests[:k]:
            if _same(d.path, e.path):
                raise SpecError(f"{what} {shown(d.path)}: is the same file as {other} {shown(e.path)}")
        for other, p in inputs:
            if p is not None and os.path.exists(p) and _same(d.path, Path(p)):
                raise SpecError(f"{what} {shown(d.path)}: is the same file as the input {other} {shown(p)}; "
                                  f"refusing to overwrite it")
    return [d for _, d in dests]


def check_folder(folder: PathLike, inputs: Sequence[tuple[str, PathLike | None]], what: str,
                 written: Callable[[str], bool] | None = None) -> None:
    """Refuse a folder output that would overwrite or remove one of the `inputs` (SpecError naming both).

    With `written` None the folder is replaced or removed as a whole (a generated tree, a sweep's chunk
    folder): no input may lie inside it, after resolving symlinks. Otherwise `written(name)` says which
    entries the command writes there (a sweep's run-<run>.csv): none may be an input or lead to one (a
    symlink is written through; a hard link is the same file). Inputs that do not exist are skipped.
    """
    root = os.path.realpath(folder)
    present = [(label, p) for label, p in inputs if p is not None and os.path.exists(p)]
    if written is None:
        for label, p in present:
            if os.path.commonpath([os.path.realpath(p), root]) == root:
                raise SpecError(f"{what} {shown(folder)}: holds the input {label} {shown(p)}, which writing the "
                                f"folder would remove; refusing (move the input, or write elsewhere)")
        return
    if not os.path.isdir(root):
        return
    for entry in os.scandir(root):
        for label, p in present if written(entry.name) else ():
            if _same(Path(entry.path), Path(p)):
                raise SpecError(f"{what} {shown(folder)}: would overwrite the input {label} {shown(p)} "
                                f"(as {shown(entry.name)}); refusing")


def check_output_dir(path: PathLike, what: str = "--output-dir") -> Path:
    """Check a folder outputs go into: a directory (made if missing) that can take new files."""
    if os.fspath(path) == "":
        raise SpecError(f"{what}: an empty folder name")
    p = Path(path)
    label = f"{what} {shown(p)}"
    if "\0" in os.fspath(path):
        raise SpecError(f"{label}: a folder name cannot contain a NUL character")
    st = _stat(p, label)
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise SpecError(f"{label}: is {_kind(st.st_mode)}, expected a directory")
    _probe(Path(os.path.realpath(p)), label)
    return p


def image_format(path: PathLike, what: str = "--plot") -> str:
    """The matplotlib format a figure path names by its extension (png without one); SpecError for an unknown one."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    ext = Path(path).suffix[1:].lower()
    if not ext:
        return "png"
    if ext not in formats:
        raise SpecError(f"{what} {shown(path)}: unknown image format {shown(ext)!s}; expected one of "
                        f"{', '.join(sorted(formats))}")
    return ext


@overload
def open_output(path: PathLike, what: str = "output",
                binary: Literal[False] = False) -> AbstractContextManager[IO[str]]: ...
@overload
def open_output(path: PathLike, what: str, binary: Literal[True]) -> AbstractContextManager[IO[bytes]]: ...
@overload
def open_output(path: PathLike, *, binary: Literal[True]) -> AbstractContextManager[IO[bytes]]: ...


def open_output(path: PathLike, what: str = "output",
                binary: bool = False) -> AbstractContextManager[IO[str] | IO[bytes]]:
    """A file object for `path` (text: UTF-8, newlines untranslated), committed when the block ends without error.

    A regular or new file is a temporary in the target's folder, renamed over
    the target at the end (with the replaced file's permission bits, or 0666
    less the umask for a new one); an
    exception removes it and leaves the target as it was. A FIFO or character
    device is opened and written directly. For streaming a long output: write
    in chunks inside the block. An OSError of the write becomes a SpecError
    naming `what` and the path.
    """
    return _open_output(path, what, binary)


@contextmanager
def _open_output(path: PathLike, what: str, binary: bool) -> Iterator[IO[str] | IO[bytes]]:
    d = destination(path, what)
    label = f"{what} {shown(d.path)}"

    def fdopen(fd: int) -> IO[str] | IO[bytes]:
        return os.fdopen(fd, "wb") if binary else os.fdopen(fd, "w", encoding="utf-8", newline="")
    if d.direct:
        try:
            fd = os.open(d.path, os.O_WRONLY)     # no O_CREAT, no O_TRUNC: the node exists and is kept
            f = fdopen(fd)
        except OSError as exc:
            raise SpecError(f"{label}: cannot open for writing: {exc.strerror}") from None
        try:
            with f:
                yield f
        except OSError as exc:
            if exc.filename is not None:
                raise
            raise SpecError(f"{label}: writing failed: {exc.strerror}") from None
        return
    try:
        d.target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{d.target.name}.", dir=d.target.parent)
    except OSError as exc:
        raise SpecError(f"{label}: cannot create a file in {shown(d.target.parent)}: {exc.strerror}") from None
    umask = os.umask(0)
    os.umask(umask)
    try:
        with fdopen(fd) as f:
            yield f
        os.chmod(tmp, d.mode if d.mode is not None else 0o666 & ~umask)
        os.replace(tmp, d.target)
    except BaseException as exc:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if isinstance(exc, OSError) and exc.filename in (None, tmp, str(d.target)):
            raise SpecError(f"{label}: writing failed: {exc.strerror}") from None
        raise


# the errors of a folder that cannot take what is written into it: read-only, full, over quota, not permitted
_NO_ROOM = {errno.EROFS: "make it writable", errno.EACCES: "make it writable", errno.EPERM: "make it writable",
            errno.ENOSPC: "free some space there", errno.EDQUOT: "free some space there (or raise the quota)"}


@contextmanager
def writing_into(folder: PathLike, what: str, elsewhere: str) -> Iterator[None]:
    """Turn an OSError that says `folder` cannot take files (read-only, full, over quota) into a SpecError.

    The message names `what` and the folder, the system's reason, and what to do: make it writable or
    free space, or `elsewhere` (how to write to another folder). Cleaning up what was half-written is
    the caller's (its `finally`), which runs before this sees the error; other OSErrors pass unchanged.
    """
    try:
        yield
    except OSError as exc:
        if exc.errno not in _NO_ROOM:
            raise
        raise SpecError(f"{what} {shown(folder)}: cannot write there ({exc.strerror}); {_NO_ROOM[exc.errno]}, "
                        f"or {elsewhere}") from None


def write_file(path: PathLike, data: str | bytes, what: str = "output") -> None:
    """Write `data` (text as UTF-8) to `path` in one go, by `open_output`'s rules."""
    with open_output(path, what, binary=True) as f:
        f.write(data.encode("utf-8") if isinstance(data, str) else data)


# ---- strict JSON ---------------------------------------------------------------

def _finite(obj: object, reasons: Mapping[str, str], key: str | None, notes: dict[str, str]) -> object:
    """obj with every non-finite number None; notes[key] says why, for the key of the dict holding it."""
    if isinstance(obj, dict):
        out: dict[str, object] = {}
        for k, v in obj.items():
            sub: dict[str, str] = {}
            out[k] = _finite(v, reasons, str(k), sub)
            if sub and f"{k}_reason" not in obj:
                out[f"{k}_reason"] = sub[str(k)]
        return out
    if isinstance(obj, (list, tuple)):
        return [_finite(v, reasons, key, notes) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, (str, bytes)):      # numpy arrays and scalars
        return _finite(obj.tolist(), reasons, key, notes)
    if isinstance(obj, float) and not math.isfinite(obj):
        if key is not None:
            default = f"not a finite number ({'nan' if obj != obj else '+inf' if obj > 0 else '-inf'})"
            notes.setdefault(key, reasons.get(key, default))
        return None
    return obj


def json_text(obj: object, reasons: Mapping[str, str] | None = None, indent: int | None = 2,
              default: Callable[[object], object] | None = None) -> str:
    """obj as strict JSON text (RFC 8259: no NaN or Infinity), ending in a newline.

    A non-finite number becomes null, and the dict holding it gets "<key>_reason":
    reasons[key], or a plain statement of the value. numpy arrays and scalars
    become lists and numbers; `default` converts other objects (json.dumps's
    hook, whose results are not checked for finiteness, but allow_nan=False
    still refuses a non-finite one, so no regression can pass silently).
    """
    return json.dumps(_finite(obj, reasons or {}, None, {}), indent=indent, allow_nan=False,
                      default=default) + "\n"
