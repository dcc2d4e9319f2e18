"""scale.py - the mechanism's own length scale, to which every tolerance and floor of the derivation is relative.

A mechanism scaled by s (every length times s) has the same angles and its lengths, squared lengths
and the circle intersections' margins (fourth powers) times s, s², s⁴. A tolerance written in metres
(1e-9 m, 1e-6 m⁴) is then strict for a large mechanism and vacuous, or refusing, for a small one (a
four-bar scaled by 0.05 was refused as "cannot close", issue 21 §4). So each is a relative tolerance
times the matching power of L = length_scale(mech).
"""
from __future__ import annotations

import math


def length_scale(mech) -> float:
    """L, m: the largest link dimension (any named point's distance from its link's origin, the tip, the
    centre of mass), joint offset in its parent link, or distance between two base joints of `mech` (planar
    or spatial); not the base joints' distances from the world origin, which only place the mechanism.
    L scales exactly as the file does.

    Positive for any valid file (a link with a length or a loop point off its joint is required to close a
    loop); 1.0 only for a file without a single non-zero length, which no loop can close."""
    sizes = []
    for link in mech.links:
        sizes += [math.hypot(*link.point(p)) for p in link.point_names]
    base = []
    for joint in mech.joints:
        sizes.append(math.hypot(*getattr(joint, "child_position", (0.0,))))
        if joint.parent == "base":
            base.append(joint.position)     # where the base is put in the world is no size of the mechanism
        else:
            sizes.append(math.hypot(*joint.position))
    sizes += [math.dist(a, b) for a in base for b in base]
    largest = max(sizes, default=0.0)
    return largest if largest > 0.0 else 1.0


def power(length: float, k: int) -> float:
    """length**k by repeated multiplication: correctly rounded steps, so the same bits on every machine
    (a libm pow need not be), for floors that become constants of the generated C."""
    out = 1.0
    for _ in range(k):
        out *= length
    return out
