"""The merge stage: the arm channels into the model's full skeleton, every other channel
from its neutral pose (docs/design.md, "The stages after the model")."""

from __future__ import annotations

import numpy as np

from ...motion.types import Motion
from .stage import Choice, Live, Offline, Stage

__all__ = ["STAGE"]


def _settings(choice: Choice):
    return choice.model.arm_space


def _offline(space, arms, run: Offline):
    return Motion(space.skeleton, space.merge(arms), 1.0 / run.model.fps)


class _Live:
    delay_frames = 0

    def __init__(self, space, _run: Live):
        self.space = space

    def step(self, arms):
        if not arms.shape[0]:
            return np.empty((0, self.space.neutral_pose.shape[0]))
        return self.space.merge(arms)


STAGE = Stage(name="merge", does="puts the arms into the full skeleton, the rest of it at the neutral pose",
              acts_on="arms", settings=_settings, offline=_offline, live=_Live)
