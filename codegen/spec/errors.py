"""errors.py - the exceptions ccgen raises for bad input (the command line maps them to exit status 2)."""
from __future__ import annotations

from collections.abc import Sequence


class SpecError(ValueError):
    """A mechanism or experiment file, or an option, is malformed; the message names the file and key.

    `lines` lists the blockers of one input one line each (`ccgen import` refuses a file with all of its
    problems at once), and the message is those lines, one per line. Without it `lines` is the message alone.
    """

    def __init__(self, message: str = "", *, lines: Sequence[str] = ()) -> None:
        self.lines: tuple[str, ...] = tuple(lines) or (message,)
        super().__init__(message or "\n".join(self.lines))

    def __reduce__(self) -> tuple[type[SpecError], tuple[str], dict[str, tuple[str, ...]]]:
        return type(self), (str(self),), {"lines": self.lines}     # pickled (a worker's error) with its lines


class BuildError(RuntimeError):
    """Compiling the generated C failed; the message carries the compiler's output."""


def number(x: object) -> str:
    """A number as a message shows it: its Python repr, so a NumPy scalar reads 0.385, not np.float64(0.385).

    Anything with NumPy's `item()` (a scalar or a 0-d array) is converted to the Python int, float or bool
    it holds first; everything else is repr'd as it is.
    """
    item = getattr(x, "item", None)
    if type(x).__module__ == "numpy" and callable(item) and getattr(x, "ndim", 0) == 0:
        x = item()
    return repr(x)


_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}


def shown(text: object, lines: bool = False) -> str:
    """`text` (a path or a message) safe to print: every non-printable character escaped, repr-style.

    Control characters (NUL, ESC, newline, ...), format and separator characters
    become \\xNN, \\uNNNN or \\n, so a file name cannot inject terminal escapes or
    fake lines; bytes that are not UTF-8 (os.fsdecode's surrogate escapes) become
    \\xNN. Backslashes are kept as they are, so escaping twice changes nothing.
    With `lines`, newlines and tabs are kept (a multi-line message such as a
    compiler's output).
    """
    out = []
    for c in str(text):
        if c.isprintable() or (lines and c in "\n\t"):
            out.append(c)
        elif c in _NAMED:
            out.append(_NAMED[c])
        elif 0xDC80 <= ord(c) <= 0xDCFF:                # an undecodable byte of a file name
            out.append(f"\\x{ord(c) - 0xDC00:02x}")
        elif ord(c) < 0x100:
            out.append(f"\\x{ord(c):02x}")
        elif ord(c) < 0x10000:
            out.append(f"\\u{ord(c):04x}")
        else:
            out.append(f"\\U{ord(c):08x}")
    return "".join(out)
