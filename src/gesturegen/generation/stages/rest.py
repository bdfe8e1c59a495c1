"""The rest stage: the arms come to rest in the pauses between phrases (docs/design.md,
"The stages after the model", "Pauses").

People lower their hands in the pauses between phrases; the model's own motion goes on
through them.

1. **Speech activity** per frame (:func:`speech_activity`): a frame is speech when its
   intensity is within ``RestConfig.below_db`` of the recording's speech level (the median
   intensity of its voiced frames, :func:`gesturegen.audio.prosody.speech_reference`), so a
   pause reads as a pause whatever the microphone, gain or noise floor. Silences shorter than
   ``min_gap_s`` belong to the speech around them (the gaps between words), sounds shorter
   than ``min_sound_s`` do not count as speech (clicks, breaths).
2. **The rest weight** per frame (:func:`rest_weight`), in [0, 1]: in a pause the arms keep
   moving for ``delay_s``, then come to rest over ``rise_s`` (a smoothstep), and leave it over
   the ``lead_s`` before speech resumes, so the hands are up when the words come (gestures
   lead speech). A pause too short for the ramps only dips. Generation starts at rest and
   blends in over ``blend_in_s``.
3. **The blend** (:func:`blend_to_rest`): each arm joint's rotation is interpolated towards
   the rest pose's by that weight (quaternion slerp, so the path is the shortest rotation).

The rest pose is learned from the training motion: the median arm pose of the frames in
which both wrists hang below the gesture threshold and hardly move (``gesturegen prepare``);
a style whose person holds the hands elsewhere in long pauses has a pause pose of its own
(:func:`gesturegen.training.calibration.calibrate_pause_pose`). Live, a frame's rest weight
sees the speech up to the label window's edge ahead of it, so the arms leave rest later than
offline when speech resumes, no faster than the offline ramp (:func:`leave_rest_by`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ...audio.prosody import SpeechReference, speech_reference
from ...data.resample import slerp
from ...errors import ConfigError
from ...motion.rotations import euler_to_quaternion, joints_by_order, nearest_euler, quaternion_to_euler
from .speech import SILENT_DB, check_settings
from .stage import Choice, Live, Offline, Stage, Switch

__all__ = ["STAGE", "RestConfig", "RestSettings", "speech_activity", "rest_weight", "leave_rest_by",
           "blend_to_rest"]


@dataclass(frozen=True)
class RestConfig:
    """Settings of the rest mechanism (docs/design "Pauses"); times in seconds.

    Parameters
    ----------
    below_db : float
        A frame is speech when its intensity is within this many dB of the speech level.
    min_gap_s : float
        Silences shorter than this are part of the speech (the gaps between words).
    min_sound_s : float
        Sounds shorter than this are not speech.
    delay_s : float
        How long the arms go on moving into a pause before they start to come to rest.
    rise_s : float
        How long coming to rest takes.
    lead_s : float
        How long before speech resumes the arms start to leave rest.
    blend_in_s : float
        At the start of generation the arms are at rest and blend into the model's motion
        over this long (unless the speech starts with a pause).
    """

    below_db: float = 20.0
    min_gap_s: float = 0.15
    min_sound_s: float = 0.1
    delay_s: float = 0.9
    rise_s: float = 0.4
    lead_s: float = 0.4
    blend_in_s: float = 0.5

    def __post_init__(self):
        check_settings(self, "rest", positive=("below_db", "rise_s", "lead_s", "blend_in_s"))


def _runs(values: list, of: bool) -> list[tuple[int, int]]:
    """(start, stop) of every run of ``of`` in a list of bools (a Python loop: a stream's windows
    are short, where numpy's cost per call outweighs the work, and a whole file's are fast enough)."""
    runs, start = [], None
    for i, v in enumerate(values):
        if v == of and start is None:
            start = i
        elif v != of and start is not None:
            runs.append((start, i))
            start = None
    if start is not None:
        runs.append((start, len(values)))
    return runs


def speech_activity(pitch_hz, intensity_db, *, fps: float, config: RestConfig | None = None,
                    reference: SpeechReference | None = None) -> np.ndarray:
    """Which frames are speech.

    Parameters
    ----------
    pitch_hz : np.ndarray [shape=(n,)], Hz, 0 where unvoiced
    intensity_db : np.ndarray [shape=(n,)], dB
    fps : float
    config : RestConfig, optional
    reference : SpeechReference, optional
        The speech level to measure against; default the recording's own.

    Returns
    -------
    np.ndarray [shape=(n,), bool]
    """
    config = RestConfig() if config is None else config
    db = np.asarray(intensity_db, dtype=np.float64)
    ref = speech_reference(pitch_hz, db) if reference is None else reference
    # digital silence (Praat's -300 dB, floored at SILENT_DB) is never speech, whatever the
    # level: a file of silence alone has no voiced frames, and its prior level is its own floor
    active = (np.where(np.isfinite(db), db, -np.inf) > max(ref.level_db - config.below_db, SILENT_DB)).tolist()
    n = len(active)
    for a, b in _runs(active, False):                 # the gaps between words are speech
        if a > 0 and b < n and (b - a) < config.min_gap_s * fps:
            active[a:b] = [True] * (b - a)
    for a, b in _runs(active, True):                  # clicks and breaths are not
        if (b - a) < config.min_sound_s * fps:
            active[a:b] = [False] * (b - a)
    return np.array(active, dtype=bool)




def _smoothstep(x):
    # one value (a stream's frame) is clipped without numpy
    x = min(max(x, 0.0), 1.0) if isinstance(x, float) else np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def rest_weight(active, *, fps: float, config: RestConfig | None = None,
                start_at_rest: bool = True, at: int | None = None):
    """How far towards rest each frame's arms are, in [0, 1].

    A pause running into the last frame stays at rest: the recording ends there, or, for a
    stream that has heard up to here, the pause goes on as far as is known. So a stream that
    recomputes the weights as the audio arrives gives every frame the offline weight, except
    in the ``lead_s`` before speech resumes that it had not heard yet when the frame left.

    Parameters
    ----------
    active : np.ndarray [shape=(n,), bool]
        :func:`speech_activity`.
    fps : float
    config : RestConfig, optional
    start_at_rest : bool
        The first frames blend in from rest over ``blend_in_s`` (generation starts at rest),
        and a pause at the start is at rest from its first frame; False (generation from a
        given initial pose): a pause at the start comes to rest as any other.
    at : int, optional
        Only this frame's weight (a float), the same number as the whole array's element ``at``
        (a stream needs one frame's at a time).

    Returns
    -------
    np.ndarray [shape=(n,), float64], or float with ``at``
    """
    config = RestConfig() if config is None else config
    active = np.asarray(active, dtype=bool)
    n = active.size
    if at is not None:
        k = int(at)
        if not 0 <= k < n:
            raise IndexError(f"frame {k} is outside the {n} frames")
        tk = k / float(fps)                            # Python floats: the same numbers, no numpy calls
        w = 0.0
        flags = active.tolist()
        if not flags[k]:                               # in a pause: the run around frame k
            a = next((i + 1 for i in range(k - 1, -1, -1) if flags[i]), 0)
            b = next((i for i in range(k, n) if flags[i]), n)
            w = _pause_weight(tk, a, b, n, fps=fps, config=config, start_at_rest=start_at_rest)
        if start_at_rest:
            w = max(w, _smoothstep(1.0 - tk / config.blend_in_s))
        return float(w)
    w = np.zeros(n)
    t = np.arange(n) / float(fps)
    for a, b in _runs(active.tolist(), False):
        w[a:b] = _pause_weight(t[a:b], a, b, n, fps=fps, config=config, start_at_rest=start_at_rest)
    if start_at_rest:
        first = _smoothstep(1.0 - t / config.blend_in_s)
        w = np.maximum(w, first)
    return w


def _pause_weight(t, a: int, b: int, n: int, *, fps: float, config: RestConfig, start_at_rest: bool):
    """Rest weights at times ``t`` (s) inside the pause of frames [a, b) of n."""
    one = isinstance(t, float)
    if a == 0 and start_at_rest:
        up = 1.0 if one else np.ones_like(t)           # silent from the start: at rest already
    else:
        up = _smoothstep((t - a / fps - config.delay_s) / config.rise_s)
    if b == n:
        down = 1.0 if one else np.ones_like(t)         # runs to the end (or to all that is heard)
    else:
        down = _smoothstep((b / fps - t) / config.lead_s)
    return min(up, down) if one else np.minimum(up, down)


def leave_rest_by(weight: float, previous: float, *, fps: float, config: RestConfig | None = None) -> float:
    """A live frame's rest weight, leaving rest no faster than the offline ramp does.

    Offline, the arms leave rest over ``lead_s`` before speech resumes. A stream hears the
    speech only up to its label window ahead, so its weight would fall at once from 1 to
    where that ramp already is when the words come into view: a jump of the arms. Limiting the
    fall to the ramp's steepest slope (a smoothstep over ``lead_s``: 1.5 / ``lead_s`` per
    second) makes the arms leave later but smoothly; a weight that falls no faster than that,
    as every offline one does, is unchanged.
    """
    config = RestConfig() if config is None else config
    step = 1.5 / (config.lead_s * float(fps))
    return max(float(weight), float(previous) - step)


def blend_to_rest(arms_deg: np.ndarray, rest_deg: np.ndarray, weight: np.ndarray, *,
                  joints: list[tuple[np.ndarray, str]]) -> np.ndarray:
    """Arm channels blended towards the rest pose, joint by joint.

    Parameters
    ----------
    arms_deg : np.ndarray [shape=(n, C)], degrees
        The arm channels, continuous over time.
    rest_deg : np.ndarray [shape=(C,)], degrees
        The rest pose's arm channels.
    weight : np.ndarray [shape=(n,)]
        :func:`rest_weight`: 0 keeps the frame, 1 is the rest pose.
    joints : list of (indices, order)
        Per arm joint, the positions of its three rotation channels in the C columns and their
        Euler order (e.g. "ZYX"); channels in no joint are interpolated linearly.

    Returns
    -------
    np.ndarray [shape=(n, C)], degrees, continuous: each frame's Euler triple is the one
    nearest the input frame's, so unblended frames come back unchanged.
    """
    x = np.asarray(arms_deg, dtype=np.float64)
    rest = np.asarray(rest_deg, dtype=np.float64)
    w = np.clip(np.asarray(weight, dtype=np.float64), 0.0, 1.0)
    if x.ndim != 2 or rest.shape != (x.shape[1],) or w.shape != (x.shape[0],):
        raise ValueError(f"shapes do not fit: arms {x.shape}, rest {rest.shape}, weight {w.shape}")
    out = x.copy()
    moved = w > 0
    if not moved.any():
        return out
    covered = np.zeros(x.shape[1], dtype=bool)
    rows = np.flatnonzero(moved)[:, None, None]
    key = tuple((tuple(int(i) for i in idx), order) for idx, order in joints)
    for order, cols, qr in _rest_quaternions(rest.tobytes(), key):           # cols: (k, 3), qr: (k, 4)
        covered[cols.ravel()] = True
        xm = x[moved][:, cols]                                                 # (m, k, 3)
        q = euler_to_quaternion(xm, order)                                     # (m, k, 4)
        e = quaternion_to_euler(slerp(q, qr, w[moved][:, None]), order)      # qr broadcast over frames
        out[rows, cols[None]] = nearest_euler(e, xm)
    lin = ~covered
    if lin.any():
        out[:, lin] = x[:, lin] + w[:, None] * (rest[lin] - x[:, lin])
    return out


@functools.lru_cache(maxsize=32)
def _rest_quaternions(rest: bytes, joints: tuple) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """Per Euler order of ``joints`` ((channel positions, order) per joint): its columns and the
    rest pose's quaternions there; made once per rest pose (a stream blends a push at a time)."""
    r = np.frombuffer(rest, dtype=np.float64)
    groups = joints_by_order([(np.asarray(idx), order) for idx, order in joints])
    out = [(order, cols, euler_to_quaternion(r[cols], order)) for order, cols, _ in groups]
    for _, cols, qr in out:                         # shared by every later call: read-only
        cols.flags.writeable = qr.flags.writeable = False
    return out



@dataclass(frozen=True)
class RestSettings:
    """The rest stage of one utterance: its rules, the style's pose (arm channels, degrees)
    and whether the output starts at rest (not when an initial pose is given)."""

    config: RestConfig
    pose: np.ndarray
    start_at_rest: bool


def _check_rest(value):
    if not (value is None or isinstance(value, (bool, np.bool_))):
        raise ConfigError("rest", f"expected True or False, got {value!r}")
    return None if value is None else bool(value)


def _settings(choice: Choice):
    has = choice.model.arm_space.has_rest
    if choice.value and not has:
        raise ConfigError("rest", "the model has no rest pose (its corpus was prepared before rest poses were "
                                  "measured); prepare and train again, or generate without rest")
    if not (has if choice.value is None else choice.value):
        return None
    return RestSettings(RestConfig(), choice.record.rest_pose, choice.start_at_rest)


def _offline(s: RestSettings, arms, run: Offline):
    sp, fps, space = run.speech, run.model.fps, run.model.arm_space
    active = speech_activity(sp.pitch_hz, sp.intensity_db, fps=fps, config=s.config, reference=sp.reference)
    w = rest_weight(active, fps=fps, config=s.config, start_at_rest=s.start_at_rest)
    return blend_to_rest(arms, s.pose, w, joints=space.joint_rotations)


# the rest weight of a frame is computed on this much speech before it (longer pauses are at
# rest whatever came before them: the stream's delay + rise_s is well under it)
_LIVE_WINDOW_S = 3.0


class _Live:
    """The rest weight frame by frame, on the speech heard up to the label window ahead of
    each frame (all of it at the end), never leaving rest faster than the offline ramp."""

    delay_frames = 0

    def __init__(self, s: RestSettings, run: Live):
        self.s, self.speech, self.fps = s, run.speech, float(run.model.fps)
        self.joints = run.model.arm_space.joint_rotations
        self.weight = 1.0 if s.start_at_rest else 0.0      # the last frame's
        self.window = int(round(_LIVE_WINDOW_S * self.fps))

    def step(self, arms):
        sp, cfg, n = self.speech, self.s.config, arms.shape[0]
        weights = np.zeros(n)
        for j in range(n):
            t = sp.t0 + j
            end = len(sp.intensity_db) if sp.final else min(t + sp.ahead + 1, len(sp.intensity_db))
            start = max(0, end - self.window)
            active = speech_activity(sp.pitch_hz[start:end], sp.intensity_db[start:end], fps=self.fps,
                                     config=cfg, reference=SpeechReference(0.0, sp.level_db[t]))
            w = rest_weight(active, fps=self.fps, config=cfg, start_at_rest=start == 0 and self.s.start_at_rest,
                            at=t - start)
            weights[j] = self.weight = leave_rest_by(w, self.weight, fps=self.fps, config=cfg)
        return blend_to_rest(arms, self.s.pose, weights, joints=self.joints)


STAGE = Stage(
    name="rest", does="brings the arms to the style's rest pose in the pauses between phrases",
    acts_on="arms", settings=_settings, offline=_offline, live=_Live,
    switch=Switch("rest", None, _check_rest,
                  (("--no-rest", False, "keep the arms moving through pauses instead of bringing them "
                                "to rest"),)))
