"""Generation: speech -> gestures with a trained model (whole utterances, or live with
:class:`GestureStream`), and the stages after the model."""

from ..data.armspace import merge_arms
from .generate import correlation_track, generate, generate_many, generator_for, speech_labels
from .options import GenerationOptions, generation_options, seed_frames
from .stages import STAGES
from .stages.smoothing import smooth_motion, wrist_acceleration, wrist_position_fn
from .stream import GestureStream, stream_motion

__all__ = ["generate", "generate_many", "generator_for", "GenerationOptions", "generation_options", "STAGES",
           "GestureStream", "merge_arms", "correlation_track",
           "seed_frames", "speech_labels", "stream_motion", "smooth_motion", "wrist_acceleration",
           "wrist_position_fn"]
