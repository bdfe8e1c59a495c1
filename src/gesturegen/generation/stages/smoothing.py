"""The paper's smoothing of generated motion (Chiu & Marsella, "How to train your avatar",
section 3.5), on de-normalised arm rotations, judged by the wrists' world acceleration.

For each frame t (in time order, using the already smoothed frames t−1 and t−2):

- the wrist acceleration of the candidate frame is ``a_t = max over both wrists of
  |p_t − 2 p_{t−1} + p_{t−2}| · fps²`` (file units/s²), with p the wrist's world position
  from forward kinematics (:func:`wrist_acceleration`; the corpus's ``max_wrist_accel``
  threshold is this same measure, maximised over the training motion);
- **above the threshold** the rotation velocity is pulled towards the previous one::

      r = 0.2;  x'_t = x_t
      while a(x'_t) > threshold and r < 1:
          x'_t = (1 − r)(x_t − 2 x'_{t−1} + x'_{t−2}) + 2 x'_{t−1} − x'_{t−2}
          r += 0.1

  i.e. x'_t = e + (1 − r)(x_t − e) with e = 2 x'_{t−1} − x'_{t−2}, the constant-velocity
  extrapolation. Run literally in floating point (as the paper's code would be), r =
  0.2 + 0.1 + … never lands exactly on 1: after eight increments it is
  0.9999999999999999 < 1, so a ninth update runs with r = 1 and sets the frame to e. We
  make that explicit: r takes the values 0.2, 0.3, …, 0.9, 1.0; a frame whose candidates
  up to r = 0.9 all stay above the threshold ends at the extrapolation e (the loop's
  limit, where the rotations have zero acceleration);
- **otherwise** it is low-pass filtered:
  ``x'_t = 0.8 x_t + (x'_{t−1} + x_{t+1})/15 + (x'_{t−2} + x_{t+2})/30``
  (weights 0.8 + 2/15 + 2/30 = 1, so a constant signal is unchanged).

- **re-check** (``recheck=True``, our addition, the default): the paper sends a frame to the
  filter when its own acceleration is under the threshold, but the filter mixes in the raw
  next two frames, and when those are a spike the filtered frame can end above it (it
  happens: ``docs/model-selection.md``). Such a frame is pulled
  back towards its raw value, which is under the threshold, in steps of a tenth:
  ``x'_t = f + s (x_t − f)`` for s = 0.1, 0.2, …, 1 with f the filtered frame, the first
  s whose frame is under the threshold. And a spike that none of the paper's candidates up to
  r = 0.9 brings under the threshold slows down instead of going on at the previous
  velocity: of ``x'_t = x'_{t−1} + v (x'_{t−1} − x'_{t−2})`` for v = 1, 0.9, …, 0 it takes
  the first under the threshold (the most speed that is), else the slowest. Going on at the
  previous velocity (v = 1, the paper's limit) keeps a joint turning at a constant rate, and
  when the raw frames stay far away the next frames are spikes too: on a model whose motion
  starts fast the arms span around at constant speed for the rest of the clip.
  ``recheck=False`` is the paper's algorithm as written.

Boundaries: frames 0 and 1 have no acceleration (it needs two previous frames) and are kept
as they are (in generation they are the seed pose). In the last two frames the filter's
missing x_{t+1}, x_{t+2} are the last input frame repeated.

The loop is cheap: the raw frames' wrist positions come from one batched call before it, and
since most frames are only filtered, the filter runs ahead over up to ``RUN_FRAMES`` frames
with their wrists in one batched forward-kinematics call; the frames are taken up to the
first one the algorithm would treat otherwise (a spike, or a re-check), which goes through
the frame-by-frame body (one batched call of its candidates). The result is the frame-by-frame
algorithm's, bit for bit (a test runs both).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence

import numpy as np

from ...errors import ConfigError
from ...motion.kinematics import ancestors, forward_kinematics, joint_positions
from ...motion.rotations import euler_to_matrix
from ...motion.trajectory import backward_acceleration
from ...motion.types import Skeleton
from .stage import Choice, Live, Offline, Stage, Switch

__all__ = ["STAGE", "check_smooth", "smooth_motion", "wrist_acceleration", "wrist_position_fn", "arm_space_wrist_fn",
           "FILTER_WEIGHTS", "SPIKE_RATIOS", "RECHECK_STEPS", "SLOW_DOWN"]

# Paper, section 3.5: weights of x_t, (x'_{t-1}, x_{t+1}), (x'_{t-2}, x_{t+2}).
FILTER_WEIGHTS = (0.8, 1.0 / 15.0, 1.0 / 30.0)
# Paper, section 3.5: r = 0.2, 0.3, ... while r < 1 (see the module docstring for the last).
SPIKE_RATIOS = np.round(np.arange(2, 11) / 10.0, 12)    # 0.2 ... 1.0, nine values
# Re-check of a filtered frame above the threshold: shares of the way back to the raw frame.
RECHECK_STEPS = np.round(np.arange(1, 10) / 10.0, 12)   # 0.1 ... 0.9; 1.0 is the raw frame
SLOW_DOWN = np.round(np.arange(10, -1, -1) / 10.0, 12)  # 1.0, 0.9 ... 0: velocity kept by a spike

WristFn = Callable[[np.ndarray], np.ndarray]


def wrist_acceleration(wrist_positions: np.ndarray, *, fps: float) -> np.ndarray:
    """Wrist acceleration per frame as the smoothing measures it: the largest over the wrists
    of :func:`gesturegen.motion.trajectory.backward_acceleration`.

    Parameters
    ----------
    wrist_positions : np.ndarray [shape=(n_frames, n_wrists, 3)], file units
        World positions of the wrists (or any joints).
    fps : float
        Frame rate, frames per second.

    Returns
    -------
    np.ndarray [shape=(n_frames,), float64], file units/s²
        ``a_t = max_w |p_t − 2 p_{t−1} + p_{t−2}| · fps²``; 0 for frames 0 and 1, which
        have no two previous frames (so ``.max()`` is the largest defined value).
    """
    acc = backward_acceleration(wrist_positions, fps=fps)
    return acc if acc.ndim == 1 else acc.max(axis=-1)


_SPACE_WRIST_FNS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def arm_space_wrist_fn(space) -> WristFn:
    """:func:`wrist_position_fn` of an :class:`~gesturegen.data.armspace.ArmSpace`, made once per
    arm space (a model generating many files, or many streams, builds it once)."""
    fn = _SPACE_WRIST_FNS.get(space)
    if fn is None:
        fn = _SPACE_WRIST_FNS[space] = wrist_position_fn(space.skeleton, space.channel_index,
                                                         space.neutral_pose, space.wrist_joints)
    return fn


def wrist_position_fn(skeleton: Skeleton, channel_index: Sequence[int] | np.ndarray,
                      neutral_pose: np.ndarray, wrist_joints: Sequence[str | int]) -> WristFn:
    """A function from arm-channel values to world wrist positions, for :func:`smooth_motion`.

    Parameters
    ----------
    skeleton : Skeleton
        The full skeleton (e.g. the model's training skeleton).
    channel_index : sequence of int [shape=(C,)]
        Column of each arm channel in the skeleton's full channel vector.
    neutral_pose : np.ndarray [shape=(n_channels,)]
        Values of every channel; the non-arm ones (root, spine, ...) stay at these.
    wrist_joints : sequence of str or int
        The wrist joints, e.g. ``("RightHand", "LeftHand")``.

    Returns
    -------
    callable
        ``f(x)`` with x of shape (C,) or (n, C) (degrees) returns the wrists' world
        positions, shape (n_wrists, 3) or (n, n_wrists, 3), file units. Only the chains from
        the root to the wrists are evaluated
        (:func:`gesturegen.motion.kinematics.joint_positions`).
    """
    cols = np.asarray(channel_index, dtype=np.int64).ravel()
    neutral = np.asarray(neutral_pose, dtype=np.float64).ravel()
    if neutral.size != skeleton.n_channels:
        raise ConfigError("neutral_pose", f"has {neutral.size} values; the skeleton has "
                          f"{skeleton.n_channels} channels")
    if cols.size and (cols.min() < 0 or cols.max() >= skeleton.n_channels):
        raise ConfigError("channel_index", f"indices must lie in 0..{skeleton.n_channels - 1}")
    try:
        wrists = [skeleton.index(j) if isinstance(j, str) else int(j) for j in wrist_joints]
    except KeyError as exc:
        raise ConfigError("wrist_joints", str(exc.args[0])) from None

    chain = _ArmChain.build(skeleton, cols, neutral, wrists)
    if chain is not None:
        return chain

    def positions(x: np.ndarray) -> np.ndarray:   # general case: position channels on the arm
        x = np.asarray(x, dtype=np.float64)
        single = x.ndim == 1
        x2 = x.reshape(-1, cols.size)
        full = np.repeat(neutral[None, :], x2.shape[0], axis=0)   # (n, n_channels)
        full[:, cols] = x2
        p = joint_positions(skeleton, full, wrists)                # (n, n_wrists, 3)
        return p[0] if single else p

    return positions


class _ArmChain:
    """Forward kinematics of the wrist chains, specialised to a fixed body.

    Only the joints whose world transform can change (those with an arm channel, and their
    descendants on the way to the wrists) are evaluated per call; the rest of the chain
    (root, spine) is at the neutral pose, so its world transforms are computed once. Local
    rotations of all moving joints come from one ``euler_to_matrix`` call per Euler order.
    Same conventions as :mod:`gesturegen.motion.kinematics` (the tests compare the two).
    """

    def __init__(self, **fields):
        self.__dict__.update(fields)

    @classmethod
    def build(cls, skeleton, cols, neutral, wrists):
        parents = np.asarray(skeleton.parents, dtype=int)
        starts = skeleton.channel_offsets
        arm_cols = set(int(c) for c in cols)
        chain = ancestors(skeleton, wrists)
        moving: list[int] = []
        for j in chain:                                  # parents come before children
            own = any(c in arm_cols for c in range(starts[j], starts[j + 1]))
            if own or parents[j] in moving:
                moving.append(j)
        orders, rot_cols = [], []
        for j in moving:
            chans = skeleton.channels[j]
            if len(chans) != 3 or not all(c.endswith("rotation") for c in chans) \
                    or len({c[0] for c in chans}) != 3:
                return None                              # position channels: general path
            orders.append("".join(c[0] for c in chans))
            rot_cols.extend(range(starts[j], starts[j] + 3))
        grot0, gpos0 = forward_kinematics(skeleton, neutral[None, :])
        rot_cols = np.asarray(rot_cols, dtype=np.int64)
        col_of = {int(c): k for k, c in enumerate(rot_cols)}
        src = np.array([i for i, c in enumerate(cols) if int(c) in col_of], dtype=np.int64)
        dst = np.array([col_of[int(cols[i])] for i in src], dtype=np.int64)
        slot = {j: m for m, j in enumerate(moving)}
        return cls(
            n_cols=cols.size, base=neutral[rot_cols], src=src, dst=dst, n_moving=len(moving),
            groups=[(o, np.array([m for m, om in enumerate(orders) if om == o]))
                    for o in sorted(set(orders))],
            steps=[(slot[j], slot.get(int(parents[j]), -1), grot0[0, parents[j]],
                    gpos0[0, parents[j]], np.asarray(skeleton.offsets[j], float)) for j in moving],
            wrist_rows=[("moving", slot[w]) if w in slot else ("fixed", gpos0[0, w]) for w in wrists],
        )

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        single = x.ndim == 1
        x2 = x.reshape(-1, self.n_cols)
        n = x2.shape[0]
        vals = np.repeat(self.base[None, :], n, axis=0)          # (n, 3 * n_moving)
        vals[:, self.dst] = x2[:, self.src]
        euler = vals.reshape(n, self.n_moving, 3)
        lrot = np.empty((n, self.n_moving, 3, 3))
        for order, rows in self.groups:
            lrot[:, rows] = euler_to_matrix(euler[:, rows], order)
        grot = [None] * self.n_moving
        gpos = [None] * self.n_moving
        for m, pm, prot0, ppos0, offset in self.steps:
            prot, ppos = (prot0, ppos0) if pm < 0 else (grot[pm], gpos[pm])
            gpos[m] = ppos + prot @ offset                      # (n, 3) or (3,)
            grot[m] = prot @ lrot[:, m]                         # (n, 3, 3)
        rows = [gpos[v] if kind == "moving" else v for kind, v in self.wrist_rows]   # (n, 3), or (3,) if fixed
        out = np.stack([r if r.ndim == 2 else np.broadcast_to(r, (n, 3)) for r in rows], axis=1)  # (n, n_wrists, 3)
        return out[0] if single else out


def _check(x: np.ndarray, fps: float, threshold: float) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ConfigError("x", f"expected arm rotations of shape (n_frames, n_channels), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ConfigError("x", "arm rotations contain NaN or infinity")
    if not (np.isfinite(fps) and fps > 0):
        raise ConfigError("fps", f"must be a positive frame rate, got {fps!r}")
    if not (np.isfinite(threshold) and threshold > 0):
        raise ConfigError("threshold", f"must be a positive wrist acceleration in file units/s², "
                          f"got {threshold!r}")
    return x


# frames of filtering computed ahead at once (see smooth_motion's loop)
RUN_FRAMES = 32


def smooth_motion(x: np.ndarray, wrist_fn: WristFn, *, fps: float, threshold: float,
                  recheck: bool = True, return_spikes: bool = False, frames: int | None = None):
    """Smooth generated arm rotations as the paper's section 3.5 does.

    Parameters
    ----------
    x : np.ndarray [shape=(n_frames, C)], degrees
        De-normalised arm rotations (the channels ``wrist_fn`` expects). Not modified.
    wrist_fn : callable
        Arm values (C,) or (n, C) -> wrist world positions (n_wrists, 3) or
        (n, n_wrists, 3), file units; e.g. from :func:`wrist_position_fn`.
    fps : float
        Frame rate of ``x``, frames per second.
    threshold : float, file units/s²
        Largest acceptable wrist acceleration: the largest one in the training motion
        (``Corpus.max_wrist_accel``, measured by :func:`wrist_acceleration`).
    recheck : bool
        Pull a filtered frame that ends above the threshold back towards its raw value (see
        the module docstring); False runs the paper's algorithm exactly as written.
    return_spikes : bool
        Also return which frames took the spike (while-loop) branch.
    frames : int, optional
        Smooth only the first ``frames`` frames; the rest of ``x`` is their look-ahead (frame
        t's filter reads raw frames t + 1 and t + 2). Those frames are the same as in the whole
        result: the smoothing of a frame depends on the frames before it and two raw ones
        after (a live stream smooths what its look-ahead allows).

    Returns
    -------
    smoothed : np.ndarray [shape=(n_frames, C), float64], degrees (``frames`` rows if given)
    spikes : np.ndarray [shape=(n_frames,), bool]
        Only with ``return_spikes``.

    Raises
    ------
    ConfigError
        ``x`` not 2-D or not finite, a bad ``fps`` or ``threshold``, or ``wrist_fn``
        returning the wrong shape.
    """
    x = _check(x, fps, threshold)
    if frames is not None:
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)) or not 0 <= frames <= x.shape[0]:
            raise ConfigError("frames", f"must be a whole number in 0..{x.shape[0]}, got {frames!r}")
    n_frames = x.shape[0] if frames is None else int(frames)       # the frames smoothed
    out = x[:n_frames].copy()
    spikes = np.zeros(n_frames, dtype=bool)
    if n_frames < 3:
        return (out, spikes) if return_spikes else out

    w0, w1, w2 = FILTER_WEIGHTS
    x_ahead = np.concatenate([x, x[-1:], x[-1:]])                         # (T + 2, C)

    def filtered(t: int, stop: int) -> None:
        """out[t:stop] as the filter makes them, none of them taken as a spike."""
        for u in range(t, stop):
            out[u] = (w0 * x[u] + w1 * (out[u - 1] + x_ahead[u + 1])
                      + w2 * (out[u - 2] + x_ahead[u + 2]))

    # the raw frames' wrists and the first run's filtered ones (below) in one call
    first_stop = min(n_frames, 2 + RUN_FRAMES)
    filtered(2, first_stop)
    p_both = np.asarray(wrist_fn(np.concatenate([x[:n_frames], out[2:first_stop]])), dtype=np.float64)
    n_both = n_frames + first_stop - 2
    if p_both.ndim != 3 or p_both.shape[0] != n_both or p_both.shape[2] != 3:
        raise ConfigError("wrist_fn", f"returned shape {p_both.shape} for {n_both} frames; "
                          f"expected ({n_both}, n_wrists, 3)")
    p_raw, pf_first = p_both[:n_frames], p_both[n_frames:]                 # (T, W, 3), (k, W, 3)
    p = p_raw.copy()                                                      # positions of out
    # wrist_acceleration(...) > threshold, tested on squared second differences (no sqrt, no fps²)
    limit2 = (threshold / (fps * fps)) ** 2
    keep = (1.0 - SPIKE_RATIOS)[:, None]                                  # (9, 1)
    back = RECHECK_STEPS[:, None]                                         # (9, 1)
    slow_down = SLOW_DOWN[:, None]                                        # (11, 1)

    def one_frame(t: int) -> None:
        """Frame t by the algorithm itself, one frame at a time."""
        p_ext = 2.0 * p[t - 1] - p[t - 2]                                 # (W, 3)
        d = p_raw[t] - p_ext
        if (d * d).sum(axis=-1).max() > limit2:
            e = 2.0 * out[t - 1] - out[t - 2]
            cand = e + keep * (x[t] - e)                                  # (9, C): r = .2 … 1
            pc = wrist_fn(cand)                                           # (9, W, 3)
            dc = pc[:-1] - p_ext
            ok = np.flatnonzero((dc * dc).sum(axis=-1).max(axis=-1) <= limit2)
            if ok.size or not recheck:
                k = int(ok[0]) if ok.size else len(SPIKE_RATIOS) - 1
                out[t], p[t] = cand[k], pc[k]
            else:                                                         # slow down instead
                slow = out[t - 1] + slow_down * (out[t - 1] - out[t - 2])  # (11, C): v = 1 … 0
                ps = wrist_fn(slow)
                a2 = ((ps - p_ext) ** 2).sum(axis=-1).max(axis=-1)
                under = np.flatnonzero(a2 <= limit2)
                k = int(under[0]) if under.size else int(np.argmin(a2))
                out[t], p[t] = slow[k], ps[k]
            spikes[t] = True
        else:
            filtered(t, t + 1)
            p[t] = wrist_fn(out[t])
            d = p[t] - p_ext
            if recheck and (d * d).sum(axis=-1).max() > limit2:
                cand = out[t] + back * (x[t] - out[t])                    # (9, C): s = .1 … .9
                pc = wrist_fn(cand)
                dc = pc - p_ext
                ok = np.flatnonzero((dc * dc).sum(axis=-1).max(axis=-1) <= limit2)
                # s = 1 is the raw frame, under the threshold: that is why it was filtered
                out[t], p[t] = (cand[ok[0]], pc[ok[0]]) if ok.size else (x[t], p_raw[t])

    # Runs of filtered frames, batched: the filter is computed for up to RUN_FRAMES frames ahead
    # as if none of them were a spike, their wrists in one forward-kinematics call, and the
    # frames are taken up to the first that the algorithm would not simply filter (a spike, or
    # one the re-check pulls back); that frame goes through one_frame, and the next run starts
    # after it. Every taken frame is computed by the same expressions as one_frame's (`filtered`
    # and the same threshold tests), so the result is the same, bit for bit; only the forward
    # kinematics is batched (the first run's with the raw frames' wrists, in one call).
    t = 2
    while t < n_frames:
        stop = min(n_frames, t + RUN_FRAMES)
        if t == 2:                                                        # computed above
            pf = pf_first
        else:
            filtered(t, stop)
            pf = np.asarray(wrist_fn(out[t:stop]), dtype=np.float64)      # (k, W, 3)
        # every frame of the run checked at once, as if the ones before it were all taken (they
        # are, up to the first that fails: a spike, or one the re-check pulls back)
        ps = np.concatenate([p[t - 2:t], pf])                             # (k + 2, W, 3)
        p_ext = 2.0 * ps[1:-1] - ps[:-2]
        d = p_raw[t:stop] - p_ext
        fails = (d * d).sum(axis=-1).max(axis=-1) > limit2
        if recheck:
            df = pf - p_ext
            fails |= (df * df).sum(axis=-1).max(axis=-1) > limit2
        taken = int(np.argmax(fails)) if fails.any() else stop - t
        p[t:t + taken] = pf[:taken]
        t += taken
        if t < stop:                                                      # the frame that stopped the run
            one_frame(t)
            t += 1
    return (out, spikes) if return_spikes else out


def check_smooth(smooth) -> bool | str:
    """The ``smooth`` option of generation: True, False or "paper" (ConfigError otherwise)."""
    if isinstance(smooth, (bool, np.bool_)):
        return bool(smooth)
    if isinstance(smooth, str) and smooth == "paper":
        return smooth
    raise ConfigError("smooth", f"expected True, False or 'paper', got {smooth!r}")


def _settings(choice: Choice):
    return choice.value or None            # True (with the re-check), "paper", or None: off


def _offline(mode, arms, run: Offline):
    space = run.model.arm_space
    if arms.shape[0] < 3:
        return arms
    return smooth_motion(arms, arm_space_wrist_fn(space), fps=run.model.fps, threshold=space.max_wrist_accel,
                         recheck=mode != "paper")


class _Live:
    """The smoothing as frames arrive: a frame is smoothed once the two after it have come
    (its filter reads them), and the last two smoothed frames are kept for the next ones."""

    delay_frames = 2

    def __init__(self, mode, run: Live):
        self.mode, self.speech, self.fps = mode, run.speech, float(run.model.fps)
        space = run.model.arm_space
        self.wrist_fn, self.threshold = arm_space_wrist_fn(space), space.max_wrist_accel
        self.raw = None                  # frames not yet smoothed
        self.done = None                 # the last (up to) two smoothed frames

    def step(self, arms):
        if self.raw is None:
            if not arms.shape[0]:
                return arms
            self.raw, self.done = arms[:0], arms[:0]
        if arms.shape[0]:
            self.raw = np.concatenate([self.raw, arms])
        out = []
        # the first two frames of a motion are kept as they are (the smoothing starts at frame 2)
        while self.done.shape[0] < 2 and self.raw.shape[0]:
            out.append(self.raw[0])
            self.done = np.concatenate([self.done, self.raw[:1]])
            self.raw = self.raw[1:]
        n_final = self.raw.shape[0] if self.speech.final else self.raw.shape[0] - 2
        if n_final > 0 and self.done.shape[0] == 2:
            window = np.concatenate([self.done, self.raw])
            sm = smooth_motion(window, self.wrist_fn, fps=self.fps, threshold=self.threshold,
                               recheck=self.mode != "paper", frames=2 + n_final)
            new = sm[2:]
            out.extend(new)
            self.done = np.concatenate([self.done, new])[-2:]
            self.raw = self.raw[n_final:]
        return np.asarray(out).reshape(-1, self.raw.shape[1])


STAGE = Stage(
    name="smooth", does="the paper's wrist-acceleration smoothing (section 3.5), with our re-check",
    acts_on="arms", settings=_settings, offline=_offline, live=_Live,
    switch=Switch("smooth", True, check_smooth,
                  (("--no-smooth", False, "skip the paper's wrist-acceleration smoothing"),
                   ("--paper-smoothing", "paper", "the paper's smoothing exactly as written, without our re-check "
                                                  "of the frames its low-pass filter pushes above the threshold"))))
