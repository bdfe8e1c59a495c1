"""The arm space: what the model's features are, and how they map back to a whole skeleton.

A corpus and a model both need the same facts to go between a BVH's channels and the
normalised features the stack models (docs/design "Arm channels", "Rotation values"):

* the full training ``skeleton`` and ``channel_index``, the columns of the arm channels
  that move;
* the ``representation`` of those channels (:class:`~gesturegen.data.representation.ArmCodec`:
  Euler degrees or one exponential map per joint);
* the z-score statistics ``mean`` and ``std`` of the features over the training frames;
* the ``neutral_pose`` (per-channel median of the training frames), which every channel the
  model does not generate takes;
* the ``wrist_joints`` and the smoothing threshold ``max_wrist_accel`` (the largest training
  wrist acceleration, Chiu & Marsella section 3.5), measured in that skeleton's world space;
* the ``rest_arms`` pose the arms come to rest in during pauses, and the ``rest_height``
  under which a still wrist counts as resting (docs/design.md, "Pauses"); corpora and
  models made before they were measured have neither.

:class:`ArmSpace` holds them once; :class:`~gesturegen.data.corpus.Corpus` and
:class:`~gesturegen.models.GestureModel` each carry one, and save and load it through it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..motion.types import Skeleton
from .representation import ArmCodec

ARRAYS = ("channel_index", "neutral_pose", "mean", "std")
OPTIONAL_ARRAYS = ("rest_arms",)


def merge_arms(arms: np.ndarray, *, channel_index: np.ndarray, neutral_pose: np.ndarray) -> np.ndarray:
    """Full-skeleton channel values: the neutral pose everywhere, the arm channels from ``arms``.

    Parameters
    ----------
    arms : np.ndarray [shape=(n, C)], degrees
    channel_index : np.ndarray [shape=(C,), int]
        Column of each arm channel in the full skeleton.
    neutral_pose : np.ndarray [shape=(n_channels,)]

    Returns
    -------
    np.ndarray [shape=(n, n_channels), float64]
    """
    arms = np.asarray(arms, dtype=np.float64)
    full = np.repeat(np.asarray(neutral_pose, dtype=np.float64)[None, :], arms.shape[0], axis=0)
    full[:, np.asarray(channel_index, dtype=int)] = arms
    return full


@dataclass(frozen=True, eq=False)
class ArmSpace:
    """The arm channels of one skeleton, their features, statistics and neutral pose.

    Attributes
    ----------
    skeleton : Skeleton
        The full training skeleton.
    channel_index : np.ndarray [shape=(C,), int64]
        Column of each modelled arm channel in the full skeleton.
    neutral_pose : np.ndarray [shape=(n_channels,), float64], BVH units
    mean, std : np.ndarray [shape=(D,), float64]
        z-score statistics of the features over the training frames.
    representation : "euler" or "expmap"
        What the features are (:mod:`gesturegen.data.representation`).
    wrist_joints : (str, str)
        (right, left) wrist joints for heights, speeds and accelerations.
    max_wrist_accel : float, file units / s^2
        The smoothing threshold: the largest wrist acceleration of the training motion.
    rest_arms : np.ndarray [shape=(C,), float64] or None, degrees
        The arm channels of the rest pose: the training frames' median arm pose among those
        whose wrists hang below ``rest_height`` and hardly move.
    rest_height : float or None, file units
        The wrist height (the gesture threshold of the training wrist heights) under which a
        still wrist is at rest.
    """

    skeleton: Skeleton
    channel_index: np.ndarray
    neutral_pose: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    representation: str
    wrist_joints: tuple[str, str]
    max_wrist_accel: float
    rest_arms: np.ndarray | None = None
    rest_height: float | None = None

    def __post_init__(self):
        ci = np.asarray(self.channel_index)
        if ci.ndim != 1 or ci.dtype.kind not in "iu":
            raise ValueError(f"channel_index must be one integer per arm channel, got {ci.dtype} {ci.shape}")
        object.__setattr__(self, "channel_index", ci.astype(np.int64, copy=False))
        for name in ("neutral_pose", "mean", "std"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float64))
        object.__setattr__(self, "wrist_joints", tuple(self.wrist_joints))
        object.__setattr__(self, "max_wrist_accel", float(self.max_wrist_accel))
        n = self.skeleton.n_channels
        if np.any(ci < 0) or np.any(ci >= n):
            raise ValueError("channel_index points outside the skeleton's channels")
        if self.neutral_pose.shape != (n,):
            raise ValueError(f"neutral pose has {self.neutral_pose.shape} values, the skeleton {n} channels")
        D = self.codec.n_features          # also checks the representation against the channels
        if self.mean.shape != (D,) or self.std.shape != (D,):
            raise ValueError(f"z-score statistics of shape {self.mean.shape} / {self.std.shape} do not "
                             f"match the {D} arm features")
        if len(self.wrist_joints) != 2:
            raise ValueError(f"give two wrist joints (right, left), got {self.wrist_joints!r}")
        if not math.isfinite(self.max_wrist_accel) or self.max_wrist_accel < 0:
            raise ValueError(f"max_wrist_accel must be a finite number >= 0, got {self.max_wrist_accel!r}")
        if (self.rest_arms is None) != (self.rest_height is None):
            raise ValueError("a rest pose needs its rest height and the other way round")
        if self.rest_arms is not None:
            rest = np.asarray(self.rest_arms, dtype=np.float64)
            if rest.shape != (self.n_channels,) or not np.all(np.isfinite(rest)):
                raise ValueError(f"rest_arms must be {self.n_channels} finite arm channel values, got {rest.shape}")
            object.__setattr__(self, "rest_arms", rest)
            object.__setattr__(self, "rest_height", float(self.rest_height))

    # ------------------------------------------------------------------ channels and features
    @functools.cached_property
    def codec(self) -> ArmCodec:
        """Arm channels (degrees) <-> features (:class:`~gesturegen.data.representation.ArmCodec`)."""
        return ArmCodec(self.representation, self.skeleton, self.channel_index)

    @property
    def channel_names(self) -> list[str]:
        """``Joint.Channel`` name of each arm channel (``RightArm.Zrotation``)."""
        names = self.skeleton.channel_names
        return [names[i] for i in self.channel_index]

    @property
    def n_channels(self) -> int:
        """Arm channels C (BVH columns)."""
        return int(self.channel_index.shape[0])

    @property
    def n_features(self) -> int:
        """Features D the model sees."""
        return self.codec.n_features

    @property
    def feature_names(self) -> list[str]:
        return self.codec.feature_names

    @property
    def neutral_arms(self) -> np.ndarray:
        """The neutral pose's arm channels (C,), degrees."""
        return self.neutral_pose[self.channel_index]

    @property
    def has_rest(self) -> bool:
        """Whether a rest pose was measured (corpora and models made before it was have none)."""
        return self.rest_arms is not None

    @functools.cached_property
    def joint_rotations(self) -> list[tuple[np.ndarray, str]]:
        """Per arm joint with all three rotation channels: their positions among the C arm
        channels and their Euler order in file order (e.g. "ZYX")."""
        names = self.channel_names
        by_joint: dict[str, list[int]] = {}
        for k, n in enumerate(names):
            by_joint.setdefault(n.rsplit(".", 1)[0], []).append(k)
        out = []
        for idx in by_joint.values():
            axes = [names[k].rsplit(".", 1)[1] for k in idx]
            if len(idx) == 3 and sorted(axes) == ["Xrotation", "Yrotation", "Zrotation"]:
                out.append((np.array(idx), "".join(a[0] for a in axes)))
        return out

    def normalise(self, features: np.ndarray) -> np.ndarray:
        """Features (..., D) -> z-scored."""
        return (np.asarray(features, dtype=np.float64) - self.mean) / self.std

    def denormalise(self, z: np.ndarray) -> np.ndarray:
        """z-scored (..., D) -> features."""
        return np.asarray(z, dtype=np.float64) * self.std + self.mean

    def encode(self, arm_deg: np.ndarray) -> np.ndarray:
        """Arm channels (T, C) in degrees -> features (T, D), continuous over time."""
        return self.codec.encode(arm_deg)

    def decode(self, features: np.ndarray, *, reference_deg: np.ndarray | None = None) -> np.ndarray:
        """Features (T, D) -> arm channels (T, C) in degrees, continuous over time, the first
        frame nearest ``reference_deg`` (default: the neutral pose's arm channels)."""
        ref = self.neutral_arms if reference_deg is None else reference_deg
        return self.codec.decode(features, reference_deg=ref)

    def merge(self, arms: np.ndarray) -> np.ndarray:
        """Arm channels (n, C) in degrees -> the full skeleton's values (n, n_channels), every
        other channel at the neutral pose (:func:`merge_arms`)."""
        return merge_arms(arms, channel_index=self.channel_index, neutral_pose=self.neutral_pose)

    # ------------------------------------------------------------------ files
    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays a corpus or model file stores (:data:`ARRAYS`, and the rest pose when there is one)."""
        out = {"channel_index": self.channel_index, "neutral_pose": self.neutral_pose,
               "mean": self.mean, "std": self.std}
        if self.rest_arms is not None:
            out["rest_arms"] = self.rest_arms
        return out

    def to_dict(self) -> dict:
        """Everything but the arrays, for the JSON beside them."""
        return {"skeleton": self.skeleton.to_dict(), "representation": self.representation,
                "channel_names": self.channel_names, "feature_names": self.feature_names,
                "wrist_joints": list(self.wrist_joints), "max_wrist_accel": self.max_wrist_accel,
                "rest_height": self.rest_height}

    @classmethod
    def from_saved(cls, meta: Mapping, arrays: Mapping[str, np.ndarray]) -> ArmSpace:
        """The arm space :meth:`to_dict` and :meth:`arrays` wrote.

        Raises
        ------
        KeyError, TypeError, ValueError
            When something is missing or inconsistent (the caller names the file).
        """
        return cls(skeleton=Skeleton.from_dict(meta["skeleton"]), channel_index=arrays["channel_index"],
                   neutral_pose=arrays["neutral_pose"], mean=arrays["mean"], std=arrays["std"],
                   representation=meta["representation"], wrist_joints=tuple(meta["wrist_joints"]),
                   max_wrist_accel=float(meta["max_wrist_accel"]), rest_arms=arrays.get("rest_arms"),
                   rest_height=meta.get("rest_height"))


class ArmSpaceFields:
    """The :class:`ArmSpace` facts of an object that carries one as ``arm_space``, read through
    properties of the same names (``corpus.mean``, ``model.normalise(...)``, ...): a corpus and
    a model both expose them, and both hold them in their arm space only."""

    arm_space: ArmSpace

    @property
    def skeleton(self) -> Skeleton:
        return self.arm_space.skeleton

    @property
    def channel_index(self) -> np.ndarray:
        return self.arm_space.channel_index

    @property
    def neutral_pose(self) -> np.ndarray:
        return self.arm_space.neutral_pose

    @property
    def mean(self) -> np.ndarray:
        return self.arm_space.mean

    @property
    def std(self) -> np.ndarray:
        return self.arm_space.std

    @property
    def max_wrist_accel(self) -> float:
        return self.arm_space.max_wrist_accel

    @property
    def wrist_joints(self) -> tuple[str, str]:
        return self.arm_space.wrist_joints

    @property
    def channel_names(self) -> list[str]:
        return self.arm_space.channel_names

    @property
    def codec(self) -> ArmCodec:
        """Arm channels (degrees) <-> the features the stack models (the arm space's codec)."""
        return self.arm_space.codec

    def normalise(self, features: np.ndarray) -> np.ndarray:
        """Arm features (..., D) (see :attr:`codec`) -> z-scored."""
        return self.arm_space.normalise(features)

    def denormalise(self, z: np.ndarray) -> np.ndarray:
        """z-scored (..., D) -> arm features (see :attr:`codec`)."""
        return self.arm_space.denormalise(z)
