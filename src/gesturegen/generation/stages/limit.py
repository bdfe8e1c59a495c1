"""The range-limit stage: every arm feature kept within a margin of the training motion's
range, what lies beyond compressed smoothly (docs/design.md, "The stages after the model";
:mod:`gesturegen.models.ranges`).

It comes after the emphasis, which widens the strokes, and before the rest blend, which must
reach the rest pose whatever the range. Live, each frame is limited alone in Python floats,
continuing from the last frame's features, so that the cut of the pushes changes no bit.
"""

from __future__ import annotations

from ...models.ranges import limit_arms
from .stage import Choice, Live, Offline, Stage, Switch, on_or_off

__all__ = ["STAGE"]


def _settings(choice: Choice):
    return choice.model.feature_range if choice.value else None


def _offline(bounds, arms, run: Offline):
    return limit_arms(arms, run.model.arm_space.codec, bounds)[0]


class _Live:
    delay_frames = 0

    def __init__(self, bounds, run: Live):
        self.bounds, self.codec = bounds, run.model.arm_space.codec
        self.last_features = None

    def step(self, arms):
        out, self.last_features = limit_arms(arms, self.codec, self.bounds, previous=self.last_features,
                                             frame_by_frame=True)
        return out


STAGE = Stage(
    name="limit", does="keeps every arm feature within 5 % of the training range beyond it",
    acts_on="arms", settings=_settings, offline=_offline, live=_Live,
    switch=Switch("limit", True, lambda v: on_or_off("limit", v),
                  (("--no-limit", False, "let the arms go beyond the range of the training motion (where "
                                  "the model keeps it)"),)))
