"""Emphasis: the arms' excursions grow with the loudness of the speech and shrink when it is soft.

The model's own motion follows the speech's timing only loosely (docs/model-selection.md,
"How much of the synchrony is the model's own"). People's strokes are larger on the loud,
stressed parts of their speech. This stage, applied after the retiming and before the rest
blend (docs/design.md, "The stages after the model"), scales each frame's excursion from a moving centre
of the motion by a gain set by the frame's loudness:

    centre_t = centre_{t-1} + alpha (x_t - centre_{t-1}),  alpha = 1 - exp(-1 / (centre_s fps))
    y_t = centre_t + gain_t (x_t - centre_t)

``gain_t`` follows the frame's loudness, from ``EmphasisConfig.low`` in frames ``below_db``
or more under the speech level (the recording's median voiced level, as the pause stage
measures it) to ``high`` from ``range_db`` above that: with the defaults, at the speech level
and louder. Digital silence takes the low gain. Loudness jumps at every syllable onset, and a
jump of the gain would jump the arms, so the gain follows it through two exponential averages
in a row (``gain_s`` each: a critically damped second-order filter, whose output and slope are
both continuous). The centre is a causal exponential average, so the rule runs frame by
frame, and a live stream (:class:`~gesturegen.generation.GestureStream`) applies it as offline
generation does (:class:`Emphasiser`). Slow drifts of the pose (slower than ``centre_s``) pass
unchanged; strokes are scaled.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numpy as np

from ...errors import ConfigError
from .speech import check_settings, level_ramp
from .stage import Choice, Live, Offline, Stage, Switch

__all__ = ["STAGE", "EmphasisConfig", "check_emphasis", "emphasis_gain", "Emphasiser", "emphasise"]


@dataclass(frozen=True)
class EmphasisConfig:
    """Settings of the emphasis stage; chosen on validation folds (docs/model-selection.md,
    "Emphasis").

    Parameters
    ----------
    below_db : float
        Frames this many dB or more under the speech level take the ``low`` gain ...
    range_db : float
        ... and frames ``range_db`` above that (with the defaults: the speech level) or louder
        the ``high`` gain; the gain is linear in dB between.
    low, high : float
        The gains of the softest and the loudest frames (1 leaves a frame as it is).
    centre_s : float
        Time constant of the moving centre the excursions are measured from, in seconds.
    gain_s : float
        Time constant of each of the two averages the gain follows the loudness through, in
        seconds (0: the gain follows it frame by frame).
    scale : float
        Multiplies both gains: a style's strength of strokes, which a model may carry per
        style (``GestureModel.emphasis_scale``, calibrated on its training speech by
        :func:`gesturegen.training.calibration.calibrate_emphasis`); 1 by default.
    """

    below_db: float = 12.0
    range_db: float = 12.0
    low: float = 0.6
    high: float = 1.15
    centre_s: float = 0.5
    gain_s: float = 0.05
    scale: float = 1.0

    def __post_init__(self):
        check_settings(self, "emphasis", positive=("range_db", "centre_s", "scale"))


def emphasis_gain(intensity_db, *, level_db, config: EmphasisConfig | None = None) -> np.ndarray:
    """Each frame's gain [shape=(n,)] from its intensity (dB) and the speech level (dB; one
    number, or one per frame as a stream knows it)."""
    config = EmphasisConfig() if config is None else config
    e = level_ramp(intensity_db, level_db=level_db, below_db=config.below_db, ramp_db=config.range_db)
    return config.scale * (config.low + (config.high - config.low) * e)


def _smoothing(time_s: float, fps: float) -> float:
    """The weight of a new value in an exponential average of time constant ``time_s``."""
    return 1.0 if time_s == 0 else 1.0 - math.exp(-1.0 / (time_s * float(fps)))


class Emphasiser:
    """The emphasis rule one frame at a time; its state is the moving centre and the gain's
    two averages.

    ``step(frame, gain)`` takes an arm frame (C,) in degrees and its target gain
    (:func:`emphasis_gain`) and returns the emphasised frame. Offline generation runs it over
    all frames (:func:`emphasise`), a stream frame by frame: both give the same frames.
    """

    def __init__(self, *, fps: float, config: EmphasisConfig | None = None):
        self.config = EmphasisConfig() if config is None else config
        self.alpha = _smoothing(self.config.centre_s, fps)
        self.beta = _smoothing(self.config.gain_s, fps)
        self.centre: np.ndarray | None = None
        self.gain = (0.0, 0.0)            # the two averages of the target gain

    def step(self, frame: np.ndarray, gain: float) -> np.ndarray:
        x = np.asarray(frame, dtype=np.float64)
        g1, g2 = self.gain
        if self.centre is None:
            self.centre = x.copy()
            g1 = g2 = float(gain)
        else:
            self.centre = self.centre + self.alpha * (x - self.centre)
            g1 = g1 + self.beta * (float(gain) - g1)
            g2 = g2 + self.beta * (g1 - g2)
        self.gain = (g1, g2)
        return self.centre + g2 * (x - self.centre)


def emphasise(arms: np.ndarray, gain: np.ndarray, *, fps: float, config: EmphasisConfig | None = None) -> np.ndarray:
    """:class:`Emphasiser` over every frame of ``arms`` [shape=(n, C)], degrees, continuous."""
    x = np.asarray(arms, dtype=np.float64)
    g = np.asarray(gain, dtype=np.float64)
    if x.ndim != 2 or g.shape != (x.shape[0],):
        raise ValueError(f"shapes do not fit: arms {x.shape}, gain {g.shape}")
    e = Emphasiser(fps=fps, config=config)
    out = np.empty_like(x)
    for t in range(x.shape[0]):
        out[t] = e.step(x[t], g[t])
    return out


def check_emphasis(value) -> bool | float:
    """The ``emphasis`` option of generation: True (each style at its calibrated strength),
    False (off), or a positive number, the strength of every style's strokes instead of its
    calibrated one (ConfigError otherwise)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value) and value > 0:
        return float(value)
    raise ConfigError("emphasis", f"expected True, False or a positive stroke strength, got {value!r}")


def positive_strength(text: str) -> float:
    """``--emphasis-scale X`` read from the command line (argparse's error for anything else)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    try:
        return check_emphasis(value)               # the API's rule, one place
    except ConfigError:
        raise argparse.ArgumentTypeError(f"expected a positive stroke strength, got {text!r}") from None


def _settings(choice: Choice):
    if choice.value is False:
        return None
    scale = choice.record.emphasis_scale if choice.value is True else choice.value
    return EmphasisConfig(scale=scale)


def _offline(config: EmphasisConfig, arms, run: Offline):
    sp = run.speech
    gain = emphasis_gain(sp.intensity_db, level_db=sp.reference.level_db, config=config)
    return emphasise(arms, gain, fps=run.model.fps, config=config)


class _Live:
    """:class:`Emphasiser` frame by frame, against the speech level heard by each frame's time."""

    delay_frames = 0

    def __init__(self, config: EmphasisConfig, run: Live):
        self.config, self.speech = config, run.speech
        self.emphasiser = Emphasiser(fps=run.model.fps, config=config)

    def step(self, arms):
        sp, t0, n = self.speech, self.speech.t0, arms.shape[0]
        gain = emphasis_gain(sp.intensity_db[t0:t0 + n], level_db=sp.level_db[t0:t0 + n], config=self.config)
        return np.stack([self.emphasiser.step(arms[j], gain[j]) for j in range(n)])


STAGE = Stage(
    name="emphasis", does="lets the strokes grow with the speech's loudness and shrink when it is soft",
    acts_on="arms", settings=_settings, offline=_offline, live=_Live,
    switch=Switch("emphasis", True, check_emphasis,
                  (("--no-emphasis", False, "play the model's strokes at their own size, not larger where "
                                     "the speech is loud and smaller where it is soft"),
                   ("--emphasis-scale", positive_strength, "every style's strokes at strength X instead of the "
                                                           "one calibrated for it (gesturegen info lists those; "
                                                           "1 is the stage's own gains; smaller is calmer)"))))
