"""extract_prosody: Praat pitch/intensity on the k / fps grid, and the paper's normalisation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import parselmouth
import pytest
import soundfile as sf

from gesturegen import AudioError, ConfigError
from gesturegen.audio.prosody import (
    Prosody,
    ProsodyConfig,
    extract_prosody,
    min_duration_s,
    normalise_intensity,
    normalise_pitch,
    sample_track,
)

SR = 16000


def _tone(duration_s: float, freq_hz: float, *, amp=0.3, sr: int = SR) -> np.ndarray:
    t = np.arange(int(round(duration_s * sr))) / sr
    return amp * np.sin(2 * np.pi * freq_hz * t)


def _speechlike(rng: np.random.Generator, *, sr: int = SR) -> np.ndarray:
    """Voiced glides with harmonics, silences and noise bursts: voiced and unvoiced frames."""
    parts = []
    for _ in range(4):
        n = int(0.35 * sr)
        f0 = np.linspace(rng.uniform(140, 200), rng.uniform(220, 300), n)    # a pitch glide
        phase = 2 * np.pi * np.cumsum(f0) / sr
        voiced = sum(0.3 / k * np.sin(k * phase) for k in (1, 2, 3))
        parts.append(voiced * np.hanning(n) ** 0.2)
        parts.append(np.zeros(int(0.12 * sr)))                                 # digital silence
        parts.append(0.05 * rng.standard_normal(int(0.1 * sr)))               # a fricative
    return np.concatenate(parts)


DEFAULT_CONFIG = ProsodyConfig()


def _direct_parselmouth(x: np.ndarray, sr: int, times: np.ndarray, *, config=DEFAULT_CONFIG,
                        step_s: float):
    """Praat's own per-time queries: the reference the vectorised sampling must equal."""
    # extract_prosody works on float32 samples (load_audio's contract); so does the reference.
    snd = parselmouth.Sound(x.astype(np.float32).astype(np.float64), sampling_frequency=sr)
    pitch = snd.to_pitch(time_step=step_s, pitch_floor=config.pitch_floor_hz,
                         pitch_ceiling=config.pitch_ceiling_hz)
    intensity = snd.to_intensity(minimum_pitch=config.intensity_min_pitch_hz, time_step=step_s)
    f0 = np.array([pitch.get_value_at_time(t) for t in times])
    db = np.array([intensity.get_value(t, parselmouth.ValueInterpolation.LINEAR) for t in times])
    return f0, db, intensity


# --- known-answer signals -------------------------------------------------------------

@pytest.mark.parametrize("freq_hz", [110.0, 220.0, 440.0])
def test_tone_pitch_within_one_percent(freq_hz):
    p = extract_prosody(_tone(1.0, freq_hz), sr=SR)
    inner = p.pitch_hz[3:-3]                       # away from Praat's edge frames
    assert np.mean(inner > 0) > 0.95
    cents_err = np.abs(np.log(inner[inner > 0] / freq_hz))
    assert np.max(cents_err) < math.log(1.01)


def test_amplitude_ramp_gives_rising_intensity():
    n = 2 * SR
    amp = np.linspace(0.01, 1.0, n)
    x = amp * np.sin(2 * np.pi * 220 * np.arange(n) / SR)
    p = extract_prosody(x, sr=SR)
    inner = p.intensity_db[3:-3]
    assert np.all(np.diff(inner) > 0)
    # A sine of amplitude A (in Pa) has power A^2 / 2: 10 log10(A^2 / 2 / (2e-5)^2) dB.
    k = p.n_frames // 2
    expected_db = 10 * np.log10(np.interp(p.times[k], np.arange(n) / SR, amp) ** 2 / 2 / 4e-10)
    assert abs(p.intensity_db[k] - expected_db) < 1.0
    assert np.all(np.diff(p.intensity[3:-3]) >= 0)


@pytest.mark.parametrize("fps, step_s", [(30.0, 0.01), (25.0, 0.01), (15.0, 0.01), (60.0, 0.01),
                                         (30.0, None), (15.0, None)])
def test_values_equal_direct_parselmouth(fps, step_s, rng):
    """The default 10 ms step, and ``time_step_s=None``: one Praat frame per motion frame."""
    x = _speechlike(rng)
    config = ProsodyConfig(time_step_s=step_s)
    p = extract_prosody(x, sr=SR, fps=fps, config=config)
    f0, db, intensity = _direct_parselmouth(x, SR, p.times, config=config,
                                            step_s=1 / fps if step_s is None else step_s)
    assert 0.2 < p.voiced.mean() < 0.8            # the signal has both kinds of frame
    np.testing.assert_allclose(p.pitch_hz, np.where(np.isnan(f0), 0.0, f0), rtol=0, atol=1e-9)
    # Intensity equals Praat where Praat defines it and no -300 dB silence frame takes part
    # (those are floored at 0 dB before interpolation).
    raw = intensity.values[0]
    r = (p.times - intensity.x1) / intensity.dx
    lo = np.clip(np.floor(r).astype(int), 0, raw.size - 1)
    hi = np.clip(lo + 1, 0, raw.size - 1)
    clean = ~np.isnan(db) & (raw[lo] > 0) & (raw[hi] > 0)
    assert clean.mean() > 0.5
    np.testing.assert_allclose(p.intensity_db[clean], db[clean], rtol=0, atol=1e-9)


def test_config_time_step_is_used_and_sampled_at_frame_times(rng):
    x = _speechlike(rng)
    config = ProsodyConfig(time_step_s=0.01)
    p = extract_prosody(x, sr=SR, fps=30.0, config=config)
    f0, _, _ = _direct_parselmouth(x, SR, p.times, step_s=0.01)
    np.testing.assert_allclose(p.pitch_hz, np.where(np.isnan(f0), 0.0, f0), atol=1e-9)


def test_frame_grid_and_n_frames():
    x = _tone(1.0, 220.0)
    p = extract_prosody(x, sr=SR, fps=30.0)
    assert p.n_frames == 30 and p.fps == 30.0
    np.testing.assert_array_equal(p.times, np.arange(30) / 30.0)
    longer = extract_prosody(x, sr=SR, fps=30.0, n_frames=45)
    np.testing.assert_array_equal(longer.pitch_hz[:30], p.pitch_hz)
    assert np.all(longer.pitch_hz[32:] == 0)                     # beyond the audio: unvoiced
    assert np.all(longer.intensity_db[32:] == longer.intensity_db[31])   # edge value
    assert extract_prosody(x, sr=SR, n_frames=0).n_frames == 0
    # round(duration * fps), not floor: 1.02 s at 30 fps is 30.6 -> 31 frames
    assert extract_prosody(_tone(1.02, 220.0), sr=SR).n_frames == 31


def test_normalised_fields_follow_the_formulas(rng):
    p = extract_prosody(_speechlike(rng), sr=SR)
    np.testing.assert_array_equal(p.pitch, normalise_pitch(p.pitch_hz))
    np.testing.assert_array_equal(p.intensity, normalise_intensity(p.intensity_db))
    assert np.all(p.pitch[~p.voiced] == 0)


# --- normalisation ---------------------------------------------------------------------

def test_normalise_pitch_known_values():
    f0 = np.array([math.e ** 5 - 1, math.e ** 4.5 - 1, 0.0, -1.0, np.nan, 50.0, 600.0])
    expected = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, math.log(601) - 4])
    np.testing.assert_allclose(normalise_pitch(f0), expected, rtol=0, atol=1e-12)
    assert normalise_pitch(0.0).shape == ()


def test_normalise_intensity_known_values():
    db = np.array([math.e ** 4, math.e ** 3.5, 20.0, 1.0, 0.5, 0.0, -300.0, np.nan])
    expected = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # log(20) - 3 < 0 -> 0
    np.testing.assert_allclose(normalise_intensity(db), expected, rtol=0, atol=1e-12)
    grid = np.array([[30.0, 60.0], [80.0, 100.0]])
    np.testing.assert_allclose(normalise_intensity(grid), np.log(grid) - 3, atol=1e-12)


# --- silence, short audio, bad input ----------------------------------------------------

def test_silence_gives_zeros_not_nan():
    p = extract_prosody(np.zeros(SR), sr=SR)
    for a in (p.pitch_hz, p.intensity_db, p.pitch, p.intensity):
        assert np.all(np.isfinite(a)) and np.all(a == 0)


def test_silence_between_speech_is_finite_and_floored(rng):
    p = extract_prosody(_speechlike(rng), sr=SR)
    assert np.all(np.isfinite(p.intensity_db)) and np.all(p.intensity_db >= 0)


@pytest.mark.parametrize("duration_s,config,match", [
    (0.001, ProsodyConfig(), r"audio is 0\.001 s long; Praat needs at least 0\.064 s"),
    (0.063, ProsodyConfig(), r"needs at least 0\.064 s"),
    (0.09, ProsodyConfig(pitch_floor_hz=30.0), r"needs at least 0\.100 s.*30 Hz pitch floor"),
])
def test_too_short_audio_is_a_clear_error(duration_s, config, match):
    with pytest.raises(AudioError, match=match):
        extract_prosody(_tone(duration_s, 220.0), sr=SR, config=config)


def test_min_duration_is_enough_for_praat():
    need = min_duration_s()
    p = extract_prosody(_tone(need, 220.0), sr=SR)
    assert p.n_frames == 2 and np.all(np.isfinite(p.intensity_db))


def test_path_and_array_give_the_same_prosody(tmp_path, rng):
    x = _speechlike(rng)
    path = tmp_path / "speech.wav"
    sf.write(path, x, SR, subtype="FLOAT")
    from_file = extract_prosody(path)
    from_array = extract_prosody(x.astype(np.float32), sr=SR)
    np.testing.assert_array_equal(from_file.pitch_hz, from_array.pitch_hz)
    np.testing.assert_array_equal(from_file.intensity_db, from_array.intensity_db)
    assert extract_prosody(str(path), sr=SR).n_frames == from_file.n_frames
    with pytest.raises(AudioError, match="8000 was given"):
        extract_prosody(path, sr=8000)


def test_input_untouched_and_result_read_only(rng):
    x = _speechlike(rng)
    before = x.copy()
    p = extract_prosody(x, sr=SR)
    np.testing.assert_array_equal(x, before)
    with pytest.raises(ValueError):
        p.pitch[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.fps = 60.0


@pytest.mark.parametrize("kwargs,error,match", [
    (dict(), AudioError, "without a sample rate"),
    (dict(sr=SR, fps=0.0), ConfigError, "fps"),
    (dict(sr=SR, fps=float("nan")), ConfigError, "fps"),
    (dict(sr=SR, n_frames=-1), ConfigError, "n_frames"),
    (dict(sr=SR, n_frames=2.5), ConfigError, "n_frames"),
    (dict(sr=SR, n_frames="many"), ConfigError, "n_frames"),
    (dict(sr=SR, config={"pitch_floor_hz": 75}), ConfigError, "ProsodyConfig"),
])
def test_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        extract_prosody(_tone(0.5, 220.0), **kwargs)


# --- config -----------------------------------------------------------------------------

def test_config_round_trip_and_validation():
    c = ProsodyConfig(pitch_floor_hz=60.0, time_step_s=0.01)
    assert ProsodyConfig.from_dict(c.to_dict()) == c
    assert ProsodyConfig().to_dict() == {"pitch_floor_hz": 75.0, "pitch_ceiling_hz": 600.0,
                                         "intensity_min_pitch_hz": 100.0, "time_step_s": 0.01,
                                         "normalisation": "paper", "relative_range_db": 20.0}
    # a model prepared when the default was one Praat frame per motion frame keeps it
    assert ProsodyConfig.from_dict(dict(ProsodyConfig().to_dict(), time_step_s=None)).time_step_s is None
    # a config stored before the normalisation was a setting reads as the paper's
    assert ProsodyConfig.from_dict({"pitch_floor_hz": 75.0}).normalisation == "paper"
    with pytest.raises(ConfigError, match="unknown"):
        ProsodyConfig.from_dict({"pitch_floor": 75.0})
    with pytest.raises(ConfigError, match="above"):
        ProsodyConfig(pitch_floor_hz=300.0, pitch_ceiling_hz=200.0)
    with pytest.raises(ConfigError, match="positive"):
        ProsodyConfig(intensity_min_pitch_hz=-1.0)
    with pytest.raises(ConfigError, match="time_step_s"):
        ProsodyConfig(time_step_s=0.0)


def test_sample_track_matches_praat_rule():
    v = np.array([10.0, 20.0, 0.0, 40.0])
    ok = v > 0
    t = np.array([-1.0, -0.4, 0.0, 0.25, 0.75, 1.25, 1.75, 3.0, 3.4, 3.6])
    got = sample_track(v, x1_s=0.0, dx_s=1.0, times_s=t, defined=ok)
    #   outside, edge-half, exact, interp, interp, near=1 far=2 unvoiced -> 20, near=2 -> 0,
    #   exact, within half a frame of the last -> 40, beyond -> undefined 0
    np.testing.assert_allclose(got, [0, 10, 10, 12.5, 17.5, 20, 0, 40, 40, 0])
    edge = sample_track(v, x1_s=0.0, dx_s=1.0, times_s=np.array([-5.0, 9.0]), outside="edge")
    np.testing.assert_allclose(edge, [10, 40])


@pytest.mark.parametrize("outside", ["undefined", "edge"])
def test_sampling_a_few_times_equals_sampling_many(outside, rng):
    """Up to eight times (a stream's block) are sampled in plain floats: the same numbers as
    the vectorised rule gives for the same times among many."""
    v = rng.normal(100.0, 30.0, 25)
    ok = rng.random(25) < 0.7
    t = rng.uniform(-0.05, 0.3, 40)
    t[:4] = [-0.005, 0.0, 0.24, 0.2449]                        # the edges, and half a frame past them
    many = sample_track(v, x1_s=0.0, dx_s=0.01, times_s=t, defined=ok, outside=outside, fill=-1.0)
    for a in range(0, 40, 8):
        few = sample_track(v, x1_s=0.0, dx_s=0.01, times_s=t[a:a + 8], defined=ok, outside=outside, fill=-1.0)
        np.testing.assert_array_equal(few, many[a:a + 8])
    with pytest.raises(ValueError, match="outside"):
        sample_track(v, x1_s=0.0, dx_s=0.01, times_s=t[:2], outside="nearest")


# --- real speech ------------------------------------------------------------------------

def test_real_zeggs_ranges(zeggs_wav):
    p = extract_prosody(zeggs_wav, fps=30.0)
    assert p.n_frames == 2065                      # DATA.md: 2065 frames at 30 fps
    assert p.pitch.min() >= 0 and p.pitch.max() <= 2.6
    assert p.intensity.min() >= 0 and p.intensity.max() <= 1.6
    assert p.intensity.max() > 1.0 and p.pitch.max() > 1.5   # not all clamped away
    # DATA.md: 39 % of 10 ms frames voiced, median pitch 268 Hz (Praat).
    assert abs(p.voiced.mean() - 0.39) < 0.03
    assert abs(math.log(np.median(p.pitch_hz[p.voiced]) / 268.0)) < math.log(1.03)
    assert isinstance(p, Prosody)
