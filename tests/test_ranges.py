"""The soft limit to the training range: values inside pass untouched, values beyond are
compressed smoothly to within the margin, and generation keeps every arm feature there."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gesturegen.errors import ConfigError, ModelError
from gesturegen.evaluation.quality import range_excess
from gesturegen.generation import generate, stream_motion
from gesturegen.models import GestureModel
from gesturegen.models.ranges import LIMIT_MARGIN, FeatureRange, limit_arms, soft_limit
from gesturegen.models.variance import VarianceScaling


def test_the_limit_passes_the_range_and_compresses_beyond_it():
    bounds = FeatureRange(np.array([-1.0, 0.0, 2.0]), np.array([1.0, 10.0, 2.0]))
    x = np.linspace(-30, 30, 6001)
    f = np.stack([x, x, x], axis=1)
    y = soft_limit(f, bounds, margin=0.05)
    inside = (f >= bounds.low) & (f <= bounds.high)
    np.testing.assert_array_equal(y[inside], f[inside])
    span = bounds.high - bounds.low
    for j in (0, 1):
        assert np.all(np.diff(y[:, j]) >= 0)                           # order is kept ...
        near = (x > bounds.low[j] - 0.25 * span[j]) & (x < bounds.high[j] + 0.25 * span[j])
        assert np.all(np.diff(y[near, j]) > 0)                          # ... strictly near the range
        assert y[:, j].max() <= bounds.high[j] + 0.05 * span[j]         # never beyond the margin
        assert y[:, j].min() >= bounds.low[j] - 0.05 * span[j]
        slope = np.diff(y[:, j]) / np.diff(x)
        after = np.flatnonzero(x[:-1] >= bounds.high[j])[0]
        before = np.flatnonzero(x[1:] <= bounds.low[j])[-1]
        assert slope[after] > 0.99 and slope[before] > 0.99            # no kink at the edges
    np.testing.assert_array_equal(y[:, 2], 2.0)                          # a feature that never moved is held
    # just beyond the edge the map is nearly the identity (slope 1 there)
    near = soft_limit(np.array([[1.001, 10.01, 2.0]]), bounds, margin=0.05)
    np.testing.assert_allclose(near, [[1.001, 10.01, 2.0]], atol=1e-6)
    with pytest.raises(ValueError, match="margin"):
        soft_limit(f, bounds, margin=0.0)
    with pytest.raises(ValueError, match="2 features"):
        soft_limit(np.zeros((3, 2)), bounds)


@pytest.mark.parametrize("low, high, match", [
    ([0.0, 1.0], [1.0, 0.0], "low must be <= its high"), ([0.0], [np.inf], "finite"),
    ([0.0, 0.0], [1.0], "equal, non-empty vectors")])
def test_a_bad_range_is_refused(low, high, match):
    with pytest.raises(ConfigError, match=match):
        FeatureRange(np.array(low), np.array(high))


def test_a_trained_model_keeps_its_corpus_range(styles_corpus, styles_model, tmp_path):
    low, high = styles_corpus.feature_range()
    np.testing.assert_array_equal(styles_model.feature_range.low, low)
    np.testing.assert_array_equal(styles_model.feature_range.high, high)
    styles_model.save(tmp_path / "m")
    back = GestureModel.load(tmp_path / "m")
    np.testing.assert_array_equal(back.feature_range.high, high)
    assert styles_model.with_feature_range(None).feature_range is None and styles_model.feature_range is not None
    with pytest.raises(ConfigError, match="it has 2 features"):
        styles_model.with_feature_range(FeatureRange(np.zeros(2), np.ones(2)))
    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    meta["feature_range"]["low"] = meta["feature_range"]["low"][:-1]
    (tmp_path / "m" / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="model.json"):
        GestureModel.load(tmp_path / "m")


def _excess(model, corpus, motion):
    space = model.arm_space
    features = space.codec.encode(motion.values[:, np.asarray(space.channel_index)])
    return range_excess(features, corpus.feature_range())


def test_generation_keeps_widened_arms_within_the_margin(styles_corpus, styles_model, speech_wav):
    # a scaling that widens every feature threefold takes the arms far beyond the range ...
    f = styles_model.stack.n_channels
    wide = styles_model.with_variance_scaling({"Speech": VarianceScaling(np.zeros(f), np.full(f, 3.0))})
    options = dict(seed=1, style="Speech", fps=styles_model.fps, rest=False, smooth=False)
    free = generate(wide, speech_wav, limit=False, **options)
    held = generate(wide, speech_wav, **options)
    assert _excess(styles_model, styles_corpus, free).max() > 0.5
    # ... the limit keeps them within its margin, and leaves the frames inside the range as they were
    assert _excess(styles_model, styles_corpus, held).max() <= LIMIT_MARGIN + 1e-9
    # frames inside the range are left as they were: a range around the widened motion's own
    # 1st to 99th percentiles holds some frames wholly and leaves others beyond it
    space = wide.arm_space
    features = space.codec.encode(free.values[:, np.asarray(space.channel_index)])
    bounds = FeatureRange(np.quantile(features, 0.01, axis=0), np.quantile(features, 0.99, axis=0))
    free = generate(wide, speech_wav, limit=False, **options)
    held = generate(wide.with_feature_range(bounds), speech_wav, **options)
    inside = (range_excess(features, (bounds.low, bounds.high)) <= 0).all(axis=1)
    assert 0 < inside.sum() < inside.size
    np.testing.assert_array_equal(held.values[inside], free.values[inside])
    assert not np.allclose(held.values[~inside], free.values[~inside])
    live = stream_motion(wide, speech_wav, seed=1, style="Speech", rest=False, smooth=False)
    assert _excess(styles_model, styles_corpus, live).max() <= LIMIT_MARGIN + 1e-9
    # a model without a range (written before ranges were kept) is not limited
    np.testing.assert_array_equal(generate(wide.with_feature_range(None), speech_wav, **options).values, free.values)


def test_limited_frames_keep_their_rotation_turn(styles_model):
    # arm channels beyond the range in one joint: limited frames decode to angles near the input's
    space, bounds = styles_model.arm_space, styles_model.feature_range
    rng = np.random.default_rng(0)
    arms = space.neutral_arms[None] + rng.normal(0, 40.0, (50, space.n_channels))
    out, last = limit_arms(arms, space.codec, bounds)
    assert last.shape == (space.n_features,)
    assert np.abs(out - arms).max() < 180.0
    mid = (bounds.low + bounds.high) / 2
    back = space.codec.align(space.codec.encode(out), mid)        # the representation the limit measured in
    assert range_excess(back, (bounds.low, bounds.high)).max() <= LIMIT_MARGIN + 1e-6
    # frame by frame (a stream), the same numbers up to rounding
    one, _ = limit_arms(arms, space.codec, bounds, frame_by_frame=True)
    np.testing.assert_allclose(one, out, atol=1e-9)
