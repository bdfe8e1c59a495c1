"""scripts/cross_validate.py --extra-takes / --voices: a take that trains in every fold whole,
in its own style, and speech without motion measured for every fold's model."""

from __future__ import annotations

import json
from pathlib import Path

import soundfile as sf
from _scripts import TINY_SETS, load_script
from _synthetic_pairs import GESTURES, SR, _tone_bursts, _write_pair

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "cross_validate.py"


def _script():
    return load_script(SCRIPT, "cross_validate")


def test_extra_take_trains_whole_and_voices_are_measured(tmp_path, capsys):
    _write_pair(tmp_path / "data", "067_Speech_2_x_1_0", seed=1)
    extra = _write_pair(tmp_path / "more", "second_person", seed=3)
    (tmp_path / "voices").mkdir()
    for k in range(2):
        sf.write(tmp_path / "voices" / f"v{k}.wav", _tone_bursts(GESTURES, duration_s=6.0, f0_hz=150 + 50 * k), SR)
    hello = tmp_path / "hello.wav"
    sf.write(hello, _tone_bursts(GESTURES, duration_s=5.0), SR)
    out = tmp_path / "cv.json"
    assert _script().main(["--data", str(tmp_path / "data"), "--folds", "1", "--fold-s", "2", "--holdout-s", "2",
                           "--fps", "15", "--gen-seeds", "1", "--whole-takes", "--extra-takes", str(extra),
                           "--extra-style", "Second", "--voices", str(tmp_path / "voices"), str(hello),
                           "--voice-styles", "Second", "Absent", "--json", str(out), *TINY_SETS]) == 0
    printed = capsys.readouterr().out
    res = json.loads(out.read_text())
    (row,) = res["rows"]
    # the extra take is no validation take: only 067's block is measured
    assert [t["take"] for t in row["per_take"]] == ["067_Speech_2_x_1_0__val"]
    assert set(row["voice_r"]) == {"voices", "hello", "voices @ Second", "hello @ Second"}
    assert all(-1 <= v <= 1 for v in row["voice_r"].values())
    assert "| shared | voices @ Second |" in printed
    assert res["extra_takes"] == [str(extra)] and res["extra_style"] == "Second"
