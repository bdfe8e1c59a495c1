"""`gesturegen train`, the typed config, and bit-identical resume from checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
from _models_synthetic import TINY, sinusoid_corpus, tiny_config

from gesturegen.cli import main
from gesturegen.cli.train import checkpoint_path
from gesturegen.data.corpus import Corpus
from gesturegen.errors import ConfigError, ModelError
from gesturegen.models import CRBMConfig, GestureModel, TrainConfig, load_config, parse_overrides, train
from gesturegen.training.calibration import MAX_VARIANCE_GAIN

SETS = [f"{k}={v}" for k, v in TINY.items()] + ["crbm.epochs=4", "fcrbm.epochs=3"]


@pytest.fixture(scope="module")
def corpus():
    return sinusoid_corpus(periods=(10.0,), n_segments=2, frames_per_segment=120)


@pytest.fixture
def corpus_dir(corpus, tmp_path):
    return corpus.save(tmp_path / "corpus")


def _args(*settings):
    return [x for s in settings for x in ("--set", s)]


def _params(model: GestureModel) -> dict:
    out = {f"crbm_{k}": v for k, v in model.stack.crbm.params.items()}
    out.update({f"fcrbm_{k}": v for k, v in model.stack.fcrbm.params.items()})
    return out


# ---------------------------------------------------------------------- config
def test_defaults_are_the_design_values():
    cfg = TrainConfig()
    assert (cfg.crbm.n_hidden, cfg.crbm.order, cfg.crbm.cd_k) == (150, 6, 1)
    assert (cfg.fcrbm.n_hidden, cfg.fcrbm.order, cfg.fcrbm.factors, cfg.fcrbm.features) == (300, 6, 200, 100)
    assert cfg.crbm.learning_rate_ar < cfg.crbm.learning_rate


def test_toml_and_overrides_resolve_with_types(tmp_path):
    toml = tmp_path / "cfg.toml"
    toml.write_text('dtype = "float64"\n[crbm]\nepochs = 7\nsparsity_cost = 0.05\n[fcrbm]\nfactors = 12\n')
    cfg = load_config(toml, overrides=parse_overrides(["crbm.epochs=9", "fcrbm.learning_rate=0.002"]))
    assert cfg.dtype == "float64" and cfg.crbm.epochs == 9 and cfg.crbm.sparsity_cost == 0.05
    assert cfg.fcrbm.factors == 12 and cfg.fcrbm.learning_rate == 0.002
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg
    assert isinstance(cfg.crbm, CRBMConfig)


@pytest.mark.parametrize("settings, match", [
    (["crbm.epoch=3"], "unknown setting 'crbm.epoch'"),
    (["gpu=1"], "unknown setting 'gpu'"),
    (["crbm.epochs=many"], "must be an int"),
    (["crbm.epochs=2.5"], "must be an int"),
    (["fcrbm.momentum=1.5"], r"momentum.*\[0, 1\)"),
    (["dtype=float16"], "dtype"),
    (["crbm.n_hidden=0"], ">= 1"),
    (["noequals"], "key=value"),
    (["fcrbm.rollout_depth=-1"], "rollout_depth.*>= 0"),
    (["fcrbm.rollout_start_fraction=1"], r"rollout_start_fraction.*\[0, 1\)"),
    (["fcrbm.rollout_start=450"], "now fcrbm.rollout_start_fraction"),
    (["fcrbm.rollout_share=1.5"], r"rollout_share.*\[0, 1\]"),
    (["fcrbm.rollout_every=0"], "rollout_every.*>= 1"),
    (["fcrbm.rollout_gibbs_steps=0"], "rollout_gibbs_steps.*>= 1"),
])
def test_bad_settings_raise_config_error(settings, match):
    with pytest.raises(ConfigError, match=match):
        load_config(None, overrides=parse_overrides(settings))


def test_bad_toml_raises_config_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[crbm\nepochs = 3")
    with pytest.raises(ConfigError, match="TOML"):
        load_config(bad)
    bad.write_text("[crbm]\nlearning_rate = 'fast'\n")
    with pytest.raises(ConfigError, match="learning_rate must be a float"):
        load_config(bad)


# ---------------------------------------------------------------------- the command
def test_cli_trains_a_loadable_model_and_records_the_config(corpus_dir, tmp_path, capsys):
    out = tmp_path / "model"
    rc = main(["train", str(corpus_dir), "-o", str(out), "--no-calibrate", "--seed", "3", "--quiet"] + _args(*SETS))
    assert rc == 0, capsys.readouterr().err
    model = GestureModel.load(out)
    assert model.train_config["crbm"]["epochs"] == 4 and model.train_config["fcrbm"]["factors"] == 8
    assert model.training["seed"] == 3 and len(model.training["fcrbm_recon_error"]) == 3
    assert not checkpoint_path(out).exists()              # removed once the model is written


def test_cli_reads_a_toml_config(corpus_dir, tmp_path, capsys):
    toml = tmp_path / "cfg.toml"
    toml.write_text("[crbm]\nepochs = 2\n[fcrbm]\nepochs = 1\n")
    out = tmp_path / "model"
    sets = [s for s in SETS if not s.split("=")[0].endswith("epochs")]
    assert main(["train", str(corpus_dir), "-o", str(out), "--no-calibrate", "--config", str(toml), "--quiet"]
                + _args(*sets)) == 0
    assert GestureModel.load(out).train_config["crbm"]["epochs"] == 2


@pytest.mark.parametrize("extra, match", [
    (["--set", "crbm.bogus=1"], "unknown setting"),
    (["--resume"], "no checkpoint"),
    (["--restarts", "0"], "at least 1"),
    (["--restarts", "2", "--resume"], "without --restarts"),
])
def test_cli_errors_are_one_line_and_write_nothing(corpus_dir, tmp_path, capsys, extra, match):
    out = tmp_path / "model"
    rc = main(["train", str(corpus_dir), "-o", str(out), "--no-calibrate", "--quiet"] + _args(*SETS) + extra)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("error: ") and err.count("\n") == 1 and match in err
    assert not out.exists()


def _pair_corpus(root):
    """A corpus prepared from one synthetic take with its speech (``root / "data"``), every frame."""
    import warnings

    from _synthetic_pairs import _write_pair

    from gesturegen.data.prepare import prepare

    _write_pair(root / "data", "take1", seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prepare(root / "data", root / "corpus", threshold_cm=0.0, progress=False)
    return root / "corpus"


def test_cli_restarts_keep_one_of_the_runs(tmp_path, capsys):
    _pair_corpus(tmp_path)
    out = tmp_path / "model"
    assert main(["train", str(tmp_path / "corpus"), "-o", str(out), "--quiet", "--seed", "7", "--restarts", "2"]
                + _args(*SETS)) == 0
    t = GestureModel.load(out).training
    assert [r["seed"] for r in t["restarts"]] == [7, 8]
    kept = min(t["restarts"], key=lambda r: r["hellinger_speed"])["seed"]
    assert t["selected_seed"] == t["seed"] == kept
    assert f"kept seed {kept} of 2 runs" in capsys.readouterr().out


def test_cli_rejects_a_missing_corpus(tmp_path, capsys):
    assert main(["train", str(tmp_path / "nope"), "-o", str(tmp_path / "m"), "--quiet"]) == 2
    assert "not a corpus folder" in capsys.readouterr().err


def test_autoregressive_learning_rates_reach_only_their_parameters(corpus):
    """``crbm.learning_rate_ar`` steps A only; ``fcrbm.learning_rate_ar`` the past -> visible
    interaction (Av, Ap, Az) only: at 0 those stay at their initial values, the rest learns."""
    frozen = tiny_config(crbm__epochs=3, fcrbm__epochs=3, crbm__learning_rate_ar=0.0, fcrbm__learning_rate_ar=0.0)
    start = train(corpus, frozen.replace({"fcrbm.epochs": 0}), seed=3, progress=False)
    start_c = train(corpus, frozen.replace({"crbm.epochs": 0, "fcrbm.epochs": 0}), seed=3, progress=False)
    end = train(corpus, frozen, seed=3, progress=False)
    np.testing.assert_array_equal(end.stack.crbm.params["A"], start_c.stack.crbm.params["A"])
    assert not np.array_equal(end.stack.crbm.params["W"], start_c.stack.crbm.params["W"])
    for name in ("Av", "Ap", "Az"):
        np.testing.assert_array_equal(end.stack.fcrbm.params[name], start.stack.fcrbm.params[name])
    for name in ("Wv", "Bp", "a"):
        assert not np.array_equal(end.stack.fcrbm.params[name], start.stack.fcrbm.params[name])
    moving = train(corpus, frozen.replace({"crbm.learning_rate_ar": 1e-3, "fcrbm.learning_rate_ar": 1e-3}),
                   seed=3, progress=False)
    assert not np.array_equal(moving.stack.crbm.params["A"], start_c.stack.crbm.params["A"])
    for name in ("Av", "Ap", "Az"):
        assert not np.array_equal(moving.stack.fcrbm.params[name], start.stack.fcrbm.params[name])


# ---------------------------------------------------------------------- reproducibility
def test_seeded_training_is_reproducible(corpus):
    cfg = tiny_config(crbm__epochs=3, fcrbm__epochs=2)
    a, b = train(corpus, cfg, seed=1, progress=False), train(corpus, cfg, seed=1, progress=False)
    c = train(corpus, cfg, seed=2, progress=False)
    for k, v in _params(a).items():
        np.testing.assert_array_equal(v, _params(b)[k])
    assert not np.array_equal(_params(a)["fcrbm_Wv"], _params(c)["fcrbm_Wv"])


class _Stop(Exception):
    pass


# the self-fed histories are recomputed at FCRBM epochs 1 and 3; a stop after epoch 2 resumes
# between two recomputations, from the histories the checkpoint holds
ROLLOUT = {"fcrbm__epochs": 5, "fcrbm__rollout_depth": 2, "fcrbm__rollout_start_fraction": 0.2,
           "fcrbm__rollout_every": 2, "fcrbm__rollout_gibbs_steps": 3}


@pytest.mark.parametrize("stop_layer, stop_epoch, extra", [
    ("crbm", 2, {}), ("crbm", 4, {}), ("fcrbm", 1, {}), ("fcrbm", 2, ROLLOUT), ("fcrbm", 3, ROLLOUT)])
def test_stopped_and_resumed_training_is_bit_identical(corpus, tmp_path, stop_layer, stop_epoch, extra):
    cfg = tiny_config(**{"crbm__epochs": 4, "fcrbm__epochs": 3, "crbm__sparsity_cost": 0.1,
                         "checkpoint_every": 1, **extra})
    whole = train(corpus, cfg, seed=5, progress=False)

    def stop(layer, epoch, err):
        if (layer, epoch) == (stop_layer, stop_epoch):
            raise _Stop

    ckpt = tmp_path / "ckpt"
    with pytest.raises(_Stop):
        train(corpus, cfg, seed=5, progress=False, checkpoint_dir=ckpt, on_epoch=stop)
    resumed = train(corpus, cfg, seed=5, progress=False, checkpoint_dir=ckpt, resume=True)
    for k, v in _params(whole).items():
        np.testing.assert_array_equal(_params(resumed)[k], v, err_msg=k)
    assert resumed.training["crbm_recon_error"] == whole.training["crbm_recon_error"]
    assert resumed.training["fcrbm_recon_error"] == whole.training["fcrbm_recon_error"]


def test_resume_refuses_a_checkpoint_of_other_settings(corpus, tmp_path):
    cfg = tiny_config(crbm__epochs=2, fcrbm__epochs=1)
    ckpt = tmp_path / "ckpt"
    train(corpus, cfg, seed=0, progress=False, checkpoint_dir=ckpt)
    with pytest.raises(ModelError, match="different config"):
        train(corpus, cfg.replace({"crbm.epochs": 3}), seed=0, progress=False, checkpoint_dir=ckpt, resume=True)
    with pytest.raises(ModelError, match="different seed"):
        train(corpus, cfg, seed=1, progress=False, checkpoint_dir=ckpt, resume=True)


def test_cli_resume_continues_an_interrupted_run(corpus_dir, corpus, tmp_path, capsys):
    out = tmp_path / "model"
    cfg = load_config(None, overrides=parse_overrides(SETS + ["checkpoint_every=1"]))

    def stop(layer, epoch, err):
        if layer == "fcrbm" and epoch == 1:
            raise _Stop

    with pytest.raises(_Stop):
        train(corpus, cfg, seed=0, progress=False, checkpoint_dir=checkpoint_path(out), on_epoch=stop)
    args = (["train", str(corpus_dir), "-o", str(out), "--quiet", "--resume", "--no-calibrate"]
            + _args(*SETS, "checkpoint_every=1"))
    assert main(args) == 0, capsys.readouterr().err
    whole = train(corpus, cfg, seed=0, progress=False)
    for k, v in _params(GestureModel.load(out)).items():
        np.testing.assert_array_equal(v, _params(whole)[k], err_msg=k)


def test_cli_calibrates_each_styles_emphasis_on_the_training_speech(tmp_path, capsys):
    _pair_corpus(tmp_path)
    out = tmp_path / "model"
    assert main(["train", str(tmp_path / "corpus"), "-o", str(out), "--quiet"] + _args(*SETS)) == 0
    model = GestureModel.load(out)
    report = model.training["emphasis_calibration"]
    (style,) = model.styles
    chosen = report["styles"][style]["chosen"]
    assert model.emphasis_scale == {style: chosen} and chosen in report["scales"]
    printed = capsys.readouterr().out
    assert f"emphasis strength calibrated on the training speech: {style} x{chosen:g}" in printed
    # the pose spread first: gains within the bound, kept with the model and printed
    gains = model.training["variance_calibration"]["styles"][style]["gain"]
    np.testing.assert_array_equal(model.variance_scaling[style].gain, gains)
    assert 1 / MAX_VARIANCE_GAIN - 1e-12 <= min(gains) and max(gains) <= MAX_VARIANCE_GAIN + 1e-12
    assert f"pose spread calibrated on the training speech: {style} x{min(gains):.2f}-" in printed
    np.testing.assert_array_equal(model.feature_range.low, Corpus.load(tmp_path / "corpus").feature_range()[0])
    (tmp_path / "data" / "take1.wav").unlink()                     # the speech gone: an error before training
    again = tmp_path / "again"
    assert main(["train", str(tmp_path / "corpus"), "-o", str(again), "--quiet"] + _args(*SETS)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "take1.wav" in err[0] and "--no-calibrate" in err[0] and not again.exists()
    assert main(["train", str(tmp_path / "corpus"), "-o", str(again), "--quiet", "--no-calibrate"]
                + _args(*SETS)) == 0
    assert GestureModel.load(again).emphasis_scale == {} and GestureModel.load(again).variance_scaling == {}


def test_cli_matches_the_emphasis_to_the_persons_window_diversity_when_asked(tmp_path, capsys):
    from gesturegen.training.calibration import DIVERSITY_SCALES

    _pair_corpus(tmp_path)
    out = tmp_path / "model"
    assert main(["train", str(tmp_path / "corpus"), "-o", str(out), "--quiet", "--emphasis-target", "diversity"]
                + _args(*SETS)) == 0, capsys.readouterr().err
    report = GestureModel.load(out).training["emphasis_calibration"]
    (got,) = report["styles"].values()
    assert report["target"] == "diversity" and report["scales"] == list(DIVERSITY_SCALES)
    ratios = {r["scale"]: r["diversity_ratio"] for r in got["rows"]}
    assert all(np.isfinite(v) and v > 0 for v in ratios.values())
    assert got["chosen"] == min(ratios, key=lambda c: (abs(np.log(ratios[c])), abs(np.log(c))))
    with pytest.raises(SystemExit) as stop:
        main(["train", str(tmp_path / "corpus"), "-o", str(tmp_path / "no"), "--emphasis-target", "fgd"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and err.startswith("error: ") and err.count("\n") == 1 and "invalid choice" in err
    assert not (tmp_path / "no").exists()


# ---------------------------------------------------------------------- the recipe
TIMINGS = {"seconds"}        # the only entries of model.json that differ between two equal runs


def _without_timings(value):
    if isinstance(value, dict):
        return {k: _without_timings(v) for k, v in value.items() if k not in TIMINGS}
    if isinstance(value, list):
        return [_without_timings(v) for v in value]
    return value


def _same_folders(a, b) -> None:
    """Two model folders hold the same model: every array bit for bit, model.json but for timings."""
    import json

    with np.load(a / "model.npz") as za, np.load(b / "model.npz") as zb:
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:
            assert za[k].dtype == zb[k].dtype, k
            np.testing.assert_array_equal(za[k], zb[k], err_msg=k)
    ja, jb = (json.loads((p / "model.json").read_text()) for p in (a, b))
    assert _without_timings(ja) == _without_timings(jb)


def test_the_command_and_gg_train_give_the_same_model(tmp_path, capsys):
    """``gesturegen train`` is gg.train plus arguments, progress and writing: from the same corpus,
    settings, seed and style model, the same folder (calibrated, a style model attached)."""
    import gesturegen as gg
    from gesturegen.training import train as recipe

    assert gg.train is recipe
    corpus_dir = _pair_corpus(tmp_path)
    corpus = Corpus.load(corpus_dir)
    own = train(corpus, tiny_config(crbm__epochs=2, fcrbm__epochs=2), seed=9, progress=False)
    own_dir = own.save(tmp_path / "own")
    out = tmp_path / "cli"
    assert main(["train", str(corpus_dir), "-o", str(out), "--quiet", "--seed", "4", "--style-model", str(own_dir)]
                + _args(*SETS)) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    config = load_config(None, overrides=parse_overrides(SETS))
    model = gg.train(corpus, config, seed=4, style_models=[own], progress=False)
    model.save(tmp_path / "library")
    _same_folders(out, tmp_path / "library")
    t = model.training
    assert {"variance_calibration", "pause_pose_calibration", "pause_pace_calibration",
            "emphasis_calibration"} <= set(t) and t["emphasis_calibration"]["seconds"] >= 0
    assert list(model.style_models) == list(own.styles)
    (style,) = model.styles
    assert f"emphasis strength calibrated on the training speech: {style} x" in printed


def test_the_recipe_checks_its_inputs_before_training(tmp_path, monkeypatch):
    """A bad argument, style model or missing training speech is an error before any training."""
    from gesturegen.errors import CorpusError
    from gesturegen.training import recipe

    corpus = Corpus.load(_pair_corpus(tmp_path))
    cfg = tiny_config(crbm__epochs=1, fcrbm__epochs=1)
    own = train(corpus, cfg, seed=1, progress=False)

    def no_training(*args, **kwargs):
        raise AssertionError("trained before checking")

    monkeypatch.setattr(recipe, "train_stack", no_training)
    monkeypatch.setattr(recipe, "train_restarts", no_training)
    with pytest.raises(ConfigError, match="at least 1"):
        recipe.train(corpus, cfg, restarts=0)
    with pytest.raises(ConfigError, match="without restarts"):
        recipe.train(corpus, cfg, restarts=2, resume=True)
    with pytest.raises(ConfigError, match="emphasis_target: must be one of speed, diversity, fid_k"):
        recipe.train(corpus, cfg, emphasis_target="fgd")
    with pytest.raises(ConfigError, match=r"style_models\[1\]: a second model for the style 'default'"):
        recipe.train(corpus, cfg, style_models=[own, own], calibrate=False)
    with pytest.raises(ConfigError, match="exactly one style"):
        recipe.train(corpus, cfg, style_models=[own.with_style_model(own)], calibrate=False)
    with pytest.raises(ModelError):
        recipe.train(corpus, cfg, style_models=[tmp_path / "no_model"], calibrate=False)
    (tmp_path / "data" / "take1.wav").unlink()
    with pytest.raises(CorpusError, match="take1.wav.*calibrate=False"):
        recipe.train(corpus, cfg)
