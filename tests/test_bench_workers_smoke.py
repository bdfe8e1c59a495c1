"""The workers benchmark still runs end to end (two short files, one run each, a short control
loop). No timing is asserted: speed belongs to the benchmark itself."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_bench_workers_alternates_one_and_two_processes_and_compares_the_bytes(shipped_model, monkeypatch):
    spec = importlib.util.spec_from_file_location("bench_workers", BENCHMARKS / "bench_workers.py")
    bench = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "bench_workers", bench)   # its control loop's processes find it by name
    spec.loader.exec_module(bench)
    out = bench.run(files=(2,), seconds=1.0, workers=2, repeats=1, control_loop=1000)
    x = out["runs"]["2"]
    assert x["byte_identical"] and x["outputs"] == 2 and x["batches"] == 1
    assert x["timings"]["1"]["median_s"] > 0 and x["timings"]["2"]["busy"] > 0
    assert "byte-identical: True" in bench.format_result(out)
