"""The pose-spread stage: the style's global-variance compensation of the model's output
(docs/design.md, "The stages after the model").

A model trained to predict the next frame spreads its poses less than the person did. Each
style keeps, from its training speech, a per-feature gain about the output's own mean
(:class:`~gesturegen.models.variance.VarianceScaling`, calibrated by
:func:`gesturegen.training.calibration.calibrate_variance`); this stage applies it to the normalised features the chain
gives, frame by frame, so that a stream and a whole file get the same numbers. The chain
itself runs on its own output: only what leaves the model is scaled.
"""

from __future__ import annotations

from .stage import Choice, Live, Offline, Stage, Switch, on_or_off

__all__ = ["STAGE"]


def _settings(choice: Choice):
    return choice.record.variance_scaling if choice.value else None


def _offline(scaling, z, _run: Offline):
    return scaling.apply(z)


class _Live:
    delay_frames = 0

    def __init__(self, scaling, _run: Live):
        self.scaling = scaling

    def step(self, z):
        return self.scaling.apply(z) if z.shape[0] else z


STAGE = Stage(
    name="variance", does="widens the model's output to the style's pose spread (global-variance compensation)",
    acts_on="features", settings=_settings, offline=_offline, live=_Live,
    switch=Switch("variance", True, lambda v: on_or_off("variance", v),
                  (("--no-variance", False, "decode the model's poses as they come, without restoring the "
                                     "spread of the style's poses that the model lacks (where the model "
                                     "keeps one for the style)"),)))
