"""scripts/stream_quality.py still runs on the ZEGGS pair (one seed): the live table and the
offline one, each with its means. Skips without the data folder
(``gesturegen.defaults.data_dir``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "stream_quality.py"


def test_stream_quality_script_runs(zeggs_bvh, capsys):
    spec = importlib.util.spec_from_file_location("stream_quality", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--data", str(zeggs_bvh.parent), "--seeds", "1"]) == 0
    out = capsys.readouterr().out
    assert "live, 100 ms pushes: mean r" in out and "offline: mean r" in out
    assert out.count("| generated, seed 0 |") == 2
