"""Known-answer tests of the objective metrics (gesturegen.evaluation.metrics)."""

from __future__ import annotations

import numpy as np
import pytest

from gesturegen.evaluation import metrics as M

FPS = 30.0


def _line(n, velocity_cm_s, *, fps=FPS, start=(0.0, 100.0, 0.0)):
    t = np.arange(n)[:, None] / fps
    return np.asarray(start)[None, :] + t * np.asarray(velocity_cm_s)[None, :]


def test_constant_velocity_has_zero_acceleration_and_jerk():
    pos = np.stack([_line(90, [30.0, -40.0, 0.0]), _line(90, [0.0, 0.0, 12.0])], axis=1)  # (F, 2, 3)
    speed = M.wrist_speed(pos, fps=FPS)
    assert speed.shape == (90, 2)
    np.testing.assert_allclose(speed[:, 0], 50.0, rtol=1e-9)
    np.testing.assert_allclose(speed[:, 1], 12.0, rtol=1e-9)
    np.testing.assert_allclose(M.summed_wrist_speed(pos, fps=FPS), 62.0, rtol=1e-9)
    assert M.mean_acceleration(pos, fps=FPS) == pytest.approx(0.0, abs=1e-6)
    assert M.mean_jerk(pos, fps=FPS) == pytest.approx(0.0, abs=1e-4)


@pytest.mark.parametrize("fps", [20.0, 30.0, 60.0])
def test_units_follow_fps(fps):
    # p(t) = 0.5 a t² along x: acceleration a (cm/s²) whatever the frame rate
    t = np.arange(int(3 * fps)) / fps
    pos = np.zeros((t.size, 3))
    pos[:, 0] = 0.5 * 200.0 * t ** 2
    acc = M.wrist_acceleration(pos, fps=fps)
    np.testing.assert_allclose(acc[2:-2], 200.0, rtol=1e-6)
    # jerk of a cubic c t³ is 6c
    pos[:, 0] = 10.0 * t ** 3
    np.testing.assert_allclose(M.wrist_jerk(pos, fps=fps)[4:-4], 60.0, rtol=1e-6)


def test_jittery_motion_has_more_jerk_than_smooth():
    rng = np.random.default_rng(0)
    smooth = _line(120, [20.0, 0.0, 0.0])
    jitter = smooth + rng.normal(0.0, 0.5, smooth.shape)
    assert M.mean_jerk(jitter, fps=FPS) > 100 * M.mean_jerk(smooth, fps=FPS) + 100.0


def test_hellinger_identical_zero_disjoint_one():
    p = np.array([0.2, 0.3, 0.5, 0.0])
    assert M.hellinger_distance(p, p) == pytest.approx(0.0, abs=1e-7)
    assert M.hellinger_distance([1, 1, 0, 0], [0, 0, 2, 3]) == pytest.approx(1.0, abs=1e-12)
    mid = M.hellinger_distance([1, 1, 0], [0, 1, 1])
    assert 0.0 < mid < 1.0


def test_histogram_shared_edges_keep_every_sample():
    rng = np.random.default_rng(1)
    ref = rng.gamma(2.0, 20.0, 5000)
    edges = M.histogram_edges(ref, n_bins=20)
    assert edges[0] == 0.0 and edges.size == 21
    assert edges[-1] == pytest.approx(np.quantile(ref, M.HIST_UPPER_QUANTILE))
    h = M.histogram(ref * 3.0, bin_edges=edges)          # many beyond the last edge
    assert h.sum() == pytest.approx(1.0)
    assert h[-1] > 0.2
    same = M.hellinger_distance(M.histogram(ref[:2500], bin_edges=edges), M.histogram(ref[2500:], bin_edges=edges))
    far = M.hellinger_distance(M.histogram(ref, bin_edges=edges), h)
    assert same < 0.1 < far


def _intensity(n, rng):
    # a smooth, speech-like loudness curve in dB
    raw = rng.normal(size=n + 40)
    kernel = np.hanning(9)
    smooth = np.convolve(raw, kernel / kernel.sum(), mode="same")[20:-20]
    return 60.0 + 8.0 * smooth


def test_synchrony_copy_gives_r_one_at_lag_zero():
    rng = np.random.default_rng(2)
    intensity = _intensity(300, rng)
    speed = 3.0 * (intensity - intensity.min())          # speed copies the intensity
    res = M.lagged_correlation(intensity, speed, fps=FPS)
    assert res["r"] == pytest.approx(1.0, abs=1e-9)
    assert res["lag_s"] == pytest.approx(0.0, abs=1e-12)
    assert res["lags_s"][0] == pytest.approx(-0.5) and res["lags_s"][-1] == pytest.approx(0.5)


@pytest.mark.parametrize("shift_s", [0.2, -0.2])
def test_synchrony_shift_is_found_with_its_sign(shift_s):
    rng = np.random.default_rng(3)
    n, d = 300, int(round(abs(shift_s) * FPS))
    base = _intensity(n + d, rng)
    if shift_s > 0:     # motion after the speech: speed[t] = intensity[t - d]
        intensity, speed = base[d:], base[:-d]
    else:               # motion before the speech
        intensity, speed = base[:-d], base[d:]
    res = M.lagged_correlation(intensity, speed, fps=FPS)
    assert res["lag_s"] == pytest.approx(shift_s, abs=1e-9)
    assert res["r"] == pytest.approx(1.0, abs=1e-9)
    assert res["r_at_zero"] < 0.9


def test_synchrony_of_still_motion_is_zero():
    rng = np.random.default_rng(4)
    res = M.lagged_correlation(_intensity(100, rng), np.zeros(100), fps=FPS)
    assert res["r"] == 0.0 and np.isnan(res["lag_s"])


def test_motion_beats_are_speed_minima():
    t = np.arange(300) / FPS
    speed = 50.0 + 40.0 * np.cos(2 * np.pi * 1.0 * t)    # minima at 0.5, 1.5, ... s
    beats = M.motion_beats(speed, fps=FPS)
    np.testing.assert_allclose(beats, np.arange(0.5, 10.0, 1.0), atol=1.0 / FPS)
    # a dip shallower than the prominence is no beat
    assert M.motion_beats(50.0 + 1.0 * np.cos(2 * np.pi * t), fps=FPS).size == 0


def test_beat_alignment_prefers_beats_at_prosodic_peaks():
    rng = np.random.default_rng(5)
    peaks = np.sort(rng.uniform(0.0, 20.0, 40))
    aligned = M.beat_alignment(peaks, peaks)
    assert aligned == pytest.approx(1.0)
    random_scores = [M.beat_alignment(np.sort(rng.uniform(0.0, 20.0, 40)), peaks) for _ in range(20)]
    assert aligned > max(random_scores)
    # peaks 2 s apart, every beat late by σ: exp(-1/2)
    spaced = np.arange(0.0, 20.0, 2.0)
    assert M.beat_alignment(spaced + M.BEAT_SIGMA_S, spaced) == pytest.approx(np.exp(-0.5), rel=1e-9)
    assert M.beat_alignment(np.array([]), peaks) == 0.0
    assert np.isnan(M.beat_alignment(peaks, np.array([])))
    for direction in ("motion", "symmetric"):
        assert M.beat_alignment(peaks, peaks, direction=direction) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="direction"):
        M.beat_alignment(peaks, peaks, direction="sideways")


def test_prosody_peaks_found_from_intensity():
    t = np.arange(300) / FPS
    intensity = 60.0 + 10.0 * np.sin(2 * np.pi * 2.0 * t)   # maxima at 0.125 + k/2 s
    peaks = M.prosody_peaks(intensity, fps=FPS)
    np.testing.assert_allclose(peaks, 0.125 + 0.5 * np.arange(peaks.size), atol=1.0 / FPS)
    assert peaks.size >= 19


def test_kinetic_features_shape_and_values():
    pos = np.stack([_line(90, [30.0, 40.0, 0.0]), _line(90, [0.0, 6.0, 8.0])], axis=1)
    f = M.kinetic_features(pos, fps=FPS)
    assert f.shape == (5, 12)       # 1 s windows every 0.5 s over 3 s
    np.testing.assert_allclose(f[:, 0], 50.0, rtol=1e-9)     # mean speed of wrist 0
    np.testing.assert_allclose(f[:, 1], 0.0, atol=1e-9)      # its std
    np.testing.assert_allclose(f[:, 6], 10.0, rtol=1e-9)     # mean speed of wrist 1
    short = M.kinetic_features(pos[:10], fps=FPS)
    assert short.shape == (1, 12)


def test_frechet_zero_for_identical_and_grows_with_shift():
    rng = np.random.default_rng(6)
    a = rng.normal(size=(400, 4)) @ rng.normal(size=(4, 4))
    mu, cov = M.gaussian_stats(a)
    assert M.frechet_distance(mu, cov, mu, cov) == pytest.approx(0.0, abs=1e-6)
    shift = np.array([1.0, 0.0, 0.0, 0.0])
    d = [M.frechet_distance(mu + k * shift, cov, mu, cov) for k in (0.5, 1.0, 2.0)]
    np.testing.assert_allclose(d, [0.25, 1.0, 4.0], rtol=1e-6)
    # different covariances: 1-D closed form (s1 - s2)^2
    assert M.frechet_distance([0.0], [[4.0]], [0.0], [[1.0]]) == pytest.approx(1.0)
    assert M.kinetic_frechet(a, a) == pytest.approx(0.0, abs=1e-6)
    assert M.kinetic_frechet(a + 3.0 * a.std(0), a) > M.kinetic_frechet(a + 1.0 * a.std(0), a) > 0.5


def test_diversity():
    f = np.array([[0.0, 0.0], [3.0, 4.0]])
    assert M.diversity(f) == pytest.approx(5.0)
    assert M.diversity(np.ones((4, 3))) == pytest.approx(0.0)
    assert M.diversity(f, scale=np.array([3.0, 4.0])) == pytest.approx(np.sqrt(2.0))
    assert np.isnan(M.diversity(f[:1]))


def test_bad_positions_shape():
    with pytest.raises(ValueError, match="shape"):
        M.wrist_speed(np.zeros((10, 2)), fps=FPS)


def test_inputs_not_mutated():
    pos = _line(30, [1.0, 2.0, 3.0])
    before = pos.copy()
    M.kinetic_features(pos, fps=FPS)
    M.mean_jerk(pos, fps=FPS)
    np.testing.assert_array_equal(pos, before)
