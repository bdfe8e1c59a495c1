"""Validation folds inside the training part, for choosing settings without the test hold-out.

One 10 s validation stretch says little (on ZEGGS one stretch and the test hold-out
disagreed widely, see ``docs/model-selection.md``). :func:`write_folds` cuts the
training part of every take with speech (everything before its last ``holdout_s`` seconds,
which no fold touches) into, per fold, the part before a validation block, the block itself
and the part after it, each written as its own BVH + WAV pair (an SMPL-X take's pieces as
SMPL-X ``.npz`` + WAV, retargeted when the fold is prepared). ``prepare --holdout-files``
then holds the blocks out whole, and every fold is a complete corpus to train and measure on
(:func:`gesturegen.evaluation.quality.holdout_quality`; the mismatched condition comes from
the fold's other recordings). The blocks' starts are spread evenly over the training part.

A mirror is cut at its original's times, so its piece of a block is the mirror of the
block and never trains in that fold (the corpus's mirror rule, docs/design "Takes and
styles"); a motion-only take that mirrors no take with speech goes into every fold whole.
Each fold carries the take map of its pieces (styles, mirrors, motion-only pieces), to pass
to ``prepare`` with the fold's ``motion_only`` takes.

Everything fitted by ``prepare`` (gesture threshold, normalisation, neutral pose, smoothing
threshold) is fitted again per fold on that fold's training pieces only.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import soundfile as sf

from ..audio.load import load_audio
from ..errors import ConfigError, CorpusError
from ..motion.bvh import write_bvh
from ..motion.smplx import write_smplx_npz
from ..motion.types import Motion
from .motionfiles import read_source_motion
from .resample import resampled_length
from .takes import Take, TakeMap, find_takes, read_take_map

PIECES = ("pre", "val", "post")


@dataclass(frozen=True)
class Fold:
    index: int
    data_dir: Path                 # BVH + WAV pieces of every recording
    holdout_files: tuple[str, ...]  # the validation blocks, for prepare(holdout_files=...)
    blocks: dict[str, tuple[float, float]]   # recording -> validation block (start_s, end_s)
    takes: dict = field(default_factory=dict)        # the pieces' take map, for prepare(takes=...)
    motion_only: tuple[Path, ...] = ()               # whole motion-only takes, for prepare(motion_only=...)


def _training_seconds(motion, audio_s: float | None, *, holdout_s: float, fps: float) -> float:
    """Where ``prepare --holdout-s`` ends a recording's training part, in seconds: it trims
    motion and audio to their common length in ``fps`` frames and holds out the last
    ``round(holdout_s * fps)`` of them (a take without speech: its whole length)."""
    n = resampled_length(motion.n_frames, src_fps=motion.fps, fps=fps)
    if audio_s is None:
        return n / fps
    n = min(n, int(round(audio_s * fps)))
    return (n - int(round(holdout_s * fps))) / fps


def _root(take: Take, by_name: dict[str, Take]) -> Take:
    while take.mirror_of is not None and take.mirror_of in by_name:
        take = by_name[take.mirror_of]
    return take


def write_folds(data, out_dir: str | os.PathLike, *, n_folds: int = 4,
                fold_s: float = 10.0, holdout_s: float = 20.0, min_piece_s: float = 2.0,
                fps: float = 30.0, motion_only=(), takes=None) -> list[Fold]:
    """Write ``n_folds`` fold data folders under ``out_dir`` (``fold0/``, ``fold1/``, ...).

    Parameters
    ----------
    data : path or sequence of paths
        Takes with speech, as for ``gesturegen prepare``.
    n_folds : int
        Validation blocks per take, starts spread evenly from 0 to the end of the
        training part minus ``fold_s``.
    fold_s : float, s
        Length of each validation block.
    holdout_s : float, s
        The test hold-out at the end of every take with speech (as ``prepare --holdout-s``):
        left out of every fold, and, at the same times, out of its mirrors.
    min_piece_s : float, s
        Training pieces shorter than this (before or after a block) are dropped.
    fps : float
        The frame rate ``prepare`` will use: the training part ends exactly where its
        ``--holdout-s`` split puts it, and no piece reaches into the test hold-out.
    motion_only : sequence of paths
        Motion-only takes, as for ``prepare``.
    takes : path or TakeMap, optional
        The take map, as for ``prepare``.

    Returns
    -------
    list of Fold
    """
    if n_folds < 1:
        raise ConfigError("n_folds", f"must be at least 1, got {n_folds}")
    if not fold_s > 0:
        raise ConfigError("fold_s", f"must be > 0, got {fold_s}")
    if holdout_s < 0 or min_piece_s < 0:
        raise ConfigError("holdout_s" if holdout_s < 0 else "min_piece_s", "must be >= 0")
    out = Path(out_dir)
    take_map = takes if isinstance(takes, TakeMap) else TakeMap() if takes is None else read_take_map(takes)
    found = find_takes(data, motion_only=motion_only, take_map=take_map)
    by_name = {t.name: t for t in found}
    loaded, whole = _read_takes(found, by_name, holdout_s=holdout_s, fps=fps)
    train_s = _fold_training_seconds(loaded, by_name, fold_s=fold_s, min_piece_s=min_piece_s, holdout_s=holdout_s)
    for t in whole:
        if t.paired:
            raise CorpusError(t.bvh, f"has speech but mirrors {t.mirror_of}, which has none; a fold cannot "
                                     "hold out its blocks")
    plan = _FoldPlan(loaded=loaded, whole=whole, by_name=by_name, train_s=train_s, n_folds=n_folds,
                     fold_s=fold_s, min_piece_s=min_piece_s)
    return [_write_fold(plan, out / f"fold{k}", k) for k in range(n_folds)]


def _read_takes(found: list[Take], by_name: dict[str, Take], *, holdout_s: float,
                fps: float) -> tuple[dict, list[Take]]:
    """Read every take that follows a take with speech, with its own training seconds; the
    others (no validation block to follow) go into every fold whole."""
    loaded, whole = {}, []
    for take in found:
        if not _root(take, by_name).paired:
            whole.append(take)                  # no validation block to follow: in every fold whole
            continue
        motion = read_source_motion(take.bvh)
        audio, sr = load_audio(take.audio) if take.paired else (None, None)
        # a mirror's own end holds nothing out: its split follows its original's (below)
        is_mirror = _root(take, by_name) is not take
        own = _training_seconds(motion, None if audio is None else audio.shape[0] / sr,
                                holdout_s=0.0 if is_mirror else holdout_s, fps=fps)
        loaded[take.name] = (take, motion, audio, sr, own)
    return loaded, whole


def _fold_training_seconds(loaded: dict, by_name: dict[str, Take], *, fold_s: float, min_piece_s: float,
                           holdout_s: float) -> dict[str, float]:
    """Each read take's training part in seconds (a mirror's: its original's), long enough for
    a validation block and a training piece."""
    train_s = {}
    for name, (take, _, _, _, own) in loaded.items():
        root = _root(take, by_name)
        train_s[name] = loaded[root.name][4] if root is not take else own
        if root is take and own < fold_s + min_piece_s:
            raise CorpusError(take.bvh, f"{own:.1f} s before the {holdout_s:g} s hold-out: too short for "
                                        f"a {fold_s:g} s validation block and a {min_piece_s:g} s training piece")
    return train_s


@dataclass(frozen=True, eq=False)
class _FoldPlan:
    """The takes read for the folds and how every fold cuts them."""

    loaded: dict                     # name -> (take, motion, audio, sr, own training seconds)
    whole: list[Take]                # takes in every fold whole
    by_name: dict[str, Take]
    train_s: dict[str, float]        # name -> training seconds (a mirror: its original's)
    n_folds: int
    fold_s: float
    min_piece_s: float


def _write_fold(plan: _FoldPlan, folder: Path, k: int) -> Fold:
    """Fold ``k``: every read take's pieces around its k-th validation block, and the whole
    takes, written to ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    holdout, blocks, fold_map = [], {}, {}
    for name, (take, motion, _, _, own) in plan.loaded.items():
        root = _root(take, plan.by_name)
        t_s = plan.train_s[root.name]
        start = (t_s - plan.fold_s) * (k / (plan.n_folds - 1) if plan.n_folds > 1 else 1.0)
        end_s = min(t_s, own)                 # a mirror may be shorter than its original
        spans = {"pre": (0.0, start), "val": (start, start + plan.fold_s), "post": (start + plan.fold_s, t_s)}
        stem = name.replace("/", "_")
        for piece in PIECES:
            a_s, b_s = spans[piece][0], min(spans[piece][1], end_s)
            if (piece != "val" or root is not take) and b_s - a_s < plan.min_piece_s:
                continue
            # source frames; never a frame at or after the end of the training part
            a = int(round(a_s * motion.fps))
            b = min(int(round(b_s * motion.fps)), int(np.ceil(end_s * motion.fps - 1e-6)))
            fold_map[f"{stem}__{piece}"] = _write_piece(folder, f"{stem}__{piece}", piece, plan.loaded[name], (a, b))
        if root is take:
            holdout.append(f"{stem}__val")
            blocks[name] = (float(start), float(start + plan.fold_s))
    for t in plan.whole:
        fold_map[t.name] = {"style": t.style, **({"mirror_of": t.mirror_of} if t.mirror_of else {})}
    return Fold(k, folder, tuple(holdout), blocks, takes=fold_map,
                motion_only=tuple(t.bvh for t in plan.whole))


def _write_piece(folder: Path, piece_name: str, piece: str, read: tuple, frames: tuple[int, int]) -> dict:
    """Write source frames ``[a, b)`` of a read take as ``piece_name`` (motion, and its speech
    if it has any); returns the piece's take map entry."""
    take, motion, audio, sr, _ = read
    a, b = frames
    piece_motion = Motion(motion.skeleton, motion.values[a:b], motion.frame_time)
    if take.smplx:                    # an SMPL-X take's pieces stay SMPL-X (retargeted by prepare)
        write_smplx_npz(folder / f"{piece_name}.npz", piece_motion)
    else:
        write_bvh(folder / f"{piece_name}.bvh", piece_motion)
    if audio is not None:
        first, end = int(round(a / motion.fps * sr)), int(round(b / motion.fps * sr))
        sf.write(folder / f"{piece_name}.wav", audio[first:end], sr)
    entry = {"style": take.style}
    if take.mirror_of is not None:
        entry["mirror_of"] = f"{take.mirror_of.replace('/', '_')}__{piece}"
    if audio is None:
        entry["motion_only"] = True
    return entry
