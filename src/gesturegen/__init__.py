"""gesturegen: speech-driven arm-gesture animation for virtual humans.

Prosody (pitch, intensity via Praat) drives a hierarchical factored conditional RBM
(Chiu & Marsella, "How to train your avatar") that generates arm motion frame by frame.
"""

from __future__ import annotations

__version__ = "0.1.0"

from .errors import (AudioError, BVHError, ConfigError, CorpusError, GestureGenError,
                     ModelError, StudyError)
from .motion.types import Motion, Skeleton

__all__ = ["__version__", "GestureGenError", "BVHError", "AudioError", "CorpusError",
           "ModelError", "ConfigError", "StudyError", "Motion", "Skeleton"]
