"""Pauses: the arms slow down between words and come to rest between phrases.

People gesture while they speak, slow down in the gaps between words and lower their hands in
the pauses between phrases; the model's own motion goes on at its own pace through both.
This module holds the two explicit mechanisms generation applies on top of the model
(docs/design "Pauses"), after decoding and before the smoothing:

**Retiming** (:func:`retime`): the model's motion is played at a rate set by the speech. In
the quiet frames between words it plays at ``RetimeConfig.slow`` of real time; when speech
resumes it plays faster (up to ``fast``) until it has caught up with the speech. The played
position never runs ahead of real time, so the rule is causal and a stream applies it as
offline generation does, and the motion lags the speech it was generated for by at most
what the last gaps held back.

**Rest** in pauses:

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
which both wrists hang below the gesture threshold and hardly move (``gesturegen prepare``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from ..audio.prosody import SpeechReference, speech_reference
from ..data.resample import slerp
from ..errors import ConfigError
from ..motion.rotations import euler_to_quaternion, joints_by_order, nearest_euler, quaternion_to_euler

# Intensity (dB) at or below which a frame is digital silence: Praat's -300 dB for all-zero
# samples, floored at 0 dB by the prosody extraction.
SILENT_DB = 0.0

__all__ = ["RestConfig", "RetimeConfig", "speech_activity", "level_ramp", "speech_level", "rest_weight",
           "leave_rest_by", "blend_to_rest", "retime", "play_positions", "Retimer"]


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


def check_settings(config, prefix: str, *, positive: tuple[str, ...] = ()) -> None:
    """Every field of a settings dataclass a number >= 0, those in ``positive`` > 0
    (ConfigError naming ``prefix.field`` otherwise)."""
    for f in dataclasses.fields(config):
        v = getattr(config, f.name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ConfigError(f"{prefix}.{f.name}", f"must be a number >= 0, got {v!r}")
    for name in positive:
        if getattr(config, name) == 0:
            raise ConfigError(f"{prefix}.{name}", "must be > 0")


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


# Up to this many frames (a live stream's push) level_ramp runs in Python floats: the same
# arithmetic, without numpy's cost per call.
_FEW_FRAMES = 64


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
class RetimeConfig:
    """Settings of the retiming (docs/design "Pauses").

    Parameters
    ----------
    slow : float
        Rate of play (of real time) in a quiet frame.
    fast : float
        The fastest rate at which the motion catches up once speech resumes.
    catch_per_s : float
        How quickly it catches up: in speech the rate is ``1 + catch_per_s × lag`` (the lag in
        seconds), at most ``fast``.
    below_db : float
        As :class:`RestConfig`: a frame this many dB under the speech level is quiet ...
    ramp_db : float
        ... and one ``ramp_db`` above that is fully speech (the rate ramps in between).
    """

    slow: float = 0.3
    fast: float = 1.6
    catch_per_s: float = 4.0
    below_db: float = 20.0
    ramp_db: float = 10.0

    def __post_init__(self):
        check_settings(self, "retime", positive=("ramp_db",))
        if not 0 < self.slow <= 1:
            raise ConfigError("retime.slow", f"must be in (0, 1], got {self.slow!r}")
        if self.fast < 1:
            raise ConfigError("retime.fast", f"must be >= 1, got {self.fast!r}")


def level_ramp(intensity_db, *, level_db, below_db: float, ramp_db: float) -> np.ndarray:
    """Each frame's loudness on [0, 1]: 0 at ``below_db`` under the speech level ``level_db``
    (one number, or one per frame as a stream knows it) and quieter, and for digital silence;
    1 from ``ramp_db`` above that; linear in dB between."""
    db = np.asarray(intensity_db, dtype=np.float64)
    if db.ndim == 1 and db.size <= _FEW_FRAMES:                # a stream's push: plain floats, same numbers
        out = []
        level = np.asarray(level_db, dtype=np.float64)
        refs = [float(level)] * db.size if level.ndim == 0 else level.tolist()
        if len(refs) != db.size:
            raise ValueError(f"level_db has {len(refs)} values for {db.size} frames")
        for d, ref in zip(db.tolist(), refs):
            d = d if math.isfinite(d) else -math.inf
            out.append(min(max((d - (ref - below_db)) / ramp_db, 0.0), 1.0) if d > SILENT_DB else 0.0)
        return np.array(out, dtype=np.float64)
    db = np.where(np.isfinite(db), db, -np.inf)
    level = np.clip((db - (np.asarray(level_db, dtype=np.float64) - below_db)) / ramp_db, 0.0, 1.0)
    return np.where(db > SILENT_DB, level, 0.0)               # digital silence is quiet


def speech_level(pitch_hz, intensity_db, *, config: RetimeConfig | None = None,
                 reference: SpeechReference | None = None) -> np.ndarray:
    """How much each frame is speech, in [0, 1]: 0 at ``below_db`` under the speech level and
    quieter, 1 from ``ramp_db`` above that (the speech level: :func:`speech_reference`)."""
    config = RetimeConfig() if config is None else config
    ref = speech_reference(pitch_hz, intensity_db) if reference is None else reference
    return level_ramp(intensity_db, level_db=ref.level_db, below_db=config.below_db, ramp_db=config.ramp_db)


class Retimer:
    """The retiming's rule, one frame at a time: where in the model's motion each output frame plays.

    ``step(level)`` takes a frame's :func:`speech_level` and returns its play position, in
    frames of the model's motion (0 for the first frame; never more than the frame's own
    index). The state is two numbers, so a stream keeps one and offline generation runs it
    over all frames (:func:`play_positions`): both give the same positions.
    """

    def __init__(self, *, fps: float, config: RetimeConfig | None = None):
        self.config = RetimeConfig() if config is None else config
        self.fps = float(fps)
        self.frame = -1
        self.position = 0.0

    def step(self, level: float) -> float:
        c = self.config
        self.frame += 1
        if self.frame == 0:
            return 0.0
        lag = (self.frame - 1) - self.position              # frames held back so far
        rate = c.slow + (1.0 - c.slow) * float(level)
        if level > 0.5:
            rate = min(c.fast, max(rate, 1.0 + c.catch_per_s * lag / self.fps))
        self.position += min(rate, 1.0 + lag)                # never ahead of real time
        return self.position


def play_positions(level, *, fps: float, config: RetimeConfig | None = None) -> np.ndarray:
    """:class:`Retimer` over every frame [shape=(n,), float64], frames of the model's motion."""
    r = Retimer(fps=fps, config=config)
    return np.array([r.step(v) for v in np.asarray(level, dtype=np.float64)])


def retime(frames: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The frames at fractional play positions, by linear interpolation between neighbours.

    Parameters
    ----------
    frames : np.ndarray [shape=(n, C)]
        The model's motion (arm channels, continuous over time).
    positions : np.ndarray [shape=(m,)]
        Play positions in [0, n - 1] (:func:`play_positions`).

    Returns
    -------
    np.ndarray [shape=(m, C)]
    """
    x = np.asarray(frames, dtype=np.float64)
    pos = np.clip(np.asarray(positions, dtype=np.float64), 0.0, x.shape[0] - 1)
    i0 = np.floor(pos).astype(np.int64)
    i1 = np.minimum(i0 + 1, x.shape[0] - 1)
    frac = (pos - i0)[:, None]
    return x[i0] + frac * (x[i1] - x[i0])
