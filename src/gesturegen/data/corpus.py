"""The prepared corpus: what ``gesturegen prepare`` writes and ``train``/``evaluate`` read.

A corpus is a folder with ``corpus.json`` (everything that is not a big array) and
``corpus.npz`` (the arrays; read with ``allow_pickle=False``).

It holds one :class:`~gesturegen.data.armspace.ArmSpace` (skeleton, arm channels, neutral
pose, z-score statistics, codec, wrist joints, smoothing threshold), one
:class:`~gesturegen.data.labels.LabelLayout` (the label columns, with the styles), the
takes (:class:`Recording`) and the segments.

Per segment (a training piece of one take — a run of gesture frames, or with whole takes
every contiguous training piece — or a held-out stretch):

* ``motion``  (n, D) float64 — the model's arm features (raw, not z-scored;
  ``Corpus.normalise`` z-scores them): by the arm space's ``representation`` either the
  kept arm channels in Euler degrees, unwrapped over time (``"euler"``), or one exponential
  map per arm joint (``"expmap"``), see :mod:`gesturegen.data.representation`;
  :meth:`Corpus.arm_degrees` turns them into the arm channels ``channel_index`` in degrees;
* ``labels``  (n, L) float32 — the FCRBM label vector per frame (``Corpus.label_layout``:
  prosody windows, correlation parameters, style); None for a segment of a motion-only
  take (``paired`` False), which trains the bottom layer only;
* ``full_motion`` (n, n_channels) float64 — for held-out segments only: the whole
  skeleton's real channel values (the "original" condition of evaluation).

Frame k of a segment is at time ``(start_frame + k) / fps`` of its take, whose audio file
is ``Recording.audio_path``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._folder import read_folder, write_folder
from ..errors import CorpusError
from .armspace import ArmSpace, ArmSpaceFields
from .labels import LabelLayout
from .takes import DEFAULT_STYLE

FORMAT = "gesturegen-corpus"
FORMAT_VERSION = 2        # 2: several takes, styles, motion-only takes, the arm space and label layout


@dataclass(frozen=True, eq=False)
class Segment:
    recording: str            # name of the source take
    start_frame: int          # first frame, in model-fps frames of that take
    motion: np.ndarray        # (n, D) arm features (raw)
    labels: np.ndarray | None  # (n, L) label vector per frame (Corpus.label_layout); None: motion-only
    split: str = "train"      # "train" or "holdout"
    full_motion: np.ndarray | None = None  # (n, n_channels) whole skeleton, holdout only

    @property
    def n_frames(self) -> int:
        return int(self.motion.shape[0])

    @property
    def paired(self) -> bool:
        """Whether the segment has speech (labels): False for a motion-only take's."""
        return self.labels is not None


@dataclass(frozen=True)
class Recording:
    """One take of the corpus (a recording: BVH, with or without its speech)."""

    stem: str                  # the take's name: its file stem, or a relative path when stems repeat
    bvh_path: str              # absolute path of the source BVH
    audio_path: str | None     # absolute path of the source audio; None for a motion-only take
    n_frames: int              # at the model frame rate, after trimming to the common length
    seconds_kept: float        # frames kept for training, in seconds
    seconds_holdout: float     # seconds from holdout_start_frame on (held out, or for a mirror excluded)
    style: str = DEFAULT_STYLE
    mirror_of: str | None = None          # the take of the corpus it mirrors (same times, same split)
    holdout_start_frame: int | None = None  # frames from here on never train; None: nothing held out

    @property
    def paired(self) -> bool:
        return self.audio_path is not None

    @property
    def train_end_frame(self) -> int:
        """Frames [0, train_end_frame) may train; the rest are held out (a mirror's: excluded)."""
        return self.n_frames if self.holdout_start_frame is None else int(self.holdout_start_frame)

    @property
    def split(self) -> str:
        """``"train"``, ``"holdout"`` (all of it) or ``"train+holdout"`` (the end held out)."""
        end = self.train_end_frame
        return "train" if end >= self.n_frames else "holdout" if end <= 0 else "train+holdout"


@dataclass(frozen=True, eq=False)
class Corpus(ArmSpaceFields):
    """A prepared corpus (see the module docstring for the arrays).

    The arm space's facts (``skeleton``, ``channel_index``, ``neutral_pose``, ``mean``,
    ``std``, ``max_wrist_accel``, ``wrist_joints``, ``codec``, ``channel_names``,
    :meth:`normalise`, :meth:`denormalise`) are read through properties of the same names
    (:class:`~gesturegen.data.armspace.ArmSpaceFields`); they live in :attr:`arm_space` only.
    """

    fps: float
    arm_space: ArmSpace                # skeleton, arm channels, neutral pose, statistics, codec, threshold
    label_layout: LabelLayout          # the label columns (prosody windows, correlations, styles)
    segments: list[Segment]
    recordings: list[Recording]
    config: dict = field(default_factory=dict)   # resolved preparation settings (prosody, threshold…)

    # ------------------------------------------------------------------ the arm space
    def arm_degrees(self, features: np.ndarray) -> np.ndarray:
        """Arm features (n, D) -> the arm channels ``channel_index`` (n, C) in degrees, the first
        frame nearest the neutral pose."""
        return self.arm_space.decode(features)

    # ------------------------------------------------------------------ labels and styles
    @property
    def label_window(self) -> int:
        return self.label_layout.window

    @property
    def n_labels(self) -> int:
        return self.label_layout.n_columns

    @property
    def styles(self) -> tuple[str, ...]:
        """The styles of the takes with speech that train (sorted); the label layout's."""
        return self.label_layout.styles

    @property
    def default_style(self) -> str:
        """The style with the most paired training frames (ties: the first in :attr:`styles`)."""
        return default_style(self)

    def style_of(self, recording: str) -> str:
        """The style of the take named ``recording``."""
        for r in self.recordings:
            if r.stem == recording:
                return r.style
        raise CorpusError(recording, "names no take of the corpus")

    # ------------------------------------------------------------------ segments
    def train_segments(self, *, paired: bool | None = None) -> list[Segment]:
        """The training segments: all of them (``paired=None``: what the bottom layer trains
        on), only those with speech (``True``: the top layer's, with labels), or only the
        motion-only takes' (``False``)."""
        return [s for s in self.segments if s.split == "train" and (paired is None or s.paired == paired)]

    def holdout_segments(self) -> list[Segment]:
        return [s for s in self.segments if s.split == "holdout"]

    def feature_range(self) -> tuple[np.ndarray, np.ndarray]:
        """The lowest and highest value of every arm feature over the training segments."""
        train = np.concatenate([s.motion for s in self.train_segments()])
        return train.min(axis=0), train.max(axis=0)

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> Path:
        """Write the corpus folder atomically (a failure leaves no half-written folder)."""
        path = Path(path)
        arrays = dict(self.arm_space.arrays())
        seg_meta = []
        for i, s in enumerate(self.segments):
            arrays[f"seg{i}_motion"] = np.asarray(s.motion, dtype=np.float64)
            if s.labels is not None:
                arrays[f"seg{i}_labels"] = np.asarray(s.labels, dtype=np.float32)
            if s.full_motion is not None:
                arrays[f"seg{i}_full_motion"] = np.asarray(s.full_motion, dtype=np.float64)
            seg_meta.append({"recording": s.recording, "start_frame": int(s.start_frame),
                             "n_frames": s.n_frames, "split": s.split, "paired": s.paired,
                             "has_full_motion": s.full_motion is not None})
        meta = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "fps": float(self.fps),
            "arm_space": self.arm_space.to_dict(),
            "label_layout": self.label_layout.to_dict(),
            "default_style": self.default_style,
            "segments": seg_meta,
            "recordings": [vars(r) for r in self.recordings],
            "config": self.config,
        }
        return write_folder(path, "corpus", meta, arrays, compress=True)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Corpus:
        """Read a corpus folder written by :meth:`save` (no pickle)."""
        meta, arrays = read_folder(path, "corpus", fmt=FORMAT, version=FORMAT_VERSION, error=CorpusError,
                                   what="corpus", remedy="prepare the corpus again "
                                                         "(`gesturegen prepare DATA_DIR -o CORPUS`)")
        try:
            segments = []
            for i, m in enumerate(meta["segments"]):
                segments.append(Segment(
                    recording=m["recording"], start_frame=int(m["start_frame"]),
                    motion=arrays[f"seg{i}_motion"],
                    labels=arrays[f"seg{i}_labels"] if m.get("paired", True) else None,
                    split=m["split"],
                    full_motion=arrays.get(f"seg{i}_full_motion") if m.get("has_full_motion") else None))
            return cls(
                fps=float(meta["fps"]),
                arm_space=ArmSpace.from_saved(meta["arm_space"], arrays),
                label_layout=LabelLayout.from_dict(meta["label_layout"]),
                segments=segments,
                recordings=[Recording(**r) for r in meta["recordings"]],
                config=meta.get("config", {}),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CorpusError(path, f"corpus files are inconsistent ({type(exc).__name__}: {exc}); "
                                    "prepare the corpus again") from None


def default_style(corpus: Corpus) -> str:
    """The style with the most paired training frames of ``corpus`` (ties: the first in
    ``corpus.styles``); the corpus's only style, or ``"default"`` without any."""
    styles = corpus.styles
    if not styles:
        return DEFAULT_STYLE
    style_of = {r.stem: r.style for r in corpus.recordings}
    frames = dict.fromkeys(styles, 0)
    for s in corpus.train_segments(paired=True):
        st = style_of.get(s.recording)
        if st in frames:
            frames[st] += s.n_frames
    return max(styles, key=lambda st: (frames[st], -styles.index(st)))
