"""The glTF benchmark still runs on the ZEGGS clip (one repetition). No timing is asserted:
speed belongs to the benchmark itself."""

from __future__ import annotations

from pathlib import Path

from _scripts import load_script

BENCH_DIR = Path(__file__).resolve().parents[1] / "benchmarks"


def test_bench_gltf_runs(zeggs_bvh):
    bench = load_script(BENCH_DIR / "bench_gltf.py", "bench_gltf")
    out = bench.run_benchmark(zeggs_bvh, repeats=1)
    assert out["n_frames"] == 1800 and out["n_joints"] == 75
    assert set(out["timings"]) >= {"write_glb", "write_gltf", "animation_samples"}
    assert out["glb_bytes"] < out["gltf_bytes"]
    assert "write_glb" in bench.format_table(out)
