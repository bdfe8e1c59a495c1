"""The frame-rate stage: the finished motion at the output frame rate (docs/design.md, "The
stages after the model").

A model trained at 15 fps from 30 fps capture writes 30 fps by default (its
``output_fps``): every channel is interpolated by a natural cubic spline through the
model's frames, a joint's three rotation channels as one rotation (its quaternion splined,
:func:`at_frame_rate`). A stream gives the model's own frames; only whole files are resampled.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

from ...data.channels import rotation_channel_index, unwrap_degrees
from ...data.resample import euler_joints
from ...errors import ConfigError
from ...motion.rotations import euler_to_quaternion, nearest_euler, quaternion_to_euler
from ...motion.types import Motion
from .stage import Choice, Offline, Stage, Switch

__all__ = ["STAGE", "check_fps", "at_frame_rate"]


def check_fps(model, fps) -> float:
    """The output frame rate: ``fps``, or the model's :attr:`~gesturegen.models.GestureModel.output_fps`."""
    if fps is None:
        return model.output_fps
    try:
        out = float(fps)
    except (TypeError, ValueError):
        raise ConfigError("fps", f"expected a frame rate in frames per second, got {fps!r}") from None
    if not (math.isfinite(out) and 1.0 <= out <= 1000.0):
        raise ConfigError("fps", f"expected a frame rate between 1 and 1000 frames per second, got {fps!r}")
    return out


def at_frame_rate(motion: Motion, fps: float) -> Motion:
    """``motion`` at another frame rate, ``round(duration x fps)`` frames at ``t = k / fps``.

    Every channel (rotations unwrapped to continuous degrees) is interpolated by a natural
    cubic spline through the frames, so the wrists' acceleration stays continuous at the
    original frames (linear interpolation or slerp would put a kink there and double the
    measured acceleration); frames after the last one hold it. For generated motion, whose
    frames are close together, this is the curve the frames sample.

    A joint with three rotation channels is splined as a rotation: its unit quaternions, kept
    in one hemisphere from frame to frame, are splined component by component and normalised,
    and written back as the Euler triple nearest the channels' own spline (so the channels
    stay as continuous as their frames). Near gimbal lock a joint's first and third angle can
    trade a hundred degrees between two frames whose rotations are close; splined channel by
    channel, the frames between would turn the joint the long way round, and the wrist would
    flick in one output frame. At the model's frames the rotation is the frame's own.
    """
    if abs(fps - motion.fps) <= 1e-6 * fps:
        return motion
    n = max(1, int(round(motion.n_frames * fps / motion.fps)))
    values = np.asarray(motion.values, dtype=np.float64)
    if values.shape[0] < 2:
        return motion.with_values(np.repeat(values[:1], n, axis=0), frame_time=1.0 / fps)
    # only the channels that move are interpolated (generated motion moves the arms alone);
    # the spline of a constant is that constant
    moving = np.flatnonzero((values != values[:1]).any(axis=0))
    out = np.repeat(values[:1], n, axis=0)
    if moving.size:
        rot = np.isin(moving, rotation_channel_index(motion.skeleton))
        cont = unwrap_degrees(values[:, moving], columns=np.flatnonzero(rot))
        t_src = np.arange(values.shape[0]) / motion.fps
        t = np.minimum(np.arange(n) / fps, t_src[-1])
        out[:, moving] = CubicSpline(t_src, cont, axis=0, bc_type="natural")(t)
        moves = np.zeros(values.shape[1], dtype=bool)
        moves[moving] = True
        for order, joints in euler_joints(motion.skeleton).items():
            cols = np.asarray([j for j in joints if moves[j].any()], dtype=np.int64).reshape(-1, 3)
            if not cols.size:
                continue
            q = euler_to_quaternion(values[:, cols], order)                        # (F, k, 4)
            # q and -q are one rotation: flip each frame's to the hemisphere of the one before
            turn = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0.0, -1.0, 1.0)
            q[1:] *= np.cumprod(turn, axis=0)[..., None]
            qi = CubicSpline(t_src, q, axis=0, bc_type="natural")(t)
            qi /= np.linalg.norm(qi, axis=-1, keepdims=True)
            out[:, cols] = nearest_euler(quaternion_to_euler(qi, order), out[:, cols])
    return motion.with_values(out, frame_time=1.0 / fps)


def _settings(choice: Choice):
    return check_fps(choice.model, choice.value)      # None: the model's output frame rate


def _offline(fps, motion: Motion, _run: Offline) -> Motion:
    return at_frame_rate(motion, fps)


STAGE = Stage(name="frame_rate", does="resamples the motion to the output frame rate (a cubic spline per channel, "
                                             "a joint's three rotations as one)",
              acts_on="motion", settings=_settings, offline=_offline, live=None,
              switch=Switch("fps", None, lambda v: v, ()), option_text="`--fps F`")
