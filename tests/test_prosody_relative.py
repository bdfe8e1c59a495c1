"""The relative prosody normalisation: known answers, and invariance to voice, gain and noise floor."""

from __future__ import annotations

import numpy as np
import pytest

from gesturegen import ConfigError
from gesturegen.audio.prosody import (
    MIN_VOICED_FRAMES,
    PRIOR_F0_HZ,
    ProsodyConfig,
    RunningReference,
    SpeechReference,
    extract_prosody,
    relative_intensity,
    relative_pitch,
    speech_reference,
)

SR = 16000
RELATIVE = ProsodyConfig(normalisation="relative")


def _voiced(duration_s: float, f0_hz: float, *, amp: float) -> np.ndarray:
    t = np.arange(int(round(duration_s * SR))) / SR
    return sum(amp / k * np.sin(2 * np.pi * k * f0_hz * t) for k in (1, 2, 3))


def _utterance(f0_scale: float = 1.0, gain: float = 1.0, noise_db: float | None = None,
               seed: int = 0) -> np.ndarray:
    """Phrases at 180 and 240 Hz (longer at 180) with pauses between them."""
    rng = np.random.default_rng(seed)
    parts = []
    for f0, dur in ((180, 0.6), (240, 0.3), (180, 0.5), (240, 0.3)):
        parts += [_voiced(dur, f0 * f0_scale, amp=0.2), np.zeros(int(0.4 * SR))]
    x = gain * np.concatenate(parts)
    if noise_db is not None:      # a noise floor noise_db below the voiced level, everywhere
        rms = np.sqrt(np.mean(x[np.abs(x) > 0] ** 2))
        x = x + rms * 10 ** (-noise_db / 20) * rng.standard_normal(x.size)
    return x


def test_known_values():
    assert relative_pitch([0.0, 200.0, 400.0, 100.0, 50.0], reference_hz=200.0) == pytest.approx(
        [0.0, 1.0, 2.0, 0.05, 0.05])
    assert relative_pitch([np.nan, -1.0], reference_hz=200.0) == pytest.approx([0.0, 0.0])
    assert relative_intensity([60.0, 40.0, 30.0, 70.0, 100.0, -300.0], reference_db=60.0) == pytest.approx(
        [1.0, 0.0, 0.0, 1.5, 1.5, 0.0])
    assert relative_intensity([50.0], reference_db=60.0, range_db=10.0) == pytest.approx([0.0])


def test_reference_is_the_voiced_medians_with_fallbacks():
    f0 = np.array([0, 100, 200, 300, 0] * 4, dtype=float)
    db = np.array([10, 50, 60, 70, 20] * 4, dtype=float)
    ref = speech_reference(f0, db)
    assert ref == SpeechReference(200.0, 60.0)
    few = np.zeros(20)
    few[:3] = 150.0
    assert speech_reference(few, db).f0_hz == PRIOR_F0_HZ            # too little voice to measure
    assert speech_reference(few, db).level_db == pytest.approx(np.percentile(db, 90))
    prior = SpeechReference(120.0, 55.0)
    assert speech_reference(few, db, prior=prior) is prior


def test_same_features_for_another_voice_gain_and_noise_floor():
    base = extract_prosody(_utterance(), sr=SR, config=RELATIVE)
    voiced = base.pitch_hz > 0
    assert 0.9 < np.median(base.pitch[voiced]) < 1.1                  # the speaker's median reads 1
    assert np.median(base.intensity[voiced]) == pytest.approx(1.0, abs=0.02)
    for other in (_utterance(f0_scale=0.6), _utterance(gain=0.1), _utterance(noise_db=30.0, seed=1)):
        p = extract_prosody(other, sr=SR, config=RELATIVE)
        both = voiced & (p.pitch_hz > 0)
        assert both.mean() > 0.8 * voiced.mean()
        # the same intervals above and below the speaker's median, in octaves
        assert np.median(np.abs(p.pitch[both] - base.pitch[both])) < 0.02
        assert np.median(np.abs(p.intensity[voiced] - base.intensity[voiced])) < 0.05
    # the paper's scales move with the voice and the gain, the relative ones did not
    paper = extract_prosody(_utterance(f0_scale=0.6), sr=SR)
    assert np.median(paper.pitch[paper.pitch_hz > 0]) < np.median(
        extract_prosody(_utterance(), sr=SR).pitch[voiced]) - 0.3


def test_a_pause_reads_as_a_pause_over_a_noise_floor():
    quiet = _utterance(noise_db=30.0, seed=2)
    p = extract_prosody(quiet, sr=SR, config=RELATIVE)
    paper = extract_prosody(quiet, sr=SR)
    t = p.times
    pauses = np.zeros(t.size, dtype=bool)
    start = 0.0
    for dur in (0.6, 0.3, 0.5, 0.3):          # the middle of every pause
        start += dur
        pauses |= (t > start + 0.12) & (t < start + 0.28)
        start += 0.4
    assert p.intensity[pauses].max() == 0.0
    assert paper.intensity[pauses].min() > 0.5       # on the paper's scale the noise floor is "loud"


def test_running_reference_converges_to_the_whole_and_uses_the_prior_first():
    prior = SpeechReference(150.0, 50.0)
    run = RunningReference(prior=prior)
    assert run.reference() is prior
    rng = np.random.default_rng(0)
    f0 = np.where(rng.random(900) < 0.4, rng.uniform(150, 300, 900), 0.0)
    db = rng.uniform(20, 80, 900)
    for a in range(0, 900, 3):
        run.add(f0[a:a + 3], db[a:a + 3])
    assert run.reference() == speech_reference(f0, db)
    short = RunningReference(window_frames=50)
    for a in range(0, 900, 3):
        short.add(f0[a:a + 3], db[a:a + 3])
    v = f0 > 0
    assert short.reference().f0_hz == pytest.approx(np.median(f0[v][-50:]))


@pytest.mark.parametrize("window", [1, 10, 11, 64])
def test_running_reference_is_the_median_of_its_window_after_every_block(window):
    """Kept sorted as frames arrive (repeated values included), the reference is exactly
    np.median of the last ``window`` voiced frames after every block."""
    rng = np.random.default_rng(window)
    f0 = np.where(rng.random(600) < 0.6, np.round(rng.uniform(100, 300, 600), 0), 0.0)   # ties
    db = np.round(rng.uniform(20, 80, 600), 1)
    run = RunningReference(window_frames=window)
    for a in range(0, 600, 4):
        run.add(f0[a:a + 4], db[a:a + 4])
        v = f0[:a + 4] > 0
        if v.sum() >= MIN_VOICED_FRAMES:
            ref = run.reference()
            assert ref.f0_hz == np.median(f0[:a + 4][v][-window:])
            assert ref.level_db == np.median(db[:a + 4][v][-window:])


@pytest.mark.parametrize("kwargs, match", [({"normalisation": "loudness"}, "normalisation"),
                                           ({"relative_range_db": 0}, "relative_range_db"),
                                           ({"relative_range_db": float("nan")}, "relative_range_db")])
def test_bad_settings(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ProsodyConfig(**kwargs)
