"""``gesturegen plot-prosody SPEECH.wav [--bvh MOTION.bvh] -o prosody.png``."""

from __future__ import annotations

import argparse
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "plot-prosody",
        help="plot pitch, intensity and (with --bvh) wrist speed over time to a PNG",
        description="Plot the Praat pitch (Hz) and intensity (dB) of SPEECH and, with --bvh, "
                    "the summed speed of both wrists of the motion (cm/s), on one time axis.")
    p.add_argument("speech", metavar="SPEECH", help="speech audio (WAV, FLAC, OGG, MP3)")
    p.add_argument("--bvh", metavar="MOTION.bvh", default=None,
                   help="motion recorded with the speech: adds the wrist-speed panel")
    p.add_argument("-o", "--output", metavar="OUT.png", required=True, help="the PNG to write")
    p.add_argument("--fps", type=float, default=30.0,
                   help="prosody frame rate without --bvh (default 30; with --bvh the motion's)")
    p.add_argument("--wrist-pattern", default=None, metavar="REGEX",
                   help="regular expression for the wrist joint names "
                        "(default '(Right|Left)(Hand|Wrist)')")
    p.add_argument("--pitch-floor", type=float, default=None, metavar="HZ",
                   help="Praat pitch floor in Hz (default 75)")
    p.add_argument("--pitch-ceiling", type=float, default=None, metavar="HZ",
                   help="Praat pitch ceiling in Hz (default 600)")
    p.add_argument("--width", type=int, default=1200, help="image width in pixels (default 1200)")
    p.add_argument("--height", type=int, default=None,
                   help="image height in pixels (default 300 per panel)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..audio.prosody import ProsodyConfig
    from ..render.plot import DEFAULT_WRIST_PATTERN, plot_prosody

    overrides = {k: v for k, v in (("pitch_floor_hz", args.pitch_floor),
                                   ("pitch_ceiling_hz", args.pitch_ceiling)) if v is not None}
    config = ProsodyConfig(**overrides)
    motion = None
    if args.bvh is not None:
        from ..motion.bvh import read_bvh

        motion = read_bvh(args.bvh)
    out = plot_prosody(args.speech, args.output, motion=motion, fps=args.fps, config=config,
                       wrist_pattern=args.wrist_pattern or DEFAULT_WRIST_PATTERN,
                       width_px=args.width, height_px=args.height)
    sys.stderr.write(f"wrote {out}\n")
    return 0
