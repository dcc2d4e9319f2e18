"""poses.py - a mechanism file's `outputs`: the links and named points whose world poses eval and the C return."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from codegen.spec.errors import SpecError

# The world axes a position has: planar today; a spatial mechanism adds "z".
POSITION_AXES = ("x", "y")
# A link's orientation is always given as a 3x3 rotation matrix, row-major (R11 .. R33): planar
# rotations about z are embedded in it, so the columns stay the same when mechanisms go spatial.
ROTATION_DIM = 3


@dataclass(frozen=True)
class Output:
    """One entry of `outputs`: a link (its frame's origin, its joint point, and its rotation) or a link point.

    `name` is as written in the file: "platform" for a link, "crank.tip" for a point
    (joint, tip, com or a point of [link.points]); point is None for a link.
    """

    name: str
    link: str
    point: str | None = None

    @property
    def stem(self) -> str:
        """The prefix of its columns: the name with "." written "_"."""
        return self.name.replace(".", "_")

    def columns(self, axes: Sequence[str] = POSITION_AXES) -> tuple[str, ...]:
        """<stem>_x, <stem>_y (m, world frame), then for a link <stem>_R11 .. <stem>_R33 (row-major)."""
        cols = [f"{self.stem}_{a}" for a in axes]
        if self.point is None:
            cols += [f"{self.stem}_R{i + 1}{j + 1}" for i in range(ROTATION_DIM) for j in range(ROTATION_DIM)]
        return tuple(cols)


def columns(outputs: Sequence[Output], axes: Sequence[str] = POSITION_AXES) -> tuple[str, ...]:
    """Every output's columns, in file order."""
    return tuple(c for out in outputs for c in out.columns(axes))


def parse(raw: Any, where: str, points: Mapping[str, Sequence[str]]) -> tuple[Output, ...]:
    """The `outputs` list of a file, validated; `points` maps each link to its point names.

    Refused (SpecError naming `where`): anything but a list of strings, an unknown link or
    point, an entry listed twice, and two entries that would give one column name (a
    link `a_b` and a point `a.b` both give a_b_x).
    """
    if raw is None:
        return ()
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        raise SpecError(f"{where}: expected a list of link names and 'link.point' names, got {raw!r}")
    outs: list[Output] = []
    owner: dict[str, str] = {}      # column -> the entry that gives it
    for text in raw:
        link, dot, point = text.partition(".")
        if link not in points:
            raise SpecError(f"{where}: {text!r}: no link named {link!r} (links: {', '.join(points)})")
        if dot and point not in points[link]:
            raise SpecError(f"{where}: {text!r}: link {link!r} has no point {point!r} "
                            f"(it has {', '.join(points[link])})")
        if any(o.name == text for o in outs):
            raise SpecError(f"{where}: {text!r} is listed twice")
        out = Output(text, link, point if dot else None)
        for col in out.columns():
            if col in owner:
                raise SpecError(f"{where}: {owner[col]!r} and {text!r} would both give the column {col!r}; "
                                "rename one of them")
            owner[col] = text
        outs.append(out)
    return tuple(outs)
