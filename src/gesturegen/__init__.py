"""gesturegen: speech-driven arm-gesture animation for virtual humans.

Prosody (pitch, intensity via Praat) drives a hierarchical factored conditional RBM
(Chiu & Marsella, "How to train your avatar") that generates arm motion frame by frame.

Every command line tool is also a function here (the README lists which is which)::

    import gesturegen as gg
    model = gg.GestureModel.load(gg.default_model_path())
    motion = gg.generate(model, "speech.wav", seed=0)
    gg.write_bvh("speech.bvh", motion)
"""

from __future__ import annotations

import importlib

from ._version import __version__
from .errors import (
    AudioError,
    BVHError,
    ConfigError,
    CorpusError,
    GestureGenError,
    GLTFError,
    ModelError,
    RetargetError,
    StudyError,
)
from .motion.types import Motion, Skeleton

# public name -> module that defines it (imported on first use, so `import gesturegen` stays light)
_LAZY = {
    "read_bvh": "gesturegen.motion.bvh",
    "write_bvh": "gesturegen.motion.bvh",
    "write_gltf": "gesturegen.motion.gltf",
    "read_gltf_rig": "gesturegen.motion.gltf",
    "write_vrma": "gesturegen.motion.vrma",
    "write_motion": "gesturegen.motion.formats",
    "retarget": "gesturegen.motion.retarget",
    "load_target": "gesturegen.motion.retarget",
    "mirror_motion": "gesturegen.motion.mirror",
    "Rig": "gesturegen.motion.rig",
    "load_audio": "gesturegen.audio.load",
    "extract_prosody": "gesturegen.audio.prosody",
    "Prosody": "gesturegen.audio.prosody",
    "ProsodyConfig": "gesturegen.audio.prosody",
    "Corpus": "gesturegen.data.corpus",
    "prepare": "gesturegen.data.prepare",
    "build_corpus": "gesturegen.data.prepare",
    "LabelLayout": "gesturegen.data.labels",
    "ArmSpace": "gesturegen.data.armspace",
    "GestureModel": "gesturegen.models",
    "TrainConfig": "gesturegen.models",
    "train": "gesturegen.training",
    "generate": "gesturegen.generation",
    "generate_many": "gesturegen.generation",
    "generation_options": "gesturegen.generation",
    "GenerationOptions": "gesturegen.generation",
    "GestureStream": "gesturegen.generation",
    "stream_motion": "gesturegen.generation",
    "smooth_motion": "gesturegen.generation",
    "resample_motion": "gesturegen.data.resample",
    "render_video": "gesturegen.render.video",
    "plot_prosody": "gesturegen.render.plot",
    "bvh_info": "gesturegen.motion.info",
    "motion_info": "gesturegen.motion.info",
    "format_info": "gesturegen.motion.info",
    "model_info": "gesturegen.models.info",
    "evaluate": "gesturegen.evaluation.evaluate",
    # measured as the field measures (docs/design.md, "Measured as the field measures")
    "fgd": "gesturegen.evaluation.encoder",
    "train_encoder": "gesturegen.evaluation.encoder",
    "load_encoder": "gesturegen.evaluation.encoder",
    "MotionEncoder": "gesturegen.evaluation.encoder",
    "EncoderConfig": "gesturegen.evaluation.encoder",
    "fid": "gesturegen.evaluation.aist",
    "kinetic_features": "gesturegen.evaluation.aist",
    "geometric_features": "gesturegen.evaluation.aist",
    "beat_consistency": "gesturegen.evaluation.beats",
    "audio_onsets": "gesturegen.evaluation.beats",
    "feature_diversity": "gesturegen.evaluation.beats",
    "l1_diversity": "gesturegen.evaluation.beats",
    "field_measures": "gesturegen.evaluation.field",
    "ArmBody": "gesturegen.evaluation.armbody",
    "train_restarts": "gesturegen.training",
    "default_model_path": "gesturegen.defaults",
}

__all__ = ["__version__", "GestureGenError", "BVHError", "GLTFError", "AudioError", "CorpusError",
           "ModelError", "ConfigError", "StudyError", "RetargetError", "Motion", "Skeleton", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'gesturegen' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
