"""The evaluation benchmark still runs against the metric functions it times (it broke once
when their signature changed). No timing is asserted: speed belongs to the benchmark itself."""

from __future__ import annotations

import math
from pathlib import Path

from _scripts import load_script

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_evaluate.py"


def test_bench_evaluate_runs_on_synthetic_data(tmp_path):
    bench = load_script(BENCH, "bench_evaluate")
    out = bench.run(data_dir=tmp_path / "no_data", repeats=1, n_clips=4)
    assert out["data"].startswith("synthetic")
    for key in ("clip_metrics_s", "whole_metrics_s", "frechet_s", "bootstrap_s"):
        assert math.isfinite(out[key]) and out[key] >= 0.0
