"""Speech-only evaluation: how a model's motion behaves for speech that has no recorded motion.

Another speaker, a synthetic voice, a recording of your own: there is no person's motion to
compare with, but some things can still be measured from the speech and the generated
motion alone (docs/design "Evaluation"):

* **synchrony** — r of Praat intensity (clipped at the recording's noise floor) against
  summed wrist speed at the best lag within ±0.5 s (:func:`~.metrics.lagged_correlation`),
  and the same with the wrist speed turned half the clip round (circularly: frame t's speed
  against the intensity of frame t + F/2), the mismatched reference: the same motion and the
  same speech, their timing apart, so a model that just moves gets about the same r for both;
* **pauses** — runs of at least ``MIN_PAUSE_S`` of frames more than ``PAUSE_BELOW_DB`` under
  the speech level (the median intensity of the voiced frames; shorter quiet runs are the
  gaps between syllables and words, counted as speech): the pause/speech speed ratio, the share of the long
  pauses in which the arms come to rest, the share of pause frames at rest
  (:mod:`.behaviour`);
* **range** — the share of frames with a wrist above the head, the higher wrist's height and
  the wrists' horizontal spread (medians; :func:`gesturegen.data.summary.hand_measures`),
  set beside the same of the model's training motion (``model.corpus_summary
  ["motion_reference"]``), and the wrist-speed mean and standard deviation.

Every measure is per file and seed; :func:`format_speech_report` prints them as a table with
the mean over seeds.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..audio.load import load_audio
from ..audio.prosody import extract_prosody, speech_reference
from ..data.summary import HEAD_JOINT, hand_measures, higher_wrist_height, wrist_spread
from ..errors import ConfigError
from ..generation.generate import generator_for, model_prosody_config
from ..motion.kinematics import joint_positions
from . import behaviour
from .metrics import lagged_correlation, noise_floor_clip, summed_wrist_speed

PAUSE_BELOW_DB = 20.0      # frames this far under the speech level are quiet ...
MIN_PAUSE_S = 0.3          # ... and pause frames when the quiet lasts at least this long

__all__ = ["SpeechRow", "speech_report", "format_speech_report", "pause_frames", "PAUSE_BELOW_DB", "MIN_PAUSE_S"]


@dataclass(frozen=True)
class SpeechRow:
    """The measures of one speech file and seed (NaN where a measure does not apply)."""

    name: str
    seed: int
    seconds: float
    r: float                     # synchrony, best lag
    lag_s: float
    r_shifted: float             # the same with the speed turned half the clip round
    pause_share: float           # of the frames
    pause_speed_ratio: float
    long_pauses: int
    long_pauses_to_rest: float   # share of the long pauses
    pause_rest_share: float      # share of the pause frames at rest
    above_head_share: float
    height_median: float         # the higher wrist's height, file units (cm)
    spread_median: float         # the wrists' horizontal distance, file units (cm)
    speed_mean: float            # cm/s, summed over the wrists
    speed_std: float


def pause_frames(pitch_hz, intensity_db, *, fps: float) -> np.ndarray:
    """Pause frames [shape=(F,), bool]: runs of at least ``MIN_PAUSE_S`` more than
    ``PAUSE_BELOW_DB`` under the recording's speech level."""
    db = np.asarray(intensity_db, dtype=np.float64)
    quiet = db < speech_reference(pitch_hz, db).level_db - PAUSE_BELOW_DB
    out = np.zeros_like(quiet)
    for a, b in behaviour.pause_runs(quiet, fps=fps, min_s=MIN_PAUSE_S):
        out[a:b] = True
    return out


def _head_joint(skeleton) -> str | None:
    names = list(skeleton.names)
    if HEAD_JOINT in names:
        return HEAD_JOINT
    return next((n for n in names if n.lower() == "head"), None)


def _measure(model, motion, intensity_db, pause, *, fps: float) -> dict:
    head_name = _head_joint(motion.skeleton)
    joints = list(model.wrist_joints) + ([head_name] if head_name is not None else [])
    pos = joint_positions(motion.skeleton, motion.values, joints)        # one pass for wrists and head
    n = min(pos.shape[0], intensity_db.size)
    wrists, db, pause = pos[:n, :2], intensity_db[:n], pause[:n]
    head = pos[:n, 2] if head_name is not None else None
    speed = summed_wrist_speed(wrists, fps=fps)
    sync = lagged_correlation(noise_floor_clip(db), speed, fps=fps)
    shifted = lagged_correlation(noise_floor_clip(db), np.roll(speed, n // 2), fps=fps)
    rest_height = model.arm_space.rest_height
    share, count = behaviour.pauses_coming_to_rest(wrists, pause, fps=fps, rest_height=rest_height)
    hands = hand_measures(wrists, head)
    mid = hands["percentiles"].index(50)
    return {"r": sync["r"], "lag_s": sync["lag_s"], "r_shifted": shifted["r"], "speed": speed,
            "height": higher_wrist_height(wrists), "spread": wrist_spread(wrists),
            "height_median": hands["higher_wrist_height"][mid], "spread_median": hands["wrist_spread"][mid],
            "pause_speed_ratio": behaviour.pause_speed_ratio(wrists, pause, fps=fps),
            "long_pauses": count, "long_pauses_to_rest": share,
            "pause_rest_share": behaviour.rest_share(wrists, fps=fps, rest_height=rest_height, frames=pause)
            if pause.any() else float("nan"),
            "above_head_share": hands["above_head_share"]}


def speech_report(model, audio: Sequence, *, seeds: Sequence[int] = (0, 1, 2), names: Sequence[str] | None = None,
                  tracks: dict | None = None, **options) -> list[SpeechRow]:
    """Generate for every speech file (or ``(samples, sr)`` pair) with every seed and measure.

    Parameters
    ----------
    model : GestureModel
    audio : sequence of paths or (samples, sr) pairs
    seeds : generation seeds
    names : how the rows name the inputs (default: the file names, or "speech k")
    tracks : dict, optional
        Filled, for pictures, with ``tracks[(k, seed)]`` (k: the input's position in
        ``audio``): the generated ``motion``, per frame the higher wrist's ``height`` and the
        wrists' horizontal ``spread`` (file units) and the speech's ``pause`` frames, and the
        speech's ``prosody`` (at the model's frame rate, the grid of ``pause``).
    **options : passed to generation (``style``, ``correlation``, ``retime``, ``rest``, ...)

    Returns
    -------
    list of SpeechRow, by input then seed
    """
    if not seeds:
        raise ConfigError("seeds", "give at least one seed")
    generate = generator_for(model)
    fps = model.fps
    rows = []
    for k, item in enumerate(audio):
        if isinstance(item, (str, os.PathLike)):
            x, sr = load_audio(item)
            name = os.path.basename(os.fspath(item))
        else:
            x, sr = item
            x = np.asarray(x, dtype=np.float32)
            name = f"speech {k + 1}"
        if names is not None:
            name = names[k]
        pros = extract_prosody(x, sr=sr, fps=fps, config=model_prosody_config(model))
        db = np.asarray(pros.intensity_db, dtype=np.float64)
        pause = pause_frames(pros.pitch_hz, db, fps=fps)
        for seed in seeds:
            motion = generate(x, sr=sr, seed=seed, **options)
            m = _measure(model, motion, db, pause, fps=fps)
            speed = m.pop("speed")
            height, spread = m.pop("height"), m.pop("spread")
            if tracks is not None:
                tracks[(k, int(seed))] = {"motion": motion, "height": height, "spread": spread, "pause": pause,
                                             "prosody": pros}
            rows.append(SpeechRow(name=name, seed=int(seed), seconds=float(x.shape[0] / sr), r=m["r"],
                                  lag_s=m["lag_s"], r_shifted=m["r_shifted"], pause_share=float(pause.mean()),
                                  pause_speed_ratio=m["pause_speed_ratio"], long_pauses=m["long_pauses"],
                                  long_pauses_to_rest=m["long_pauses_to_rest"],
                                  pause_rest_share=m["pause_rest_share"],
                                  above_head_share=m["above_head_share"],
                                  height_median=m["height_median"], spread_median=m["spread_median"],
                                  speed_mean=float(speed.mean()), speed_std=float(speed.std())))
    return rows


def _f(x: float, spec: str = ".2f") -> str:
    return "" if x is None or (isinstance(x, float) and np.isnan(x)) else format(x, spec)


def format_speech_report(rows: Sequence[SpeechRow], reference: dict | None = None, *,
                         label: str = "the training motion") -> str:
    """A Markdown table, one line per file and seed and one for the mean over each file's seeds;
    with ``reference`` (:meth:`gesturegen.models.GestureModel.motion_reference`) a last line,
    called ``label``, for the model's training motion."""
    head = ("| speech | seed | s | r | r shifted | pause share | pause/speech speed | long pauses | "
            "to rest | pause frames at rest | wrist above head | higher wrist cm | wrist spread cm | "
            "speed mean cm/s | speed std cm/s |")
    lines = [head, "|" + " --- |" * (head.count("|") - 1)]

    def line(name, seed, rs: Sequence[SpeechRow]) -> str:
        def mean(attr):
            v = np.array([getattr(r, attr) for r in rs], dtype=np.float64)
            return float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
        return (f"| {name} | {seed} | {rs[0].seconds:.1f} | {_f(mean('r'))} | {_f(mean('r_shifted'))} | "
                f"{_f(100 * mean('pause_share'), '.0f')} % | {_f(mean('pause_speed_ratio'))} | "
                f"{rs[0].long_pauses} | {_f(100 * mean('long_pauses_to_rest'), '.0f')}"
                f"{' %' if np.isfinite(mean('long_pauses_to_rest')) else ''} | "
                f"{_f(100 * mean('pause_rest_share'), '.0f')}{' %' if np.isfinite(mean('pause_rest_share')) else ''} | "
                f"{_f(100 * mean('above_head_share'), '.1f')} % | {_f(mean('height_median'), '.0f')} | "
                f"{_f(mean('spread_median'), '.0f')} | {_f(mean('speed_mean'), '.1f')} | "
                f"{_f(mean('speed_std'), '.1f')} |")

    by_name: dict[str, list[SpeechRow]] = {}
    for r in rows:
        by_name.setdefault(r.name, []).append(r)
    for name, rs in by_name.items():
        for r in rs:
            lines.append(line(name, r.seed, [r]))
        if len(rs) > 1:
            lines.append(line(f"**{name}**", "mean", rs))
    if reference:
        mid = reference["percentiles"].index(50)
        lines.append(f"| {label} | | | | | | | | | | {_f(100 * reference['above_head_share'], '.1f')} % | "
                     f"{reference['higher_wrist_height'][mid]:.0f} | {reference['wrist_spread'][mid]:.0f} | | |")
    return "\n".join(lines)
