"""Retargeting benchmark: 60 s of 30 fps ZEGGS motion onto each built-in profile, and as GLB.

Targets (docs/design.md, "Retargeting"): retargeting 1800 frames onto a profile in < 0.1 s,
and writing the result as GLB in < 0.1 s, so ``generate --skeleton X -o out.glb`` stays far
above real time. Timed per profile: the whole ``retarget`` call (finding both bodies,
matching, the solve, the Euler channels), the GLB write of its result on the target rig
(``write_motion`` with the rig: units, rest rotations and axes), and the two together, as
``generate`` runs them. The motion is the ZEGGS capture's first 60 s, every joint moving.

    python benchmarks/bench_retarget.py [BVH] [--repeats N] [--json OUT.json]

As a module: ``run_benchmark(path, repeats=...) -> dict`` (used by ``benchmarks/run_all.py``).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from gesturegen.motion.bvh import read_bvh
from gesturegen.motion.profiles import PROFILE_NAMES, profile
from gesturegen.motion.retarget import retarget, source_rig, write_motion

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_bvh import DEFAULT_BVH, machine_info, package_version, report, time_calls, timing_lines  # noqa: E402

SECONDS = 60.0
TARGETS = {"retarget_s": 0.100, "write_glb_s": 0.100}


def _time_profile(motion, source, rig, glb: Path, repeats: int) -> dict:
    out, _ = retarget(motion, rig, source=source)          # warm: profile built, caches filled
    return {"retarget": time_calls(lambda: retarget(motion, rig, source=source), repeats),
            "write_glb": time_calls(lambda: write_motion(glb, out, rig=rig), repeats),
            "retarget+glb": time_calls(lambda: write_motion(glb, retarget(motion, rig, source=source)[0], rig=rig),
                                  repeats)}


def run_benchmark(path: str | os.PathLike | None = None, *, repeats: int = 9,
                  profiles: tuple[str, ...] | None = None) -> dict:
    """Time retargeting 60 s of the clip onto each profile, and writing it as GLB.

    Returns
    -------
    dict
        ``file``, ``n_frames``, ``n_joints``, ``machine``, ``versions``, ``timings``
        (``<profile>/retarget``, ``<profile>/write_glb``, ``<profile>/retarget+glb`` ->
        median_s/min_s/max_s/repeats), ``targets`` and ``meets`` (per profile and measure).
    """
    path = Path(DEFAULT_BVH if path is None else path)
    if not path.exists():
        return {"file": str(path), "skipped": "BVH file not found"}
    motion = read_bvh(path)
    n = min(motion.n_frames, int(round(SECONDS / motion.frame_time)))
    motion = motion.with_values(motion.values[:n])
    source = source_rig(motion)
    names = PROFILE_NAMES if profiles is None else tuple(profiles)
    timings, meets, joints = {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            rig = profile(name)
            timings |= {f"{name}/{k}": v for k, v in _time_profile(motion, source, rig, Path(tmp) / f"{name}.glb",
                                                                     repeats).items()}
            joints[name] = rig.n_joints
            meets[f"{name}/retarget_s"] = timings[f"{name}/retarget"]["median_s"] < TARGETS["retarget_s"]
            meets[f"{name}/write_glb_s"] = timings[f"{name}/write_glb"]["median_s"] < TARGETS["write_glb_s"]
    return {
        "file": str(path),
        "n_frames": motion.n_frames,
        "n_joints": motion.skeleton.n_joints,
        "profiles": list(names),
        "target_joints": joints,
        "machine": machine_info(),
        "versions": {p: package_version(p) for p in ("gesturegen", "numpy", "pygltflib")},
        "timings": timings,
        "targets": dict(TARGETS),
        "meets": meets,
    }


def format_table(result: dict) -> str:
    if "skipped" in result:
        return f"retarget benchmark skipped: {result['skipped']} ({result['file']})"
    lines = [f"retarget benchmark: {result['file']}, first {result['n_frames']} frames, "
             f"{result['n_joints']} joints onto {', '.join(result['profiles'])}",
             *timing_lines(result["timings"], 28)]
    missed = [k for k, v in result["meets"].items() if not v]
    limits = ", ".join(f"{k} < {v * 1e3:.0f} ms" for k, v in result["targets"].items())
    lines.append(f"targets ({limits}): " + ("all met" if not missed else "NOT met: " + ", ".join(missed)))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("bvh", nargs="?", default=None, help="BVH file (default: the ZEGGS clip)")
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--json", metavar="OUT.json", default=None, help="also write the results as JSON")
    args = parser.parse_args(argv)
    result = run_benchmark(args.bvh, repeats=args.repeats)
    return report(result, format_table(result), args.json)


if __name__ == "__main__":
    sys.exit(main())
