"""What the speech-driven stages read of the speech: the pitch and loudness of every model
frame and the recording's speech level (docs/design.md, "The stages after the model").

Offline (:class:`SpeechTrack`) a stage sees the whole recording and measures the speech
level over all of it (:func:`gesturegen.audio.prosody.speech_reference`); live
(:class:`LiveSpeech`) it sees what has been heard so far, with the speech level as it was
known at each frame. The settings checks and the loudness ramp the retiming and the
emphasis share live here too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...audio.prosody import Prosody, SpeechReference, speech_reference
from ...errors import ConfigError

__all__ = ["SILENT_DB", "SpeechTrack", "LiveSpeech", "check_settings", "level_ramp"]

# Intensity (dB) at or below which a frame is digital silence: Praat's -300 dB for all-zero
# samples, floored at 0 dB by the prosody extraction.
SILENT_DB = 0.0

# Up to this many frames (a live stream's push) level_ramp runs in Python floats: the same
# arithmetic, without numpy's cost per call.
_FEW_FRAMES = 64


@dataclass(frozen=True)
class SpeechTrack:
    """A whole recording's prosody, one value per model frame, cut to the motion's ``n`` frames,
    and its speech level (measured once, for every stage)."""

    pitch_hz: np.ndarray
    intensity_db: np.ndarray
    reference: SpeechReference

    @classmethod
    def of(cls, prosody: Prosody, n: int) -> SpeechTrack:
        pitch_hz, intensity_db = prosody.pitch_hz[:n], prosody.intensity_db[:n]
        return cls(pitch_hz, intensity_db, speech_reference(pitch_hz, intensity_db))


@dataclass
class LiveSpeech:
    """What a stream has heard: per frame, its pitch (Hz), intensity (dB) and the speech level
    known by then (lists that grow as audio arrives); ``t0`` the first frame of the push the
    stages are working on, ``final`` whether the speech has ended, and ``ahead`` how many
    frames past a frame the speech is known before the frame leaves (the label window)."""

    pitch_hz: list
    intensity_db: list
    level_db: list
    ahead: int
    t0: int = 0
    final: bool = False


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
