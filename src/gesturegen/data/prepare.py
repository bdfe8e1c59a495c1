"""Corpus preparation (``gesturegen prepare``): takes of motion (with or without speech) -> a corpus.

The steps follow Chiu & Marsella, section 3 ("Data processing") and docs/design:

1. find the takes (:mod:`gesturegen.data.takes`): every ``*.bvh`` (and SMPL-X ``*.npz``) of
   the inputs with the audio file of the same stem (``.wav``, ``.flac``, ``.ogg``, ``.mp3``), the
   ``motion_only`` takes without speech, each take's style and the take it mirrors; unpaired
   files are reported; the training skeleton (:mod:`gesturegen.data.motionfiles`): the first
   BVH take's, or ``skeleton``'s, and SMPL-X takes retargeted onto it;
2. resample the motion to the model frame rate (:mod:`gesturegen.data.resample`), trim
   motion and audio to their common length, unwrap the Euler channels over time;
3. Praat prosody on the same frame grid (:func:`gesturegen.audio.prosody.extract_prosody`),
   for the takes with speech;
4. split off the hold-out: the last ``holdout_s`` seconds of every take with speech and/or
   whole named takes; a mirror follows its original (its frames from the original's
   hold-out start on never train, and are not evaluated either). Nothing below looks at
   held-out frames except their own labels;
5. the training pieces: gesture frames (the higher wrist above a height threshold —
   labelled intervals, Otsu or given — minus exclusion intervals, runs of at least
   ``min_segment_s``, :mod:`gesturegen.data.segments`), or with ``segments="whole"`` every
   training frame that is not excluded, one segment per contiguous piece;
6. from the training frames of every take (with speech or not): the neutral pose
   (per-channel median of the whole skeleton), the arm channels that move
   (:mod:`gesturegen.data.channels`), the model's arm features
   (:mod:`gesturegen.data.representation`: exponential maps by default, or the Euler
   channels) and their z-score statistics, and the largest wrist acceleration (the
   smoothing threshold, paper 3.5) — the corpus's :class:`~gesturegen.data.armspace.ArmSpace`;
7. per-frame label vectors of the takes with speech (:class:`~gesturegen.data.labels.LabelLayout`:
   prosody windows, correlations, and a one-hot style when the takes with speech that train
   have more than one style), computed over each take's training part and hold-out part
   separately, so that no window reaches across the split.

"Training frames" below always means the frames of the training segments: the frames the
model is fitted to.
"""

from __future__ import annotations

import math
import os
import re
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .._version import __version__
from ..audio.load import load_audio
from ..audio.prosody import ProsodyConfig, extract_prosody
from ..errors import AudioError, BVHError, ConfigError, CorpusError
from ..motion.kinematics import joint_positions
from ..motion.smplx import smplx_skeleton
from ..motion.trajectory import backward_acceleration
from ..motion.types import Skeleton
from .armspace import ArmSpace
from .channels import (
    DEFAULT_ARM_PATTERN,
    DEFAULT_WRIST_JOINTS,
    ZERO_CHANNEL_ATOL,
    arm_joints,
    nonzero_channels,
    rotation_channel_index,
    unwrap_degrees,
)
from .corpus import Corpus, Recording, Segment
from .labels import LabelLayout, correlation_parameters, label_window, motion_signals
from .motionfiles import arm_defaults, on_skeleton, read_source_motion, same_skeleton, training_skeleton
from .representation import DEFAULT_REPRESENTATION, REPRESENTATIONS, ArmCodec
from .resample import resample_motion
from .segments import (
    MIN_REST_S,
    Interval,
    best_separating_threshold,
    check_interval_files,
    gesture_mask,
    interval_mask,
    intervals_for,
    long_runs,
    max_wrist_height,
    min_run_frames,
    names_recording,
    otsu_threshold,
    read_intervals,
    rest_frames,
    runs,
)
from .summary import summary_table
from .takes import AUDIO_SUFFIXES, Pair, PrepareWarning, Take, TakeMap, find_pairs, find_takes, read_take_map

__all__ = ["build_corpus", "prepare", "summary_table", "find_pairs", "find_takes", "read_take_map",
           "Pair", "Take", "TakeMap", "PrepareWarning", "AUDIO_SUFFIXES", "SEGMENT_MODES"]

# Motion and audio lengths differing by more than this are reported (both are trimmed to the
# shorter; a larger gap usually means a wrong pairing or a cut file).
LENGTH_MISMATCH_WARN_S = 0.5
# z-score guard: a kept channel that is (nearly) constant over the training frames is
# divided by this instead of ~0 (degrees).
STD_FLOOR = 1e-6
UP_AXIS = 1                                      # BVH / ZEGGS: Y up
# What trains: the paper's gesture segments, or every training frame of every take.
SEGMENT_MODES = ("gesture", "whole")


def _warn(message: str) -> None:
    warnings.warn(message, PrepareWarning, stacklevel=3)


# ---------------------------------------------------------------------- one take
@dataclass(frozen=True, eq=False)
class _Loaded:
    take: Take
    skeleton: Skeleton
    src_fps: float
    values: np.ndarray        # (n, n_channels) at the model fps, rotations unwrapped
    wrists: np.ndarray        # (n, 2, 3) world positions of (right, left) wrist, file units
    pitch: np.ndarray | None  # (n,) pitch'; None for a motion-only take
    intensity: np.ndarray | None  # (n,) intensity'
    n_train: int              # frames [0, n_train) may train; [n_train, n) are held out

    @property
    def name(self) -> str:
        return self.take.name

    @property
    def n_frames(self) -> int:
        return int(self.values.shape[0])


def _joint_list(sk: Skeleton, limit: int = 16) -> str:
    names = sk.names[:limit]
    return ", ".join(names) + (f", … ({sk.n_joints} joints)" if sk.n_joints > limit else "")


def _load(take: Take, motion, *, fps: float, prosody: ProsodyConfig, arm_pattern: str,
          wrist_joints: tuple[str, str]) -> tuple[Skeleton, float, np.ndarray, np.ndarray,
                                                 np.ndarray | None, np.ndarray | None]:
    """One take's motion (already on the training skeleton) at ``fps``, with its prosody."""
    sk = motion.skeleton
    if not arm_joints(sk, pattern=arm_pattern):
        raise BVHError(take.bvh, f"no joint matches the arm pattern {arm_pattern!r} (joints: "
                                 f"{_joint_list(sk)}); give --arm-joints REGEX")
    missing = [w for w in wrist_joints if w not in sk.names]
    if missing:
        raise BVHError(take.bvh, f"no wrist joint {', '.join(missing)} (joints: {_joint_list(sk)}); "
                                 "give --wrist-joints RIGHT,LEFT")
    moved = resample_motion(motion, fps=fps)
    pitch = intensity = None
    n = moved.n_frames
    if take.paired:
        samples, sr = load_audio(take.audio)
        audio_s = samples.shape[0] / sr
        motion_s = motion.duration_s
        if abs(motion_s - audio_s) > LENGTH_MISMATCH_WARN_S:
            _warn(f"{take.bvh}: motion lasts {motion_s:.2f} s but {take.audio.name} {audio_s:.2f} s; "
                  f"both trimmed to {min(motion_s, audio_s):.2f} s")
        n = min(moved.n_frames, int(round(audio_s * fps)))
        if n < 1:
            raise AudioError(take.audio, f"audio is {audio_s:.3f} s long, shorter than one frame at {fps:g} fps")
        try:
            pros = extract_prosody(samples, sr=sr, fps=fps, config=prosody, n_frames=n)
        except AudioError as exc:
            raise AudioError(take.audio, exc.message) from None
        pitch, intensity = pros.pitch, pros.intensity
    elif n < 1:
        raise BVHError(take.bvh, "holds no frame of motion")
    values = unwrap_degrees(moved.values[:n], columns=rotation_channel_index(sk))
    wrists = joint_positions(sk, values, list(wrist_joints))
    return sk, motion.fps, values, wrists, pitch, intensity


# ---------------------------------------------------------------------- thresholds
def _threshold(loaded: list[_Loaded], heights: list[np.ndarray], train_masks: list[np.ndarray], *,
               threshold_cm: float | None, labels: list[Interval] | None, labels_path,
               fps: float) -> tuple[float, str]:
    if threshold_cm is not None:
        return float(threshold_cm), "given"
    if labels is not None:
        vals, flags = [], []
        for r, h, ok in zip(loaded, heights, train_masks):
            mine = intervals_for(labels, r.name, n_recordings=len(loaded), path=labels_path)
            ges = interval_mask([(i.start_s, i.end_s) for i in mine if i.gesture], n_frames=r.n_frames, fps=fps)
            non = interval_mask([(i.start_s, i.end_s) for i in mine if not i.gesture], n_frames=r.n_frames, fps=fps)
            if np.any(ges & non):
                raise CorpusError(labels_path, f"intervals of {r.name} label some frames both "
                                               "gesture and non-gesture")
            use = (ges | non) & ok
            vals.append(h[use])
            flags.append(ges[use])
        v, g = np.concatenate(vals), np.concatenate(flags)
        if v.size == 0:
            raise CorpusError(labels_path, "no labelled interval covers a training frame "
                                           "(held-out and excluded frames do not count)")
        return best_separating_threshold(v, g), "labels"
    sample = np.concatenate([h[ok] for h, ok in zip(heights, train_masks)])
    if sample.size < 2 or np.ptp(sample) == 0:
        raise CorpusError(loaded[0].take.bvh, "wrist height never changes in the training frames, so "
                                              "Otsu's method has nothing to split; give --threshold-cm")
    return otsu_threshold(sample), "otsu"


# ---------------------------------------------------------------------- the corpus
def _check_options(fps, threshold_cm, labels_path, min_segment_s, holdout_s, segments) -> None:
    def bad(x):
        return isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)

    if bad(fps) or fps <= 0:
        raise ConfigError("fps", f"must be a positive number of frames per second, got {fps!r}")
    if threshold_cm is not None and labels_path is not None:
        raise ConfigError("threshold", "give either a threshold in cm or a labels file, not both")
    if threshold_cm is not None and bad(threshold_cm):
        raise ConfigError("threshold_cm", f"must be a number (file units, cm), got {threshold_cm!r}")
    if bad(min_segment_s) or min_segment_s <= 0:
        raise ConfigError("min_segment_s", f"must be a positive number of seconds, got {min_segment_s!r}")
    if bad(holdout_s) or holdout_s < 0:
        raise ConfigError("holdout_s", f"must be a number of seconds >= 0, got {holdout_s!r}")
    if segments not in SEGMENT_MODES:
        raise ConfigError("segments", f"must be one of {', '.join(SEGMENT_MODES)}, got {segments!r}")
    if segments == "whole" and (threshold_cm is not None or labels_path is not None):
        raise ConfigError("--whole-takes", "every training frame trains, so there is no gesture threshold; "
                                           "leave out --threshold-cm / --labels")


def _take_map(takes) -> TakeMap:
    if takes is None:
        return TakeMap()
    if isinstance(takes, TakeMap):
        return takes
    if isinstance(takes, Mapping):
        return TakeMap.from_mapping(takes)
    return read_take_map(takes)


def build_corpus(data, *, motion_only=(), takes=None, segments: str = "gesture", fps: float = 30.0,
                 threshold_cm: float | None = None,
                 labels_path=None,
                 exclude_path=None,
                 arm_pattern: str = DEFAULT_ARM_PATTERN,
                 wrist_joints: tuple[str, str] = DEFAULT_WRIST_JOINTS,
                 min_segment_s: float = 2.0,
                 holdout_s: float = 0.0,
                 holdout_files: tuple[str, ...] = (),
                 prosody: ProsodyConfig | None = None,
                 representation: str = DEFAULT_REPRESENTATION,
                 skeleton=None,
                 progress: bool | None = None) -> Corpus:
    """Prepare a corpus in memory (see the module docstring); :func:`prepare` also saves it.

    Parameters
    ----------
    data : path or sequence of paths
        Folders searched recursively for ``*.bvh`` (or SMPL-X ``*.npz``) + same-stem
        ``.wav``/``.flac``/``.ogg``/``.mp3``, and motion files (paired with the audio of the same
        stem beside them).
    motion_only : sequence of paths
        Folders (every BVH under them) and BVH files of motion without speech: they train
        the bottom layer, the normalisation, the neutral pose and the smoothing threshold,
        never the speech-conditioned top layer or its labels.
    takes : path or mapping, optional
        A take map (``.toml`` / ``.csv``, :func:`gesturegen.data.takes.read_take_map`, or
        ``{take: {"style": ..., "mirror_of": ..., "motion_only": ...}}``): styles, mirrors
        and motion-only takes by name. Without it styles come from ZEGGS names
        (``NNN_Style_...``) and mirrors from ``_mirror_`` in the name.
    segments : "gesture" or "whole"
        What trains: gesture segments (the paper; the threshold options below), or every
        training frame that is not excluded, one segment per contiguous piece.
    fps : float
        Model frame rate (docs/design "Frame rate").
    threshold_cm : float, optional
        Gesture threshold on the higher wrist's world height, file units (cm).
    labels_path : path, optional
        CSV of ``start_s,end_s,label`` (gesture / non-gesture, 1 / 0; ``file`` column when
        several takes): the threshold is the height that classifies these frames best.
        Without this and ``threshold_cm``: Otsu's method on the training wrist heights.
    exclude_path : path, optional
        CSV of ``start_s,end_s`` (+ ``file``) intervals removed from the training frames.
    arm_pattern : str
        Regular expression matched against whole joint names (docs/design "Arm channels").
    wrist_joints : (str, str)
        (right, left) wrist joints for heights and accelerations.
    min_segment_s : float
        Shortest gesture run kept, seconds (the paper's 2 s).
    holdout_s : float
        Seconds at the end of every take with speech held out for evaluation (a mirror
        follows its original instead).
    holdout_files : tuple of str
        Takes with speech held out completely (stem or file name).
    prosody : ProsodyConfig, optional
        Praat settings.
    representation : "expmap" or "euler"
        What the model sees of the arms (:mod:`gesturegen.data.representation`): one
        exponential map per arm joint (default), or the BVH Euler channels.
    skeleton : None, "smplx", Skeleton or path of a BVH file
        The training skeleton (:mod:`gesturegen.data.motionfiles`): by default the first BVH
        take's, or the SMPL-X skeleton when every take is SMPL-X. SMPL-X takes are retargeted
        onto it; BVH takes must be on it. On the SMPL-X skeleton the default ``arm_pattern``
        and ``wrist_joints`` (ZEGGS names) become SMPL-X's collar/shoulder/elbow/wrist.
    progress : bool, optional
        tqdm bar on stderr; default: when there is more than one take.

    Returns
    -------
    Corpus

    Raises
    ------
    CorpusError, BVHError, AudioError, ConfigError
        Naming the file or option at fault.
    """
    _check_options(fps, threshold_cm, labels_path, min_segment_s, holdout_s, segments)
    _check_arm_options(representation, arm_pattern, wrist_joints)
    opts = _Options(segments=segments, fps=float(fps), threshold_cm=threshold_cm, labels_path=labels_path,
                    exclude_path=exclude_path, arm_pattern=arm_pattern, wrist_joints=tuple(wrist_joints),
                    min_segment_s=min_segment_s, holdout_s=holdout_s, holdout_files=holdout_files,
                    prosody=ProsodyConfig() if prosody is None else prosody, representation=representation)
    src = _find_sources(data, motion_only, takes, opts)
    rig = _training_rig(src.found, skeleton)
    arm_pattern, wrist_joints = arm_defaults(rig.target, opts.arm_pattern, opts.wrist_joints)
    opts = replace(opts, arm_pattern=arm_pattern, wrist_joints=wrist_joints)
    loaded = _load_all(src.first, src.found, rig.target, fps=opts.fps, prosody=opts.prosody,
                       arm_pattern=arm_pattern, wrist_joints=wrist_joints, holdout_s=holdout_s,
                       holdout_files=holdout_files, progress=progress, read=rig.read)
    train_ok = _train_masks(loaded, src.excluded, exclude_path=exclude_path, fps=opts.fps)
    heights = [max_wrist_height(r.wrists, up_axis=UP_AXIS) for r in loaded]
    kept = _training_spans(src, loaded, heights, train_ok, opts)
    stats = _arm_statistics(src.first, loaded, kept.spans, arm_pattern=arm_pattern,
                            representation=representation, fps=opts.fps)
    rest_arms, rest_height = _rest_pose(loaded, heights, train_ok, stats, fps=opts.fps)
    styles = sorted({r.take.style for r, sp in zip(loaded, kept.spans) if r.take.paired and len(sp)})
    layout = LabelLayout(label_window(opts.fps), styles=tuple(styles))
    segs, recordings = _segments(loaded, kept.spans, stats, layout=layout, fps=opts.fps)
    arm_space = ArmSpace(skeleton=rig.target, channel_index=stats.channel_index, neutral_pose=stats.neutral,
                         mean=stats.mean, std=stats.std, representation=representation,
                         wrist_joints=(wrist_joints[0], wrist_joints[1]), max_wrist_accel=float(stats.accel.max()),
                         rest_arms=rest_arms, rest_height=rest_height)
    config = {**_input_config(opts, src, rig, loaded), **_arm_config(opts, rig, stats),
              **_segment_config(opts, loaded, kept, layout, stats)}
    return Corpus(fps=opts.fps, arm_space=arm_space, label_layout=layout, segments=segs, recordings=recordings,
                  config=config)


@dataclass(frozen=True, eq=False)
class _Options:
    """:func:`build_corpus`'s options once checked (``fps`` a float, ``wrist_joints`` a tuple)."""

    segments: str
    fps: float
    threshold_cm: float | None
    labels_path: object
    exclude_path: object
    arm_pattern: str
    wrist_joints: tuple[str, str]
    min_segment_s: float
    holdout_s: float
    holdout_files: tuple[str, ...]
    prosody: ProsodyConfig
    representation: str


@dataclass(frozen=True, eq=False)
class _Sources:
    """What the inputs hold: the paths given, the take map, the takes found and the interval files."""

    inputs: list
    motion_only: list
    first: Path               # the first input (or ``data``), named in errors about the whole corpus
    take_map: TakeMap
    found: list[Take]
    labels: list[Interval] | None
    excluded: list[Interval]


@dataclass(frozen=True, eq=False)
class _Rig:
    """The training skeleton, where it comes from, and the motion read to find it (by take name)."""

    target: Skeleton
    source: str
    read: dict


@dataclass(frozen=True, eq=False)
class _Kept:
    """What trains: the gesture threshold (None for whole takes), how it was found, the spans per take."""

    threshold: float | None
    method: str
    spans: list[np.ndarray]


def _find_sources(data, motion_only, takes, opts: _Options) -> _Sources:
    """Read the interval files and the take map, find the takes and check the names they give."""
    labels = read_intervals(opts.labels_path, labelled=True) if opts.labels_path is not None else None
    excluded = read_intervals(opts.exclude_path, labelled=False) if opts.exclude_path is not None else []
    take_map = _take_map(takes)
    inputs = [data] if isinstance(data, (str, os.PathLike)) else list(data)
    motion_only = [motion_only] if isinstance(motion_only, (str, os.PathLike)) else list(motion_only)
    first = Path(inputs[0]) if inputs else Path("data")
    found = find_takes(inputs, motion_only=motion_only, take_map=take_map)
    _check_names(found, holdout_files=opts.holdout_files, labels=labels, labels_path=opts.labels_path,
                 excluded=excluded, exclude_path=opts.exclude_path)
    return _Sources(inputs=inputs, motion_only=motion_only, first=first, take_map=take_map, found=found,
                    labels=labels, excluded=excluded)


def _training_rig(found: list[Take], skeleton) -> _Rig:
    """The training skeleton: ``skeleton`` as given, or the first BVH take's (read once, here)."""
    first_bvh = next((t for t in found if not t.smplx), None)
    first_motion = None if first_bvh is None or skeleton is not None else read_source_motion(first_bvh.bvh)
    target, source = training_skeleton(skeleton, first_bvh=first_motion,
                                       first_name=None if first_bvh is None else first_bvh.name)
    return _Rig(target=target, source=source, read={first_bvh.name: first_motion} if first_motion else {})


def _training_spans(src: _Sources, loaded: list[_Loaded], heights, train_ok, opts: _Options) -> _Kept:
    """The frames that train: gesture runs above the threshold, or every training frame."""
    if opts.segments == "gesture":
        threshold, method = _threshold(loaded, heights, train_ok, threshold_cm=opts.threshold_cm,
                                       labels=src.labels, labels_path=opts.labels_path, fps=opts.fps)
        spans = _gesture_spans(src.first, loaded, heights, train_ok, threshold=threshold, method=method,
                               min_segment_s=opts.min_segment_s, fps=opts.fps)
    else:
        threshold, method = None, "none (whole takes)"
        spans = _whole_spans(src.first, loaded, train_ok)
    return _Kept(threshold=threshold, method=method, spans=spans)


def _input_config(opts: _Options, src: _Sources, rig: _Rig, loaded: list[_Loaded]) -> dict:
    """The corpus config's first part: what was read, at which rates, onto which skeleton."""
    return {
        "gesturegen_version": __version__,
        "fps": opts.fps,
        "inputs": [str(Path(p).resolve()) for p in src.inputs],
        "motion_only_inputs": [str(Path(p).resolve()) for p in src.motion_only],
        "take_map": src.take_map.path if src.take_map.path is None else str(Path(src.take_map.path).resolve()),
        "source_fps": {r.name: float(r.src_fps) for r in loaded},
        "skeleton": rig.source,
        "retargeted": [r.name for r in loaded if r.take.smplx and not same_skeleton(smplx_skeleton(), rig.target)],
        "prosody": opts.prosody.to_dict(),
        "representation": opts.representation,
    }


def _arm_config(opts: _Options, rig: _Rig, stats: _ArmStatistics) -> dict:
    """The corpus config's arm part: the features, the arm joints and channels, the wrists."""
    return {
        "feature_names": stats.codec.feature_names,
        "arm_pattern": opts.arm_pattern,
        "arm_joints": arm_joints(rig.target, pattern=opts.arm_pattern),
        "dropped_channels": stats.dropped,
        "wrist_joints": list(opts.wrist_joints),
    }


def _segment_config(opts: _Options, loaded: list[_Loaded], kept: _Kept, layout: LabelLayout,
                    stats: _ArmStatistics) -> dict:
    """The corpus config's last part: what trains, what is held out, the labels and the motion signals."""
    n_kept = int(sum(b - a for sp in kept.spans for a, b in sp))
    n_paired = int(sum(b - a for r, sp in zip(loaded, kept.spans) if r.take.paired for a, b in sp))
    return {
        "segments": opts.segments,
        "min_segment_s": float(opts.min_segment_s),
        "holdout_s": float(opts.holdout_s),
        "holdout_files": list(opts.holdout_files),
        "threshold_cm": None if kept.threshold is None else float(kept.threshold),
        "threshold_method": kept.method,
        "labels_file": None if opts.labels_path is None else str(Path(opts.labels_path).resolve()),
        "exclude_file": None if opts.exclude_path is None else str(Path(opts.exclude_path).resolve()),
        "frames_kept": n_kept,
        "seconds_kept": n_kept / opts.fps,
        "paired_frames_kept": n_paired,
        "styles": list(layout.styles),
        "label_columns": {"pitch_window": layout.span, "intensity_window": layout.span,
                          "correlations": list(layout.correlation_names),
                          "styles": list(layout.style_columns)},
        "motion_signals": "speed and acceleration magnitude of the z-scored arm feature vector "
                          "(numpy.gradient, per second)",
        "max_wrist_accel_definition": "max over training-segment frames of |p[t+1] - 2 p[t] + p[t-1]| "
                                      "* fps^2 of both wrists' world positions, file units / s^2",
        "wrist_accel_p99": float(np.percentile(stats.accel, 99)),
        "std_floor": STD_FLOOR,
    }


def _check_arm_options(representation, arm_pattern, wrist_joints) -> None:
    if representation not in REPRESENTATIONS:
        raise ConfigError("representation", f"must be one of {', '.join(REPRESENTATIONS)}, got {representation!r}")
    if len(tuple(wrist_joints)) != 2:
        raise ConfigError("wrist_joints", f"give two joints (right, left), got {tuple(wrist_joints)!r}")
    try:
        re.compile(arm_pattern)
    except (re.error, TypeError) as exc:
        raise ConfigError("arm_pattern", f"{arm_pattern!r} is not a regular expression ({exc})") from None


def _check_names(takes: list[Take], *, holdout_files, labels, labels_path, excluded, exclude_path) -> None:
    """Every take that --holdout-files and the interval files name exists (and can be held out)."""
    names = [t.name for t in takes]
    for f in holdout_files:
        hits = [t for t in takes if names_recording(f, t.name)]
        if not hits:
            raise CorpusError(f, f"--holdout-files names no recording of the inputs (recordings: {', '.join(names)})")
        for t in hits:
            if not t.paired:
                raise CorpusError(f, f"--holdout-files names {t.name}, a take without speech, which cannot "
                                     "be evaluated; leave it out of the inputs instead")
    if labels is not None:
        check_interval_files(labels, names, path=labels_path)
    check_interval_files(excluded, names, path=exclude_path)


def _load_all(first, takes: list[Take], skeleton: Skeleton, *, fps: float, prosody: ProsodyConfig,
              arm_pattern: str, wrist_joints: tuple[str, str], holdout_s: float, holdout_files, progress,
              read: dict) -> list[_Loaded]:
    """Every take read onto the training ``skeleton`` (SMPL-X takes retargeted), with its
    training part [0, n_train); ``read``: motions already read, by take name."""
    loaded: list[_Loaded] = []
    show = len(takes) > 1 if progress is None else progress
    for take in tqdm(takes, desc="prepare", unit="file", file=sys.stderr, disable=not show):
        source = read[take.name] if take.name in read else read_source_motion(take.bvh)
        motion = on_skeleton(source, skeleton, path=take.bvh)
        sk, src_fps, values, wrists, pitch, intensity = _load(
            take, motion, fps=fps, prosody=prosody, arm_pattern=arm_pattern, wrist_joints=wrist_joints)
        n = values.shape[0]
        if any(names_recording(f, take.name) for f in holdout_files):
            n_train = 0
        elif not take.paired or take.mirror_of is not None:
            n_train = n                      # motion-only: no hold-out; a mirror: set below
        else:
            n_train = n - int(round(holdout_s * fps))
            if n_train <= 0:
                raise CorpusError(take.bvh, f"recording lasts {n / fps:.2f} s; holding out the last "
                                            f"{holdout_s:g} s leaves nothing to train on")
        loaded.append(_Loaded(take, sk, src_fps, values, wrists, pitch, intensity, n_train))
    loaded = _mirror_splits(loaded)
    if all(r.n_train == 0 for r in loaded if r.take.paired):
        raise CorpusError(first, "every recording is held out; nothing is left to train on"
                          if all(r.take.paired for r in loaded) else
                          "every take with speech is held out; the speech-conditioned layer has nothing "
                          "to train on")
    return loaded


def _mirror_splits(loaded: list[_Loaded]) -> list[_Loaded]:
    """A mirror trains only on the times its original trains on: frames from the original's
    hold-out start on (all of it, when the original is held out whole) never train."""
    by_name = {r.name: r for r in loaded}

    def train_end(r: _Loaded) -> int:
        if r.take.mirror_of is None or r.take.mirror_of not in by_name:
            return r.n_train
        return min(r.n_train, train_end(by_name[r.take.mirror_of]))

    return [r if r.take.mirror_of is None else _Loaded(r.take, r.skeleton, r.src_fps, r.values, r.wrists,
                                                        r.pitch, r.intensity, train_end(r))
            for r in loaded]


def _train_masks(loaded: list[_Loaded], excluded, *, exclude_path, fps: float) -> list[np.ndarray]:
    """Per take, the frames that may train: not held out, not excluded."""
    masks = []
    for r in loaded:
        mine = intervals_for(excluded, r.name, n_recordings=len(loaded), path=exclude_path)
        ok = ~interval_mask([(i.start_s, i.end_s) for i in mine], n_frames=r.n_frames, fps=fps)
        ok[r.n_train:] = False
        masks.append(ok)
    return masks


def _gesture_spans(first, loaded, heights, train_ok, *, threshold: float, method: str, min_segment_s: float,
                   fps: float) -> list[np.ndarray]:
    """Per take, the runs of gesture frames of at least ``min_segment_s`` (frame ranges)."""
    min_frames = min_run_frames(min_segment_s, fps=fps)
    spans = [long_runs(gesture_mask(h, threshold=threshold) & ok, min_frames=min_frames)
             for h, ok in zip(heights, train_ok)]
    if not any(len(s) for r, s in zip(loaded, spans) if r.take.paired):
        all_h = np.concatenate([h[ok] for r, h, ok in zip(loaded, heights, train_ok) if r.take.paired])
        if all_h.size == 0:
            raise CorpusError(first, "no training frame is left in a take with speech (all held out or excluded)")
        where = "" if all(r.take.paired for r in loaded) else " of a take with speech"
        raise CorpusError(first, f"no gesture segment{where} of at least {min_segment_s:g} s with the higher "
                                 f"wrist above {threshold:.2f} ({method}); training wrist heights range "
                                 f"{all_h.min():.1f}-{all_h.max():.1f}: give a lower --threshold-cm "
                                 "or --min-segment-s")
    return spans


def _whole_spans(first, loaded, train_ok) -> list[np.ndarray]:
    """Per take, every contiguous run of training frames (held-out and excluded frames cut it)."""
    spans = [runs(ok) for ok in train_ok]
    if not any(len(s) for r, s in zip(loaded, spans) if r.take.paired):
        raise CorpusError(first, "no training frame is left in a take with speech (all held out or excluded)")
    return spans


@dataclass(frozen=True, eq=False)
class _ArmStatistics:
    neutral: np.ndarray           # (n_channels,) per-channel median of the training frames
    channel_index: np.ndarray     # (C,) the arm channels kept
    dropped: list[str]            # arm channels that never move in the training frames
    codec: ArmCodec
    features: list[np.ndarray]    # per take, (n, D) arm features of every frame
    mean: np.ndarray              # (D,) z-score statistics of the training frames' features
    std: np.ndarray
    accel: np.ndarray             # each wrist's acceleration over the training frames


def _arm_statistics(first, loaded: list[_Loaded], spans, *, arm_pattern: str, representation: str,
                    fps: float) -> _ArmStatistics:
    """What the corpus learns from the training frames only (every take's, with speech or
    not): the neutral pose, the arm channels that move, the features' z-score statistics,
    the wrists' accelerations."""
    skeleton = loaded[0].skeleton
    train_values = np.concatenate([r.values[a:b] for r, sp in zip(loaded, spans) for a, b in sp])
    neutral = np.median(train_values, axis=0)
    candidates = rotation_channel_index(skeleton, arm_joints(skeleton, pattern=arm_pattern))
    moving = nonzero_channels(train_values[:, candidates], atol=ZERO_CHANNEL_ATOL)
    if representation == "expmap":
        # a joint's rotation needs all three of its channels: drop only joints that never move
        joint_of = np.array([skeleton.channel_names[i].rsplit(".", 1)[0] for i in candidates])
        moving = np.array([moving[joint_of == j].any() for j in joint_of])
    channel_index = candidates[moving]
    if channel_index.size == 0:
        raise CorpusError(first, f"the arm joints ({arm_pattern!r}) have no rotation channel that "
                                 "moves in the training frames")
    all_names = skeleton.channel_names
    codec = ArmCodec(representation, skeleton, channel_index)
    # features over each whole take, so the exponential maps are continuous across parts
    feats = [codec.encode(r.values[:, channel_index]) for r in loaded]
    arm = np.concatenate([f[a:b] for f, sp in zip(feats, spans) for a, b in sp])
    # each wrist's acceleration inside the segments, as the smoothing measures it
    accels = [backward_acceleration(r.wrists[a:b], fps=fps)[2:].ravel()
              for r, sp in zip(loaded, spans) for a, b in sp if b - a >= 3]
    return _ArmStatistics(neutral=neutral, channel_index=channel_index,
                          dropped=[all_names[i] for i in candidates[~moving]], codec=codec, features=feats,
                          mean=arm.mean(axis=0), std=np.maximum(arm.std(axis=0), STD_FLOOR),
                          accel=np.concatenate(accels) if accels else np.zeros(1))


def _rest_pose(loaded: list[_Loaded], heights, train_ok, stats: _ArmStatistics, *,
               fps: float) -> tuple[np.ndarray | None, float | None]:
    """The rest pose and rest height (docs/design.md, "Pauses"), from every take's training
    part whether its frames train or not (held-out and excluded frames never count).

    The rest height is Otsu's threshold of the training parts' higher-wrist heights; the rest
    pose the median arm features of the frames at rest (:func:`rest_frames`) decoded to degrees.
    None and None when fewer than ``MIN_REST_S`` of frames rest.
    """
    sample = np.concatenate([h[ok] for h, ok in zip(heights, train_ok)])
    if sample.size < 2 or np.ptp(sample) == 0:
        return None, None
    height = otsu_threshold(sample)
    resting = [f[rest_frames(r.wrists, threshold=height, fps=fps) & ok]
               for r, f, ok in zip(loaded, stats.features, train_ok)]
    resting = np.concatenate(resting)
    if resting.shape[0] < MIN_REST_S * fps:
        return None, None
    arms = stats.codec.decode(np.median(resting, axis=0)[None], reference_deg=stats.neutral[stats.channel_index])[0]
    return arms, float(height)


def _segments(loaded: list[_Loaded], spans, stats: _ArmStatistics, *, layout: LabelLayout,
              fps: float) -> tuple[list[Segment], list[Recording]]:
    """The training segments and held-out stretches with their labels, and the takes.

    Labels are computed over each take's training part and held-out part separately, so
    that no label window reaches across the split. A motion-only take's segments have no
    labels; a mirror's held-out part is no held-out segment (it is not independent data).
    """
    segments: list[Segment] = []
    recordings: list[Recording] = []
    for r, sp, f in zip(loaded, spans, stats.features):
        take = r.take
        if not take.paired:
            segments += [Segment(r.name, int(a), f[a:b].copy(), None) for a, b in sp]
        style = take.style if take.style in layout.styles else None
        for lo, hi, split in ((0, r.n_train, "train"), (r.n_train, r.n_frames, "holdout")):
            if hi <= lo or not take.paired or (split == "holdout" and take.mirror_of is not None):
                continue
            z = (f[lo:hi] - stats.mean) / stats.std
            speed, acc = motion_signals(z, fps=fps)
            pitch, intensity = r.pitch[lo:hi], r.intensity[lo:hi]
            corr = correlation_parameters(pitch, intensity, speed, acc, window=layout.window)
            lab = layout.build(layout.windows({"pitch": pitch, "intensity": intensity}), corr, style=style,
                               dtype=np.float32)
            if split == "holdout":
                segments.append(Segment(r.name, lo, f[lo:hi].copy(), lab,
                                        split="holdout", full_motion=r.values[lo:hi].copy()))
                continue
            for a, b in sp:
                segments.append(Segment(r.name, int(a), f[a:b].copy(), lab[a:b].copy()))
        recordings.append(Recording(
            stem=r.name, bvh_path=str(take.bvh.resolve()),
            audio_path=str(take.audio.resolve()) if take.paired else None,
            n_frames=r.n_frames, seconds_kept=float(sum(b - a for a, b in sp) / fps),
            seconds_holdout=float((r.n_frames - r.n_train) / fps), style=take.style,
            mirror_of=take.mirror_of, holdout_start_frame=r.n_train if r.n_train < r.n_frames else None))
    return segments, recordings


def prepare(data, out_dir, **options) -> Corpus:
    """Prepare a corpus from ``data`` (a folder, a BVH file, or several) and write it to
    ``out_dir`` (npz + JSON, atomically).

    Takes the keyword options of :func:`build_corpus`; returns the corpus written.
    """
    corpus = build_corpus(data, **options)
    corpus.save(out_dir)
    return corpus
