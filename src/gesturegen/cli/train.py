"""``gesturegen train CORPUS -o MODEL``: train the HFCRBM on a prepared corpus.

The recipe (training or restarts, style models, calibrations, their reports) is
:func:`gesturegen.training.train`; this module adds the arguments, the progress lines and the
writing of the model folder and its checkpoint."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .._atomic import check_output_dir
from ..defaults import EMPHASIS_TARGET, EMPHASIS_TARGETS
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
                        "training speech (gesturegen.training.train): the model's poses as they come, "
                        "every style resting in the corpus's rest pose at the default pace, every emphasis "
                        "strength 1")
    p.add_argument("--emphasis-target", choices=EMPHASIS_TARGETS, default=EMPHASIS_TARGET,
                   help="what each style's stroke strength is matched to on the training speech: how "
                        "much the person's 2 s windows differ from each other (diversity, the default), "
                        "their wrist-speed histogram (speed, as earlier versions calibrated), or the windows' "
                        "kinetic features (fid_k, their Fréchet distance)")
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in MODEL.ckpt")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def checkpoint_path(model_path: str | os.PathLike) -> Path:
    """Where ``train`` keeps the checkpoint of a run writing ``model_path``."""
    model_path = Path(model_path)
    return model_path.with_name(model_path.name + ".ckpt")


def run(args) -> int:
    from ..data.corpus import Corpus
    from ..models import load_config, parse_overrides
    from ..training import train

    out = Path(args.output)
    check_output_dir(out)           # fail now, not after training
    if args.restarts < 1:
        raise GestureGenError("--restarts", f"must be at least 1, got {args.restarts}")
    if args.restarts > 1 and args.resume:
        raise GestureGenError("--resume", "continues one stopped run; use it without --restarts")
    config = load_config(args.config, overrides=parse_overrides(args.settings))
    corpus = Corpus.load(args.corpus)
    ckpt = checkpoint_path(out)
    model = train(corpus, config, seed=args.seed, restarts=args.restarts, style_models=args.style_models,
                  calibrate=not args.no_calibrate, progress=not args.quiet, checkpoint_dir=ckpt,
                  resume=args.resume, emphasis_target=args.emphasis_target)
    for line in _calibration_summary(model.training):
        print(line)
    model.save(out)
    shutil.rmtree(ckpt, ignore_errors=True)
    t = model.training
    if "restarts" in t:
        print(f"kept seed {t['selected_seed']} of {len(t['restarts'])} runs")
    errors = ", ".join(f"{name} {t[f'{name}_recon_error'][-1]:.4g}" for name in ("crbm", "fcrbm")
                       if t[f"{name}_recon_error"])
    print(f"model written to {out} ({t['seconds']:.0f} s; final reconstruction error {errors or 'n/a'})")
    return 0


def _calibration_summary(training: dict) -> list[str]:
    """One line per calibration that chose something, from its report in ``model.training``."""
    import numpy as np

    def styles(key):
        return training.get(key, {}).get("styles", {}).items()

    parts = (("pose spread calibrated on the training speech",
              [f"{st} x{min(got['gain']):.2f}-{max(got['gain']):.2f} (median {float(np.median(got['gain'])):.2f})"
               for st, got in styles("variance_calibration")]),
             ("pause pose learned from the training speech's long pauses",
              [f"{st} with the higher wrist at {got['higher_wrist']:.0f}"
               for st, got in styles("pause_pose_calibration") if "higher_wrist" in got]),
             ("pause pace calibrated on the training speech",
              [f"{st} x{got['chosen']:g}" for st, got in styles("pause_pace_calibration")]),
             ("emphasis strength calibrated on the training speech",
              [f"{st} x{got['chosen']:g}" for st, got in styles("emphasis_calibration")]))
    return [f"{what}: {', '.join(items)}" for what, items in parts if items]
