"""chain_family.py - the scaling family of issue 11: an n-link planar serial chain closed by a two-link dyad.

The chain runs from a base pivot at the origin through links l1..ln (joints q1..qn,
all actuated, so the mechanism has n degrees of freedom). A dyad closes it: link d1
hangs from the tip of ln (passive joint p1) and link d2 from a base pivot at
(PIVOT_X, 0) (passive joint p2); the loop is d1.tip = d2.tip.

It assembles everywhere: the chain's tip stays within CHAIN_REACH of the origin, so
its distance r to the pivot lies in [PIVOT_X - CHAIN_REACH, PIVOT_X + CHAIN_REACH] =
[0.2, 0.8] m, inside the dyad's reach [|D1 - D2|, D1 + D2] = [0.05, 0.85] m. The link
lengths differ from each other (no accidental symmetry), gravity is along -y.
"""
from __future__ import annotations

from pathlib import Path

CHAIN_REACH = 0.3       # m, the sum of the chain's link lengths
PIVOT_X = 0.5           # m, the dyad's base pivot
D1, D2 = 0.4, 0.45      # m, the dyad's link lengths


def chain_lengths(n: int) -> list[float]:
    """The chain's link lengths (m): unequal, summing to CHAIN_REACH."""
    weights = [1.0 + 0.25 * i for i in range(n)]
    return [CHAIN_REACH * w / sum(weights) for w in weights]


def chain_toml(n: int, name: str | None = None) -> str:
    """The mechanism file of the n-link member of the family."""
    if n < 1:
        raise ValueError(f"chain_toml: n must be at least 1, got {n}")
    lines = [f'name = "{name or f"chain{n}"}"',
             f'description = "{n}-link serial chain closed by a dyad (tests/chain_family.py)"',
             "gravity = [0.0, -9.81]", ""]

    def link(lname: str, mass: float, length: float) -> None:
        lines.extend(["[[link]]", f'name = "{lname}"', f"mass = {mass:.6g}", f"length = {length:.6g}", ""])

    for i, length in enumerate(chain_lengths(n), 1):
        link(f"l{i}", 0.2 + 0.02 * i, length)
    link("d1", 0.15, D1)
    link("d2", 0.18, D2)
    for i in range(1, n + 1):
        parent = "base" if i == 1 else f"l{i - 1}"
        lines.extend(["[[joint]]", f'name = "q{i}"', f'link = "l{i}"', f'parent = "{parent}"'])
        if i == 1:
            lines.append("position = [0.0, 0.0]")
        lines.extend(["actuated = true", ""])
    lines.extend(["[[joint]]", 'name = "p1"', 'link = "d1"', f'parent = "l{n}"', "actuated = false", ""])
    lines.extend(["[[joint]]", 'name = "p2"', 'link = "d2"', 'parent = "base"',
                  f"position = [{PIVOT_X!r}, 0.0]", "actuated = false", ""])
    lines.extend(["[[loop]]", 'a = "d1.tip"', 'b = "d2.tip"', ""])
    return "\n".join(lines)


def write_chain(n: int, folder: Path, name: str | None = None) -> Path:
    """Write the n-link member's file into `folder`; return its path."""
    path = Path(folder) / f"{name or f'chain{n}'}.toml"
    path.write_text(chain_toml(n, name))
    return path
