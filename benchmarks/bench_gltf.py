"""glTF benchmark: writing 60 s of 30 fps motion on the 75-joint ZEGGS skeleton as GLB.

Target: one GLB (skeleton, capsule body, animation) of 1800 frames in < 0.1 s. Timed: the
whole ``write_gltf`` (bytes on disk, atomically), and its parts: the animation samples
(Euler channels -> float32 quaternions) and the document's encoding by pygltflib; the
``.gltf`` (JSON, embedded buffer) beside it, and, for reference, ``write_bvh`` of the same.
The motion is the ZEGGS capture's first 60 s, every joint moving.

    python benchmarks/bench_gltf.py [BVH] [--repeats N] [--json OUT.json]

As a module: ``run_benchmark(path, repeats=...) -> dict`` (used by ``benchmarks/run_all.py``).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from gesturegen.motion.bvh import read_bvh, write_bvh
from gesturegen.motion.gltf import animation_samples, encode_document, skeleton_document, write_gltf

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_bvh import DEFAULT_BVH, machine_info, package_version, report, time_calls, timing_lines  # noqa: E402

SECONDS = 60.0
TARGETS = {"write_glb_s": 0.100}


def run_benchmark(path: str | os.PathLike | None = None, *, repeats: int = 15) -> dict:
    """Time writing 60 s of the clip as GLB (and its parts, and .gltf, and BVH).

    Returns
    -------
    dict
        ``file``, ``n_frames``, ``n_joints``, ``glb_bytes``, ``machine``, ``versions``,
        ``timings`` (name -> median_s/min_s/max_s/repeats), ``targets`` and ``meets``.
    """
    path = Path(DEFAULT_BVH if path is None else path)
    if not path.exists():
        return {"file": str(path), "skipped": "BVH file not found"}
    motion = read_bvh(path)
    n = min(motion.n_frames, int(round(SECONDS / motion.frame_time)))
    motion = motion.with_values(motion.values[:n])
    doc, data = skeleton_document(motion)
    timings = {"animation_samples": time_calls(lambda: animation_samples(motion, position_scale=0.01), repeats),
               "skeleton_document": time_calls(lambda: skeleton_document(motion), repeats),
               "encode_glb": time_calls(lambda: encode_document(doc, data, binary=True), repeats)}
    with tempfile.TemporaryDirectory() as tmp:
        glb, gltf, bvh = Path(tmp) / "m.glb", Path(tmp) / "m.gltf", Path(tmp) / "m.bvh"
        timings["write_glb"] = time_calls(lambda: write_gltf(glb, motion), repeats)
        timings["write_gltf"] = time_calls(lambda: write_gltf(gltf, motion), repeats)
        timings["write_bvh"] = time_calls(lambda: write_bvh(bvh, motion), max(3, repeats // 5))
        sizes = {"glb_bytes": glb.stat().st_size, "gltf_bytes": gltf.stat().st_size, "bvh_bytes": bvh.stat().st_size}
    return {
        "file": str(path),
        "n_frames": motion.n_frames,
        "n_joints": motion.skeleton.n_joints,
        **sizes,
        "machine": machine_info(),
        "versions": {p: package_version(p) for p in ("gesturegen", "numpy", "pygltflib")},
        "timings": timings,
        "targets": dict(TARGETS),
        "meets": {"write_glb_s": timings["write_glb"]["median_s"] < TARGETS["write_glb_s"]},
    }


def format_table(result: dict) -> str:
    if "skipped" in result:
        return f"glTF benchmark skipped: {result['skipped']} ({result['file']})"
    lines = [f"glTF benchmark: {result['file']}, first {result['n_frames']} frames, {result['n_joints']} joints; "
             f"GLB {result['glb_bytes'] / 1e6:.2f} MB, .gltf {result['gltf_bytes'] / 1e6:.2f} MB, "
             f"BVH {result['bvh_bytes'] / 1e6:.2f} MB",
             *timing_lines(result["timings"], 22)]
    lines.append("targets met: " + ", ".join(f"{k}={'yes' if v else 'NO'} (< {result['targets'][k] * 1e3:.0f} ms)"
                                             for k, v in result["meets"].items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("bvh", nargs="?", default=None, help="BVH file (default: the ZEGGS clip)")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--json", metavar="OUT.json", default=None, help="also write the results as JSON")
    args = parser.parse_args(argv)
    result = run_benchmark(args.bvh, repeats=args.repeats)
    return report(result, format_table(result), args.json)


if __name__ == "__main__":
    sys.exit(main())
