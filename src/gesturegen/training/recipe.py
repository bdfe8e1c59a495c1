"""The one training recipe, read top to bottom: train (or restart), attach the style models,
calibrate each style's stages on its training speech, and keep every report in the model.

``gesturegen train`` and ``scripts/train_default_model.py`` call :func:`train` and add only
their arguments, progress and writing; :func:`gesturegen.train` is this function.

1. The stack (:func:`gesturegen.models.train`), one run from ``seed``; or, with
   ``restarts=N``, N runs from seeds ``seed .. seed+N-1`` of which the one whose motion on
   the training speech is closest to the real motion is kept
   (:func:`~gesturegen.training.restarts.train_restarts`).
2. The style models (:meth:`gesturegen.models.GestureModel.with_style_model`): each
   generates its one style, the model trained here the others.
3. The calibrations on the training speech, in the order generation applies them
   (:func:`gesturegen.training.calibration.calibrate`): each style's pose spread, pause
   pose, pause pace and emphasis strength. Their reports go to ``model.training``
   (``variance_calibration``, ``pause_pose_calibration``, ``pause_pace_calibration``,
   ``emphasis_calibration``, the last with the calibration's ``seconds``).

Everything that can be checked before training is (the arguments, the style models against
the corpus, the training speech the calibration needs), so that a bad input costs no
training time.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from ..data.corpus import Corpus
from ..defaults import EMPHASIS_TARGET, EMPHASIS_TARGETS
from ..errors import ConfigError, CorpusError
from ..models.config import TrainConfig
from ..models.model import GestureModel, style_model_problem
from ..models.train import train as train_stack
from .calibration import calibrate as calibrate_stages
from .restarts import train_restarts

# model.training key of each calibration's report (the model card reads them there)
CALIBRATION_REPORTS = {"variance": "variance_calibration", "pause_pose": "pause_pose_calibration",
                       "pause_pace": "pause_pace_calibration", "emphasis": "emphasis_calibration"}


def train(corpus: Corpus, config: TrainConfig | None = None, *, seed: int = 0, restarts: int = 1,
          style_models: Sequence[GestureModel | str | os.PathLike] = (), calibrate: bool = True,
          progress: bool = True, checkpoint_dir: str | os.PathLike | None = None, resume: bool = False,
          on_epoch: Callable[[str, int, float], None] | None = None,
          emphasis_target: str = EMPHASIS_TARGET) -> GestureModel:
    """Train the model that generation loads from a prepared corpus, as ``gesturegen train`` does.

    Parameters
    ----------
    corpus : Corpus
        From :func:`gesturegen.prepare` (or ``Corpus.load``).
    config : TrainConfig, optional
        The stack's training settings; the package defaults when omitted.
    seed : int
        The training seed (the first of the restarts' seeds).
    restarts : int
        Training runs, from seeds ``seed .. seed + restarts - 1``; the one most human on the
        training speech is kept (:func:`~gesturegen.training.restarts.train_restarts`). At
        least 1.
    style_models : sequence of GestureModel or model folder paths
        Models of one style each, trained on that style's takes alone, attached to the
        trained model (one per style); checked against the corpus before training.
    calibrate : bool
        Calibrate each style's pose spread, pause pose, pause pace and emphasis strength on
        the corpus's training speech, whose files must be where ``prepare`` found them
        (checked before training). False: the model's poses as they come, every style resting
        in the corpus's rest pose at the default pace, every emphasis strength 1.
    progress : bool
        A progress bar per layer (and one line per restart) on stderr.
    checkpoint_dir : path, optional
        Where a single run (``restarts == 1``) keeps its checkpoint; restarted runs keep none.
    resume : bool
        Continue the single run stopped in ``checkpoint_dir``.
    on_epoch : callable(layer, epoch, recon_error), optional
        Called after every epoch of a single run.
    emphasis_target : {"speed", "diversity", "fid_k"}
        What each style's emphasis strength is matched to on the training speech
        (:func:`~gesturegen.training.calibration.calibrate_emphasis`): the person's wrist-speed
        histogram, the diversity of their 2 s windows (the default), or those windows'
        kinetic features (Fréchet distance).

    Returns
    -------
    GestureModel
        Its ``training`` holds the run's record (seed, reconstruction errors, seconds; with
        restarts, every run's check and ``selected_seed``) and the calibration reports.

    Raises
    ------
    ConfigError
        ``restarts`` below 1, ``resume`` with restarts, an unknown ``emphasis_target``, or a
        style model that does not fit the corpus or repeats a style.
    CorpusError
        When calibrating and a training take's speech file is gone.
    """
    if int(restarts) != restarts or restarts < 1:
        raise ConfigError("restarts", f"must be a whole number of at least 1, got {restarts!r}")
    if restarts > 1 and resume:
        raise ConfigError("resume", "continues one stopped run; use it without restarts")
    if emphasis_target not in EMPHASIS_TARGETS:
        raise ConfigError("emphasis_target", f"must be one of {', '.join(EMPHASIS_TARGETS)}, got {emphasis_target!r}")
    subs = _style_models(style_models, corpus)
    if calibrate:
        _check_speech(corpus)
    if restarts > 1:
        model = train_restarts(corpus, config, seeds=range(seed, seed + int(restarts)), progress=progress)
    else:
        model = train_stack(corpus, config, seed=seed, progress=progress, checkpoint_dir=checkpoint_dir,
                            resume=resume, on_epoch=on_epoch)
    for sub in subs:
        model = model.with_style_model(sub)
    if calibrate:
        t0 = time.perf_counter()
        model, reports = calibrate_stages(corpus, model, emphasis_target=emphasis_target)   # their one call
        reports["emphasis"]["seconds"] = time.perf_counter() - t0      # all four calibrations
        for name, key in CALIBRATION_REPORTS.items():
            model.training[key] = reports[name]
    return model


def _style_models(entries: Sequence[GestureModel | str | os.PathLike], corpus: Corpus) -> list[GestureModel]:
    """The style models, loaded where given as folders and checked against ``corpus``: each
    of one of its styles, at its rate and arm space, and one per style. An error names the
    folder, or ``style_models[i]`` for a model given as an object."""
    out, seen = [], {}
    for i, entry in enumerate(entries):
        where = f"style_models[{i}]" if isinstance(entry, GestureModel) else os.fspath(entry)
        sub = entry if isinstance(entry, GestureModel) else GestureModel.load(entry)
        problem = style_model_problem(sub, styles=corpus.styles, fps=corpus.fps, arm_space=corpus.arm_space,
                                      other="the corpus")
        if problem:
            raise ConfigError(where, problem)
        style = sub.styles[0]
        if style in seen:
            raise ConfigError(where, f"a second model for the style {style!r} (the first: {seen[style]})")
        seen[style] = where
        out.append(sub)
    return out


def _check_speech(corpus: Corpus) -> None:
    """The calibration generates for the corpus's training speech: its files must still be
    where ``prepare`` found them."""
    paired = {seg.recording for seg in corpus.train_segments(paired=True)}
    for r in corpus.recordings:
        if r.stem in paired and (r.audio_path is None or not Path(r.audio_path).is_file()):
            raise CorpusError(r.audio_path or r.stem, "the corpus's training speech is needed to calibrate "
                                                      "the pose spread and emphasis strength and is not "
                                                      "there; put it back, or train without calibrating "
                                                      "(calibrate=False, `gesturegen train --no-calibrate`)")
