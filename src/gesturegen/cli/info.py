"""``gesturegen info FILE.bvh [--json]``: what a BVH file holds."""

from __future__ import annotations

import argparse
import json
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "info",
        help="summarise a BVH file (joints, channels, frames, fps, duration, bounding box)",
        description="Read a BVH file and print its joints, channels, frame count, frame rate, "
                    "duration and the world-space bounding box of all joints over all frames "
                    "(file units).")
    p.add_argument("file", metavar="FILE.bvh", help="the BVH file")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..motion.info import bvh_info, format_info

    info = bvh_info(args.file)
    sys.stdout.write((json.dumps(info, indent=2) if args.json else format_info(info)) + "\n")
    return 0
