"""The merge stage: the arm channels into the model's full skeleton, every other channel
from its neutral pose (docs/design.md, "The stages after the model")."""

from __future__ import annotations

import numpy as np

from ...motion.types import Motion
from .stage import Choice, Live, Offline, Stage

__all__ = ["STAGE"]


def _settings(_choice: Choice):
    return True                                # always on; the skeleton is the model's


def _offline(_on, arms, run: Offline):
    space = run.model.arm_space
    return Motion(space.skeleton, space.merge(arms), 1.0 / run.model.fps)


class _Live:
    delay_frames = 0

    def __init__(self, _on, run: Live):
        self.space = run.model.arm_space

    def step(self, arms):
        if not arms.shape[0]:
            return np.empty((0, self.space.neutral_pose.shape[0]))
        return self.space.merge(arms)


STAGE = Stage(name="merge", does="puts the arms into the full skeleton, the rest of it at the neutral pose",
              acts_on="arms", settings=_settings, offline=_offline, live=_Live)
