"""Reading speech: any file soundfile (libsndfile) reads, as float32 mono at its own rate.

WAV (8/16/24/32-bit integer, 32/64-bit float), FLAC, OGG/Vorbis, MP3 (libsndfile 1.1 or later,
which soundfile's wheels bundle) and the other formats of libsndfile are read through
``soundfile``; integer samples are scaled to [-1, 1) by
soundfile, several channels are mixed down by averaging. The sample rate is kept as it
is: Praat analyses any rate, so nothing is resampled here.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import soundfile as sf

from ..errors import AudioError

__all__ = ["AUDIO_SUFFIXES", "load_audio", "as_mono"]

# The speech files a folder is searched for, in the order a recording's stem prefers them
# when it has several; load_audio reads any other format libsndfile knows as well.
AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".mp3")


def as_mono(samples, *, sr, name: str | os.PathLike | None = None) -> tuple[np.ndarray, int]:
    """Check an in-memory signal and return it as a new float32 mono array.

    Parameters
    ----------
    samples : array_like [shape=(n,) or (n, channels)]
        The signal, channels last (soundfile's layout); several channels are averaged. Floats
        are full scale at ±1; integer PCM (int16 from a microphone, say) is scaled to ±1 as
        soundfile reads such files (signed: / 2^(bits-1); unsigned: offset by 2^(bits-1) first,
        the 8-bit WAV convention).
    sr : int
        Sample rate in Hz (a positive whole number).
    name : str or os.PathLike, optional
        What to call the signal in error messages (a file name, or ``"audio"``).

    Returns
    -------
    samples : np.ndarray [shape=(n,), dtype=float32]
        The mono signal (never the input object itself).
    sr : int
        The sample rate, in Hz.

    Raises
    ------
    AudioError
        When the signal is empty, not 1-D/2-D, not numeric, not finite, or ``sr`` is not a
        positive integer.
    """
    name = "audio" if name is None else name
    try:
        sr_int = int(sr)
    except (TypeError, ValueError):
        raise AudioError(name, f"sample rate {sr!r} is not a number; give sr in Hz, e.g. sr=16000") from None
    if sr_int <= 0 or sr_int != sr:
        raise AudioError(name, f"sample rate {sr!r} must be a positive whole number of Hz, e.g. 16000")
    x = np.asarray(samples)
    if not (np.issubdtype(x.dtype, np.floating) or np.issubdtype(x.dtype, np.integer)):
        raise AudioError(name, f"samples have dtype {x.dtype}; expected a numeric (float) array")
    if np.issubdtype(x.dtype, np.integer):
        half = float(2 ** (8 * x.dtype.itemsize - 1))
        x = (x.astype(np.float64) - (half if np.issubdtype(x.dtype, np.unsignedinteger) else 0.0)) / half
    if x.ndim == 2:
        if x.shape[1] == 0:
            raise AudioError(name, "audio has 0 channels")
        # Mix down in float64 so that averaging int or float32 channels loses nothing.
        x = x.astype(np.float64).mean(axis=1)
    elif x.ndim != 1:
        raise AudioError(name, f"samples have shape {x.shape}; expected (n,) or (n, channels)")
    if x.shape[0] == 0:
        raise AudioError(name, "audio is empty (0 samples)")
    if not np.all(np.isfinite(x)):
        bad = int(np.count_nonzero(~np.isfinite(x)))
        first = int(np.flatnonzero(~np.isfinite(x))[0])
        raise AudioError(name, f"{bad} sample(s) are NaN or infinite (first at sample {first}, "
                               f"{first / sr_int:.3f} s); the audio must be finite")
    return np.array(x, dtype=np.float32, copy=True), sr_int


def load_audio(path: str | os.PathLike) -> tuple[np.ndarray, int]:
    """Read an audio file as float32 mono samples at the file's own sample rate.

    Parameters
    ----------
    path : str or os.PathLike
        A WAV (8/16/24/32-bit integer or 32/64-bit float), FLAC, OGG or MP3 file, or any
        other format libsndfile reads. Several channels are mixed down by averaging.

    Returns
    -------
    samples : np.ndarray [shape=(n,), dtype=float32]
        The signal; integer formats scaled to [-1, 1).
    sr : int
        Sample rate in Hz.

    Raises
    ------
    AudioError
        When the file is missing, unreadable, not audio, empty, or has non-finite samples.
    """
    path = Path(path)
    if not path.exists():
        raise AudioError(path, "file does not exist")
    if path.is_dir():
        raise AudioError(path, "is a folder, not an audio file")
    try:
        # float64 keeps 32-bit integer and 64-bit float files exact until the mix-down.
        data, sr = sf.read(path, dtype="float64", always_2d=True)
    except sf.LibsndfileError as exc:
        raise AudioError(path, f"not a readable audio file ({exc.error_string}); "
                               "expected WAV, FLAC, OGG or MP3") from None
    except (RuntimeError, TypeError, ValueError) as exc:
        raise AudioError(path, f"not a readable audio file ({exc}); expected WAV, FLAC, OGG or MP3") from None
    except OSError as exc:
        raise AudioError(path, f"cannot read: {exc.strerror or exc}") from None
    return as_mono(data, sr=sr, name=path)
