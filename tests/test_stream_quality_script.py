"""scripts/stream_quality.py still runs on the ZEGGS pair (one seed): the live table and the
offline one, each with its means. Skips without the data folder
(``gesturegen.defaults.data_dir``)."""

from __future__ import annotations

from pathlib import Path

from _scripts import load_script

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "stream_quality.py"


def test_stream_quality_script_runs(zeggs_bvh, capsys):
    script = load_script(SCRIPT, "stream_quality")
    assert script.main(["--data", str(zeggs_bvh.parent), "--seeds", "1"]) == 0
    out = capsys.readouterr().out
    assert "live, 100 ms pushes: mean r" in out and "offline: mean r" in out
    assert out.count("| generated, seed 0 |") == 2
