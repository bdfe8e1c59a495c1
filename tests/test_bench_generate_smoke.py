"""The generation benchmark still runs end to end on the shipped model (a short speech, one
repetition), including its Gibbs-steps sweep. No timing is asserted: speed belongs to the
benchmark itself."""

from __future__ import annotations

import math
from pathlib import Path

from _scripts import load_script

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_generate.py"
HELLO = Path(__file__).resolve().parents[1] / "examples" / "hello.wav"


def test_bench_generate_runs_on_the_shipped_model():
    bench = load_script(BENCH, "bench_generate")
    assert bench.default_model_dir() is not None          # the package ships its default model
    out = bench.run(wav=HELLO, seconds=3.0, reps=1, batch=2)
    assert out["n_frames"] == round(3.0 * out["fps"])
    sweep = out["gibbs_steps_sweep"]
    assert sorted(int(k) for k in sweep) == sorted((*bench.OTHER_STEPS, bench.GIBBS_STEPS))
    flops = [sweep[str(k)]["mflop_per_frame"] for k in sorted(int(k) for k in sweep)]
    assert all(a < b for a, b in zip(flops, flops[1:]))          # more steps, more work
    for v in sweep.values():
        assert math.isfinite(v["ms_per_frame"]) and v["ms_per_frame"] > 0
    assert "steps" in bench.format_result(out)
