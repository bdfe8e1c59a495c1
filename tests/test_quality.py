"""The one-step prediction check (``gesturegen.evaluation.quality.one_step_prediction``)
on a corpus whose answers are known: noiseless sinusoids, the last segment held out."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from _models_synthetic import sinusoid_corpus, tiny_config

from gesturegen.evaluation.quality import format_one_step, one_step_prediction
from gesturegen.models import train
from gesturegen.models.crbm import history_windows


@pytest.fixture(scope="module")
def split():
    c = sinusoid_corpus(periods=(16.0,), n_segments=3, frames_per_segment=200, noise=0.0)
    segs = list(c.segments)
    segs[-1] = replace(segs[-1], split="holdout")
    c = replace(c, segments=segs)
    cfg = tiny_config(crbm__epochs=150, fcrbm__epochs=0, crbm__learning_rate=1e-2,
                      crbm__learning_rate_ar=1e-3, dtype="float64")
    return c, train(c, cfg, progress=False)


def test_known_answers_for_the_references(split):
    corpus, model = split
    res = one_step_prediction(corpus, model, steps=10)
    n = model.stack.crbm.order
    x = model.normalise(corpus.holdout_segments()[0].motion)
    assert res["order"] == n and res["frames"] == x.shape[0] - n
    # repeat the last frame: the mean squared frame-to-frame difference, by hand
    assert res["repeat_last_frame"] == pytest.approx(float(np.mean((x[n:] - x[n - 1:-1]) ** 2)), rel=1e-12)
    # a sinusoid is an exact linear recurrence: least squares of order n >= 2 predicts it
    assert res["linear_ar"] < 1e-12 * res["repeat_last_frame"]
    assert res["train"]["frames"] == sum(s.n_frames - n for s in corpus.train_segments())
    assert res["train"]["linear_ar"] < 1e-12


def test_crbm_prediction_is_its_own_predict(split):
    corpus, model = split
    res = one_step_prediction(corpus, model, steps=10)
    crbm = model.stack.crbm
    v, past = history_windows(model.normalise(corpus.holdout_segments()[0].motion), crbm.order)
    assert res["crbm"] == pytest.approx(float(np.mean((crbm.predict(past, steps=10) - v) ** 2)), rel=1e-9)
    recon = crbm.visible_mean(crbm.hidden_probs(v, past), past)
    assert res["crbm_reconstruction"] == pytest.approx(float(np.mean((recon - v) ** 2)), rel=1e-9)
    # in distribution (same sinusoid held out) the trained CRBM beats repeating the last frame
    assert res["crbm"] < 0.5 * res["repeat_last_frame"], res
    table = format_one_step(res)
    assert "held out" in table and "in-sample" in table and f"{res['crbm']:.4f}" in table


def test_hand_distributions_known_answers():
    from gesturegen.evaluation.quality import hand_distributions

    rng = np.random.default_rng(0)
    person = rng.normal(0.0, 5.0, size=(400, 2, 3))
    person[:, :, 1] += 110.0                                  # Y up: hands near 110 cm
    person[:, 1, 0] += 50.0                                   # the left wrist 50 cm to the side
    raised = person.copy()
    raised[:, :, 1] += 12.0                                   # every frame 12 cm higher, same spread
    got = hand_distributions(raised, person)
    assert got["height_w1_cm"] == pytest.approx(12.0, abs=1e-9)   # a shift moves every frame by it
    assert got["spread_w1_cm"] == pytest.approx(0.0, abs=1e-9)
    assert got["height_median_cm"] == pytest.approx(hand_distributions(person, person)["height_median_cm"] + 12.0)
    wide = person.copy()
    wide[:, 1, 0] += 20.0                                     # the wrists 20 cm further apart
    got = hand_distributions(wide, person)
    assert got["height_w1_cm"] == pytest.approx(0.0, abs=1e-9)
    assert 18.0 < got["spread_w1_cm"] < 20.5 and 65 < got["spread_median_cm"] < 75
