"""Calibrating a style's emphasis strength on training speech: on the ZEGGS Speech take the
shipped model's motion is calmer than the person's, so the calibration makes its strokes
stronger and brings the speed spread nearer the person's. Skips without the data
folder (``gesturegen.defaults.data_dir``)."""

from __future__ import annotations

import numpy as np
import pytest
from _synthetic_pairs import quiet_build
from conftest import ZEGGS_BVH, _need

from gesturegen.training.calibration import calibrate_emphasis, format_calibration


@pytest.fixture(scope="module")
def speech_corpus():
    return quiet_build([_need(ZEGGS_BVH).parent], holdout_s=20.0, fps=15.0, segments="whole")


def test_a_calm_style_gets_stronger_strokes(shipped_model, speech_corpus):
    model, report = calibrate_emphasis(speech_corpus, shipped_model, scales=(1.0, 1.3, 1.6), seeds=(0,),
                                       max_excess_pct=100.0, target="speed")
    assert list(report["styles"]) == ["Speech"]            # the only style with training speech here
    rows = {r["scale"]: r for r in report["styles"]["Speech"]["rows"]}
    chosen = report["styles"]["Speech"]["chosen"]
    assert chosen == min(rows, key=lambda c: rows[c]["hellinger_speed"])
    assert rows[1.0]["speed_std_ratio"] < 0.9                # calmer than the person at the plain setting
    assert chosen > 1.0
    assert abs(np.log(rows[chosen]["speed_std_ratio"])) < abs(np.log(rows[1.0]["speed_std_ratio"]))
    assert model.emphasis_scale == {**shipped_model.emphasis_scale, "Speech": chosen}      # Neutral as it was
    assert f"| Speech | {chosen:g} (chosen) |" in format_calibration(report)

    excess = [r["max_excess_pct"] for r in report["styles"]["Speech"]["rows"]]
    assert excess == sorted(excess) and excess[-1] > excess[0]    # stronger strokes reach further out


def test_no_scale_beyond_the_range_bound_is_chosen(shipped_model, speech_corpus):
    _, free = calibrate_emphasis(speech_corpus, shipped_model, scales=(1.3, 1.6), seeds=(0,), max_excess_pct=100.0,
                                 target="speed")
    rows = free["styles"]["Speech"]["rows"]
    bound = (rows[0]["max_excess_pct"] + rows[1]["max_excess_pct"]) / 2      # between the two scales' excess
    _, bounded = calibrate_emphasis(speech_corpus, shipped_model, scales=(1.3, 1.6), seeds=(0,), max_excess_pct=bound,
                                    target="speed")
    assert bounded["styles"]["Speech"]["chosen"] == 1.3
    model, none = calibrate_emphasis(speech_corpus, shipped_model, scales=(1.3, 1.6), seeds=(0,), max_excess_pct=0.0,
                                     target="speed")
    assert none["styles"]["Speech"]["chosen"] == 1.0 and model.emphasis_scale["Speech"] == 1.0


def test_the_diversity_target_keeps_the_scale_whose_windows_vary_as_the_persons(shipped_model, speech_corpus):
    scales = (1.0, 1.8, 2.6)
    model, report = calibrate_emphasis(speech_corpus, shipped_model, scales=scales, seeds=(0,))   # the default
    got = report["styles"]["Speech"]
    rows = {r["scale"]: r for r in got["rows"]}
    ratios = [rows[c]["diversity_ratio"] for c in scales]
    assert report["target"] == "diversity" and got["person_diversity"] > 0
    assert ratios == sorted(ratios) and ratios[-1] > 1.2 * ratios[0]     # stronger strokes, more varied windows
    assert got["chosen"] == min(scales, key=lambda c: abs(np.log(rows[c]["diversity_ratio"])))
    assert model.emphasis_scale["Speech"] == got["chosen"]
    assert all(np.isfinite(r["fid_k"]) and r["fid_k"] >= 0 for r in got["rows"])
    assert "| diversity / the person's | FID_k |" in format_calibration(report)

    _, by_fid = calibrate_emphasis(speech_corpus, shipped_model, scales=scales, seeds=(0,), target="fid_k")
    again = {r["scale"]: r for r in by_fid["styles"]["Speech"]["rows"]}
    assert again == rows                                    # the same grid, seeded alike: only the choice differs
    assert by_fid["styles"]["Speech"]["chosen"] == min(scales, key=lambda c: rows[c]["fid_k"])


def test_the_windows_are_2_s_two_frames_apart_and_a_held_pose_has_no_diversity(speech_corpus):
    from gesturegen.evaluation import beats as BT
    from gesturegen.evaluation.armbody import ArmBody
    from gesturegen.training.calibration import _window_kinetics

    body = ArmBody.from_arm_space(speech_corpus.arm_space)
    values = [speech_corpus.arm_space.merge(speech_corpus.arm_degrees(s.motion))
              for s in speech_corpus.train_segments(paired=True)]
    feats = _window_kinetics(body, values, float(speech_corpus.fps))
    # 30-frame windows (2 s at 15 fps), every second start; 3 kinetic features per arm joint
    assert feats.shape == (sum(-(-(v.shape[0] - 29) // 2) for v in values), 18)
    assert BT.feature_diversity(feats) > 0
    frozen = _window_kinetics(body, [np.repeat(v[:1], v.shape[0], axis=0) for v in values], float(speech_corpus.fps))
    assert BT.feature_diversity(frozen) == pytest.approx(0.0, abs=1e-9)     # a held pose: every window the same


def test_an_unknown_target_is_refused(shipped_model, speech_corpus):
    with pytest.raises(ValueError, match="target must be one of speed, diversity, fid_k"):
        calibrate_emphasis(speech_corpus, shipped_model, scales=(1.0,), seeds=(0,), target="fgd")


def test_the_held_out_check_reports_the_hand_height_beside_the_persons(shipped_model, speech_corpus):
    from gesturegen.data.summary import above_head_share
    from gesturegen.evaluation.quality import format_quality, holdout_quality
    from gesturegen.motion.kinematics import joint_positions

    q = holdout_quality(speech_corpus, shipped_model, seeds=(0,))
    space = speech_corpus.arm_space
    (seg,) = speech_corpus.holdout_segments()
    pos = joint_positions(space.skeleton, seg.full_motion, [*space.wrist_joints, "Head"])     # the person's own body
    person = 100 * above_head_share(pos[:, :2], pos[:, 2])
    assert q["reference"]["original"]["above_head_pct"] == pytest.approx(person, abs=1e-9)
    assert person > 20.0                      # the held-out end of 067 is high-handed
    assert 0.0 <= q["seeds"][0]["above_head_pct"] <= 100.0
    assert "| hand above head % |" in format_quality(q) and f"| {person:.1f} |" in format_quality(q)
