"""The decode stage: the model's normalised features to arm channels in degrees
(docs/design.md, "The stages after the model"; :mod:`gesturegen.data.representation`).

Offline the first frame is decoded nearest the neutral pose and each later one nearest the
frame before; live, each push continues from the last frame of the one before, which gives
the same angles.
"""

from __future__ import annotations

from .stage import Choice, Live, Offline, Stage

__all__ = ["STAGE"]


def _settings(_choice: Choice):
    return True                                # always on; the arm space is the model's


def _offline(_on, z, run: Offline):
    space = run.model.arm_space
    return space.decode(space.denormalise(z))


class _Live:
    delay_frames = 0

    def __init__(self, _on, run: Live):
        self.space = space = run.model.arm_space
        self.last = space.neutral_arms.astype(float)       # as offline: the first frame nearest neutral

    def step(self, z):
        if not z.shape[0]:
            return z.reshape(0, len(self.space.channel_index))
        arms = self.space.decode(self.space.denormalise(z), reference_deg=self.last)
        self.last = arms[-1]
        return arms


STAGE = Stage(name="decode", does="turns the model's normalised features into arm rotations (degrees)",
              acts_on="features", settings=_settings, offline=_offline, live=_Live)
