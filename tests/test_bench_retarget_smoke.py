"""The retargeting benchmark still runs on the ZEGGS clip (one repetition, two profiles). No
timing is asserted: speed belongs to the benchmark itself."""

from __future__ import annotations

from pathlib import Path

from _scripts import load_script

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


def test_bench_retarget_runs(zeggs_bvh, tmp_path):
    bench = load_script(BENCH_DIR / "bench_retarget.py", "bench_retarget")
    out = bench.run_benchmark(zeggs_bvh, repeats=1, profiles=("mixamo", "unreal"))
    assert out["n_frames"] == 1800 and out["n_joints"] == 75
    assert set(out["timings"]) == {f"{p}/{m}" for p in ("mixamo", "unreal") for m in ("retarget", "write_glb",
                                                                                     "retarget+glb")}
    assert set(out["meets"]) == {f"{p}/{m}" for p in ("mixamo", "unreal") for m in ("retarget_s", "write_glb_s")}
    table = bench.format_table(out)
    assert "mixamo/retarget" in table and "targets" in table
    assert bench.main([str(zeggs_bvh), "--repeats", "1", "--json", str(tmp_path / "r.json")]) == 0
    assert (tmp_path / "r.json").stat().st_size > 0
