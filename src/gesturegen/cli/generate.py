"""``gesturegen generate SPEECH.wav [MORE.wav ...] -o OUT.bvh|.glb|.gltf|.vrma|OUTDIR``: the product's main job."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..defaults import GIBBS_STEPS
from ..errors import ConfigError
from ._switches import add_stage_switches, stage_switches
from .retarget import add_target_options, retargeting_from_args

MOTION_SUFFIXES = (".bvh", ".glb", ".gltf", ".vrma")   # gesturegen.motion.formats (not imported: --help stays fast)


def correlation_arg(text: str, *, curves: bool = True):
    """argparse type of ``--correlation``: 'sample', 'random', a number in [-1, 1], or (with
    ``curves``) the path of a .csv/.txt/.npy curve file."""
    if text in ("sample", "random"):
        return text
    try:
        value = float(text)
    except ValueError:
        path = Path(text)
        if curves and path.suffix.lower() in (".csv", ".txt", ".npy"):
            return path
        raise argparse.ArgumentTypeError(
            f"{text!r} is not 'sample', 'random', a number in [-1, 1]"
            + (", or a .csv/.npy curve file" if curves else "")) from None
    if not -1.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"correlation {value} is outside [-1, 1]")
    return value


def _load_curve(path: Path):
    import numpy as np

    if not path.is_file():
        raise ConfigError(path, "correlation curve file does not exist")
    try:
        if path.suffix.lower() == ".npy":
            curve = np.load(path, allow_pickle=False)
        else:
            curve = np.loadtxt(path, delimiter=",", ndmin=1)
    except (ValueError, OSError) as exc:
        raise ConfigError(path, f"cannot read a correlation curve ({exc}); expected rows of 1 or 4 numbers") from None
    return curve


def register(sub) -> None:
    p = sub.add_parser("generate", help="turn speech into arm-gesture animation (BVH or glTF, optional MP4 preview)",
                       description="Generate arm gestures for one or more speech files with the shipped "
                                   "default model or a model folder from `gesturegen train`. With one "
                                   "input, -o names the motion file: .bvh, .glb or .gltf (glTF 2.0 with a "
                                   "simple body, metres) or .vrma (VRM Animation); with several (or a folder, "
                                   "or a .txt manifest listing files), -o is a folder that gets <stem>.bvh "
                                   "(--format for another type; and <stem>.mp4 with --video), using every core "
                                   "or a Dask cluster; a bad file is reported and the others are still written.")
    p.add_argument("speech", nargs="+", help="speech files (WAV, FLAC, OGG, MP3), folders of them, or .txt "
                                             "manifests (one path per line)")
    p.add_argument("-o", "--output", required=True,
                   help="motion file, .bvh, .glb, .gltf or .vrma (one input), or folder (several)")
    p.add_argument("--format", choices=[s.lstrip(".") for s in MOTION_SUFFIXES], default=None,
                   help="with several inputs: the type of the files written into the folder (default bvh)")
    p.add_argument("--model", help="model folder (default: the shipped model)")
    p.add_argument("--video", nargs="?", const=True, default=None, metavar="OUT.mp4",
                   help="also write a stick-figure preview with the speech; without a path (or with "
                        "several inputs) it goes beside the BVH as <stem>.mp4")
    p.add_argument("--seed", type=int, default=0, help="random seed; the same seed gives the same motion (default 0)")
    p.add_argument("--correlation", type=correlation_arg, default=None, metavar="X",
                   help="how closely motion follows prosody: 'sample' (drawn from training stretches "
                        "whose prosody matches the speech; default), 'random' (drawn uniformly from the "
                        "training data, the paper's choice; the default with --live), a number in "
                        "[-1, 1], or a CSV/NPY curve with one row per frame (1 or 4 columns)")
    p.add_argument("--live", action="store_true",
                   help="make the motion as live generation would (gesturegen.GestureStream): the "
                        "speech pushed in 100 ms pieces, at most 0.38 s behind it (15 fps); correlation "
                        "'random' or a number")
    p.add_argument("--style", default=None, metavar="NAME",
                   help="the style to gesture in, for a model trained on several (`gesturegen info MODEL_DIR` "
                        "lists them); default: the model's default style")
    p.add_argument("--initial-pose", metavar="POSE.bvh",
                   help="seed pose (first frames of a BVH of the training skeleton)")
    p.add_argument("--gibbs-steps", type=int, default=GIBBS_STEPS,
                   help="top-layer Gibbs steps per frame (default %(default)s)")
    p.add_argument("--fps", type=float, default=None, metavar="F",
                   help="frame rate of the BVH and video (default: that of the motion the model learned "
                        "from; a 15 fps model's frames are interpolated to it)")
    add_stage_switches(p)
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="with several inputs: worker processes (default: one per core)")
    p.add_argument("--batch-size", type=int, default=None, metavar="N",
                   help="with several inputs: utterances whose chains run together (default 16)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="with several inputs: run them on a Dask cluster, e.g. tcp://host:8786 (needs "
                        "gesturegen[cluster]); the outputs are written here")
    add_target_options(p, required=False)
    p.add_argument("--quiet", action="store_true", help="no progress bar, no joint map")
    p.set_defaults(func=run)


def _render_preview(motion, speech, out_mp4) -> None:
    """The preview of one generated file (run in the worker that generated it)."""
    from ..render.video import render_video

    render_video([motion], out_mp4, audio=speech, progress=False)


def _is_bulk(speech: list[str], output: str) -> bool:
    out = Path(output)
    return (len(speech) > 1 or out.is_dir() or output.endswith(("/", "\\"))
            or any(Path(s).is_dir() or Path(s).suffix.lower() == ".txt" for s in speech))


def _outputs(speech: list[str], output: str, video,
             fmt: str | None = None) -> tuple[list[tuple[Path, Path | None]], Path | None]:
    """The (motion file, MP4 or None) path of every input, and the output folder when -o names one."""
    out = Path(output)
    many = _is_bulk(speech, output)
    if many:
        if out.exists() and not out.is_dir():
            raise ConfigError(out, "with several inputs -o must be a folder")
        stems = [Path(s).stem for s in speech]
        if len(set(stems)) != len(stems):
            raise ConfigError(out, "two inputs share a file stem; their outputs would overwrite each other")
        suffix = f".{fmt or 'bvh'}"
        return [(out / f"{st}{suffix}", (out / f"{st}.mp4") if video else None) for st in stems], out
    if fmt is not None:
        raise ConfigError("--format", "applies to several inputs; with one, the suffix of -o says the type")
    if out.suffix.lower() not in MOTION_SUFFIXES:
        raise ConfigError(out, f"the output file must end in {', '.join(MOTION_SUFFIXES)} (or name a folder)")
    vid = None if not video else (out.with_suffix(".mp4") if video is True else Path(video))
    return [(out, vid)], None


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..defaults import default_model_path
    from ..generation import generate_many, generation_options
    from ..generation.stages import finish_stream
    from ..models import GestureModel
    from ..motion.formats import write_motion
    from ..render.video import render_video

    bulk = _is_bulk(args.speech, args.output)
    if not bulk and (args.cluster or args.workers is not None or args.batch_size is not None):
        raise ConfigError("--cluster" if args.cluster else "--workers" if args.workers is not None else "--batch-size",
                          "applies to several inputs (give several files, a folder or a manifest, and -o a folder)")
    if bulk:
        from ..generation.files import find_speech

        args.speech = [str(p) for p in find_speech(args.speech)]
    pairs, out_dir = _outputs(args.speech, args.output, args.video, args.format)
    if args.cluster and args.live:
        raise ConfigError("--cluster", "live generation runs on this machine; leave out --live or --cluster")
    for s in args.speech:
        if not bulk and not Path(s).is_file():
            raise ConfigError(s, "speech file does not exist")
    # every output must be writable before any work, so a failure leaves nothing behind
    for target in {p.parent for pair in pairs for p in pair if p is not None}:
        folder = target.parent if target == out_dir else target
        if not folder.is_dir():
            raise ConfigError(target, "cannot write there: the folder does not exist")
        if not os.access(folder, os.W_OK):
            raise ConfigError(target, "cannot write there: the folder is not writable")
    correlation = args.correlation if args.correlation is not None else "random" if args.live else "sample"
    if args.live and (correlation == "sample" or isinstance(correlation, Path)):
        raise ConfigError("--correlation", "live generation takes 'random' or a number: the prosody-matched "
                                           "draw and curves need the speech ahead")
    model_dir = args.model if args.model else default_model_path()
    model = GestureModel.load(model_dir)
    correlation = _load_curve(correlation) if isinstance(correlation, Path) else correlation
    # every option checked once, before any work; the style's own model where it has one
    options = generation_options(model, style=args.style, option="--style", correlation=correlation,
                                 initial_pose=args.initial_pose, gibbs_steps=args.gibbs_steps, fps=args.fps,
                                 **stage_switches(args))
    # --skeleton (or a .vrma output): the target, its map printed, checked on one frame before any work
    retargeting = retargeting_from_args(args, model.skeleton, [out for out, _ in pairs])
    if any(out.suffix.lower() == ".vrma" for out, _ in pairs):
        from ..motion.vrma import check_vrm_skeleton

        check_vrm_skeleton(model.skeleton if retargeting is None else retargeting.rig.skeleton, path=pairs[0][0])
    model = options.model_for(model)
    if bulk and not args.live:
        return _run_bulk(args, model, pairs, out_dir, options=options, retargeting=retargeting)
    if args.live:
        from ..generation import stream_motion

        motions = [finish_stream(stream_motion(model, s, seed=args.seed, options=options), options.stages)
                   for s in args.speech]
    else:
        motions = generate_many(model, args.speech, seeds=[args.seed] * len(args.speech), options=options)
    if out_dir is not None:
        out_dir.mkdir(exist_ok=True)      # checked above: its parent exists and is writable
    bar = tqdm(total=len(pairs), desc="writing", unit="file", disable=args.quiet or len(pairs) < 2,
               file=sys.stderr)
    for speech, motion, (bvh, mp4) in zip(args.speech, motions, pairs):
        if mp4 is not None:       # the video first: it is the step more likely to fail
            render_video([motion], mp4, audio=speech, progress=not args.quiet and len(pairs) == 1)
        if retargeting is None:
            write_motion(bvh, motion)
            on = ""
        else:
            retargeting.write(bvh, motion)
            on = f", on {retargeting.rig.name}"
        print(f"{bvh}  ({motion.n_frames} frames, {motion.duration_s:.2f} s at {motion.fps:g} fps{on})")
        if mp4 is not None:
            print(mp4)
        bar.update(1)
    bar.close()
    return 0


def _run_bulk(args, model, pairs, out_dir: Path, *, options, retargeting=None) -> int:
    """Several inputs: batches over this machine's cores or a Dask cluster; each output is
    written as its batch finishes; a bad file is reported at the end and the rest are written."""
    from tqdm import tqdm

    from ..generation.files import FileJob, FileOptions, generate_files
    from ..generation.pool import BATCH_SIZE

    options = FileOptions(options, render=_render_preview if args.video else None, retarget=retargeting)
    batch_size = BATCH_SIZE if args.batch_size is None else args.batch_size
    jobs = [FileJob(s, s, bvh, mp4, args.seed) for s, (bvh, mp4) in zip(args.speech, pairs)]
    out_dir.mkdir(exist_ok=True)      # checked above: its parent exists and is writable
    bar = tqdm(total=len(jobs), desc="generating", unit="file", disable=args.quiet, file=sys.stderr)

    def report(r) -> None:
        if r.error is None:
            for path in r.outputs:
                bar.write(f"{path}" + (f"  ({r.n_frames} frames, {r.duration_s:.2f} s at {r.fps:g} fps)"
                                       if Path(path).suffix in MOTION_SUFFIXES else ""), file=sys.stdout)
        bar.update(1)

    try:
        if args.cluster:
            from ..generation.cluster import generate_files_on_cluster

            results = generate_files_on_cluster(model, jobs, address=args.cluster, options=options,
                                                batch_size=batch_size, on_result=report)
        else:
            results = generate_files(model, jobs, options=options, batch_size=batch_size, workers=args.workers,
                                     on_result=report)
    finally:
        bar.close()
    failed = [r for r in results if r.error is not None]
    for r in failed:                  # stderr: one line per bad file; the summary on stdout
        where = r.error.path if r.error.path is not None else r.job.name
        sys.stderr.write(f"error: {where}: {r.error.message}\n")
    print(f"{len(results) - len(failed)} of {len(results)} files generated into {out_dir}"
          + (f"; {len(failed)} failed (listed on stderr)" if failed else ""))
    return 2 if failed else 0
