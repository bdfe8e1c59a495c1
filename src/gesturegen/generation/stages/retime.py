"""The retiming stage: the arms slow down between words and catch up as speech resumes
(docs/design.md, "The stages after the model", "Pauses").

People gesture while they speak and slow down in the gaps between words; the model's own
motion goes on at its own pace. The model's motion is played at a rate set by the speech
(:func:`retime`). In the quiet frames between words it plays at ``RetimeConfig.slow`` of
real time (the style's pause pace, where training calibrated one:
:func:`gesturegen.training.calibration.calibrate_pause_pace`); when speech resumes it
plays faster (up to ``fast``) until it has caught up with the speech. The played position
never runs ahead of real time, so the rule is causal and a stream applies it as offline
generation does (:class:`Retimer`), and the motion lags the speech it was generated for by
at most what the last gaps held back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...audio.prosody import SpeechReference, speech_reference
from ...errors import ConfigError
from .speech import check_settings, level_ramp
from .stage import Choice, Live, Offline, Stage, Switch, on_or_off

__all__ = ["STAGE", "RetimeConfig", "speech_level", "Retimer", "play_positions", "retime"]


@dataclass(frozen=True)
class RetimeConfig:
    """Settings of the retiming (docs/design "Pauses").

    Parameters
    ----------
    slow : float
        Rate of play (of real time) in a quiet frame.
    fast : float
        The fastest rate at which the motion catches up once speech resumes.
    catch_per_s : float
        How quickly it catches up: in speech the rate is ``1 + catch_per_s × lag`` (the lag in
        seconds), at most ``fast``.
    below_db : float
        As :class:`RestConfig`: a frame this many dB under the speech level is quiet ...
    ramp_db : float
        ... and one ``ramp_db`` above that is fully speech (the rate ramps in between).
    """

    slow: float = 0.3
    fast: float = 1.6
    catch_per_s: float = 4.0
    below_db: float = 20.0
    ramp_db: float = 10.0

    def __post_init__(self):
        check_settings(self, "retime", positive=("ramp_db",))
        if not 0 < self.slow <= 1:
            raise ConfigError("retime.slow", f"must be in (0, 1], got {self.slow!r}")
        if self.fast < 1:
            raise ConfigError("retime.fast", f"must be >= 1, got {self.fast!r}")



def speech_level(pitch_hz, intensity_db, *, config: RetimeConfig | None = None,
                 reference: SpeechReference | None = None) -> np.ndarray:
    """How much each frame is speech, in [0, 1]: 0 at ``below_db`` under the speech level and
    quieter, 1 from ``ramp_db`` above that (the speech level: :func:`speech_reference`)."""
    config = RetimeConfig() if config is None else config
    ref = speech_reference(pitch_hz, intensity_db) if reference is None else reference
    return level_ramp(intensity_db, level_db=ref.level_db, below_db=config.below_db, ramp_db=config.ramp_db)


class Retimer:
    """The retiming's rule, one frame at a time: where in the model's motion each output frame plays.

    ``step(level)`` takes a frame's :func:`speech_level` and returns its play position, in
    frames of the model's motion (0 for the first frame; never more than the frame's own
    index). The state is two numbers, so a stream keeps one and offline generation runs it
    over all frames (:func:`play_positions`): both give the same positions.
    """

    def __init__(self, *, fps: float, config: RetimeConfig | None = None):
        self.config = RetimeConfig() if config is None else config
        self.fps = float(fps)
        self.frame = -1
        self.position = 0.0

    def step(self, level: float) -> float:
        c = self.config
        self.frame += 1
        if self.frame == 0:
            return 0.0
        lag = (self.frame - 1) - self.position              # frames held back so far
        rate = c.slow + (1.0 - c.slow) * float(level)
        if level > 0.5:
            rate = min(c.fast, max(rate, 1.0 + c.catch_per_s * lag / self.fps))
        self.position += min(rate, 1.0 + lag)                # never ahead of real time
        return self.position


def play_positions(level, *, fps: float, config: RetimeConfig | None = None) -> np.ndarray:
    """:class:`Retimer` over every frame [shape=(n,), float64], frames of the model's motion."""
    r = Retimer(fps=fps, config=config)
    return np.array([r.step(v) for v in np.asarray(level, dtype=np.float64)])


def retime(frames: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The frames at fractional play positions, by linear interpolation between neighbours.

    Parameters
    ----------
    frames : np.ndarray [shape=(n, C)]
        The model's motion (arm channels, continuous over time).
    positions : np.ndarray [shape=(m,)]
        Play positions in [0, n - 1] (:func:`play_positions`).

    Returns
    -------
    np.ndarray [shape=(m, C)]
    """
    x = np.asarray(frames, dtype=np.float64)
    pos = np.clip(np.asarray(positions, dtype=np.float64), 0.0, x.shape[0] - 1)
    i0 = np.floor(pos).astype(np.int64)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    frac = (pos - i0)[:, None]
    return x[i0] + frac * (x[i1] - x[i0])


def _settings(choice: Choice):
    if not choice.value:
        return None
    pace = choice.record.pause_pace
    return RetimeConfig() if pace is None else RetimeConfig(slow=pace)


def _offline(config: RetimeConfig, arms, run: Offline):
    sp = run.speech
    level = speech_level(sp.pitch_hz, sp.intensity_db, config=config, reference=sp.reference)
    return retime(arms, play_positions(level, fps=run.model.fps, config=config))


class _Live:
    """:func:`retime` as frames arrive: the model's frames are kept from the one before the
    play position on, and each new frame's level is measured against the speech level heard
    by its time."""

    delay_frames = 0

    def __init__(self, config: RetimeConfig, run: Live):
        self.config, self.speech = config, run.speech
        self.retimer = Retimer(fps=run.model.fps, config=config)
        self.kept = None                 # the model's frames from frame `start` on
        self.start = 0

    def step(self, arms):
        self.kept = arms if self.kept is None else np.concatenate([self.kept, arms])
        n, t0, c, sp = arms.shape[0], self.speech.t0, self.config, self.speech
        levels = level_ramp(sp.intensity_db[t0:t0 + n], level_db=sp.level_db[t0:t0 + n],
                            below_db=c.below_db, ramp_db=c.ramp_db)
        pos = np.empty(n)
        for j in range(n):
            pos[j] = self.retimer.step(float(levels[j])) - self.start
        x = self.kept                    # each frame between its two neighbours, as retime() does
        i0 = np.floor(pos).astype(np.int64)
        i1 = np.minimum(i0 + 1, x.shape[0] - 1)
        out = x[i0] + (pos - i0)[:, None] * (x[i1] - x[i0])
        drop = max(0, int(math.floor(self.retimer.position)) - self.start - 1)   # not needed again
        self.kept = self.kept[drop:]
        self.start += drop
        return out


STAGE = Stage(
    name="retime", does="slows the motion between words and lets it catch up as speech resumes",
    acts_on="arms", settings=_settings, offline=_offline, live=_Live,
    switch=Switch("retime", True, lambda v: on_or_off("retime", v),
                  (("--no-retime", False, "play the model's motion as it comes, without slowing it down "
                                   "between words"),)))
