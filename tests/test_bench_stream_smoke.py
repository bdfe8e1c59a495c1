"""The live-generation benchmark still runs on the shipped model (3 s of speech). No timing is
asserted: speed belongs to the benchmark itself."""

from __future__ import annotations

import math
from pathlib import Path

from _scripts import load_script

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"
HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"


def test_bench_stream_runs_on_the_shipped_model():
    bench = load_script(BENCH_DIR / "bench_stream.py", "bench_stream")
    assert bench.default_model_dir() is not None          # the package ships its default model
    out = bench.run(wav=HELLO, seconds=3.0, chunk_ms=100.0)
    assert out["frames"] == round(3.0 * out["fps"])
    assert out["pushes"] == 30
    assert math.isfinite(out["push_ms"]["max"]) and out["latency_s_max"] > out["delay_s"] > 0
    assert "delay" in bench.format_result(out)
