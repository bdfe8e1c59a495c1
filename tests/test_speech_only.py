"""Speech-only evaluation (``gesturegen evaluate-speech``): on a synthetic voice with long
pauses the shipped model's arms slow down and come to rest in the pauses, its speed follows
the loudness better than the same speed turned half the clip round, and the command writes
its table and JSON or fails with one line."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
import soundfile as sf

from gesturegen.evaluation.speech_only import format_speech_report, speech_report

SR = 16000


def phrases(n_phrases=3, speech_s=3.0, pause_s=2.5, seed=0) -> np.ndarray:
    """A harmonic voice (f0 gliding 110-150 Hz) in syllables at ~4 Hz, phrases between silences."""
    rng = np.random.default_rng(seed)
    parts = [np.zeros(int(0.5 * SR), np.float32)]
    for _ in range(n_phrases):
        t = np.arange(int(speech_s * SR)) / SR
        f0 = 130 + 20 * np.sin(2 * math.pi * 0.7 * t + rng.uniform(0, 6))
        phase = 2 * math.pi * np.cumsum(f0) / SR
        voice = sum(np.sin(k * phase) / k for k in range(1, 8))
        syll = np.clip(np.sin(2 * math.pi * rng.uniform(3.5, 4.5) * t), 0, None) ** 0.7
        loud = 0.6 + 0.4 * np.sin(2 * math.pi * 0.5 * t + rng.uniform(0, 6)) ** 2
        parts.append((0.1 * voice * syll * loud).astype(np.float32))
        parts.append(np.zeros(int(pause_s * SR), np.float32))
    return np.concatenate(parts)


@pytest.fixture(scope="module")
def model(shipped_model):
    return shipped_model


def test_pauses_slow_the_arms_and_bring_them_to_rest(model):
    x = phrases()
    tracks = {}
    rows = speech_report(model, [(x, SR)], seeds=(0, 1), tracks=tracks)
    assert [r.seed for r in rows] == [0, 1] and rows[0].seconds == pytest.approx(x.size / SR)
    for r in rows:
        assert 0.25 < r.pause_share < 0.6                 # 2.5 s of every 5.5 s, and the lead-in
        assert r.long_pauses == 3
        assert r.pause_speed_ratio < 1.0                  # slower in the pauses (ZEGGS people: 0.3-0.5)
        assert r.long_pauses_to_rest >= 2 / 3
        assert r.above_head_share < 0.05
    assert np.mean([r.r for r in rows]) > np.mean([r.r_shifted for r in rows]) + 0.2
    # without the pause and emphasis stage the same model moves on through the pauses
    free = speech_report(model, [(x, SR)], seeds=(0, 1), retime=False, rest=False, emphasis=False)
    assert np.mean([r.pause_speed_ratio for r in free]) > np.mean([r.pause_speed_ratio for r in rows])
    for r in rows:                                      # the hands of the ZEGGS speaker, in cm
        assert 80 < r.height_median < 160 and 10 < r.spread_median < 120
        kept = tracks[(0, r.seed)]                       # the tracks behind the row, for pictures
        assert np.median(kept["height"]) == pytest.approx(r.height_median)
        assert np.median(kept["spread"]) == pytest.approx(r.spread_median)
        assert kept["pause"].mean() == pytest.approx(r.pause_share, abs=0.01)
    table = format_speech_report(rows)
    assert table.count("\n") == 4 and "| **speech 1** | mean |" in table
    ref = model.corpus_summary.get("motion_reference")
    if ref:                                             # a model that keeps its training motion's hands
        assert format_speech_report(rows, ref).splitlines()[-1].startswith("| the training motion |")


def test_cli_table_json_and_bad_input(tmp_path):
    wav = tmp_path / "voice.wav"
    sf.write(wav, phrases(n_phrases=1), SR)
    out, js = tmp_path / "report.md", tmp_path / "report.json"
    run = subprocess.run([sys.executable, "-m", "gesturegen", "evaluate-speech", str(wav), "--seeds", "3",
                          "-o", str(out), "--json", str(js), "--plots", str(tmp_path / "plots")],
                         capture_output=True, text=True)
    if run.returncode == 2 and "default model" in run.stderr:
        pytest.skip("the package has no default model")
    assert run.returncode == 0, run.stderr
    assert "| voice.wav | 3 |" in run.stdout and out.read_text() == run.stdout
    rows = json.loads(js.read_text())["rows"]
    assert len(rows) == 1 and rows[0]["seed"] == 3 and rows[0]["long_pauses"] == 1
    for name in ("voice.png", "voice-hands.png"):                 # prosody and speed; where the hands are
        png = (tmp_path / "plots" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    for bad, what in ((tmp_path / "missing.wav", "does not exist"),):
        run = subprocess.run([sys.executable, "-m", "gesturegen", "evaluate-speech", str(bad), "--json",
                              str(tmp_path / "x.json")], capture_output=True, text=True)
        assert run.returncode == 2 and run.stderr.startswith("error: ") and what in run.stderr
        assert run.stderr.count("\n") == 1 and not (tmp_path / "x.json").exists()


def test_the_model_keeps_each_styles_training_motion_beside_all_of_it(two_styles):
    from gesturegen.data.summary import HEAD_JOINT, hand_measures
    from gesturegen.motion.kinematics import joint_positions

    _, corpus, model = two_styles
    space = corpus.arm_space
    styles = {r.stem: r.style for r in corpus.recordings}
    kept = {}
    for style in ("Speech", "Neutral"):
        # the reference of one style is the hand measures of that style's training frames alone
        arms = np.concatenate([space.decode(s.motion) for s in corpus.train_segments() if styles[s.recording] == style])
        pos = joint_positions(space.skeleton, space.merge(arms), [*space.wrist_joints, HEAD_JOINT])
        expected = hand_measures(pos[:, :2], pos[:, 2])
        kept[style], label = model.motion_reference(style)
        assert label == f"the {style} style's training motion"
        np.testing.assert_allclose(kept[style]["higher_wrist_height"], expected["higher_wrist_height"], rtol=1e-9)
        np.testing.assert_allclose(kept[style]["wrist_spread"], expected["wrist_spread"], rtol=1e-9)
    # the synthetic styles move differently, so their references differ; without a style, all of it
    assert not np.allclose(kept["Speech"]["higher_wrist_height"], kept["Neutral"]["higher_wrist_height"])
    every, label = model.motion_reference(None)
    assert every == model.corpus_summary["motion_reference"] and label == "the training motion of all 2 styles"
    assert model.motion_reference("Nope")[1] == "the training motion of all 2 styles"
