"""The pause pose per style (``gesturegen.training.calibration.calibrate_pause_pose``): a
style whose person holds the arms raised through a long pause settles there, a style whose
person lowers them rests low; generation, offline and live, and the model files keep it."""

from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf
from _models_synthetic import tiny_config
from _synthetic_pairs import SR, SRC_FPS, _bvh_text, _motion_values, _tone_bursts, quiet_build

from gesturegen.errors import ConfigError, ModelError
from gesturegen.generation import generate, stream_motion
from gesturegen.models import GestureModel, train
from gesturegen.training.calibration import calibrate_pause_pose, format_pause_pose

SPEECH = [(1.0, 4.0), (8.0, 11.5)]          # a 4 s pause between the two phrases
HOLDER, LOWERER = "067_Speech_2_x_1_0", "001_Neutral_0_x_1_0"
RAISED_DEG = -120.0                          # RightArm.Zrotation with the arm raised to the side


def _pair(folder, stem, *, motion_spans, seed):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{stem}.bvh").write_text(_bvh_text(_motion_values(seed, spans=motion_spans), SRC_FPS))
    sf.write(folder / f"{stem}.wav", _tone_bursts(SPEECH), SR)


@pytest.fixture(scope="module")
def styles(tmp_path_factory):
    root = tmp_path_factory.mktemp("pause_pose")
    _pair(root / "holds", HOLDER, motion_spans=[(0.5, 11.8)], seed=1)      # arms up through the pause
    _pair(root / "lowers", LOWERER, motion_spans=SPEECH, seed=2)           # arms down in it
    corpus = quiet_build([root / "holds", root / "lowers"], holdout_s=0.4, segments="whole", fps=15.0)
    model = train(corpus, tiny_config(crbm__epochs=20, fcrbm__epochs=20), seed=0, progress=False)
    calibrated, report = calibrate_pause_pose(corpus, model)
    return corpus, model, calibrated, report


def _channel(model, name: str) -> int:
    return list(model.channel_names).index(name)


def test_each_style_settles_where_its_person_does(styles):
    corpus, model, calibrated, report = styles
    k = _channel(model, "RightArm.Zrotation")
    assert set(calibrated.pause_pose) == {"Speech", "Neutral"}
    # the holder's pose is the raised arm (the wiggle of +-8 degrees averages out), the
    # lowerer's the hanging one, as the shared rest pose is
    assert calibrated.pause_pose["Speech"][k] == pytest.approx(RAISED_DEG, abs=6.0)
    assert calibrated.pause_pose["Neutral"][k] == pytest.approx(0.0, abs=6.0)
    assert corpus.arm_space.rest_arms[k] == pytest.approx(0.0, abs=6.0)
    speech, neutral = report["styles"]["Speech"], report["styles"]["Neutral"]
    assert speech["long_pauses"] == neutral["long_pauses"] == 1
    assert speech["higher_wrist"] > neutral["higher_wrist"] + 30
    assert neutral["higher_wrist"] == pytest.approx(report["rest_higher_wrist"], abs=5.0)
    assert "Speech: 1 long pauses" in format_pause_pose(report)
    # the uncalibrated model rests every style in the shared pose
    assert model.pause_pose == {}
    assert np.array_equal(model.rest_pose("Speech"), corpus.arm_space.rest_arms)


def test_each_pause_counts_once_however_long(tmp_path):
    # a take that opens in a stance of its own (arms raised for 4.5 s before the first words)
    # and lowers them in its two shorter pauses between phrases: the stance has the most
    # frames, but it is one pause of three, so the pose is the lowered one
    speech = [(4.5, 6.0), (8.0, 9.0), (11.0, 11.8)]
    folder = tmp_path / "take"
    folder.mkdir()
    raised = [(0.0, 6.0), (8.0, 9.0), (11.0, 11.8)]
    (folder / f"{HOLDER}.bvh").write_text(_bvh_text(_motion_values(3, spans=raised), SRC_FPS))
    sf.write(folder / f"{HOLDER}.wav", _tone_bursts(speech), SR)
    corpus = quiet_build([folder], holdout_s=0.1, segments="whole", fps=15.0)
    model = train(corpus, tiny_config(crbm__epochs=5, fcrbm__epochs=5), seed=0, progress=False)
    calibrated, report = calibrate_pause_pose(corpus, model)
    assert report["styles"]["Speech"]["long_pauses"] == 3
    k = _channel(model, "RightArm.Zrotation")
    assert calibrated.pause_pose["Speech"][k] == pytest.approx(0.0, abs=10.0)     # lowered, as in two of three


def test_a_style_without_long_pauses_keeps_the_shared_rest_pose(styles):
    corpus, model, _, _ = styles
    none, report = calibrate_pause_pose(corpus, model, min_s=60.0)
    assert none.pause_pose == {} and "keeps the shared rest pose" in format_pause_pose(report)


def test_generation_in_silence_comes_to_the_style_pose_offline_and_live(styles):
    _, _, model, _ = styles
    k = _channel(model, "RightArm.Zrotation")
    audio = np.zeros(int(4.0 * SR), dtype=np.float32)                   # 4 s of digital silence
    for style in ("Speech", "Neutral"):
        pose = model.pause_pose[style]
        offline = generate(model, audio, sr=SR, seed=0, style=style, fps=model.fps)
        live = stream_motion(model, audio, sr=SR, piece_s=0.1, seed=0, style=style, correlation="random")
        for m in (offline, live):
            arm = m.values[int(1.5 * m.fps):, model.arm_space.channel_index[k]]
            assert np.all(np.abs(arm - pose[k]) < 2.0), (style, arm.min(), arm.max())


def test_the_pause_pose_travels_with_the_model(styles, tmp_path):
    _, _, model, _ = styles
    back = GestureModel.load(model.save(tmp_path / "m"))
    assert set(back.pause_pose) == set(model.pause_pose)
    for style, pose in model.pause_pose.items():
        assert np.array_equal(back.pause_pose[style], pose)
    line = next(x for x in _info(tmp_path / "m").splitlines() if x.startswith("pauses "))
    assert "Speech settles with the higher wrist at" in line and "the shared rest pose" in line
    # a model written before the pause pose existed (format 4, no entry) loads without one; a
    # pose of the wrong length is refused at loading
    import json

    meta = json.loads((tmp_path / "m" / "model.json").read_text())
    assert meta["format_version"] == 6 and sorted(meta["pause_pose"]) == ["Neutral", "Speech"]
    meta["format_version"] = 4
    del meta["pause_pose"]
    (tmp_path / "m" / "model.json").write_text(json.dumps(meta))
    assert GestureModel.load(tmp_path / "m").pause_pose == {}
    meta["pause_pose"] = {"Speech": [0.0, 1.0]}
    (tmp_path / "m" / "model.json").write_text(json.dumps(meta))
    with pytest.raises(ModelError, match="model.json.*finite arm channels"):
        GestureModel.load(tmp_path / "m")
    cleared = model.with_pause_pose({"Speech": None})
    assert set(cleared.pause_pose) == {"Neutral"} and "Speech" in model.pause_pose
    with pytest.raises(ConfigError, match="unknown style|not a style|Nope"):
        model.with_pause_pose({"Nope": model.pause_pose["Speech"]})
    with pytest.raises(ConfigError, match="finite arm channels"):
        model.with_pause_pose({"Speech": np.zeros(3)})


def _info(path) -> str:
    from gesturegen.models.info import format_model_info, model_info

    return format_model_info(model_info(path))


def test_pause_pace_follows_how_much_the_person_slows_in_pauses(styles):
    """The holder's arms wiggle through the pause as in speech, the lowerer's hang still, and
    the person's ratios say so; a faster pace moves the holder's generated arms more in the
    pauses; each chosen pace is the grid's nearest to the person's ratio. (The tiny model
    hardly moves in speech, so its ratios are far above any person's: only their order and
    the choice are checked.)"""
    from gesturegen.generation import generation_options
    from gesturegen.training.calibration import calibrate_pause_pace, format_pause_pace

    corpus, _, posed, _ = styles
    paced, report = calibrate_pause_pace(corpus, posed, paces=(0.3, 0.6, 1.0), seeds=(0,))
    speech, neutral = report["styles"]["Speech"], report["styles"]["Neutral"]
    assert speech["person_pause_ratio"] > 2 * neutral["person_pause_ratio"]
    ratios = [r["pause_ratio"] for r in speech["rows"]]
    assert ratios == sorted(ratios) and ratios[-1] > 1.2 * ratios[0]
    for got in (speech, neutral):
        gap = {r["pace"]: abs(np.log(r["pause_ratio"] / got["person_pause_ratio"])) for r in got["rows"]}
        assert gap[got["chosen"]] == min(gap.values())
    assert "| Speech |" in format_pause_pace(report)
    # generation reads the style's pace; the model files keep it
    assert generation_options(paced, style="Speech").stages["retime"].slow == paced.pause_pace["Speech"]
    assert generation_options(posed, style="Speech").stages["retime"].slow == 0.3
    with pytest.raises(ConfigError, match=r"\(0, 1\]"):
        paced.with_pause_pace({"Speech": 1.5})


def test_the_pause_pace_travels_with_the_model(styles, tmp_path):
    _, _, posed, _ = styles
    paced = posed.with_pause_pace({"Speech": 0.7})
    back = GestureModel.load(paced.save(tmp_path / "m"))
    assert back.pause_pace == {"Speech": 0.7}
    assert "pace        Speech x0.7 of real time in quiet frames" in _info(tmp_path / "m")
