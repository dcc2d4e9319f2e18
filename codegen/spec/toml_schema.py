"""toml_schema.py - reading TOML tables with typed getters whose errors name the file and the key."""
from __future__ import annotations

import keyword
import math
import re
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal, overload

from codegen.spec.errors import SpecError

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while _Bool _Complex _Imaginary".split()
)

# A parsed TOML value: a string, number, boolean, date, list or table. tomllib types it Any, and so does this
# alias: the getters below check each value's type before they return it.
TomlValue = Any
TomlTable = dict[str, TomlValue]

_REQUIRED = object()
MAGNITUDE_LIMIT = 1e12     # any number in a file: larger magnitudes are refused as out of range
INT_LIMIT = 2**31 - 1      # integers go into C ints


def read_toml(path: Path) -> TomlTable:
    """Parse a TOML file; a syntax or read error becomes a SpecError naming the file."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path.name}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(f"{path}: cannot read: {exc}") from None


class Table:
    """A TOML table being read: typed getters that name the file and key on error, and unknown-key checks."""

    def __init__(self, data: TomlTable, where: str, nested: bool = False) -> None:
        """`where` names the file (a top-level table) or, with `nested`, the table in it ("f.toml: [plant]")."""
        self.data, self.where, self.nested = data, where, nested
        self.used: set[str] = set()

    def at(self, key: str) -> str:
        """Where `key` is, for a message: "f.toml: key" at the top level, "f.toml: [plant].key" in a table."""
        return f"{self.where}.{key}" if self.nested else f"{self.where}: {key}"

    def raw(self, key: str, default: object = _REQUIRED) -> TomlValue:
        """The value of `key` as parsed, or `default`; a missing required key is an error."""
        return self._get(key, default)

    def _get(self, key: str, default: object) -> TomlValue:
        self.used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                raise SpecError(f"{self.where}: missing key '{key}'")
            return default
        return self.data[key]

    def number(self, key: str, default: float | None = None, *, positive: bool = False,
               nonneg: bool = False) -> float:
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SpecError(f"{self.at(key)}: expected a number, got {value!r}")
        if isinstance(value, int) and abs(value) > MAGNITUDE_LIMIT:
            raise SpecError(f"{self.at(key)}: {value} is out of range (|x| <= {MAGNITUDE_LIMIT:g})")
        value = float(value)
        if not math.isfinite(value):
            raise SpecError(f"{self.at(key)}: expected a finite number, got {value!r}")
        if abs(value) > MAGNITUDE_LIMIT:
            raise SpecError(f"{self.at(key)}: {value!r} is out of range (|x| <= {MAGNITUDE_LIMIT:g})")
        if positive and not value > 0:
            raise SpecError(f"{self.at(key)}: expected a positive number, got {value!r}")
        if nonneg and not value >= 0:
            raise SpecError(f"{self.at(key)}: expected a non-negative number, got {value!r}")
        return value

    @overload
    def vector(self, key: str, length: Literal[2], default: Sequence[float] | None = None, *,
               allow_inf: bool = False, nonneg: bool = False, positive: bool = False) -> tuple[float, float]: ...
    @overload
    def vector(self, key: str, length: Literal[3], default: Sequence[float] | None = None, *,
               allow_inf: bool = False, nonneg: bool = False, positive: bool = False) -> tuple[float, float, float]:
        ...
    @overload
    def vector(self, key: str, length: int, default: Sequence[float] | None = None, *,
               allow_inf: bool = False, nonneg: bool = False, positive: bool = False) -> tuple[float, ...]: ...

    def vector(self, key: str, length: int, default: Sequence[float] | None = None, *, allow_inf: bool = False,
               nonneg: bool = False, positive: bool = False) -> tuple[float, ...]:
        """A list of `length` numbers (a 2- or 3-vector is typed as a pair or a triple)."""
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise SpecError(f"{self.at(key)}: expected a list of {length} numbers, got {value!r}")
        out = []
        for v in value:
            if isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAGNITUDE_LIMIT:
                raise SpecError(f"{self.at(key)}: {v} is out of range (|x| <= {MAGNITUDE_LIMIT:g})")
            ok = not isinstance(v, bool) and isinstance(v, (int, float)) and not math.isnan(v)
            if ok and math.isfinite(v) and abs(v) > MAGNITUDE_LIMIT:
                raise SpecError(f"{self.at(key)}: {v!r} is out of range (|x| <= {MAGNITUDE_LIMIT:g})")
            if not ok or (not allow_inf and not math.isfinite(v)):
                raise SpecError(f"{self.at(key)}: expected {'numbers' if allow_inf else 'finite numbers'}, "
                                f"got {value!r}")
            if (nonneg and v < 0) or (positive and not v > 0):
                raise SpecError(f"{self.at(key)}: expected {'positive' if positive else 'non-negative'} "
                                f"numbers, got {value!r}")
            out.append(float(v))
        return tuple(out)

    def integer(self, key: str, default: int | None = None, *, nonneg: bool = False) -> int:
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise SpecError(f"{self.at(key)}: expected an integer, got {value!r}")
        if nonneg and value < 0:
            raise SpecError(f"{self.at(key)}: expected a non-negative integer, got {value!r}")
        if abs(value) > INT_LIMIT:
            raise SpecError(f"{self.at(key)}: {value} is out of range (|n| <= {INT_LIMIT})")
        return value

    def choice(self, key: str, options: tuple[str, ...], default: str | None = None) -> str:
        value = self.string(key, default)
        if value not in options:
            raise SpecError(f"{self.at(key)}: expected one of {', '.join(map(repr, options))}, got {value!r}")
        return value

    def string(self, key: str, default: str | None = None) -> str:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise SpecError(f"{self.at(key)}: expected a string, got {value!r}")
        return value

    def boolean(self, key: str, default: bool | None = None) -> bool:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, bool):
            raise SpecError(f"{self.at(key)}: expected true or false, got {value!r}")
        return value

    def tables(self, key: str) -> list[Table]:
        value = self._get(key, _REQUIRED)
        if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
            raise SpecError(f"{self.where}: expected one or more [[{key}]] tables")
        return [Table(v, f"{self.where}: {key}[{i}]", nested=True) for i, v in enumerate(value)]

    def table(self, key: str) -> Table:
        value = self._get(key, {})
        if not isinstance(value, dict):
            raise SpecError(f"{self.at(key)}: expected a table")
        return Table(value, f"{self.where}: [{key}]", nested=True)

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            raise SpecError(f"{self.where}: unknown key '{unknown[0]}'")


def check_identifier(name: object, where: str) -> str:
    """Return `name` if it is a usable C and Python identifier, else raise SpecError naming `where`."""
    if not isinstance(name, str) or not _IDENT.match(name):
        raise SpecError(f"{where}: {name!r} is not a C identifier (letters, digits, _; not starting with a digit)")
    if name in _C_KEYWORDS or keyword.iskeyword(name) or name.startswith("__"):
        raise SpecError(f"{where}: {name!r} is a reserved word")
    return name
