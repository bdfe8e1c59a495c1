"""The stages after the model, in the one order every way of generating runs them
(docs/design.md, "The stages after the model").

Each stage is a module here holding its settings, its offline function and its live
stepper (:class:`~.stage.Stage`); :data:`STAGES` is the only place that orders them, and
:func:`run_offline`, :class:`LiveStages` and :func:`finish_stream` the only code that
applies them: offline for a
whole utterance (:func:`gesturegen.generation.generate`, many files, the cluster), live for a
stream (:class:`gesturegen.generation.GestureStream`, ``gesturegen serve``). The command
line's switches are made from the stages' :class:`~.stage.Switch` es.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...audio.prosody import Prosody
from ...errors import ConfigError
from . import decode, emphasis, frame_rate, limit, merge, rest, retime, smoothing, variance
from .speech import LiveSpeech, SpeechTrack
from .stage import Choice, Live, Offline, Stage, Switch

__all__ = ["STAGES", "SWITCHES", "StageSettings", "stage_settings", "run_offline", "LiveStages", "finish_stream",
           "stage_table"]

STAGES: tuple[Stage, ...] = (
    variance.STAGE,      # the model's normalised features, widened to the style's spread
    decode.STAGE,        # -> arm rotations in degrees
    retime.STAGE,        # slower between words
    emphasis.STAGE,      # strokes by loudness
    limit.STAGE,         # within the training range (after the emphasis widens, before the rest)
    rest.STAGE,          # to the style's rest pose in pauses
    smoothing.STAGE,     # the paper's wrist-acceleration smoothing
    merge.STAGE,         # -> the full skeleton
    frame_rate.STAGE,    # -> the output frame rate (offline only)
)

# the user's switches of the stages that have one, by option name
SWITCHES: dict[str, Switch] = {s.switch.option: s.switch for s in STAGES if s.switch is not None}


@dataclass(frozen=True)
class StageSettings:
    """What every stage runs with for one style, in :data:`STAGES` order (None: the stage is
    off). Made once by :func:`stage_settings`; read by name (``settings["rest"]``)."""

    values: tuple

    def __getitem__(self, name: str) -> Any:
        for stage, value in zip(STAGES, self.values):
            if stage.name == name:
                return value
        raise KeyError(name)

    def on(self) -> Iterator[tuple[Stage, Any]]:
        """The stages that run, in order, with their settings."""
        return ((s, v) for s, v in zip(STAGES, self.values) if v is not None)


def stage_settings(model, record, *, start_at_rest: bool = True, **switches) -> StageSettings:
    """The settings of every stage for the style of ``record``
    (:meth:`~gesturegen.models.GestureModel.style_record`), ``model`` the one that generates
    it; ``switches``: the stages' options by name (:data:`SWITCHES`; a missing one takes
    its default; ``fps``, the output frame rate, None for the model's ``output_fps``), each
    checked here. ConfigError for an unknown switch or a bad value."""
    unknown = sorted(set(switches) - set(SWITCHES))
    if unknown:
        raise ConfigError(unknown[0], f"not a stage's option; the options are {', '.join(sorted(SWITCHES))}")
    values = []
    for stage in STAGES:
        if stage.switch is None:
            value = True
        else:
            value = stage.switch.check(switches.get(stage.switch.option, stage.switch.default))
        values.append(stage.settings(Choice(model, record, value, start_at_rest)))
    return StageSettings(tuple(values))


def run_offline(model, z: np.ndarray, prosody: Prosody, settings: StageSettings):
    """Every stage that is on, in order, on one utterance's model output ``z`` (T, F):
    the finished :class:`~gesturegen.motion.types.Motion` at the output frame rate."""
    run = Offline(model, SpeechTrack.of(prosody, z.shape[0]))
    x = z
    for stage, value in settings.on():
        x = stage.offline(value, x, run)
    return x


class LiveStages:
    """Every stage with a live part that is on, in order, as a stream's frames arrive.

    ``step(z)`` takes the model's new normalised frames (after the stream has added their
    speech to ``speech`` and set ``speech.t0`` to their first frame) and returns the full
    skeleton's channel values of the frames that are final; a stage that looks ahead holds
    frames back until later pushes, or until ``speech.final``.
    """

    def __init__(self, model, settings: StageSettings, speech: LiveSpeech):
        run = Live(model, speech)
        self.steppers = [stage.live(value, run) for stage, value in settings.on() if stage.live is not None]
        self.delay_frames = sum(s.delay_frames for s in self.steppers)

    def step(self, z: np.ndarray) -> np.ndarray:
        x = z
        for stepper in self.steppers:
            if x.shape[0] or stepper.delay_frames:     # a stage that holds frames may release some
                x = stepper.step(x)
        return x


def finish_stream(motion, settings: StageSettings):
    """A finished stream's motion (:func:`gesturegen.generation.stream_motion`) through the
    stages a stream does not run (those without a live part: the output frame rate), as
    ``gesturegen generate --live`` writes it."""
    run = Offline(None, None)
    for stage, value in settings.on():
        if stage.live is None:
            motion = stage.offline(value, motion, run)
    return motion


def stage_table() -> str:
    """The stages in order as a Markdown table (docs/design.md shows it; a test keeps the two equal)."""
    rows = ["| # | stage | acts on | what it does | switch | live |", "| --- | --- | --- | --- | --- | --- |"]
    for i, s in enumerate(STAGES, 1):
        flags = s.option_text or (", ".join(f"`{f[0]}{' X' if callable(f[1]) else ''}`" for f in s.switch.flags)
                                  if s.switch else "always")
        rows.append(f"| {i} | {s.name} | {s.acts_on} | {s.does} | {flags} | {'yes' if s.live else 'no'} |")
    return "\n".join(rows)

