"""Global-variance compensation: a style's scaling of the model's output features, exactly the
same offline and live, kept in the model folder, and calibrated so that a calm model's output
spreads as the person's does."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _models_synthetic import tiny_config

from gesturegen.cli import main
from gesturegen.errors import ConfigError, ModelError
from gesturegen.generation import GestureStream, generate, generate_many, stream_motion
from gesturegen.generation.generate import generate_features
from gesturegen.generation.stages.frame_rate import at_frame_rate
from gesturegen.models import GestureModel, train
from gesturegen.models.variance import VarianceScaling
from gesturegen.motion.bvh import read_bvh
from gesturegen.training.calibration import calibrate_variance, format_variance

OFF = dict(retime=False, rest=False, emphasis=False, limit=False, smooth=False)     # the model's frames, decoded


def _scaling(model, gain, seed=0):
    rng = np.random.default_rng(seed)
    f = model.stack.n_channels
    return VarianceScaling(rng.normal(0, 0.3, f), np.full(f, gain) if np.isscalar(gain) else gain)


def _features(model, motion):
    """The normalised arm features of generated motion (the model frame rate)."""
    space = model.arm_space
    return space.normalise(space.encode(motion.values[:, np.asarray(space.channel_index)]))


def test_the_scaling_is_an_affine_map_about_its_centre():
    s = VarianceScaling(np.array([1.0, -2.0]), np.array([2.0, 0.5]))
    z = np.array([[1.0, -2.0], [2.0, 0.0], [0.0, -4.0]])
    np.testing.assert_allclose(s.apply(z), [[1.0, -2.0], [3.0, -1.0], [-1.0, -3.0]])
    back = VarianceScaling.from_dict(json.loads(json.dumps(s.to_dict())))
    np.testing.assert_array_equal(back.centre, s.centre)
    np.testing.assert_array_equal(back.gain, s.gain)
    with pytest.raises(ValueError, match="3 features"):
        s.apply(np.zeros((4, 3)))


def test_a_target_moves_the_centre():
    s = VarianceScaling(np.array([1.0, -2.0]), np.array([2.0, 0.5]), np.array([0.0, 1.0]))
    z = np.array([[1.0, -2.0], [2.0, 0.0]])
    np.testing.assert_allclose(s.apply(z), [[0.0, 1.0], [2.0, 2.0]])     # target + gain (z - centre)
    np.testing.assert_allclose(s.shift, [-1.0, 3.0])
    back = VarianceScaling.from_dict(json.loads(json.dumps(s.to_dict())))
    np.testing.assert_array_equal(back.target, s.target)
    # a format-5 scaling (no target) keeps its centre where it is
    old = VarianceScaling.from_dict({"centre": [1.0, -2.0], "gain": [2.0, 0.5]})
    np.testing.assert_array_equal(old.target, old.centre)
    np.testing.assert_array_equal(old.shift, [0.0, 0.0])
    with pytest.raises(ConfigError, match="finite"):
        VarianceScaling(np.zeros(2), np.ones(2), np.array([0.0, np.inf]))
    with pytest.raises(ConfigError, match="equal"):
        VarianceScaling(np.zeros(2), np.ones(2), np.zeros(3))


@pytest.mark.parametrize("centre, gain, match", [
    ([0.0, 0.0], [1.0, 0.0], "every gain must be a number > 0"),
    ([0.0, np.nan], [1.0, 1.0], "must be finite"),
    ([0.0, 0.0], [1.0], "equal, non-empty vectors"),
    ([], [], "non-empty"),
])
def test_a_bad_scaling_is_refused(centre, gain, match):
    with pytest.raises(ConfigError, match=match):
        VarianceScaling(np.array(centre), np.array(gain))


def test_from_dict_refuses_what_is_not_a_scaling():
    for bad in ({"centre": [0.0]}, {"centre": ["a"], "gain": [1.0]}, [1, 2], {"centre": [0], "gain": [1], "x": 1}):
        with pytest.raises(ConfigError):
            VarianceScaling.from_dict(bad)


def test_a_model_takes_a_scaling_per_style_and_checks_it(styles_model):
    s = _scaling(styles_model, 1.5)
    scaled = styles_model.with_variance_scaling({"Speech": s})
    assert scaled.variance_scaling == {"Speech": s} and styles_model.variance_scaling == {}     # a copy
    assert scaled.with_variance_scaling({"Speech": None}).variance_scaling == {}
    with pytest.raises(ConfigError, match="unknown style 'Foo'"):
        styles_model.with_variance_scaling({"Foo": s})
    with pytest.raises(ConfigError, match="has 3 features, the model"):
        styles_model.with_variance_scaling({"Speech": VarianceScaling(np.zeros(3), np.ones(3))})
    with pytest.raises(ConfigError, match="expected VarianceScaling"):
        styles_model.with_variance_scaling({"Speech": {"centre": [0.0], "gain": [1.0]}})


def test_generation_scales_the_models_frames_and_nothing_else(styles_model, speech_wav):
    s = _scaling(styles_model, np.linspace(0.7, 1.6, styles_model.stack.n_channels))
    scaled = styles_model.with_variance_scaling({"Speech": s})
    z = generate_features(styles_model, speech_wav, seed=3, style="Speech")
    out = generate(scaled, speech_wav, seed=3, style="Speech", fps=styles_model.fps, **OFF)
    np.testing.assert_allclose(_features(styles_model, out), s.apply(z), atol=1e-6)
    plain = generate(styles_model, speech_wav, seed=3, style="Speech", fps=styles_model.fps, **OFF)
    np.testing.assert_allclose(_features(styles_model, plain), z, atol=1e-6)
    # the other style, and variance=False, are the model without the scaling, bit for bit
    np.testing.assert_array_equal(generate(scaled, speech_wav, seed=3, style="Neutral").values,
                                  generate(styles_model, speech_wav, seed=3, style="Neutral").values)
    np.testing.assert_array_equal(generate(scaled, speech_wav, seed=3, style="Speech", variance=False).values,
                                  generate(styles_model, speech_wav, seed=3, style="Speech").values)
    # a gain of 1 changes nothing, wherever the centre is
    one = styles_model.with_variance_scaling({"Speech": _scaling(styles_model, 1.0)})
    np.testing.assert_allclose(generate(one, speech_wav, seed=3, style="Speech").values,
                               generate(styles_model, speech_wav, seed=3, style="Speech").values, atol=1e-9)
    many = generate_many(scaled, [speech_wav], seeds=[3], style="Speech", workers=1)
    np.testing.assert_allclose(many[0].values, generate(scaled, speech_wav, seed=3, style="Speech").values, atol=1e-5)


def test_a_stream_scales_its_frames_as_offline_does(styles_model, speech_wav):
    s = _scaling(styles_model, np.linspace(1.6, 0.7, styles_model.stack.n_channels), seed=1)
    scaled = styles_model.with_variance_scaling({"Speech": s})
    live = stream_motion(scaled, speech_wav, seed=2, style="Speech", **OFF)
    plain = stream_motion(styles_model, speech_wav, seed=2, style="Speech", **OFF)
    np.testing.assert_allclose(_features(styles_model, live), s.apply(_features(styles_model, plain)), atol=1e-6)
    np.testing.assert_array_equal(stream_motion(scaled, speech_wav, seed=2, style="Speech", variance=False).values,
                                  stream_motion(styles_model, speech_wav, seed=2, style="Speech").values)
    with pytest.raises(ConfigError, match="variance"):
        GestureStream(scaled, sr=16000, variance="yes")


def test_the_scaling_is_kept_in_the_model_folder(styles_model, speech_wav, tmp_path, capsys):
    s = _scaling(styles_model, np.linspace(0.8, 1.4, styles_model.stack.n_channels))
    scaled = styles_model.with_variance_scaling({"Neutral": s})
    scaled.save(tmp_path / "m")
    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    assert meta["format_version"] == 6 and list(meta["variance_scaling"]) == ["Neutral"]
    back = GestureModel.load(tmp_path / "m")
    np.testing.assert_array_equal(back.variance_scaling["Neutral"].gain, s.gain)
    np.testing.assert_array_equal(generate(back, speech_wav, seed=1).values,
                                  generate(scaled, speech_wav, seed=1).values)
    assert back.describe()["variance_gain"]["Neutral"]["max"] == pytest.approx(1.4)
    assert main(["info", str(tmp_path / "m")]) == 0
    printed = capsys.readouterr().out
    assert "variance    Neutral x0.80-1.40 (median 1.10)" in printed      # no target: the centre stays
    assert "(median) to" not in next(x for x in printed.splitlines() if x.startswith("variance"))
    f = styles_model.stack.n_channels
    moved = VarianceScaling(s.centre, s.gain, s.centre + np.linspace(-0.5, 0.2, f))
    back = GestureModel.load(styles_model.with_variance_scaling({"Neutral": moved}).save(tmp_path / "t"))
    np.testing.assert_array_equal(back.variance_scaling["Neutral"].target, moved.target)
    assert back.describe()["variance_gain"]["Neutral"]["shift_max"] == pytest.approx(0.5)
    assert main(["info", str(tmp_path / "t")]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("variance"))
    assert "Neutral x0.80-1.40 (median 1.10) moved " in line and "(median) to 0.50" in line
    assert "range       kept: no arm feature goes more than 5 % of its training range beyond it" in printed
    # a model written before the scaling existed (format 3, no entry) loads without one
    meta["format_version"] = 3
    del meta["variance_scaling"]
    (tmp_path / "m" / "model.json").write_text(json.dumps(meta))
    assert GestureModel.load(tmp_path / "m").variance_scaling == {}
    meta["format_version"] = 4
    meta["variance_scaling"] = {"Neutral": {"centre": [0.0], "gain": [1.0]}}
    (tmp_path / "m" / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="model.json.*features"):
        GestureModel.load(tmp_path / "m")


def test_calibration_brings_the_outputs_spread_to_the_persons(styles_corpus):
    # a model trained briefly is calmer than the motion it learned from
    calm = train(styles_corpus, tiny_config(crbm__epochs=5, fcrbm__epochs=5), seed=1, progress=False)
    model, report = calibrate_variance(styles_corpus, calm, seeds=(0, 1), max_gain=3.0)
    assert sorted(report["styles"]) == ["Neutral", "Speech"]
    for style, got in report["styles"].items():
        person, made = np.asarray(got["person_std"]), np.asarray(got["model_std"])
        gain = np.asarray(got["gain"])
        np.testing.assert_allclose(gain, np.clip(person / made, 1 / 3.0, 3.0), rtol=1e-9)
        np.testing.assert_array_equal(model.variance_scaling[style].gain, gain)
        moving = person > 0                                     # the synthetic arms hold some channels still
        assert np.median(made[moving] / person[moving]) < 0.9    # calmer than the person ...
        # ... and on the same speech and seeds, the scaled output spreads as the person's does
        recs = {r.stem: r for r in styles_corpus.recordings}
        seg = next(s for s in styles_corpus.train_segments(paired=True) if recs[s.recording].style == style)
        from gesturegen.evaluation.heldout import audio_span
        clip, sr = audio_span(recs[seg.recording], seg.start_frame, seg.n_frames, styles_corpus.fps)
        z = generate_features(calm, clip, sr=sr, seed=0, correlation="random", style=style)
        widened = model.variance_scaling[style].apply(z)
        assert np.median(widened.std(axis=0)[moving] / z.std(axis=0)[moving]) > 1.1
    assert "| Speech |" in format_variance(report) and "| Neutral |" in format_variance(report)
    kept, rep = calibrate_variance(styles_corpus, calm, seeds=(0, 1), max_gain=3.0, match_mean=False)
    assert all(np.all(np.asarray(g["shift"]) == 0) for g in rep["styles"].values())
    for style in report["styles"]:
        np.testing.assert_array_equal(kept.variance_scaling[style].gain, model.variance_scaling[style].gain)
    bounded, rep = calibrate_variance(styles_corpus, calm, seeds=(0,), max_gain=1.2)
    assert all(max(g["gain"]) <= 1.2 + 1e-12 and min(g["gain"]) >= 1 / 1.2 - 1e-12 for g in rep["styles"].values())
    with pytest.raises(ValueError, match="max_gain"):
        calibrate_variance(styles_corpus, calm, max_gain=0.5)


def test_calibration_moves_the_outputs_mean_in_speech_to_the_persons(styles_corpus):
    from gesturegen.audio.prosody import extract_prosody
    from gesturegen.evaluation.heldout import audio_span, prosody_config
    from gesturegen.evaluation.speech_only import pause_frames

    # a model whose poses sit off the person's: trained briefly, and its output shifted
    calm = train(styles_corpus, tiny_config(crbm__epochs=5, fcrbm__epochs=5), seed=1, progress=False)
    seeds = (0, 1)
    model, report = calibrate_variance(styles_corpus, calm, seeds=seeds, max_gain=3.0)
    recs = {r.stem: r for r in styles_corpus.recordings}
    for style, got in report["styles"].items():
        assert 0 < got["speech_frames"] <= got["frames"]
        gen = calm.for_style(style)
        made, real = [], []
        segs = [s for s in styles_corpus.train_segments(paired=True) if recs[s.recording].style == style]
        for k, seg in enumerate(segs):                      # the calibration's own speech and seeds
            clip, sr = audio_span(recs[seg.recording], seg.start_frame, seg.n_frames, styles_corpus.fps)
            pros = extract_prosody(clip, sr=sr, fps=styles_corpus.fps, config=prosody_config(styles_corpus),
                                   n_frames=seg.n_frames)
            talk = ~pause_frames(pros.pitch_hz, pros.intensity_db, fps=styles_corpus.fps)
            person = gen.normalise(seg.motion)
            for s in seeds:
                z = generate_features(gen, clip, sr=sr, seed=1000 * s + k, correlation="random", style=style)
                n = min(z.shape[0], person.shape[0], talk.size)
                made.append(model.variance_scaling[style].apply(z[:n])[talk[:n]])
                real.append(person[:n][talk[:n]])
        made, real = np.concatenate(made), np.concatenate(real)
        # the scaled output's mean in speech is the person's there, to rounding
        np.testing.assert_allclose(made.mean(axis=0), real.mean(axis=0), atol=1e-9)
        assert np.max(np.abs(got["shift"])) > 0.05             # and it had to move to get there


def test_the_cli_generates_with_the_scaling_unless_told_not_to(styles_model, speech_wav, tmp_path, capsys):
    s = _scaling(styles_model, np.linspace(0.8, 1.4, styles_model.stack.n_channels))
    styles_model.with_variance_scaling({"Speech": s}).save(tmp_path / "m")
    import shutil

    (tmp_path / "in").mkdir()
    for stem in ("a", "b"):
        shutil.copy(speech_wav, tmp_path / "in" / f"{stem}.wav")
    out = {}
    for name, extra in (("on", []), ("off", ["--no-variance"]), ("live", ["--live"]), ("two", [])):
        target = tmp_path / name if name == "two" else tmp_path / f"{name}.bvh"
        speech = [str(tmp_path / "in")] if name == "two" else [str(speech_wav)]
        workers = ["--workers", "1"] if name == "two" else []
        assert main(["generate", *speech, "-o", str(target), "--model", str(tmp_path / "m"), "--style", "Speech",
                     "--seed", "4", "--quiet", *workers, *extra]) == 0
        out[name] = read_bvh(target / "a.bvh" if name == "two" else target).values
    capsys.readouterr()
    assert out["on"] == pytest.approx(generate(styles_model.with_variance_scaling({"Speech": s}), speech_wav,
                                               seed=4, style="Speech").values, abs=1e-3)
    assert out["off"] == pytest.approx(generate(styles_model, speech_wav, seed=4, style="Speech").values, abs=1e-3)
    assert not np.allclose(out["on"], out["off"], atol=1e-2)
    assert out["two"] == pytest.approx(out["on"], abs=1e-3)                # the many-files path scales too
    live = stream_motion(styles_model.with_variance_scaling({"Speech": s}), speech_wav, seed=4, style="Speech")
    assert out["live"] == pytest.approx(at_frame_rate(live, styles_model.output_fps).values, abs=1e-3)
