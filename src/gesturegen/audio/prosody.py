"""Prosody on the motion frame grid: Praat pitch and intensity, and the paper's normalisation.

Chiu & Marsella (section 4) extract pitch and intensity with Praat (Boersma 2001) and feed
the generator log-normalised values. Here Praat runs through praat-parselmouth's object API
(``Sound.to_pitch``, ``Sound.to_intensity``) with a 10 ms time step, and both tracks are then
sampled at the motion frame times t_k = k / fps from Praat's own time axis (``xs()``):
Praat's first frame sits half an analysis window after t = 0, not at t = 0.

Sampling rule (the same as Praat's "Get value at time" with linear interpolation,
``Sampled_getValueAtX``): take the Praat frame nearest to t_k; if it is unvoiced (pitch)
the value is 0; otherwise interpolate linearly towards the other neighbour when that one is
voiced/defined, and keep the nearest value when it is not. So pitch is never interpolated
across an unvoiced frame. Outside Praat's time range (more than half a frame beyond its
first or last frame) pitch is 0 (unvoiced) and intensity is the edge frame's value.
"""

from __future__ import annotations

import bisect
import collections
import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import parselmouth

from ..errors import AudioError, ConfigError
from .load import as_mono, load_audio

__all__ = ["ProsodyConfig", "Prosody", "extract_prosody", "praat_tracks", "normalise_pitch",
           "normalise_intensity", "relative_pitch", "relative_intensity", "SpeechReference",
           "speech_reference", "RunningReference", "normalise_prosody", "NORMALISATIONS",
           "min_duration_s", "sample_track"]

# Praat's autocorrelation pitch analysis uses a window of 3 periods of the pitch floor
# (Praat manual, "Sound: To Pitch (ac)...": "periods per window" = 3.0).
_PITCH_PERIODS_PER_WINDOW = 3.0
# Praat's intensity analysis uses a Kaiser window of 6.4 periods of the minimum pitch
# (effective duration 3.2 periods; Praat manual, "Sound: To Intensity...").
_INTENSITY_PERIODS_PER_WINDOW = 6.4
# Praat's pitch silence threshold: frames whose peak is below this share of the sound's peak
# count as silent ("Sound: To Pitch (ac)...", default 0.03; what to_pitch uses).
_PRAAT_SILENCE_THRESHOLD = 0.03
# Intensity below 0 dB re 20 µPa (the threshold of hearing) is reported as 0 dB. Praat
# writes -300 dB for digital silence; the normalised intensity is 0 there either way.
_INTENSITY_FLOOR_DB = 0.0
# How pitch' and intensity' are made from Hz and dB (ProsodyConfig.normalisation).
NORMALISATIONS = ("paper", "relative")
# The relative normalisation's reference needs this many voiced frames (1/3 s at 30 fps);
# with fewer it falls back to the prior (a stream's first moments) or to the loudest frames.
MIN_VOICED_FRAMES = 10
# Where the relative reference comes from before enough speech was heard, when nothing
# better is known: a mid-range voice (between typical male and female medians) and a
# conversational level (the relative features of a recording do not depend on it once its
# own speech is heard).
PRIOR_F0_HZ = 200.0
PRIOR_LEVEL_DB = 65.0


# Praat's analysis step by default (ProsodyConfig.time_step_s): its own for a 75 Hz floor.
PRAAT_TIME_STEP_S = 0.01


@dataclass(frozen=True)
class ProsodyConfig:
    """Praat settings of the prosody analysis (saved with a model, see docs/design "Prosody").

    Parameters
    ----------
    pitch_floor_hz : float
        Lowest pitch Praat looks for (``to_pitch(pitch_floor=...)``). Praat's default, 75 Hz,
        suits both male and female speech; it also sets the analysis window (3 / floor s).
    pitch_ceiling_hz : float
        Highest pitch candidate (``to_pitch(pitch_ceiling=...)``). Praat's default is
        600 Hz, which covers female and raised speech (ZEGGS median 268 Hz).
    intensity_min_pitch_hz : float
        Praat's "minimum pitch" of ``to_intensity``: the window is 6.4 / this value s long,
        long enough that pitch periods do not ripple the intensity. Praat's default, 100 Hz.
    time_step_s : float or None
        Praat's analysis time step: 0.01 s by default (Praat's own for a 75 Hz pitch floor,
        0.75 / floor), whatever the motion frame rate; None uses the frame period 1 / fps,
        one Praat frame per motion frame (the choice of models prepared before the default
        was 0.01 s, which keep it). A fine step keeps Praat's pitch path the same in the
        short windows of a live stream as on the whole sound: at 15 fps with 1 / fps the
        stream's voicing agreed with the whole sound's on 80 % of the frames of the example
        speech, with 0.01 s on 98 % (docs/design "Prosody").
    normalisation : "paper" or "relative"
        How the normalised tracks are made: "paper", the paper's absolute log scales
        (:func:`normalise_pitch`, :func:`normalise_intensity`); "relative", pitch in octaves
        about the speaker's median voiced f0 and intensity in dB below the speech's median
        voiced level (:func:`relative_pitch`, :func:`relative_intensity`), so that another
        voice, microphone or noise floor lands on the same scale (docs/design "Prosody").
    relative_range_db : float
        For "relative": the dB range below the speech level that intensity' spans, from 1
        (the median voiced level) down to 0 (this many dB below it, and anything quieter:
        pauses, breaths, a noise floor).
    """

    pitch_floor_hz: float = 75.0
    pitch_ceiling_hz: float = 600.0
    intensity_min_pitch_hz: float = 100.0
    time_step_s: float | None = PRAAT_TIME_STEP_S
    normalisation: str = "paper"
    relative_range_db: float = 20.0

    def __post_init__(self):
        for name in ("pitch_floor_hz", "pitch_ceiling_hz", "intensity_min_pitch_hz"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ConfigError(name, f"must be a positive number of Hz, got {value!r}")
        if self.pitch_ceiling_hz <= self.pitch_floor_hz:
            raise ConfigError("pitch_ceiling_hz", f"{self.pitch_ceiling_hz} Hz must be above "
                                                  f"pitch_floor_hz = {self.pitch_floor_hz} Hz")
        step = self.time_step_s
        if step is not None and (not isinstance(step, (int, float)) or not math.isfinite(step)
                                 or step <= 0):
            raise ConfigError("time_step_s", f"must be a positive number of seconds or None "
                                             f"(= 1 / fps), got {step!r}")
        if self.normalisation not in NORMALISATIONS:
            raise ConfigError("normalisation", f"must be one of {', '.join(NORMALISATIONS)}, "
                                               f"got {self.normalisation!r}")
        rng_db = self.relative_range_db
        if not isinstance(rng_db, (int, float)) or not math.isfinite(rng_db) or rng_db <= 0:
            raise ConfigError("relative_range_db", f"must be a positive number of dB, got {rng_db!r}")

    def to_dict(self) -> dict:
        """The settings as a JSON-ready dict."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ProsodyConfig:
        """Rebuild from :meth:`to_dict` output; unknown keys raise :class:`ConfigError`."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError("prosody", f"unknown setting(s) {unknown}; known: {sorted(known)}")
        return cls(**d)


@dataclass(frozen=True)
class Prosody:
    """Pitch and intensity, one value per motion frame k at t = k / fps.

    Attributes
    ----------
    times : np.ndarray [shape=(n_frames,), dtype=float64], s
        Frame times k / fps.
    pitch_hz : np.ndarray [shape=(n_frames,), dtype=float64], Hz
        Fundamental frequency; 0 where unvoiced.
    intensity_db : np.ndarray [shape=(n_frames,), dtype=float64], dB re 20 µPa
        Praat intensity (samples taken as pascal), floored at 0 dB.
    pitch : np.ndarray [shape=(n_frames,), dtype=float64]
        pitch' of ``pitch_hz`` by the config's normalisation (:func:`normalise_prosody`;
        0 where unvoiced).
    intensity : np.ndarray [shape=(n_frames,), dtype=float64]
        intensity' of ``intensity_db`` by the config's normalisation.
    fps : float
        Frame rate of the grid, frames per second.

    The arrays are read-only: the record is shared, copy before changing values.
    """

    times: np.ndarray
    pitch_hz: np.ndarray
    intensity_db: np.ndarray
    pitch: np.ndarray
    intensity: np.ndarray
    fps: float

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def voiced(self) -> np.ndarray:
        """Boolean mask [shape=(n_frames,)] of voiced frames."""
        return self.pitch_hz > 0


def normalise_pitch(f0_hz) -> np.ndarray:
    """The paper's pitch normalisation, pitch' = max(log(f0 + 1) - 4, 0).

    Chiu & Marsella, section 4: "the pitch values are adjusted via taking log(x + 1) - 4
    and setting negative values to zero" (natural log; 0..2.4 on their data).

    Parameters
    ----------
    f0_hz : array_like, Hz
        Fundamental frequency; 0, negative or NaN (Praat's "undefined") means unvoiced.

    Returns
    -------
    np.ndarray, float64, same shape
        Normalised pitch, >= 0; exactly 0 where unvoiced.
    """
    f0 = np.asarray(f0_hz, dtype=np.float64)
    voiced = np.isfinite(f0) & (f0 > 0)
    out = np.zeros(f0.shape)
    out[voiced] = np.maximum(np.log(f0[voiced] + 1.0) - 4.0, 0.0)
    return out


def normalise_intensity(db) -> np.ndarray:
    """The paper's intensity normalisation, intensity' = max(log(I_dB) - 3, 0).

    Chiu & Marsella, section 4: "the intensity values are adjusted via taking log(x) - 3"
    (natural log; 0..1.4 on their data). docs/design clamps at 0, so that quiet frames
    (I_dB < e^3 = 20.1 dB) and those where the log is undefined (I_dB <= 1) give 0.

    Parameters
    ----------
    db : array_like, dB
        Intensity; NaN counts as silence.

    Returns
    -------
    np.ndarray, float64, same shape
        Normalised intensity, >= 0.
    """
    i_db = np.asarray(db, dtype=np.float64)
    loud = np.isfinite(i_db) & (i_db > 1.0)
    out = np.zeros(i_db.shape)
    out[loud] = np.maximum(np.log(i_db[loud]) - 3.0, 0.0)
    return out


@dataclass(frozen=True)
class SpeechReference:
    """What the relative normalisation measures a recording against.

    Attributes
    ----------
    f0_hz : float, Hz
        The speaker's median voiced fundamental frequency.
    level_db : float, dB
        The median intensity of the voiced frames (the speech level).
    """

    f0_hz: float
    level_db: float


def speech_reference(pitch_hz, intensity_db, *, prior: SpeechReference | None = None) -> SpeechReference:
    """The median voiced f0 and the median voiced level of a recording.

    Voiced frames (pitch > 0) are speech whatever the recording's noise floor, so their
    medians place the speaker's voice and level. With fewer than ``MIN_VOICED_FRAMES`` voiced
    frames there is no voice to measure: the ``prior`` is used, else ``PRIOR_F0_HZ`` and the
    90th percentile of the intensity (the loudest tenth stands for speech).

    Parameters
    ----------
    pitch_hz : array_like [shape=(n,)], Hz, 0 where unvoiced
    intensity_db : array_like [shape=(n,)], dB

    Returns
    -------
    SpeechReference
    """
    f0 = np.asarray(pitch_hz, dtype=np.float64)
    db = np.asarray(intensity_db, dtype=np.float64)
    voiced = np.isfinite(f0) & (f0 > 0)
    if voiced.sum() >= MIN_VOICED_FRAMES:
        return SpeechReference(float(np.median(f0[voiced])), float(np.median(db[voiced])))
    if prior is not None:
        return prior
    level = float(np.percentile(db, 90)) if db.size else PRIOR_LEVEL_DB
    return SpeechReference(PRIOR_F0_HZ, level)


def relative_pitch(f0_hz, *, reference_hz: float) -> np.ndarray:
    """Pitch in octaves about the speaker's median, offset to sit where the paper's pitch' does.

    pitch' = clip(1 + log2(f0 / reference_hz), 0.05, 2.5) where voiced, 0 where unvoiced: the
    speaker's median voice is 1, an octave above 2, an octave below 0 (clipped at 0.05 so that
    a very low voiced frame stays apart from "unvoiced"). The same interval above a speaker's
    own median reads the same for a male and a female voice.

    Returns
    -------
    np.ndarray, float64, same shape
    """
    f0 = np.asarray(f0_hz, dtype=np.float64)
    voiced = np.isfinite(f0) & (f0 > 0)
    out = np.zeros(f0.shape)
    out[voiced] = np.clip(1.0 + np.log2(f0[voiced] / float(reference_hz)), 0.05, 2.5)
    return out


def relative_intensity(db, *, reference_db: float, range_db: float = 20.0) -> np.ndarray:
    """Intensity in dB below the speech level, on [0, 1.5].

    intensity' = clip(1 + (I_dB − reference_db) / range_db, 0, 1.5): the median voiced level is
    1, ``range_db`` below it and anything quieter (a pause, a breath, a recording's noise
    floor, digital silence) is 0, so a pause reads as a pause in any recording.

    Returns
    -------
    np.ndarray, float64, same shape
    """
    i_db = np.asarray(db, dtype=np.float64)
    i_db = np.where(np.isfinite(i_db), i_db, -np.inf)
    return np.clip(1.0 + (i_db - float(reference_db)) / float(range_db), 0.0, 1.5)


def normalise_prosody(pitch_hz, intensity_db, *, config: ProsodyConfig,
                      reference: SpeechReference | None = None) -> tuple[np.ndarray, np.ndarray]:
    """pitch' and intensity' from Hz and dB by ``config.normalisation``.

    ``reference``: for "relative", what to measure against (default: the recording's own,
    :func:`speech_reference`); unused by "paper".
    """
    if config.normalisation == "paper":
        return normalise_pitch(pitch_hz), normalise_intensity(intensity_db)
    ref = speech_reference(pitch_hz, intensity_db) if reference is None else reference
    return (relative_pitch(pitch_hz, reference_hz=ref.f0_hz),
            relative_intensity(intensity_db, reference_db=ref.level_db, range_db=config.relative_range_db))


class RunningReference:
    """:func:`speech_reference` of the audio heard so far, for live generation.

    ``add`` the Praat frames as they are computed; ``reference`` is the median voiced f0 and
    level of the most recent ``window_frames`` voiced frames (all of them until there are that
    many), or ``prior`` until ``MIN_VOICED_FRAMES`` voiced frames have been heard. The values
    are kept sorted as they arrive, so a reference costs the same however long the stream has
    run (a median of the whole window at every block grew with it).
    """

    def __init__(self, *, prior: SpeechReference | None = None, window_frames: int = 9000):
        self.prior = prior
        self._window = int(window_frames)
        self._order: collections.deque = collections.deque()     # (f0, dB) in the order heard
        self._f0: list[float] = []                                # the same values, sorted
        self._db: list[float] = []
        self._heard = 0                                            # voiced frames, all told

    def add(self, pitch_hz, intensity_db) -> None:
        f0 = np.asarray(pitch_hz, dtype=np.float64)
        db = np.asarray(intensity_db, dtype=np.float64)
        voiced = np.isfinite(f0) & (f0 > 0)
        for f, d in zip(f0[voiced].tolist(), db[voiced].tolist()):
            self._heard += 1
            self._order.append((f, d))
            bisect.insort(self._f0, f)
            bisect.insort(self._db, d)
            if len(self._order) > self._window:                  # the oldest leaves the window
                f_old, d_old = self._order.popleft()
                del self._f0[bisect.bisect_left(self._f0, f_old)]
                del self._db[bisect.bisect_left(self._db, d_old)]

    def reference(self) -> SpeechReference:
        if self._heard < MIN_VOICED_FRAMES:
            return self.prior if self.prior is not None else SpeechReference(PRIOR_F0_HZ, PRIOR_LEVEL_DB)
        return SpeechReference(_sorted_median(self._f0), _sorted_median(self._db))


def _sorted_median(values: list[float]) -> float:
    """The median of a sorted list, as ``np.median`` computes it (the mean of the middle two)."""
    n = len(values)
    mid = n // 2
    return float(values[mid]) if n % 2 else (values[mid - 1] + values[mid]) / 2.0


def min_duration_s(config: ProsodyConfig | None = None) -> float:
    """Shortest audio, in seconds, that Praat's pitch and intensity windows fit into."""
    config = ProsodyConfig() if config is None else config
    return max(_PITCH_PERIODS_PER_WINDOW / config.pitch_floor_hz,
               _INTENSITY_PERIODS_PER_WINDOW / config.intensity_min_pitch_hz)


def sample_track(values, *, x1_s: float, dx_s: float, times_s, defined=None,
                 outside: str = "undefined", fill: float = 0.0) -> np.ndarray:
    """Sample a regularly spaced track at arbitrary times, the way Praat does.

    Praat's ``Sampled_getValueAtX`` with linear interpolation: the nearest frame decides
    whether the value is defined; it is interpolated towards the other neighbour only if
    that one is defined too, and otherwise is the nearest value.

    Parameters
    ----------
    values : array_like [shape=(n,)]
        Track values at frame times x1_s + i * dx_s.
    x1_s, dx_s : float, s
        Time of the first frame and frame spacing (Praat's ``x1`` and ``dx``).
    times_s : array_like [shape=(m,)], s
        Where to sample.
    defined : array_like of bool [shape=(n,)], optional
        Which frames are defined (e.g. voiced); default all.
    outside : {"undefined", "edge"}
        Times whose nearest frame lies outside the track: ``fill`` ("undefined") or the
        first/last frame's value ("edge").
    fill : float
        The value where undefined.

    Returns
    -------
    np.ndarray [shape=(m,), dtype=float64]
    """
    if outside not in ("undefined", "edge"):
        raise ValueError(f"outside must be 'undefined' or 'edge', got {outside!r}")
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[0]
    ok = np.ones(n, dtype=bool) if defined is None else np.asarray(defined, dtype=bool)
    t = np.asarray(times_s, dtype=np.float64)
    if t.ndim == 1 and t.shape[0] <= _FEW_TIMES:
        return _sample_few(v.tolist(), ok.tolist(), float(x1_s), float(dx_s), t.tolist(), outside, float(fill))
    r = (t - x1_s) / dx_s                        # fractional 0-based frame index, (m,)
    left = np.floor(r).astype(np.int64)
    phase = r - left
    upper = phase >= 0.5                         # the right neighbour is the nearer one
    near = np.where(upper, left + 1, left)
    far = np.where(upper, left, left + 1)
    w = np.where(upper, 1.0 - phase, phase)      # weight of the far neighbour, in [0, 0.5]
    inside = (near >= 0) & (near < n)
    if outside == "edge":
        near = np.clip(near, 0, n - 1)
        inside = np.ones_like(inside)
    near_c = np.clip(near, 0, n - 1)
    far_c = np.clip(far, 0, n - 1)
    near_ok = inside & ok[near_c]
    far_ok = (far >= 0) & (far < n) & ok[far_c]
    v_near, v_far = v[near_c], v[far_c]
    out = np.where(far_ok, v_near + w * (v_far - v_near), v_near)
    return np.where(near_ok, out, fill)


# Up to this many times (a live stream's block) sample_track runs in Python floats.
_FEW_TIMES = 8


def _sample_few(v: list, ok: list, x1: float, dx: float, times: list, outside: str, fill: float) -> np.ndarray:
    """:func:`sample_track` at a few times, the same arithmetic in Python floats."""
    n = len(v)
    out = []
    for t in times:
        r = (t - x1) / dx
        left = math.floor(r)
        phase = r - left
        upper = phase >= 0.5
        near, far = (left + 1, left) if upper else (left, left + 1)
        w = 1.0 - phase if upper else phase
        inside = 0 <= near < n
        if outside == "edge":
            near, inside = min(max(near, 0), n - 1), True
        near_c, far_c = min(max(near, 0), n - 1), min(max(far, 0), n - 1)
        if not (inside and ok[near_c]):
            out.append(fill)
            continue
        v_near = v[near_c]
        out.append(v_near + w * (v[far_c] - v_near) if 0 <= far < n and ok[far_c] else v_near)
    return np.array(out, dtype=np.float64)


def _praat_error(name, exc: Exception, duration_s: float, config: ProsodyConfig) -> AudioError:
    return AudioError(name, f"Praat could not analyse {duration_s:.3f} s of audio with "
                            f"{config.to_dict()}: {str(exc).splitlines()[0]}")


def praat_tracks(samples: np.ndarray, sr: int, times_s: np.ndarray, *, config: ProsodyConfig,
                 fps: float, start_s: float = 0.0, name="audio",
                 global_peak: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Praat pitch (Hz, 0 unvoiced) and intensity (dB) of mono ``samples`` at ``times_s``.

    Praat's time step is ``config.time_step_s``, or one motion frame (1 / ``fps``) when that is
    None. The sound's first sample sits at ``start_s`` (seconds), so a window cut from a longer
    signal is analysed on that signal's time axis (:class:`gesturegen.generation.GestureStream`);
    :func:`extract_prosody` calls it with the whole signal at 0.

    ``global_peak``: for such a window, the largest absolute sample of the signal it was cut
    from (so far). Praat judges a frame's voicing partly by its loudness against the sound's
    peak (its silence threshold, 0.03 of the peak, "Sound: To Pitch (ac)..."); the threshold
    is rescaled by that peak over the window's own, so the window's frames are judged as the
    longer signal's would be.
    """
    time_step_s = 1.0 / fps if config.time_step_s is None else float(config.time_step_s)
    samples = np.asarray(samples, dtype=np.float64)
    snd = parselmouth.Sound(samples, sampling_frequency=float(sr), start_time=float(start_s))
    try:
        own_peak = float(np.abs(samples).max()) if samples.size else 0.0
        if global_peak is not None and own_peak > 0 and global_peak > own_peak:
            pitch = snd.to_pitch_ac(time_step=time_step_s, pitch_floor=config.pitch_floor_hz,
                                    pitch_ceiling=config.pitch_ceiling_hz,
                                    silence_threshold=_PRAAT_SILENCE_THRESHOLD * global_peak / own_peak)
        else:
            pitch = snd.to_pitch(time_step=time_step_s, pitch_floor=config.pitch_floor_hz,
                                 pitch_ceiling=config.pitch_ceiling_hz)
        intensity = snd.to_intensity(minimum_pitch=config.intensity_min_pitch_hz,
                                     time_step=time_step_s)
    except parselmouth.PraatError as exc:
        raise _praat_error(name, exc, samples.shape[0] / sr, config) from None

    f0 = np.asarray(pitch.selected_array["frequency"], dtype=np.float64)   # (P,), 0 unvoiced
    voiced = np.isfinite(f0) & (f0 > 0)
    pitch_hz = sample_track(f0, x1_s=pitch.x1, dx_s=pitch.dx, times_s=times_s, defined=voiced,
                            outside="undefined", fill=0.0)
    # Floor before interpolating, so that Praat's -300 dB for digital silence (or a NaN)
    # does not drag the neighbouring frames down.
    i_db = np.asarray(intensity.values[0], dtype=np.float64)               # (I,)
    i_db = np.where(np.isfinite(i_db), np.maximum(i_db, _INTENSITY_FLOOR_DB), _INTENSITY_FLOOR_DB)
    intensity_db = sample_track(i_db, x1_s=intensity.x1, dx_s=intensity.dx, times_s=times_s,
                                outside="edge")
    return pitch_hz, intensity_db


def extract_prosody(audio, *, sr: int | None = None, fps: float = 30.0,
                    config: ProsodyConfig | None = None,
                    n_frames: int | None = None) -> Prosody:
    """Praat pitch and intensity of speech, one value per motion frame at t = k / fps.

    Parameters
    ----------
    audio : str or os.PathLike or array_like [shape=(n,) or (n, channels)]
        An audio file (read with :func:`load_audio`) or samples (then ``sr`` is needed).
        Samples are taken as sound pressure in pascal, as Praat does, for the dB values.
    sr : int, optional
        Sample rate in Hz of an array; for a file, None or the file's own rate.
    fps : float
        Motion frame rate; frame k sits at t = k / fps (docs/design "Frame rate").
    config : ProsodyConfig, optional
        Praat settings; default ``ProsodyConfig()``.
    n_frames : int, optional
        Number of frames; default round(duration_s * fps). Frames beyond the audio get
        pitch 0 and the last intensity value.

    Returns
    -------
    Prosody
        Frame times, pitch (Hz, 0 unvoiced), intensity (dB) and their normalised forms.

    Raises
    ------
    AudioError
        For unreadable, empty or non-finite audio, and audio shorter than Praat's analysis
        window (:func:`min_duration_s`, 0.064 s with the defaults).
    ConfigError
        For a non-positive ``fps`` or ``n_frames`` < 0.
    """
    config = ProsodyConfig() if config is None else config
    if not isinstance(config, ProsodyConfig):
        raise ConfigError("config", f"expected a ProsodyConfig, got {type(config).__name__}")
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) \
            or not math.isfinite(fps) or fps <= 0:
        raise ConfigError("fps", f"must be a positive number of frames per second, got {fps!r}")
    fps = float(fps)

    if isinstance(audio, (str, os.PathLike)):
        name = Path(audio)
        samples, file_sr = load_audio(audio)
        if sr is not None and sr != file_sr:
            raise AudioError(name, f"file is at {file_sr} Hz but sr={sr} was given; "
                                   "leave sr out for files (nothing is resampled)")
        sr = file_sr
    else:
        name = "audio"
        if sr is None:
            raise AudioError(name, "samples given without a sample rate; pass sr=... in Hz")
        samples, sr = as_mono(audio, sr=sr, name=name)

    duration_s = samples.shape[0] / sr
    need_s = min_duration_s(config)
    if duration_s < need_s * (1 - 1e-9):
        raise AudioError(name, f"audio is {duration_s:.3f} s long; Praat needs at least "
                               f"{need_s:.3f} s (3 periods of the {config.pitch_floor_hz:g} Hz "
                               f"pitch floor, 6.4 of the {config.intensity_min_pitch_hz:g} Hz "
                               "intensity minimum pitch); lower those settings or give longer audio")
    if n_frames is None:
        n_frames = int(round(duration_s * fps))
    elif (isinstance(n_frames, bool) or not isinstance(n_frames, (int, float, np.integer, np.floating))
          or not math.isfinite(n_frames) or int(n_frames) != n_frames or n_frames < 0):
        raise ConfigError("n_frames", f"must be a whole number >= 0, got {n_frames!r}")
    n_frames = int(n_frames)
    times = np.arange(n_frames) / fps            # t_k = k / fps, never accumulated

    pitch_hz, intensity_db = praat_tracks(samples, sr, times, config=config, fps=fps, name=name)

    pitch, intensity = normalise_prosody(pitch_hz, intensity_db, config=config)
    arrays = dict(times=times, pitch_hz=pitch_hz, intensity_db=intensity_db, pitch=pitch, intensity=intensity)
    for a in arrays.values():
        a.setflags(write=False)
    return Prosody(**arrays, fps=fps)
