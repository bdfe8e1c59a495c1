"""The many-files and training-under-load benchmarks still run end to end (a few short files,
two epochs). No timing is asserted: speed belongs to the benchmarks themselves."""

from __future__ import annotations

from _scripts import load_script


def _load(name: str):
    return load_script(f"benchmarks/{name}.py")


def test_bench_batch_runs_one_by_one_and_on_all_cores():
    bench = _load("bench_batch")
    out = bench.run(files=3, seconds=1.0, cluster=False)
    assert out["speech_s"] == 3.0
    assert out["one_by_one"]["seconds"] > 0 and out["all_cores"]["seconds"] > 0
    assert "one by one" in bench.format_result(out)


def test_bench_train_load_runs_alone_and_beside_a_competitor(zeggs_bvh):
    bench = _load("bench_train_load")
    out = bench.run(epochs=2, defaults_too=False)
    x = out["one_thread"]
    assert x["blas_threads"] == 1 and x["alone_s"] > 0 and x["beside_competitor_s"] > 0
    assert "beside" in bench.format_result(out)
