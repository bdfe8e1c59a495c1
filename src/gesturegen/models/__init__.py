"""The model: the paper's modified HFCRBM (a sparse CRBM under a label-gated FCRBM).

* :class:`CRBM` (:mod:`.crbm`) — bottom layer, Gaussian visible arm frames.
* :class:`FCRBM` (:mod:`.fcrbm`) — top layer, three-way factors gated by the labels.
* :class:`HFCRBM` (:mod:`.hfcrbm`) — the stack; its generation loop is :mod:`.chains`.
* :class:`GestureModel` (:mod:`.model`) — the stack plus the corpus facts generation needs;
  ``save``/``load`` as npz + JSON.
* :func:`train` (:mod:`.train`), the stack's training loop, and the typed config
  (:mod:`.config`). The whole recipe, with restarts, style models and calibration, is
  :func:`gesturegen.training.train` (``gesturegen train``, ``gesturegen.train``).
"""

from __future__ import annotations

from .config import CRBMConfig, FCRBMConfig, TrainConfig, load_config, parse_overrides
from .crbm import CRBM
from .fcrbm import FCRBM
from .hfcrbm import HFCRBM
from .model import GestureModel, StyleCalibration, StyleRecord
from .train import train

__all__ = ["CRBM", "FCRBM", "HFCRBM", "GestureModel", "StyleCalibration", "StyleRecord", "train", "CRBMConfig",
           "FCRBMConfig", "TrainConfig", "load_config", "parse_overrides"]
