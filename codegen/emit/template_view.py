"""template_view.py - read-only views of dataclasses: what one template is given of the facts, and no more."""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import fields
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from _typeshed import DataclassInstance


class View:
    """Some fields of a dataclass, read-only: what one template is given of it. A field not given is
    missing (an attribute error, which the environment's StrictUndefined turns into a render error)."""

    __slots__ = ("_fields",)
    _fields: dict[str, object]

    def __init__(self, values: dict[str, object]) -> None:
        object.__setattr__(self, "_fields", dict(values))

    def __getattr__(self, name: str) -> object:
        try:
            return self._fields[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("a view is read-only")
    def given(self) -> dict[str, object]:
        """The fields given, by name."""
        return dict(self._fields)


def view(obj: DataclassInstance, *names: str) -> View:
    """The fields `names` of dataclass `obj`; a name that is not one of its fields is an error."""
    known = {f.name for f in fields(obj)}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise AttributeError(f"{type(obj).__name__} has no field {', '.join(unknown)}")
    return View({n: getattr(obj, n) for n in names})


def views(items: Iterable[DataclassInstance], *names: str) -> list[View]:
    """The same of every item."""
    return [view(it, *names) for it in items]
