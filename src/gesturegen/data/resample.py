"""Motion resampling to the model frame rate (docs/design "Frame rate": frame k at t = k / fps).

Integer ratios (60 -> 30 fps) keep every r-th frame. Other ratios (50 -> 30 fps) interpolate
at the new frame times: position channels linearly, each joint's rotation by spherical
linear interpolation of its quaternion (Shoemake, "Animating rotation with quaternion
curves", SIGGRAPH 1985), converted back to Euler angles in that joint's own channel order.
Of the two Euler triples that give a rotation, the one nearest the linear interpolation of
the source angles is kept, shifted by whole turns to that neighbourhood, so a resampled
channel is as continuous as its source (no 360 or gimbal-alternative jumps).
"""

from __future__ import annotations

import math

import numpy as np

from ..motion.rotations import euler_to_quaternion, nearest_euler, quaternion_to_euler
from ..motion.types import Motion, Skeleton
from .channels import rotation_channel_index, unwrap_degrees

# BVH files store the frame time with 5–7 decimals (0.0333333, 0.016667): ratios within this
# relative tolerance of an integer are treated as that integer.
INTEGER_RATIO_RTOL = 1e-3
# Below this angle (radians) between two quaternions slerp is replaced by lerp (sin x ~ x).
_SLERP_LINEAR_RAD = 1e-6


def resampled_length(n_frames: int, *, src_fps: float, fps: float) -> int:
    """Frames at ``fps`` that fall within a ``src_fps`` clip of ``n_frames`` frames.

    With an integer ratio r this is ``ceil(n_frames / r)``; otherwise the number of
    ``k / fps <= (n_frames - 1) / src_fps``.
    """
    r = decimation_factor(src_fps=src_fps, fps=fps)
    if r is not None:
        return -(-n_frames // r)
    if n_frames == 0:
        return 0
    return int(math.floor((n_frames - 1) * fps / src_fps + 1e-9)) + 1


def decimation_factor(*, src_fps: float, fps: float) -> int | None:
    """The integer ratio ``src_fps / fps`` if it is one (within INTEGER_RATIO_RTOL), else None."""
    ratio = src_fps / fps
    r = int(round(ratio))
    if r >= 1 and abs(ratio - r) <= INTEGER_RATIO_RTOL * r:
        return r
    return None


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions along the shorter arc.

    Parameters
    ----------
    q0, q1 : np.ndarray [shape=(..., 4)], (w, x, y, z), unit norm
    t : np.ndarray [shape=(...)] or float, in [0, 1]

    Returns
    -------
    np.ndarray [shape=(..., 4)], unit quaternions; ``t = 0`` gives ``q0``, ``t = 1`` gives ±``q1``.
    """
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0.0, -q1, q1)                     # q and -q are one rotation
    dot = np.abs(dot).clip(max=1.0)
    theta = np.arccos(dot)
    small = theta < _SLERP_LINEAR_RAD
    sin_theta = np.where(small, 1.0, np.sin(theta))
    w0 = np.where(small, 1.0 - t, np.sin((1.0 - t) * theta) / sin_theta)
    w1 = np.where(small, t, np.sin(t * theta) / sin_theta)
    q = w0 * q0 + w1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def euler_joints(skeleton: Skeleton) -> dict[str, list[list[int]]]:
    """Joints with three distinct rotation channels, grouped by order -> their columns (also
    what the generation's frame-rate stage splines as rotations)."""
    groups: dict[str, list[list[int]]] = {}
    offsets = skeleton.channel_offsets
    for j, chans in enumerate(skeleton.channels):
        rot = [(offsets[j] + c, ch[0]) for c, ch in enumerate(chans) if ch.endswith("rotation")]
        order = "".join(axis for _, axis in rot)
        if len(rot) == 3 and len(set(order)) == 3:
            groups.setdefault(order, []).append([col for col, _ in rot])
    return groups


def resample_motion(motion: Motion, *, fps: float) -> Motion:
    """The motion at another frame rate, frame k at ``t = k / fps``.

    Parameters
    ----------
    motion : Motion
    fps : float
        Target frame rate (the model's, default 30).

    Returns
    -------
    Motion
        A new motion with ``frame_time = 1 / fps`` and :func:`resampled_length` frames;
        decimated for an integer ratio, otherwise interpolated (positions linearly,
        3-axis joint rotations by quaternion slerp, any other rotation channel linearly
        in unwrapped degrees). The input is not modified.
    """
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps must be a positive number, got {fps}")
    src_fps = motion.fps
    values = np.asarray(motion.values, dtype=np.float64)
    r = decimation_factor(src_fps=src_fps, fps=fps)
    if r is not None:
        return motion.with_values(values[::r].copy(), frame_time=1.0 / fps)
    n_src = values.shape[0]
    n = resampled_length(n_src, src_fps=src_fps, fps=fps)
    if n_src < 2:
        return motion.with_values(values[:n].copy(), frame_time=1.0 / fps)
    u = np.arange(n) * (src_fps / fps)                    # (n,) position in source frames
    i0 = np.minimum(np.floor(u + 1e-9).astype(np.int64), n_src - 2)
    a = np.clip(u - i0, 0.0, 1.0)                         # (n,)
    # Linear interpolation of every channel; rotations in unwrapped degrees so that a
    # 179 -> -179 step interpolates through 180, not through 0.
    skeleton = motion.skeleton
    unwrapped = unwrap_degrees(values, columns=rotation_channel_index(skeleton))
    out = (1.0 - a)[:, None] * unwrapped[i0] + a[:, None] * unwrapped[i0 + 1]   # (n, C)
    for order, joints in euler_joints(skeleton).items():
        cols = np.asarray(joints)                         # (J_o, 3)
        q = euler_to_quaternion(values[:, cols], order)   # (n_src, J_o, 4)
        qi = slerp(q[i0], q[i0 + 1], np.broadcast_to(a[:, None], (n, cols.shape[0])))
        out[:, cols] = nearest_euler(quaternion_to_euler(qi, order), out[:, cols])
    return motion.with_values(out, frame_time=1.0 / fps)
