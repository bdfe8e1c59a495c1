"""The training recipe: what ``gesturegen train`` and :func:`gesturegen.train` do to turn a
prepared corpus into the model that generation loads.

* :func:`train` (:mod:`.recipe`) — one run of the stack's training
  (:func:`gesturegen.models.train`) or several restarts (:mod:`.restarts`), the style models
  attached, then each style's stages after the model calibrated on the training speech, their
  reports kept in ``model.training`` for the model card.
* :func:`train_restarts` (:mod:`.restarts`) — model selection among training seeds.

It sits a floor above ``evaluation``: the restarts and the calibrations generate motion for
the training speech and measure it there.
"""

from __future__ import annotations

from .recipe import train
from .restarts import train_restarts

__all__ = ["train", "train_restarts"]
