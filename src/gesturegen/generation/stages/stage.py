"""What a stage after the model is: its switch, its settings, its offline function and its
live stepper (docs/design.md, "The stages after the model").

A stage module defines one :class:`Stage`. The ordered list of them, and the only code that
runs them, is :mod:`gesturegen.generation.stages` (``STAGES``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ...errors import ConfigError
from .speech import LiveSpeech, SpeechTrack

__all__ = ["Stage", "Switch", "Choice", "Offline", "Live", "Stepper", "on_or_off"]


def on_or_off(name: str, value) -> bool:
    """A stage's on/off switch as a bool (ConfigError naming ``name`` for anything else)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(name, f"expected True or False, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class Switch:
    """How a user turns a stage on, off or to another mode.

    ``option`` is the keyword of :func:`~gesturegen.generation.generate` and of
    :func:`~gesturegen.generation.stages.generation_options`, with ``default``; ``check`` turns
    a value into the stage's setting (ConfigError for a bad one). ``flags`` are the command
    line's: ``(flag, the value it sets, help)``, where a callable value makes a flag that takes
    a value (``--emphasis-scale X``), read by that callable (argparse's ``type``); several
    flags of one switch exclude each other; none for an option the command line gives a value
    of its own (``--fps F``).
    """

    option: str
    default: Any
    check: Callable[[Any], Any]
    flags: tuple[tuple[str, Any, str], ...]


@dataclass(frozen=True)
class Choice:
    """What a stage's settings are made from: the model that generates the style, the
    style's record (:class:`~gesturegen.models.model.StyleRecord`), the user's (checked)
    switch value, and whether the output starts from rest (no initial pose was given)."""

    model: Any
    record: Any
    value: Any
    start_at_rest: bool


@dataclass(frozen=True)
class Offline:
    """What a stage sees of one utterance offline: the model, and the whole speech."""

    model: Any
    speech: SpeechTrack | None


@dataclass(frozen=True)
class Live:
    """What a stage's stepper sees of a stream: the model, and the speech heard so far
    (updated in place by the stream before every push's frames go through)."""

    model: Any
    speech: LiveSpeech


class Stepper(Protocol):
    """A stage's live part: ``step(frames)`` takes a push's new frames and returns those that
    are final (all of them, except for a stage that looks ahead: ``delay_frames``)."""

    delay_frames: int

    def step(self, frames: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Stage:
    """One stage after the model.

    ``name``: how the list, the options and the docs call it; ``does``: one line for the
    docs' table; ``acts_on``: "features" (the model's normalised output), "arms" (arm
    channels, degrees), "channels" (the full skeleton's) or "motion";
    ``settings(choice)``: the settings this utterance runs with, None for off;
    ``offline(settings, x, Offline)``: the stage on a whole utterance;
    ``live(settings, Live)``: a :class:`Stepper`, None for a stage a stream does not run;
    ``switch``: None for a stage that always runs; ``option_text``: how the docs name an
    option that is not a flag of its own (``--fps F``).
    """

    name: str
    does: str
    acts_on: str
    settings: Callable[[Choice], Any]
    offline: Callable[[Any, Any, Offline], Any]
    live: Callable[[Any, Live], Stepper] | None
    switch: Switch | None = None
    option_text: str | None = None     # how the docs' table shows an option that is not a switch
