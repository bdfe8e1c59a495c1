"""The server benchmark's latency phase still runs (one real-time connection, 2 s of speech, a
server subprocess with threads). No timing is asserted: speed belongs to the benchmark itself."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from _scripts import load_script

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"
HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"


def test_bench_serve_latency_phase_runs():
    bench = load_script(BENCH_DIR / "bench_serve.py", "bench_serve")
    if bench.default_model_dir() is None:
        pytest.skip("the package has no default model")
    from gesturegen.serve.client import encode

    samples, sr, _ = bench.speech_samples(HELLO, seconds=2.0)
    p = bench.latency_phase(encode(samples, "float32"), sr, 1, host_args=bench._host_args("threads", None))
    from gesturegen.models import GestureModel

    fps = GestureModel.load(bench.default_model_dir()).fps
    assert p["complete"] == 1 and p["frames"] == round(2.0 * fps) and p["host"] == "threads"
    assert 0 < p["latency_median_s"] <= p["latency_p99_s"] <= p["latency_max_s"] < math.inf
    assert p["share_of_real_time"] > 0 and p["audio_s"] == pytest.approx(2.0)
    text = bench.format_result({"speech": "x", "chunk_ms": 100.0, "cpu_count": 2, "load_average_start": [1.0],
                                "phases": {"one": p}})
    assert "latency median" in text and "1/1 complete" in text


def test_bench_serve_counts_vmc_bundles():
    """With --vmc, the phase says what the server sent and what arrived at the counting socket."""
    bench = load_script(BENCH_DIR / "bench_serve.py", "bench_serve")
    if bench.default_model_dir() is None:
        pytest.skip("the package has no default model")
    from gesturegen.serve.client import encode

    samples, sr, _ = bench.speech_samples(HELLO, seconds=2.0)
    sink = bench.VmcSink()
    try:
        p = bench.latency_phase(encode(samples, "float32"), sr, 1, host_args=bench._host_args("threads", None),
                                vmc=sink)
    finally:
        sink.close()
    v = p["vmc"]
    assert p["complete"] == 1 and v["bundles"] == p["frames"] and v["dropped"] == 0 and v["errors"] == 0
    assert v["received"] == v["bundles"] and v["not_bundles"] == 0
    assert f"VMC {p['frames']} bundles sent, {p['frames']} arrived" in bench.format_result(
        {"speech": "x", "chunk_ms": 100.0, "cpu_count": 2, "load_average_start": [1.0], "phases": {"one": p}})
