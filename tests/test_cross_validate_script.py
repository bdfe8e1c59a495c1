"""scripts/cross_validate.py on synthetic takes of two styles: per fold the shared model and,
with --style-model, the same model with a model of the style's own; only that style's
figures change."""

from __future__ import annotations

import json
from pathlib import Path

from _scripts import TINY_SETS, load_script
from _synthetic_pairs import _write_pair

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "cross_validate.py"


def _script():
    return load_script(SCRIPT, "cross_validate")


def test_style_models_change_only_their_styles_rows(tmp_path, capsys):
    _write_pair(tmp_path / "data", "067_Speech_2_x_1_0", seed=1)
    _write_pair(tmp_path / "data", "001_Neutral_0_x_1_0", seed=2)
    out = tmp_path / "cv.json"
    assert _script().main(["--data", str(tmp_path / "data"), "--folds", "2", "--fold-s", "2", "--holdout-s", "2",
                           "--fps", "15", "--gen-seeds", "1", "--style-model", "Speech", "--whole-takes",
                           "--json", str(out), *TINY_SETS]) == 0
    printed = capsys.readouterr().out
    assert "15 fps" in printed and "| mean | | Speech own |" in printed
    res = json.loads(out.read_text())
    assert res["fps"] == 15 and res["style_models"] == ["Speech"]
    assert [(r["fold"], r["model"]) for r in res["rows"]] == [(0, "shared"), (0, "Speech own"),
                                                              (1, "shared"), (1, "Speech own")]
    for shared, own in zip(res["rows"][::2], res["rows"][1::2]):
        by_take = {t["style"]: t for t in shared["per_take"]}
        mine = {t["style"]: t for t in own["per_take"]}
        assert set(by_take) == set(mine) == {"Neutral", "Speech"}
        assert mine["Neutral"]["r"] == by_take["Neutral"]["r"]           # the shared model made both
        assert mine["Neutral"]["std_pct"] == by_take["Neutral"]["std_pct"]
        assert mine["Speech"]["std_pct"] != by_take["Speech"]["std_pct"]   # its own model made this one
        assert mine["Speech"]["original_r"] == by_take["Speech"]["original_r"]


def test_the_variance_and_the_limit_rows(tmp_path, capsys):
    _write_pair(tmp_path / "data", "067_Speech_2_x_1_0", seed=1)
    _write_pair(tmp_path / "data", "001_Neutral_0_x_1_0", seed=2)
    out = tmp_path / "cv.json"
    assert _script().main(["--data", str(tmp_path / "data"), "--folds", "1", "--fold-s", "2", "--holdout-s", "2",
                           "--fps", "15", "--gen-seeds", "1", "--whole-takes", "--calibrate-emphasis",
                           "--emphasis-scales", "1.0", "--without-limit", "--variance-gains", "1.1",
                           "--json", str(out), *TINY_SETS]) == 0
    capsys.readouterr()
    res = json.loads(out.read_text())
    assert [r["model"] for r in res["rows"]] == ["shared", "calibrated", "shared, no limit", "calibrated, no limit",
                                                 "variance <= 1.1, calibrated"]
    rows = {r["model"]: r for r in res["rows"]}
    gains = [g for st in rows["variance <= 1.1, calibrated"]["variance"]["styles"].values() for g in st["gain"]]
    assert gains and max(gains) <= 1.1 + 1e-12 and min(gains) >= 1 / 1.1 - 1e-12
    # the limit keeps the tiny model's arms near the training range; without it they go further
    assert rows["shared"]["max_excess_pct"] <= 5.0 + 1e-6
    assert rows["shared, no limit"]["max_excess_pct"] >= rows["shared"]["max_excess_pct"]


def test_a_style_model_is_calibrated_as_the_variance_rows_are(tmp_path, capsys):
    """With --variance-gains, the model with a style model of its own is calibrated as
    ``gesturegen train`` calibrates it (pose spread, pause pose and pace, emphasis; the style's
    own stages in its own model), so that it is the shipped recipe beside the last variance row;
    the shared model's style comes out as in that row."""
    _write_pair(tmp_path / "data", "067_Speech_2_x_1_0", seed=1)
    _write_pair(tmp_path / "data", "001_Neutral_0_x_1_0", seed=2)
    out = tmp_path / "cv.json"
    assert _script().main(["--data", str(tmp_path / "data"), "--folds", "1", "--fold-s", "2", "--holdout-s", "2",
                           "--fps", "15", "--gen-seeds", "1", "--whole-takes", "--emphasis-scales", "1.0",
                           "--variance-gains", "1.1", "--style-model", "Speech", "--json", str(out), *TINY_SETS]) == 0
    capsys.readouterr()
    res = json.loads(out.read_text())
    assert [r["model"] for r in res["rows"]] == ["shared", "variance <= 1.1, calibrated",
                                                 "Speech own, variance <= 1.1, calibrated"]
    _, shared, own = res["rows"]
    assert set(own["variance"]["styles"]) == {"Neutral", "Speech"}
    assert own["variance"]["styles"]["Neutral"] == shared["variance"]["styles"]["Neutral"]
    assert own["variance"]["styles"]["Speech"] != shared["variance"]["styles"]["Speech"]
    by_take = {t["style"]: t for t in shared["per_take"]}
    mine = {t["style"]: t for t in own["per_take"]}
    for key in ("r", "std_pct", "hellinger"):
        assert mine["Neutral"][key] == by_take["Neutral"][key]          # the shared model, calibrated alike
    assert mine["Speech"]["std_pct"] != by_take["Speech"]["std_pct"]
    assert set(own["emphasis_scale"]) == {"Neutral", "Speech"}            # the Speech scale: its own model's
    assert own["emphasis_scale"]["Neutral"] == shared["emphasis_scale"]["Neutral"]
