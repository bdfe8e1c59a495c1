"""load_audio: every format soundfile writes reads back as float32 mono at its own rate."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from gesturegen import AudioError
from gesturegen.audio.load import as_mono, load_audio

SR = 16000


def _tone(n: int = SR // 2, *, freq_hz: float = 220.0, amp: float = 0.5, sr: int = SR) -> np.ndarray:
    return amp * np.sin(2 * np.pi * freq_hz * np.arange(n) / sr)


# (file suffix, soundfile format, subtype, largest allowed |error| against the float signal)
FORMATS = [
    ("wav", "WAV", "PCM_U8", 1.0 / 2 ** 7),
    ("wav", "WAV", "PCM_16", 1.0 / 2 ** 15),
    ("wav", "WAV", "PCM_24", 1.0 / 2 ** 23),
    ("wav", "WAV", "PCM_32", 1e-7),      # exact in the file; float32 output limits it
    ("wav", "WAV", "FLOAT", 1e-7),
    ("wav", "WAV", "DOUBLE", 1e-7),
    ("flac", "FLAC", "PCM_16", 1.0 / 2 ** 15),
    ("flac", "FLAC", "PCM_24", 1.0 / 2 ** 23),
]


@pytest.mark.parametrize("suffix,fmt,subtype,tol", FORMATS, ids=[f"{f}-{s}" for _, f, s, _ in FORMATS])
def test_formats_read_back(tmp_path, suffix, fmt, subtype, tol):
    x = _tone()
    path = tmp_path / f"tone.{suffix}"
    sf.write(path, x, SR, format=fmt, subtype=subtype)
    y, sr = load_audio(path)
    assert sr == SR
    assert y.dtype == np.float32 and y.shape == x.shape
    assert np.max(np.abs(y - x)) <= tol


def test_ogg_vorbis_reads_back_close(tmp_path):
    # Vorbis is lossy and may pad: compare the overlap by relative RMS error.
    x = _tone(SR)
    path = tmp_path / "tone.ogg"
    sf.write(path, x, SR, format="OGG", subtype="VORBIS")
    y, sr = load_audio(path)
    assert sr == SR and y.dtype == np.float32 and y.ndim == 1
    assert abs(y.shape[0] - x.shape[0]) <= SR // 100
    n = min(x.shape[0], y.shape[0])
    rel = np.sqrt(np.mean((y[:n] - x[:n]) ** 2) / np.mean(x[:n] ** 2))
    assert rel < 0.05


@pytest.mark.parametrize("n_channels", [2, 3])
def test_channels_are_averaged(tmp_path, n_channels, rng):
    data = rng.uniform(-0.5, 0.5, size=(4000, n_channels))
    path = tmp_path / "multi.wav"
    sf.write(path, data, SR, subtype="FLOAT")
    y, _ = load_audio(path)
    np.testing.assert_allclose(y, data.mean(axis=1), atol=1e-7)


def test_native_sample_rate_is_kept(tmp_path):
    path = tmp_path / "cd.wav"
    sf.write(path, _tone(4410, sr=44100), 44100, subtype="PCM_16")
    _, sr = load_audio(path)
    assert sr == 44100 and isinstance(sr, int)


def _empty_wav(path):
    sf.write(path, np.zeros(0), SR, subtype="PCM_16")


def _text_wav(path):
    path.write_text("this is not audio\n" * 20)


def _garbage_wav(path):
    noise = np.random.default_rng(7).integers(0, 256, 200, dtype=np.uint8)
    path.write_bytes(b"RIFF" + noise.tobytes())


def _nan_wav(path):
    x = _tone(1000)
    x[500] = np.nan
    sf.write(path, x, SR, subtype="FLOAT")


def _inf_wav(path):
    x = _tone(1000)
    x[10] = np.inf
    sf.write(path, x, SR, subtype="DOUBLE")


def _folder(path):
    path.mkdir()


BAD_FILES = [
    ("missing", None, "does not exist"),
    ("empty", _empty_wav, "empty"),
    ("text", _text_wav, "not a readable audio file"),
    ("garbage", _garbage_wav, "not a readable audio file"),
    ("nan", _nan_wav, "NaN or infinite.*sample 500"),
    ("inf", _inf_wav, "NaN or infinite.*sample 10"),
    ("folder", _folder, "folder"),
]


@pytest.mark.parametrize("kind,make,match", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_files_raise_audio_error(tmp_path, kind, make, match):
    path = tmp_path / f"{kind}.wav"
    if make is not None:
        make(path)
    with pytest.raises(AudioError, match=match) as info:
        load_audio(path)
    assert info.value.path == str(path)


BAD_ARRAYS = [
    (np.zeros(0), 16000, "empty"),
    (np.zeros((10, 2, 2)), 16000, "shape"),
    (np.zeros((10, 0)), 16000, "0 channels"),
    (np.array(["a", "b"]), 16000, "dtype"),
    (np.array([0.0, np.nan]), 16000, "NaN"),
    (np.zeros(10), 0, "positive"),
    (np.zeros(10), 16000.5, "whole number"),
    (np.zeros(10), "fast", "not a number"),
]


@pytest.mark.parametrize("x,sr,match", BAD_ARRAYS)
def test_bad_arrays_raise_audio_error(x, sr, match):
    with pytest.raises(AudioError, match=match):
        as_mono(x, sr=sr)


def test_as_mono_copies_and_does_not_mutate(rng):
    x = rng.standard_normal((100, 2)).astype(np.float32)
    before = x.copy()
    y, sr = as_mono(x, sr=8000)
    np.testing.assert_array_equal(x, before)
    np.testing.assert_allclose(y, before.mean(axis=1), atol=1e-7)
    z = rng.standard_normal(100).astype(np.float32)
    w, _ = as_mono(z, sr=8000)
    assert w is not z and not np.shares_memory(w, z)


def test_real_zeggs_wav(zeggs_wav):
    # DATA.md: 16 kHz mono 16-bit PCM, 68.833 s.
    y, sr = load_audio(zeggs_wav)
    assert sr == 16000
    assert y.dtype == np.float32 and y.ndim == 1
    assert abs(y.shape[0] / sr - 68.833) < 0.001
    assert 0.1 < np.max(np.abs(y)) <= 1.0


def test_real_beat2_float_wav(beat2_wav):
    # DATA.md: 32-bit float PCM, 64.10 s, which Python's wave module cannot read.
    y, sr = load_audio(beat2_wav)
    assert sr == 16000 and abs(y.shape[0] / sr - 64.10) < 0.01


@pytest.mark.parametrize("subtype,dtype", [("PCM_16", "int16"), ("PCM_32", "int32"), ("PCM_U8", "uint8")])
def test_integer_pcm_arrays_are_scaled_as_the_files_are_read(tmp_path, subtype, dtype):
    """A microphone's int16 buffer means what the same samples mean in a 16-bit WAV: the array
    and the file read back as the same float signal (for 8-bit, unsigned with offset 128)."""
    path = tmp_path / f"tone_{subtype}.wav"
    sf.write(path, _tone(), SR, subtype=subtype)
    from_file, _ = load_audio(path)
    raw = sf.read(path, dtype=dtype if dtype != "uint8" else "int16")[0]
    if dtype == "uint8":                      # soundfile has no uint8 reader: rebuild the bytes
        raw = (raw.astype(np.int32) // 256 + 128).astype(np.uint8)
    from_array, _ = as_mono(raw.astype(dtype), sr=SR)
    np.testing.assert_allclose(from_array, from_file, atol=1e-7)
    assert 0.45 < np.abs(from_array).max() < 0.55           # the 0.5 tone, not thousands


needs_mp3 = pytest.mark.skipif("MP3" not in sf.available_formats(), reason="this libsndfile has no MP3")


@needs_mp3
def test_mp3_reads_back_close(tmp_path):
    # MP3 is lossy and its decoder adds a delay: compare at the best shift within 50 ms.
    x = _tone(SR)
    path = tmp_path / "tone.mp3"
    sf.write(path, x, SR, format="MP3")
    y, sr = load_audio(path)
    assert sr == SR and y.dtype == np.float32 and y.ndim == 1
    assert abs(y.shape[0] - x.shape[0]) <= SR // 10
    n = min(x.shape[0], y.shape[0]) - SR // 20
    rel = min(np.sqrt(np.mean((y[s:s + n] - x[:n]) ** 2) / np.mean(x[:n] ** 2)) for s in range(SR // 20))
    assert rel < 0.1


@needs_mp3
def test_folders_and_corpora_find_mp3_speech(tmp_path):
    from _synthetic_pairs import _write_pair

    from gesturegen.data.takes import find_pairs
    from gesturegen.generation.files import find_speech

    d = tmp_path / "data"
    _write_pair(d, "take1", suffix=".mp3")
    assert [p.name for p in find_speech([d])] == ["take1.mp3"]
    pairs = find_pairs(d)
    assert [(p.name, p.audio.suffix) for p in pairs] == [("take1", ".mp3")]
    y, sr = load_audio(pairs[0].audio)
    assert y.shape[0] > sr                  # the take's whole speech, decoded
