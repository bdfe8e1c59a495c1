"""What the model sees of the arms: the BVH Euler channels, or one exponential map per joint.

``docs/design`` ("Rotation values") says why the default is the exponential map. Two
representations:

* ``"euler"`` — the arm joints' BVH rotation channels themselves (degrees, unwrapped over
  time), all-zero channels dropped. One feature per channel.
* ``"expmap"`` — each arm joint's local rotation as an exponential map (axis × angle,
  radians; Grassia 1998), the representation of Taylor, Hinton & Roweis's CRBM motion code.
  Three features per joint, in the order of the joint's channels in ``channel_index``
  (all three rotation channels of every arm joint are kept). Exponential maps have no
  gimbal lock and no 360° wraps, which the wrists' Euler channels of real data do have.

An :class:`ArmCodec` converts between the arm channels in degrees (``(T, C)``, the
columns ``channel_index`` of the full skeleton) and the model's features ``(T, D)``.
Decoding chooses, frame by frame, the Euler triple nearest the previous frame's (of the two
triples of a rotation and their whole-turn shifts), so decoded channels are as continuous as
the rotations are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..motion.rotations import (
    euler_axes,
    euler_to_exp_map_one,
    euler_to_quaternion,
    exp_map_to_euler,
    exp_map_to_euler_one,
    joints_by_order,
    nearest_euler,
    nearest_euler_one,
    other_euler,
    quaternion_to_exp_map,
)
from ..motion.types import Skeleton

REPRESENTATIONS = ("euler", "expmap")
DEFAULT_REPRESENTATION = "expmap"
_ROT = ("Xrotation", "Yrotation", "Zrotation")


# Up to this many frames (a live stream's few frames a push) the rule runs frame by frame:
# the guess and its check cost more numpy calls than that.
_FRAME_BY_FRAME = 3


def continuous_euler(euler_deg: np.ndarray, *, reference_deg: np.ndarray | None = None) -> np.ndarray:
    """Make Euler triples continuous over time (axis 0), keeping every rotation.

    Frame t takes, of its two triples shifted by whole turns, the one nearest frame t-1's
    choice (frame 0: nearest ``reference_deg``, or itself): :func:`nearest_euler`, frame by
    frame. The frames are computed at once from a guess of those choices (which triple, how
    many turns), and the guess is checked by running :func:`nearest_euler` on every frame
    against the one before; from the first frame where it differs (a near tie) the frames are
    taken one by one. So the result is the frame-by-frame one, bit for bit.

    Parameters
    ----------
    euler_deg : np.ndarray [shape=(T, ..., 3)], degrees
    reference_deg : np.ndarray [shape=(..., 3)], optional

    Returns
    -------
    np.ndarray [shape=(T, ..., 3)], degrees
    """
    e = np.asarray(euler_deg, dtype=np.float64)
    out = np.empty_like(e)
    if e.shape[0] == 0:
        return out
    ref = e[0] if reference_deg is None else np.asarray(reference_deg, dtype=np.float64)
    out[0] = nearest_euler(e[0], ref)
    if e.shape[0] <= _FRAME_BY_FRAME:                                # the rule itself: fewer steps
        for t in range(1, e.shape[0]):
            out[t] = nearest_euler(e[t], out[t - 1])
        return out
    t = 1
    while t < e.shape[0]:
        guess = _guess_continuous(e[t - 1:], out[t - 1])           # frames t-1 ... from out[t-1]
        ok = np.all(nearest_euler(e[t:], guess[:-1]) == guess[1:], axis=tuple(range(1, e.ndim)))
        bad = np.flatnonzero(~ok)
        stop = e.shape[0] if bad.size == 0 else t + int(bad[0])
        out[t:stop] = guess[1:1 + stop - t]
        if stop < e.shape[0]:                                       # the guess failed here
            out[stop] = nearest_euler(e[stop], out[stop - 1])
        t = stop + 1
    return out


def _guess_continuous(e: np.ndarray, first: np.ndarray) -> np.ndarray:
    """Frames continuing ``first`` (the choice for ``e[0]``) through ``e[1:]``: which of the two
    triples and how many whole turns, decided on the frame-to-frame changes at once."""
    alt = other_euler(e)

    def wrapped2(a, b):                                             # squared distance, turns ignored
        d = a - b
        d = d - 360.0 * np.round(d / 360.0)
        return np.sum(d * d, axis=-1)

    # does frame t switch triple relative to frame t-1? (the two triples are symmetric in
    # distance, so the switch does not depend on which one frame t-1 took)
    switch = wrapped2(alt[1:], e[:-1]) < wrapped2(e[1:], e[:-1])
    d0 = wrapped2(first, alt[0]) < wrapped2(first, e[0])            # does frame 0's choice use alt
    use_alt = np.concatenate([d0[None], switch]).astype(np.int64)
    use_alt = np.cumsum(use_alt, axis=0) % 2 == 1
    choice = np.where(use_alt[..., None], alt, e)
    # whole turns: frame 0 as chosen; after it each frame within 180 degrees of the one before
    step = np.round((choice[:-1] - choice[1:]) / 360.0)
    turns = np.concatenate([np.round((first - choice[0]) / 360.0)[None], step])
    out = choice + 360.0 * np.cumsum(turns, axis=0)
    out[0] = first
    return out


def continuous_exp_map(expmap: np.ndarray) -> np.ndarray:
    """Make exponential maps continuous over time (axis 0): near 180° a rotation vector r
    and ``r - 2π r/|r|`` are the same rotation; keep the one nearest the previous frame."""
    r = np.asarray(expmap, dtype=np.float64).copy()
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    alt = r - 2.0 * np.pi * r / np.where(angle > 0, angle, 1.0)
    for t in range(1, r.shape[0]):
        use_alt = np.sum((alt[t] - r[t - 1]) ** 2, axis=-1) < np.sum((r[t] - r[t - 1]) ** 2, axis=-1)
        r[t] = np.where(use_alt[..., None], alt[t], r[t])
    return r


def whole_turns(piece: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Euler degrees: shift each channel of ``piece`` by whole turns to start nearest ``previous``."""
    return piece - 360.0 * np.round((piece[0] - previous) / 360.0)


@dataclass(frozen=True, eq=False)
class ArmCodec:
    """Arm channels (degrees) <-> model features, for one skeleton and channel selection.

    Attributes
    ----------
    representation : "euler" or "expmap"
    skeleton : Skeleton
    channel_index : np.ndarray [shape=(C,), int]
        Columns of the arm channels in the full skeleton.
    """

    representation: str
    skeleton: Skeleton
    channel_index: np.ndarray

    @classmethod
    def from_config(cls, config: dict, skeleton: Skeleton, channel_index) -> ArmCodec:
        """The codec a corpus config names (``config["representation"]``); corpora and models
        written before the representation was recorded hold Euler channels."""
        return cls(config.get("representation", "euler"), skeleton, channel_index)

    def __post_init__(self):
        if self.representation not in REPRESENTATIONS:
            raise ConfigError("representation", f"must be one of {', '.join(REPRESENTATIONS)}, "
                                                f"got {self.representation!r}")
        # per-joint layout, computed (and validated) once
        object.__setattr__(self, "_joint_groups",
                           self._find_groups() if self.representation == "expmap" else [])
        object.__setattr__(self, "_by_order", joints_by_order(self._joint_groups))
        # the same per joint in plain ints, for decoding a few frames in Python floats
        object.__setattr__(self, "_joint_axes", [(tuple(int(i) for i in idx), euler_axes(order))
                                                 for idx, order in self._joint_groups])
        object.__setattr__(self, "_joint_orders", [(tuple(int(i) for i in idx), order)
                                                   for idx, order in self._joint_groups])

    def _groups(self) -> list[tuple[np.ndarray, str]]:
        return self._joint_groups

    def _find_groups(self) -> list[tuple[np.ndarray, str]]:
        """Per arm joint: positions of its 3 rotation channels within channel_index, and the order."""
        names = self.skeleton.channel_names
        cols = [names[i] for i in np.asarray(self.channel_index)]
        groups, k = [], 0
        while k < len(cols):
            joint = cols[k].rsplit(".", 1)[0]
            chans = [c.rsplit(".", 1)[1] for c in cols[k:k + 3]]
            if len(chans) != 3 or any(c.rsplit(".", 1)[0] != joint for c in cols[k:k + 3]) \
                    or sorted(chans) != list(_ROT):
                raise ConfigError("representation", f"'expmap' needs all three rotation channels of every "
                                                    f"arm joint, in file order; joint {joint!r} has {chans}")
            groups.append((np.arange(k, k + 3), "".join(c[0] for c in chans)))
            k += 3
        return groups

    @property
    def n_features(self) -> int:
        return int(len(self.channel_index))

    @property
    def feature_names(self) -> list[str]:
        names = self.skeleton.channel_names
        cols = [names[i] for i in np.asarray(self.channel_index)]
        if self.representation == "euler":
            return cols
        return [f"{cols[g[0]].rsplit('.', 1)[0]}.expmap_{a}" for g, _ in self._groups() for a in "xyz"]

    def encode(self, arm_deg: np.ndarray) -> np.ndarray:
        """Arm channels (T, C) in degrees -> features (T, D) (continuous over time)."""
        x = np.asarray(arm_deg, dtype=np.float64)
        if self.representation == "euler":
            return x.copy()
        groups = self._groups()
        r = np.stack([quaternion_to_exp_map(euler_to_quaternion(x[..., idx], order))
                      for idx, order in groups], axis=-2)                  # (T, J, 3)
        if r.ndim == 3:
            r = continuous_exp_map(r)
        out = np.empty(x.shape)
        for j, (idx, _) in enumerate(groups):
            out[..., idx] = r[..., j, :]
        return out

    def align(self, features: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """The same rotations as ``features`` (T, D), written to continue from the frame ``previous`` (D,).

        Pieces of different recordings can describe one rotation with different numbers:
        Euler channels by whole turns (each channel of the piece is shifted by the multiple of
        360° that starts it nearest ``previous``), exponential maps near 180° by the two
        equivalent vectors (each frame keeps the one nearest the frame before). Blending
        aligned pieces never passes through an unrelated pose.
        """
        f = np.asarray(features, dtype=np.float64)
        prev = np.asarray(previous, dtype=np.float64)
        if self.representation == "euler":
            return whole_turns(f, prev)
        out = f.copy()
        for idx, _ in self._groups():
            out[:, idx] = continuous_exp_map(np.concatenate([prev[None, idx], f[:, idx]]))[1:]
        return out

    def decode(self, features: np.ndarray, *, reference_deg: np.ndarray | None = None) -> np.ndarray:
        """Features (T, D) -> arm channels (T, C) in degrees, continuous over time.

        ``reference_deg`` (C,): the channel values the first frame should be nearest to
        (e.g. the neutral pose's arm channels), so decoded angles stay in the training turn.
        """
        f = np.asarray(features, dtype=np.float64)
        if self.representation == "euler":
            return f.copy()
        single = f.ndim == 1
        f2 = f[None] if single else f
        if f2.shape[0] <= _FRAME_BY_FRAME and np.isfinite(f2).all():     # (non-finite: numpy's NaNs)
            out = self._decode_few(f2, reference_deg)
            return out[0] if single else out
        groups = self._groups()
        e = np.empty((f2.shape[0], len(groups), 3))                                       # (T, J, 3)
        for order, cols, js in self._by_order:
            e[:, js] = exp_map_to_euler(f2[:, cols], order)
        ref = None if reference_deg is None else np.stack(
            [np.asarray(reference_deg, dtype=np.float64)[idx] for idx, _ in groups])
        e = continuous_euler(e, reference_deg=ref)
        out = np.empty(f2.shape)
        for j, (idx, _) in enumerate(groups):
            out[:, idx] = e[:, j]
        return out[0] if single else out

    def decode_near(self, features: np.ndarray, near_deg: np.ndarray) -> np.ndarray:
        """Features (T, D) -> arm channels (T, C) in degrees, each frame's Euler angles the
        ones nearest the same frame of ``near_deg`` (T, C) (for frames changed a little from
        known ones: each keeps its turn)."""
        f = np.asarray(features, dtype=np.float64)
        near = np.asarray(near_deg, dtype=np.float64)
        if self.representation == "euler":
            return f.copy()
        out = np.empty(near.shape)
        for order, cols, _ in self._by_order:                 # cols: (k, 3) channel positions per joint
            e = exp_map_to_euler(f[:, cols], order)            # (T, k, 3)
            out[:, cols] = nearest_euler(e, near[:, cols])
        return out

    def encode_one(self, arm_deg: list[float], previous: list[float] | None = None) -> list[float]:
        """:meth:`encode` of one frame (C,) in Python floats (a stream's frame: a few
        microseconds where numpy's cost per call would be tens), each joint's exponential map
        by :func:`~gesturegen.motion.rotations.euler_to_exp_map_one`, near half a turn the one
        of its two forms nearest ``previous`` (D,). Equal to :meth:`encode` up to rounding, and
        the same numbers for the same frame whatever came with it."""
        x = [float(v) for v in arm_deg]
        if self.representation == "euler":
            return x
        out = list(x)
        for (i, j, k), order in self._joint_orders:
            r0, r1, r2 = euler_to_exp_map_one(x[i], x[j], x[k], order)
            if previous is not None:
                angle = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
                if angle > 0:            # the other form, r - 2π r / |r|, as continuous_exp_map
                    f = 1.0 - 2.0 * math.pi / angle
                    a0, a1, a2 = r0 * f, r1 * f, r2 * f
                    p0, p1, p2 = previous[i], previous[j], previous[k]
                    if ((a0 - p0) ** 2 + (a1 - p1) ** 2 + (a2 - p2) ** 2
                            < (r0 - p0) ** 2 + (r1 - p1) ** 2 + (r2 - p2) ** 2):
                        r0, r1, r2 = a0, a1, a2
            out[i], out[j], out[k] = r0, r1, r2
        return out

    def decode_near_one(self, features: list[float], near_deg: list[float]) -> list[float]:
        """:meth:`decode_near` of one frame in Python floats (bit for bit: the same operations)."""
        f = [float(v) for v in features]
        if self.representation == "euler":
            return f
        out = list(f)
        for (i, j, k), axes in self._joint_axes:
            e = exp_map_to_euler_one(f[i], f[j], f[k], axes)
            out[i], out[j], out[k] = nearest_euler_one(e, (near_deg[i], near_deg[j], near_deg[k]))
        return out

    def _decode_few(self, f: np.ndarray, reference_deg: np.ndarray | None) -> np.ndarray:
        """:meth:`decode` of a few frames (a live stream's push) in Python floats: the same
        operations as the vectorised path (:func:`exp_map_to_euler`, then
        :func:`continuous_euler`'s frame-by-frame rule), bit for bit, without numpy's cost per call."""
        ref = None if reference_deg is None else np.asarray(reference_deg, dtype=np.float64).tolist()
        prev = None if ref is None else [(ref[i], ref[j], ref[k]) for (i, j, k), _ in self._joint_axes]
        rows = f.tolist()
        for row in rows:
            chosen = []
            for n, ((i, j, k), axes) in enumerate(self._joint_axes):
                e = exp_map_to_euler_one(row[i], row[j], row[k], axes)
                e = nearest_euler_one(e, e if prev is None else prev[n])
                row[i], row[j], row[k] = e
                chosen.append(e)
            prev = chosen
        return np.array(rows, dtype=np.float64).reshape(f.shape)
