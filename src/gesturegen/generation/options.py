"""One generation's options, checked once (docs/design.md, "The stages after the model").

:func:`generation_options` resolves the style, checks every option and makes every stage's
settings for that style (:func:`~gesturegen.generation.stages.stage_settings`); the frozen
:class:`GenerationOptions` it returns then goes unchanged to :func:`~gesturegen.generation.generate`,
the batches of many files (in this process, in worker processes or on a Dask cluster) and
the stream, none of which checks it again.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..data.resample import resample_motion
from ..defaults import GIBBS_STEPS
from ..errors import ConfigError, ModelError
from ..motion.bvh import read_bvh
from ..motion.types import Motion
from .stages import StageSettings, stage_settings

__all__ = ["GenerationOptions", "generation_options", "options_or", "check_gibbs_steps", "seed_frames"]


@dataclass(frozen=True)
class GenerationOptions:
    """What one generation runs with, checked (:func:`generation_options` makes it).

    ``style``: the resolved style name; ``correlation``: as for
    :func:`~gesturegen.generation.correlation_track`; ``gibbs_steps``: top-layer Gibbs steps
    per frame; ``seed_pose``: the chains' normalised seed frames (:func:`seed_frames`);
    ``stages``: every stage's settings (:class:`~gesturegen.generation.stages.StageSettings`).
    """

    style: str
    correlation: Any
    gibbs_steps: int
    seed_pose: np.ndarray
    stages: StageSettings

    @property
    def fps(self) -> float:
        """The output frame rate."""
        return self.stages["frame_rate"]

    @property
    def smooth(self) -> bool | str:
        """The smoothing's mode: True, "paper", or False for none."""
        return self.stages["smooth"] or False

    def model_for(self, model):
        """The model that generates this style: the style's own, or ``model``."""
        return model.style_models.get(self.style, model)


def check_gibbs_steps(gibbs_steps) -> int:
    """The ``gibbs_steps`` option of generation as an int >= 1 (ConfigError otherwise)."""
    k = int(gibbs_steps)
    if k < 1 or k != gibbs_steps:
        raise ConfigError("gibbs_steps", f"must be a positive whole number, got {gibbs_steps!r}")
    return k


def generation_options(model, *, style: str | None = None, correlation="sample", initial_pose=None,
                       gibbs_steps: int = GIBBS_STEPS, fps: float | None = None, option: str = "style",
                       **switches) -> GenerationOptions:
    """Check the options of one generation with ``model`` and make its :class:`GenerationOptions`.

    The keywords are :func:`~gesturegen.generation.generate`'s: ``style`` (default: the
    model's default style; a style with a model of its own takes that model's settings),
    ``correlation``, ``initial_pose`` (read here, once), ``gibbs_steps``, ``fps``, and the
    stages' switches (``smooth``, ``retime``, ``rest``, ``emphasis``, ``variance``, ``limit``:
    :data:`~gesturegen.generation.stages.SWITCHES`). ``option``: how an error about the style
    names it (``--style`` on the command line).

    Raises
    ------
    ConfigError
        For an unknown style (naming the model's styles), an unknown switch or a bad value.
    ModelError
        For an initial pose that is not of the model's skeleton.
    """
    k = check_gibbs_steps(gibbs_steps)
    record = model.style_record(style, option=option)
    m = record.model
    stages = stage_settings(m, record, start_at_rest=initial_pose is None, fps=fps, **switches)
    return GenerationOptions(record.style, correlation, k, seed_frames(m, initial_pose), stages)


def options_or(model, options: GenerationOptions | None, keywords: dict, *, of: Callable) -> GenerationOptions:
    """``options`` when a caller of the entry point ``of`` gives them (the ``keywords`` then
    at ``of``'s defaults), else :func:`generation_options` made from the keywords: how every
    entry point takes either. ConfigError for options of another type, or for both."""
    if options is None:
        return generation_options(model, **keywords)
    if not isinstance(options, GenerationOptions):
        raise ConfigError("options", f"expected GenerationOptions, got {type(options).__name__}")
    params = inspect.signature(of).parameters
    for key, value in keywords.items():
        default = params[key].default
        if not (value is default or (type(value) is type(default) and value == default)):
            raise ConfigError(key, "give either options or the keywords, not both")
    return options


def seed_frames(model, initial_pose=None) -> np.ndarray:
    """Normalised seed frames [shape=(S, C)] for generation.

    ``initial_pose`` None: the model's neutral pose (one frame, repeated as history). (With
    rest on, the output still starts at the rest pose: :mod:`.stages.rest` blends the model's
    motion in from it, while the chains start where they were trained.)
    A BVH path or a :class:`Motion` of the same skeleton: its first ``model.order`` frames
    (resampled to the model frame rate), arm channels matched by name.
    """
    space = model.arm_space
    if initial_pose is None:
        return space.normalise(space.encode(space.neutral_arms[None, :]))
    source = initial_pose if isinstance(initial_pose, Motion) else None
    path = None if source is not None else os.fspath(initial_pose)
    if source is None:
        source = read_bvh(path)
    names = source.skeleton.channel_names
    missing = [c for c in model.channel_names if c not in names]
    if missing:
        raise ModelError(path or "initial_pose",
                         f"the initial pose lacks the model's arm channels {', '.join(missing[:4])}"
                         f"{' …' if len(missing) > 4 else ''}; use a pose of the training skeleton")
    if abs(source.fps - model.fps) > 1e-6 * model.fps:
        source = resample_motion(source, fps=model.fps)
    cols = [names.index(c) for c in model.channel_names]
    arms = source.values[: model.order, cols]
    if space.representation == "euler":
        # bring each channel to the training range's turn (BVH angles are only defined mod 360)
        arms = arms + 360.0 * np.round((space.mean - arms[:1]) / 360.0)
    return space.normalise(space.encode(arms))


