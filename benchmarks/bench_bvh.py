"""BVH benchmark: reading (against bvhio, in the same run), forward kinematics, writing.

Targets, on the ZEGGS clip (2065 frames, 75 joints, 228 channels):
read >= 10x faster than ``bvhio.readAsHierarchy``; world positions of all frames < 100 ms;
writing < 0.5 s.

    python benchmarks/bench_bvh.py [BVH] [--repeats N] [--peer-repeats N] [--json OUT.json]

As a module: ``run_benchmark(path, repeats=..., peer_repeats=...) -> dict`` (used by
``benchmarks/run_all.py``).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

from gesturegen._atomic import atomic_open
from gesturegen.defaults import data_dir
from gesturegen.motion.bvh import read_bvh, write_bvh
from gesturegen.motion.kinematics import joint_positions

DEFAULT_BVH = data_dir() / "zeggs" / "067_Speech_2_x_1_0.bvh"
TARGETS = {"read_speedup_vs_bvhio": 10.0, "world_positions_s": 0.100, "write_s": 0.5}


def time_calls(fn, repeats: int) -> dict:
    """Median, min and max wall time (s) of ``repeats`` calls of ``fn()`` (the file benchmarks
    bench_gltf and bench_retarget time with it too)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return {"median_s": statistics.median(times), "min_s": min(times), "max_s": max(times),
            "repeats": repeats}


def package_version(package: str) -> str | None:
    """The installed version of ``package``, or None."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def run_benchmark(path: str | os.PathLike | None = None, *, repeats: int = 7,
                  peer_repeats: int = 3) -> dict:
    """Time BVH reading, forward kinematics and writing; bvhio reading when installed.

    Parameters
    ----------
    path : path of the BVH to use (default: the ZEGGS clip in the data folder, ``$GESTUREGEN_DATA``)
    repeats : repetitions of each gesturegen measurement
    peer_repeats : repetitions of the (slow) bvhio read

    Returns
    -------
    dict
        ``file``, ``n_frames``, ``n_joints``, ``n_channels``, ``machine``, ``versions``,
        ``timings`` (name -> median_s/min_s/max_s/repeats), ``read_speedup_vs_bvhio``
        (None without bvhio), ``targets`` and ``meets`` (target name -> bool or None).
    """
    path = Path(DEFAULT_BVH if path is None else path)
    if not path.exists():
        return {"file": str(path), "skipped": "BVH file not found"}
    motion = read_bvh(path)
    skel = motion.skeleton
    wrists = [n for n in ("RightHand", "LeftHand") if n in skel.names] or [skel.names[-1]]
    timings = {
        "read_bvh": time_calls(lambda: read_bvh(path), repeats),
        "world_positions": time_calls(motion.world_positions, repeats),
        "joint_positions_wrists": time_calls(lambda: joint_positions(skel, motion.values, wrists), repeats),
    }
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out.bvh"
        timings["write_bvh"] = time_calls(lambda: write_bvh(out, motion), repeats)
    speedup = None
    try:
        import bvhio
    except ImportError:
        bvhio = None
    if bvhio is not None:
        timings["bvhio.readAsHierarchy"] = time_calls(lambda: bvhio.readAsHierarchy(str(path)), peer_repeats)
        speedup = timings["bvhio.readAsHierarchy"]["median_s"] / timings["read_bvh"]["median_s"]
    meets = {
        "read_speedup_vs_bvhio": None if speedup is None else speedup >= TARGETS["read_speedup_vs_bvhio"],
        "world_positions_s": timings["world_positions"]["median_s"] < TARGETS["world_positions_s"],
        "write_s": timings["write_bvh"]["median_s"] < TARGETS["write_s"],
    }
    return {
        "file": str(path),
        "n_frames": motion.n_frames,
        "n_joints": skel.n_joints,
        "n_channels": skel.n_channels,
        "machine": machine_info(),
        "versions": {p: package_version(p) for p in ("gesturegen", "numpy", "bvhio")},
        "timings": timings,
        "read_speedup_vs_bvhio": speedup,
        "targets": dict(TARGETS),
        "meets": meets,
    }


def timing_lines(timings: dict, width: int) -> list[str]:
    """The table of :func:`time_calls` results (ms), a heading and one line per measurement."""
    lines = [f"{'measurement':<{width}}{'median ms':>11}{'min ms':>10}{'max ms':>10}{'n':>4}"]
    for name, t in timings.items():
        lines.append(f"{name:<{width}}{t['median_s'] * 1e3:>11.1f}{t['min_s'] * 1e3:>10.1f}"
                     f"{t['max_s'] * 1e3:>10.1f}{t['repeats']:>4}")
    return lines


def machine_info() -> dict:
    """What a result says of the machine it was measured on."""
    return {"platform": platform.platform(), "processor": platform.processor(), "cpu_count": os.cpu_count(),
            "python": platform.python_version(),
            "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None}


def report(result: dict, table: str, json_path: str | None) -> int:
    """Print a benchmark's table, write its result as JSON where asked; the exit status (2 when
    it was skipped)."""
    print(table)
    if json_path:
        with atomic_open(json_path, "w") as f:
            json.dump(result, f, indent=2)
    return 0 if "skipped" not in result else 2


def format_table(result: dict) -> str:
    if "skipped" in result:
        return f"BVH benchmark skipped: {result['skipped']} ({result['file']})"
    lines = [f"BVH benchmark: {result['file']} ({result['n_frames']} frames, "
             f"{result['n_joints']} joints, {result['n_channels']} channels)",
             *timing_lines(result["timings"], 26)]
    s = result["read_speedup_vs_bvhio"]
    lines.append("read speed-up vs bvhio.readAsHierarchy: "
                 + ("n/a (bvhio not installed)" if s is None else f"{s:.1f}x (target >= 10x)"))
    lines.append("targets met: " + ", ".join(f"{k}={'n/a' if v is None else ('yes' if v else 'NO')}"
                                             for k, v in result["meets"].items()))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("bvh", nargs="?", default=None, help="BVH file (default: the ZEGGS clip)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--peer-repeats", type=int, default=3)
    parser.add_argument("--json", metavar="OUT.json", default=None, help="also write the results as JSON")
    args = parser.parse_args(argv)
    result = run_benchmark(args.bvh, repeats=args.repeats, peer_repeats=args.peer_repeats)
    return report(result, format_table(result), args.json)


if __name__ == "__main__":
    sys.exit(main())
