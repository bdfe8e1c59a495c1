"""Left/right mirroring of a BVH motion: the same take performed with the other hand.

A mirror doubles what a corpus holds of a style at no cost in capture (ZEGGS ships one for
most of its takes; docs/design.md, "Takes and styles", says how a mirror trains). BVH makes
it exact. In the rest pose (every channel zero) each joint's frame is the world's, so a
reflection of the world through the body's midplane is the same reflection ``M`` in every
joint's frame. Mirroring a pose gives each joint the world rotation ``M G_k M`` of its partner
``k`` on the other side (itself for a joint on the midline). Its local rotation is then
``M L_k M``, and in Euler angles of any order that is the partner's angles with the turns
about the two in-plane axes negated. A position channel has its lateral coordinate negated.
So mirroring twice gives the motion back bit for bit; only a joint whose Euler order differs
from its partner's goes through rotation matrices (exact to rounding).

The skeleton is kept as it is, as ZEGGS's own mirrors keep theirs. Where the two sides'
bones differ in length, the mirrored joints' world positions are the reflection of the
original's only up to that difference (on ZEGGS's skeleton the forearms differ by 0.9 cm).
"""

from __future__ import annotations

import numpy as np

from ..errors import BVHError
from .humanoid import NAME_WORDS, side_of
from .rotations import euler_to_matrix, matrix_to_euler, nearest_euler
from .types import Motion, Skeleton

AXES = "XYZ"
_SWAPS = {"left": "right", "lft": "rgt", "lf": "rt", "l": "r"}
_SWAPS.update({v: k for k, v in _SWAPS.items()})


def _same_case(word: str, like: str) -> str:
    if like.isupper():
        return word.upper()
    if like[:1].isupper():
        return word[:1].upper() + word[1:]
    return word


def _swapped_names(name: str) -> list[str]:
    """The names ``name`` could have on the other side, each with one side word swapped."""
    start = max(name.rfind(":"), name.rfind("|")) + 1
    out = []
    for m in NAME_WORDS.finditer(name, start):
        word = m.group()
        low = word.lower()
        if low in _SWAPS:
            swap = _same_case(_SWAPS[low], word)
        elif low.startswith(("left", "right")):      # one word: leftarm, RIGHTHAND
            side = "left" if low.startswith("left") else "right"
            swap = _same_case(_SWAPS[side], word) + word[len(side):]
        else:
            continue
        out.append(name[:m.start()] + swap + name[m.end():])
    return out


def mirror_partners(skeleton: Skeleton) -> np.ndarray:
    """[shape=(n_joints,), int] each joint's partner on the other side (itself on the midline).

    A joint whose name says a side (Left, l_, _R, .L, lShldr ...; the rules of
    :func:`gesturegen.motion.humanoid.side_of`) is paired with the joint named the same with
    that side word swapped. A sided joint without one is a BVHError.
    """
    names = skeleton.names
    index = {n: i for i, n in enumerate(names)}
    partners = np.arange(len(names))
    for j, name in enumerate(names):
        side = side_of(name)
        if side is None:
            continue
        found = [index[c] for c in _swapped_names(name)
                 if c in index and side_of(c) not in (None, side)]
        if not found:
            raise BVHError(None, f"joint {name!r} is on the {side} but no joint of the other side is "
                                 "named like it; a mirror needs both sides")
        partners[j] = found[0]
    for j, k in enumerate(partners):
        if skeleton.parents[j] >= 0 and partners[skeleton.parents[j]] != skeleton.parents[k]:
            raise BVHError(None, f"joints {names[j]!r} and {names[k]!r} are partners but their parents "
                                 f"{names[skeleton.parents[j]]!r} and {names[skeleton.parents[k]]!r} are not")
    return partners


def lateral_axis(skeleton: Skeleton, partners: np.ndarray | None = None) -> str:
    """The axis ("X", "Y" or "Z") across the body: the one along which the limbs' roots
    (sided joints of a midline parent) lie on opposite sides of their parent."""
    partners = mirror_partners(skeleton) if partners is None else partners
    spread = np.zeros(3)
    for j, k in enumerate(partners):
        p = skeleton.parents[j]
        if k != j and p >= 0 and partners[p] == p:
            a, b = skeleton.offsets[j], skeleton.offsets[k]
            spread += np.where(a * b < 0, np.abs(a - b), 0.0)
    if not spread.any():
        raise BVHError(None, "no pair of left and right joints lies on either side of the body; "
                             "give the lateral axis")
    return AXES[int(np.argmax(spread))]


def mirror_motion(motion: Motion, *, axis: str | None = None) -> Motion:
    """The motion performed with the sides swapped, on the same skeleton.

    Parameters
    ----------
    motion : Motion
    axis : {"X", "Y", "Z"} or None
        The world axis across the body; None finds it from the skeleton
        (:func:`lateral_axis`).

    Returns
    -------
    Motion
        Same skeleton and frame time; mirroring it again gives ``motion`` back exactly.
    """
    sk = motion.skeleton
    partners = mirror_partners(sk)
    axis = lateral_axis(sk, partners) if axis is None else str(axis).upper()
    if axis not in AXES:
        raise BVHError(None, f"lateral axis must be X, Y or Z, got {axis!r}")
    first = sk.channel_offsets
    values = np.asarray(motion.values, dtype=np.float64)
    out = np.empty_like(values)
    for j, k in enumerate(partners):
        if sorted(sk.channels[j]) != sorted(sk.channels[k]):
            raise BVHError(None, f"joints {sk.names[j]!r} and {sk.names[k]!r} are partners but have "
                                 f"different channels ({' '.join(sk.channels[j])} against "
                                 f"{' '.join(sk.channels[k])})")
        reorder = _order(sk.channels[j]) != _order(sk.channels[k])
        if reorder:
            if len(_order(sk.channels[j])) != 3:
                raise BVHError(None, f"joints {sk.names[j]!r} and {sk.names[k]!r} are partners but turn "
                                     "about their axes in different orders, with fewer than three rotations")
            cols_j, cols_k = (_rotation_columns(sk, i, first) for i in (j, k))
            out[:, cols_j] = _reordered(values[:, cols_k], _order(sk.channels[k]), _order(sk.channels[j]), axis)
        for c, name in enumerate(sk.channels[j]):
            kind, along = name[1:], name[0]
            if reorder and kind == "rotation":
                continue                            # done through the matrices above
            column = values[:, first[k] + sk.channels[k].index(name)]
            flip = (along == axis) if kind == "position" else (along != axis)
            out[:, first[j] + c] = (0.0 - column) if flip else column
    return motion.with_values(out)


def _order(channels) -> str:
    return "".join(c[0] for c in channels if c.endswith("rotation"))


def _rotation_columns(sk: Skeleton, joint: int, first: np.ndarray) -> list[int]:
    return [first[joint] + c for c, name in enumerate(sk.channels[joint]) if name.endswith("rotation")]


def _reordered(angles: np.ndarray, order: str, to: str, axis: str) -> np.ndarray:
    """A partner's rotations mirrored into a joint whose Euler order differs: through the
    matrices, each frame's triple the one nearest the frame before (no jumps of a turn)."""
    m = np.eye(3)
    m[AXES.index(axis), AXES.index(axis)] = -1.0
    out = matrix_to_euler(m @ euler_to_matrix(angles, order) @ m, to)
    for i in range(1, len(out)):
        out[i] = nearest_euler(out[i], out[i - 1])
    return out
