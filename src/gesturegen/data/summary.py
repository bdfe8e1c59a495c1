"""The table ``gesturegen prepare`` prints: every take, what it gives to training, its split."""

from __future__ import annotations

import numpy as np

from ..motion.kinematics import joint_positions
from .corpus import Corpus


def _split_text(r, fps: float) -> str:
    if r.split == "train":
        return "train"
    if r.split == "holdout":
        return "held out" + ("*" if r.mirror_of else "")
    return f"train, held out from {r.train_end_frame / fps:.1f} s" + ("*" if r.mirror_of else "")


def summary_table(corpus: Corpus) -> str:
    """A plain-text table of every take (duration, speech or motion only, style, the take it
    mirrors, frames and seconds kept for training, held-out seconds, split), plus the
    corpus-wide choices."""
    fps = corpus.fps
    n_seg: dict[str, int] = {}
    for s in corpus.train_segments():
        n_seg[s.recording] = n_seg.get(s.recording, 0) + 1
    rows = [("take", "seconds", "speech", "style", "mirror of", "segments", "kept frames", "kept s",
             "kept %", "held-out s", "split")]
    for r in corpus.recordings:
        train_s = r.n_frames / fps - r.seconds_holdout
        rows.append((r.stem, f"{r.n_frames / fps:.2f}", "yes" if r.paired else "no (motion only)", r.style,
                     r.mirror_of or "-", str(n_seg.get(r.stem, 0)), str(int(round(r.seconds_kept * fps))),
                     f"{r.seconds_kept:.2f}", f"{100 * r.seconds_kept / train_s:.0f}" if train_s > 0 else "-",
                     f"{r.seconds_holdout:.2f}", _split_text(r, fps)))
    tot_frames = sum(r.n_frames for r in corpus.recordings)
    kept = sum(r.seconds_kept for r in corpus.recordings)
    hold = sum(r.seconds_holdout for r in corpus.recordings)
    train_s = tot_frames / fps - hold
    rows.append(("total", f"{tot_frames / fps:.2f}", "", "", "", str(sum(n_seg.values())),
                 str(int(round(kept * fps))), f"{kept:.2f}", f"{100 * kept / train_s:.0f}" if train_s > 0 else "-",
                 f"{hold:.2f}", ""))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    left = {0, 2, 3, 4, 10}

    def fmt(row):
        return "  ".join(c.ljust(wd) if i in left else c.rjust(wd)
                         for i, (c, wd) in enumerate(zip(row, widths))).rstrip()

    rule = "  ".join("-" * wd for wd in widths)
    lines = [fmt(rows[0]), rule] + [fmt(r) for r in rows[1:-1]] + [rule, fmt(rows[-1])]
    cfg = corpus.config
    lines.append("")
    if any(r.mirror_of and r.split != "train" for r in corpus.recordings):
        lines.append("* a mirror's frames at the times its original holds out never train, and are not "
                     "evaluated (a mirror is not independent data)")
    if cfg.get("segments", "gesture") == "whole":
        lines.append(f"training frames: every frame not held out or excluded (whole takes), "
                     f"{cfg.get('frames_kept', '?')} at {fps:g} fps")
    else:
        lines.append(f"threshold: {cfg.get('threshold_cm', float('nan')):.2f} (file units, higher wrist's "
                     f"height; {cfg.get('threshold_method', '?')}), frames kept: "
                     f"{cfg.get('frames_kept', '?')} at {fps:g} fps")
    dropped = cfg.get("dropped_channels", [])
    lines.append(f"arm channels: {len(corpus.channel_index)} kept"
                 + (f", {len(dropped)} all-zero dropped ({', '.join(dropped)})" if dropped else ", none dropped"))
    layout = corpus.label_layout
    styles = (f"styles {', '.join(layout.styles)} (one-hot in the labels; default {corpus.default_style})"
              if layout.style_columns else f"one style ({', '.join(layout.styles) or '-'}), no style columns")
    lines.append(f"label vector: {corpus.n_labels} values (window ±{corpus.label_window} frames); {styles}; "
                 f"max wrist acceleration {corpus.max_wrist_accel:.0f} units/s^2")
    return "\n".join(lines)


# Percentiles the motion reference keeps of each distribution.
REFERENCE_PERCENTILES = (5, 25, 50, 75, 95)
UP_AXIS = 1


# The joint hand height is measured against, where a skeleton has it (ZEGGS, BEAT2 and most
# mocap skeletons name it so).
HEAD_JOINT = "Head"


def higher_wrist_height(wrists: np.ndarray) -> np.ndarray:
    """The height of the higher of the wrists (F, 2, 3) per frame [shape=(F,)], file units."""
    return np.asarray(wrists, dtype=np.float64)[:, :, UP_AXIS].max(axis=1)


def above_head_share(wrists: np.ndarray, head: np.ndarray) -> float:
    """Share of frames in which a wrist (F, 2, 3) is higher than the head joint (F, 3)."""
    w = higher_wrist_height(wrists)
    h = np.asarray(head, dtype=np.float64)[:, UP_AXIS]
    return float(np.mean(w > h))


def wrist_spread(wrists: np.ndarray) -> np.ndarray:
    """Horizontal distance between the two wrists (F, 2, 3) per frame [shape=(F,)], file units."""
    w = np.asarray(wrists, dtype=np.float64)
    return np.linalg.norm(np.delete(w[:, 0] - w[:, 1], UP_AXIS, axis=1), axis=1)


def hand_measures(wrists: np.ndarray, head: np.ndarray | None) -> dict:
    """Hand height and spread of wrist positions (F, 2, 3) in file units, Y up: percentiles of
    the higher wrist's height and of the wrists' horizontal distance (:func:`wrist_spread`),
    and the share of frames with a wrist above ``head`` (F, 3) (:func:`above_head_share`; NaN
    without it)."""
    height = higher_wrist_height(wrists)
    above = above_head_share(wrists, head) if head is not None else float("nan")
    return {"percentiles": list(REFERENCE_PERCENTILES),
            "higher_wrist_height": [float(v) for v in np.percentile(height, REFERENCE_PERCENTILES)],
            "wrist_spread": [float(v) for v in np.percentile(wrist_spread(wrists), REFERENCE_PERCENTILES)],
            "above_head_share": above}


def motion_reference(corpus: Corpus, style: str | None = None) -> dict:
    """:func:`hand_measures` of every training frame of the corpus (the arms on the neutral
    body, as generation makes them), or of its takes of one ``style``, kept with a model so
    that motion generated for any speech can be set beside what the model learned from (an
    empty dict when there is no such frame)."""
    space = corpus.arm_space
    styles = {r.stem: r.style for r in corpus.recordings}
    arms = [space.decode(s.motion) for s in corpus.train_segments()
            if style is None or styles.get(s.recording) == style]
    if not arms:
        return {}
    values = space.merge(np.concatenate(arms))
    head = HEAD_JOINT if HEAD_JOINT in space.skeleton.names else None
    joints = list(space.wrist_joints) + ([head] if head else [])
    pos = joint_positions(space.skeleton, values, joints)
    return hand_measures(pos[:, :2], pos[:, 2] if head else None)
