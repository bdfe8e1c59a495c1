"""``gesturegen evaluate-speech SPEECH... [--model MODEL] [--seeds 0 1 2] [--style S] [-o REPORT.md]
[--json REPORT.json]``: what a model's motion does for speech without recorded motion."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from ..errors import ConfigError
from ._switches import add_stage_switches, stage_switches


def register(sub) -> None:
    p = sub.add_parser(
        "evaluate-speech",
        help="synchrony, pauses and range of the motion generated for any speech (no motion needed)",
        description="Generate for each speech file with each seed and measure what needs no recorded "
                    "motion: synchrony of intensity and wrist speed (r at the best lag, and r with the "
                    "speed turned half the clip round as the mismatched reference), how the arms slow "
                    "down and come to rest in pauses, how often a wrist is above the head, and the "
                    "wrist-speed mean and spread. Prints a Markdown table.")
    p.add_argument("speech", nargs="+", help="speech files (WAV, FLAC, OGG, MP3) or folders of them")
    p.add_argument("--model", default=None, help="model folder (default: the shipped model)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], metavar="N",
                   help="generation seeds (default 0 1 2)")
    p.add_argument("--style", default=None, metavar="NAME", help="one of the model's styles (default: its default)")
    add_stage_switches(p)
    p.add_argument("-o", "--output", default=None, metavar="REPORT.md", help="also write the table to a file")
    p.add_argument("--json", default=None, metavar="REPORT.json", help="write the measures as JSON")
    p.add_argument("--plots", default=None, metavar="DIR",
                   help="write two pictures per file: DIR/<speech>.png, pitch, intensity and the wrist speed "
                        "of the first seed's motion over time with the pauses shaded, and "
                        "DIR/<speech>-hands.png, the distributions of hand height and spread of every "
                        "seed's motion beside the model's training motion")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._atomic import atomic_open
    from ..defaults import default_model_path
    from ..evaluation.speech_only import format_speech_report, speech_report
    from ..generation.files import find_speech
    from ..models import GestureModel

    for out in (args.output, args.json, args.plots):
        if out is not None and not Path(out).parent.resolve().is_dir():
            raise ConfigError(out, "cannot write there: the folder does not exist")
    files = [str(p) for p in find_speech(args.speech)]
    model = GestureModel.load(args.model if args.model else default_model_path())
    style = model.resolve_style(args.style, option="--style")
    options = stage_switches(args)
    tracks: dict = {}
    rows = speech_report(model, files, seeds=args.seeds, style=style, tracks=tracks, **options)
    reference, kept_from = model.motion_reference(style)
    table = format_speech_report(rows, reference, label=kept_from)
    sys.stdout.write(table + "\n")
    if args.output is not None:
        with atomic_open(args.output) as f:
            f.write(table + "\n")
    if args.plots is not None:
        _plots(model, files, rows, tracks, reference, kept_from, Path(args.plots))
    if args.json is not None:
        with atomic_open(args.json) as f:
            json.dump({"model": str(args.model or "default"), "style": style,
                       "training_motion": reference, "training_motion_of": kept_from,
                       "rows": [asdict(r) for r in rows]}, f, indent=1,
                      allow_nan=True)
    return 0


def _plots(model, files, rows, tracks: dict, reference: dict | None, kept_from: str, folder: Path) -> None:
    """The two pictures per speech file (see ``--plots``), from the motion the table measured."""
    from ..render.plot import plot_hands, plot_prosody

    folder.mkdir(exist_ok=True)
    per_file = len(rows) // len(files)                  # rows come by file, then seed
    for k, f in enumerate(files):
        name, seeds = Path(f).name, rows[k * per_file:(k + 1) * per_file]
        first = tracks[(k, seeds[0].seed)]
        plot_prosody(first["prosody"], folder / f"{Path(f).stem}.png", motion=first["motion"],
                     pauses=first["pause"],                                # as the table measured them
                     title=f"{name}: the model's motion, seed {seeds[0].seed}")
        runs = [(f"seed {r.seed}", tracks[(k, r.seed)]["height"], tracks[(k, r.seed)]["spread"],
                 r.above_head_share) for r in seeds]
        plot_hands(runs, folder / f"{Path(f).stem}-hands.png", reference=reference, reference_label=kept_from,
                   rest_height=model.arm_space.rest_height,
                   title=f"{name}: where the hands are, the model's motion beside {kept_from}")
