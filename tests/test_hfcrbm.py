"""The stack: the fast generation loop against a plain reference, batching, save/load, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _models_synthetic import sinusoid_corpus, tiny_config
from conftest import bad_model_dirs

from gesturegen.errors import ModelError
from gesturegen.models import GestureModel, train
from gesturegen.models.chains import CHUNK_FRAMES, flops_per_frame


@pytest.fixture(scope="module")
def corpus():
    return sinusoid_corpus(periods=(12.0, 18.0), n_segments=2, frames_per_segment=200)


@pytest.fixture(scope="module")
def model(corpus) -> GestureModel:
    cfg = tiny_config(crbm__epochs=60, fcrbm__epochs=60, crbm__learning_rate=1e-2,
                      crbm__learning_rate_ar=1e-3, fcrbm__learning_rate=1e-2, dtype="float64")
    return train(corpus, cfg, progress=False)


def _labels(rng, T, L=10):
    return 0.3 * rng.standard_normal((T, L))


def _reference_generate(stack, seed, labels, U, *, K):
    """Per-frame generation written plainly with the layer methods (float64, no noise)."""
    crbm, fcrbm = stack.crbm, stack.fcrbm
    n, m = crbm.order, fcrbm.order
    seed = np.concatenate([np.repeat(seed[:1], n + m - len(seed), axis=0), seed])[-(n + m):]
    xs = list(seed)
    hs = list(stack.hidden_probabilities(seed))                   # m bottom hidden vectors
    out = []
    for t in range(len(labels)):
        past_t = np.concatenate(hs[-m:])[None]
        ctx = fcrbm.context(past_t, labels[t][None])
        v = hs[-1][None]
        for k in range(K):
            p = fcrbm.hidden_probs(v, ctx)
            v = fcrbm.visible_mean((U[t, k] < p).astype(float), ctx)
        x = crbm.visible_mean(v, np.concatenate(xs[-n:])[None])[0]
        hs.append(v[0])
        xs.append(x)
        out.append(x)
    return np.array(out)


def test_fast_loop_equals_plain_reference(model, rng):
    T, K = 40, 5
    assert T <= CHUNK_FRAMES
    labels = _labels(rng, T)
    seed = rng.standard_normal((3, model.stack.n_channels))
    out = model.generate_normalised(seed, labels, gibbs_steps=K, rng=np.random.default_rng(7),
                                    dtype="float64", init_noise=0.0)
    U = np.random.default_rng(7).random((T, K, model.stack.fcrbm.n_hidden))
    ref = _reference_generate(model.stack, seed, labels, U, K=K)
    np.testing.assert_allclose(out, ref, atol=1e-10)


def test_seeded_generation_is_reproducible_and_seeds_differ(model, corpus, rng):
    labels = _labels(rng, 150)                            # spans several chunks
    seed = corpus.normalise(corpus.segments[0].motion[:10])
    a = model.generate_normalised(seed, labels, rng=3)
    b = model.generate_normalised(seed, labels, rng=3)
    c = model.generate_normalised(seed, labels, rng=4)
    assert a.shape == (150, model.stack.n_channels) and a.dtype == np.float64
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-4                   # a tiny, nearly deterministic model
    assert a.std() > 0.2


def test_batched_chains_equal_per_utterance_chains(model, rng):
    B, T = 3, 90
    labels = np.stack([_labels(rng, T) for _ in range(B)])
    seeds = rng.standard_normal((B, 2, model.stack.n_channels))
    batched = model.generate_normalised(seeds, labels, dtype="float64",
                                        rng=[np.random.default_rng(10 + b) for b in range(B)])
    assert batched.shape == (B, T, model.stack.n_channels)
    for b in range(B):
        single = model.generate_normalised(seeds[b], labels[b], dtype="float64", rng=np.random.default_rng(10 + b))
        np.testing.assert_allclose(batched[b], single, atol=1e-9)   # only BLAS rounding differs


def test_one_generator_for_a_batch_is_spawned_per_chain(model, rng):
    labels = np.stack([_labels(rng, 30) for _ in range(2)])
    seed = np.zeros((1, model.stack.n_channels))
    batched = model.generate_normalised(seed, labels, dtype="float64", rng=np.random.default_rng(5))
    children = np.random.default_rng(5).spawn(2)
    for b in range(2):
        single = model.generate_normalised(seed, labels[b], dtype="float64", rng=children[b])
        np.testing.assert_allclose(batched[b], single, atol=1e-9)


def test_float32_generation_stays_finite_on_float64s_scale(model, rng):
    labels = _labels(rng, 3)
    seed = np.zeros((1, model.stack.n_channels))
    a = model.generate_normalised(seed, labels, rng=1, dtype="float64", mean_field_last=True, init_noise=0.0)
    b = model.generate_normalised(seed, labels, rng=1, dtype="float32", mean_field_last=True, init_noise=0.0)
    # different random streams per dtype, so only the scale agrees; both are finite and bounded
    assert np.all(np.isfinite(b)) and np.abs(b).max() < 10 * max(np.abs(a).max(), 1.0)


class _CountingNumpy:
    """numpy, except that ``dot`` also counts the multiply-adds of its matrix products."""

    def __init__(self):
        self.multiply_adds = 0

    def __getattr__(self, name):
        return getattr(np, name)

    def dot(self, a, b, out=None):
        self.multiply_adds += a.size * b.shape[-1]          # (B, k) @ (k, n): B k n
        return np.dot(a, b, out=out)


@pytest.mark.parametrize("gibbs_steps", [1, 3])
def test_flop_count_is_the_loops_own_work(monkeypatch, gibbs_steps):
    # every size different, so that a formula mixing two of them up cannot agree by chance
    from gesturegen.models import CRBM, FCRBM, HFCRBM, chains

    rng = np.random.default_rng(0)
    C, n, H_b = 5, 3, 7                                       # bottom: channels, order, hidden
    H, m, F, Fe, L = 11, 2, 13, 4, 6                          # top: hidden, order, factors, features, labels
    stack = HFCRBM(CRBM.initialise(C, n_hidden=H_b, order=n, rng=rng),
                   FCRBM.initialise(H_b, L, n_hidden=H, order=m, factors=F, features=Fe, rng=rng))
    counting = _CountingNumpy()
    monkeypatch.setattr(chains, "np", counting)
    T = 9
    stack.generate(np.zeros((1, C)), 0.3 * rng.standard_normal((T, L)), gibbs_steps=gibbs_steps,
                   rng=1, dtype="float64")
    # the loop's matrix products for T frames of one chain (the labels' terms are per chunk)
    assert 2 * counting.multiply_adds == T * flops_per_frame(stack, gibbs_steps=gibbs_steps)["total"]


def test_one_step_prediction_shape_and_determinism(model, corpus):
    x = corpus.normalise(corpus.segments[0].motion)
    k = model.stack.context_frames
    hist = np.stack([x[i:i + k] for i in range(5)])
    y = corpus.segments[0].labels[k:k + 5]
    p1 = model.stack.predict(hist, y)
    np.testing.assert_array_equal(p1, model.stack.predict(hist, y))
    assert p1.shape == (5, model.stack.n_channels)


# ---------------------------------------------------------------------- files
def test_save_load_round_trip_is_bit_identical(model, corpus, tmp_path, rng):
    path = model.save(tmp_path / "model")
    loaded = GestureModel.load(path)
    for name, a in model.stack.fcrbm.params.items():
        np.testing.assert_array_equal(loaded.stack.fcrbm.params[name], a)
        assert loaded.stack.fcrbm.params[name].dtype == a.dtype
    labels = _labels(rng, 50)
    seed = np.zeros((1, model.stack.n_channels))
    np.testing.assert_array_equal(model.generate_normalised(seed, labels, rng=9),
                                  loaded.generate_normalised(seed, labels, rng=9))
    assert loaded.channel_names == corpus.channel_names
    assert loaded.skeleton.names == corpus.skeleton.names
    np.testing.assert_array_equal(loaded.correlations, np.concatenate([s.labels[:, -4:] for s in corpus.segments]))
    w = corpus.label_window          # the training prosody, row for row with the correlations
    np.testing.assert_array_equal(loaded.prosody, np.concatenate([s.labels[:, [w, 3 * w + 1]]
                                                                  for s in corpus.segments]))
    assert loaded.styles == ("default",) and loaded.default_style == "default"
    np.testing.assert_array_equal(loaded.pool_style, np.zeros(loaded.correlations.shape[0]))
    assert loaded.max_wrist_accel == corpus.max_wrist_accel and loaded.label_window == corpus.label_window
    assert loaded.corpus_config == corpus.config and loaded.fps == corpus.fps
    assert loaded.train_config["crbm"]["n_hidden"] == 16
    np.testing.assert_array_equal(loaded.mean, corpus.mean)


def _rewrite_npz(path, **changes):
    with np.load(path / "model.npz") as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    np.savez(path / "model.npz", **arrays)


@pytest.fixture(scope="module")
def damaged(model, tmp_path_factory):
    """Damaged copies of the model's folder (``conftest.bad_model_dirs``)."""
    root = tmp_path_factory.mktemp("damaged")
    return bad_model_dirs(model.save(root / "model"), root / "bad")


@pytest.mark.parametrize("kind, match", [
    ("missing_npz", "missing"), ("truncated_npz", "corrupt"), ("bad_json", "JSON"),
    ("missing_array", "missing: fcrbm_Wv"), ("wrong_shape", "shape"), ("pickle_npz", "pickle"),
    ("nan_mean", "finite"),
])
def test_load_rejects_damaged_model_folders(damaged, kind, match):
    path, named = damaged[kind]
    with pytest.raises(ModelError, match=match) as info:
        GestureModel.load(path)
    assert str(info.value).startswith(str(named))


def test_the_model_prints_one_short_line(model):
    text = repr(model)
    assert "\n" not in text and len(text) < 250 and text.startswith("GestureModel(")
    assert f"CRBM {model.stack.crbm.n_hidden} hidden order {model.stack.crbm.order}" in text


def test_a_model_does_not_generate_by_itself(model):
    # generation is a floor above the model: gesturegen.generate(model, audio)
    with pytest.raises(AttributeError, match=r"gesturegen\.generate\(model, audio"):
        _ = model.generate
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = model.nothing
    assert not hasattr(model, "generate")


def test_load_rejects_other_format_versions(model, tmp_path):
    path = model.save(tmp_path / "model")
    meta = json.loads((path / "model.json").read_text())
    meta["format_version"] = 99
    (path / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="version"):
        GestureModel.load(path)
    with pytest.raises(ModelError, match="not a model folder"):
        GestureModel.load(tmp_path / "nowhere")


def test_failed_save_leaves_existing_model_untouched(model, tmp_path, monkeypatch):
    path = model.save(tmp_path / "model")
    before = (path / "model.npz").read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError):
        model.save(path)
    assert (path / "model.npz").read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["model"]


@pytest.mark.parametrize("labels, seed, match", [
    (np.zeros((10, 7)), np.zeros((1, 6)), "labels"),
    (np.zeros((10, 10)), np.zeros((1, 5)), "seed"),
    (np.full((10, 10), np.nan), np.zeros((1, 6)), "finite"),
])
def test_generation_rejects_bad_inputs(model, labels, seed, match):
    with pytest.raises(ModelError, match=match):
        model.generate_normalised(seed, labels)


def test_model_without_stored_prosody_loads_and_draws_uniformly(model, tmp_path):
    from gesturegen.generation import correlation_track

    path = model.save(tmp_path / "model")
    _rewrite_npz(path, prosody=None)
    meta = json.loads((path / "model.json").read_text())
    meta["shapes"].pop("prosody")
    (path / "model.json").write_text(json.dumps(meta))
    old = GestureModel.load(path)
    assert old.prosody is None
    query = np.zeros((90, 2))
    np.testing.assert_array_equal(
        correlation_track(old, 90, "sample", np.random.default_rng(3), prosody=query),
        correlation_track(model, 90, "random", np.random.default_rng(3)))
