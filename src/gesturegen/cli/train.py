"""``gesturegen train CORPUS -o MODEL``: train the HFCRBM on a prepared corpus."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .._atomic import check_output_dir
from ..errors import GestureGenError


def register(sub) -> None:
    p = sub.add_parser("train", help="train the gesture model (CRBM then FCRBM) on a prepared corpus",
                       description="Train the HFCRBM on a corpus written by `gesturegen prepare`. "
                                   "Checkpoints go to MODEL.ckpt beside the output; --resume continues "
                                   "a stopped run from there.")
    p.add_argument("corpus", metavar="CORPUS", help="corpus folder (from `gesturegen prepare`)")
    p.add_argument("-o", "--output", required=True, metavar="MODEL", help="model folder to write")
    p.add_argument("--config", metavar="CFG.toml", help="training settings (TOML; sections [crbm], [fcrbm])")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE",
                   help="override one setting, e.g. crbm.epochs=300 (repeatable)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--restarts", type=int, default=1, metavar="N",
                   help="train N times (seeds SEED .. SEED+N-1) and keep the run whose motion on the "
                        "training speech is closest to the real motion (wrist-speed Hellinger, mean of "
                        "three generation seeds); "
                        "default 1. Restarted runs keep no checkpoint")
    p.add_argument("--style-model", dest="style_models", action="append", default=[], metavar="MODEL_DIR",
                   help="a model trained on one style's takes alone (`gesturegen train` of a corpus "
                        "prepared from them); it generates that style, the model trained here the "
                        "others (repeatable, one per style)")
    p.add_argument("--no-calibrate", action="store_true",
                   help="calibrate neither the spread of each style's poses, nor the pose it settles in during "
                        "long pauses, nor how much it slows in pauses, nor its emphasis strength on the "
                        "training speech (gesturegen.evaluation.calibration): the model's poses as they come, "
                        "every style resting in the corpus's rest pose at the default pace, every emphasis "
                        "strength 1")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in MODEL.ckpt")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def checkpoint_path(model_path: str | os.PathLike) -> Path:
    """Where ``train`` keeps the checkpoint of a run writing ``model_path``."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.name + ".ckpt")


def run(args) -> int:
    from ..data.corpus import Corpus
    from ..models import GestureModel, load_config, parse_overrides, train

    out = Path(args.output)
    check_output_dir(out)           # fail now, not after training
    if args.restarts < 1:
        raise GestureGenError("--restarts", f"must be at least 1, got {args.restarts}")
    if args.restarts > 1 and args.resume:
        raise GestureGenError("--resume", "continues one stopped run; use it without --restarts")
    config = load_config(args.config, overrides=parse_overrides(args.settings))
    corpus = Corpus.load(args.corpus)
    style_models = _style_models(args.style_models, corpus)      # fail now, not after training
    if not args.no_calibrate:
        _check_speech(corpus)
    ckpt = checkpoint_path(out)
    if args.restarts > 1:
        from ..evaluation.restarts import train_restarts

        model: GestureModel = train_restarts(corpus, config, seeds=range(args.seed, args.seed + args.restarts),
                                             progress=not args.quiet)
    else:
        model = train(corpus, config, seed=args.seed, progress=not args.quiet,
                      checkpoint_dir=ckpt, resume=args.resume)
    for sub in style_models:
        model = model.with_style_model(sub)
    if not args.no_calibrate:
        import numpy as np

        from ..evaluation.calibration import calibrate

        model, reports = calibrate(corpus, model)
        model.training["variance_calibration"] = reports["variance"]
        model.training["pause_pose_calibration"] = reports["pause_pose"]
        model.training["pause_pace_calibration"] = reports["pause_pace"]
        model.training["emphasis_calibration"] = report = reports["emphasis"]
        spread = ", ".join(f"{st} x{min(got['gain']):.2f}-{max(got['gain']):.2f} (median "
                           f"{float(np.median(got['gain'])):.2f})" for st, got in reports["variance"]["styles"].items())
        if spread:
            print(f"pose spread calibrated on the training speech: {spread}")
        held = ", ".join(f"{st} with the higher wrist at {got['higher_wrist']:.0f}"
                         for st, got in reports["pause_pose"]["styles"].items() if "higher_wrist" in got)
        if held:
            print(f"pause pose learned from the training speech's long pauses: {held}")
        paces = ", ".join(f"{st} x{got['chosen']:g}" for st, got in reports["pause_pace"]["styles"].items())
        if paces:
            print(f"pause pace calibrated on the training speech: {paces}")
        chosen = ", ".join(f"{st} x{got['chosen']:g}" for st, got in report["styles"].items())
        if chosen:
            print(f"emphasis strength calibrated on the training speech: {chosen}")
    model.save(out)
    shutil.rmtree(ckpt, ignore_errors=True)
    t = model.training
    if "restarts" in t:
        print(f"kept seed {t['selected_seed']} of {len(t['restarts'])} runs")
    errors = ", ".join(f"{name} {t[f'{name}_recon_error'][-1]:.4g}" for name in ("crbm", "fcrbm")
                       if t[f"{name}_recon_error"])
    print(f"model written to {out} ({t['seconds']:.0f} s; final reconstruction error {errors or 'n/a'})")
    return 0


def _style_models(paths: list[str], corpus) -> list:
    """The ``--style-model`` folders, loaded and checked against ``corpus`` before training."""
    from ..models import GestureModel
    from ..models.model import style_model_problem

    out, seen = [], {}
    for path in paths:
        sub = GestureModel.load(path)
        problem = style_model_problem(sub, styles=corpus.styles, fps=corpus.fps, arm_space=corpus.arm_space,
                                      other="the corpus")
        if problem:
            raise GestureGenError(path, problem)
        style = sub.styles[0]
        if style in seen:
            raise GestureGenError(path, f"a second model for the style {style!r} (the first: {seen[style]})")
        seen[style] = path
        out.append(sub)
    return out


def _check_speech(corpus) -> None:
    """The calibration generates for the corpus's training speech: its files must still be
    where ``prepare`` found them (checked before training)."""
    paired = {seg.recording for seg in corpus.train_segments(paired=True)}
    for r in corpus.recordings:
        if r.stem in paired and (r.audio_path is None or not Path(r.audio_path).is_file()):
            raise GestureGenError(r.audio_path or r.stem, "the corpus's training speech is needed to calibrate "
                                                          "the pose spread and emphasis strength and is not "
                                                          "there; put it back, or train with --no-calibrate")
