"""Generation: speech -> gestures with a trained model (whole utterances, or live with
:class:`GestureStream`), and the paper's smoothing."""

from .generate import correlation_track, generate, generate_many, merge_arms, seed_frames, speech_labels
from .smoothing import smooth_motion, wrist_acceleration, wrist_position_fn
from .stream import GestureStream

__all__ = ["generate", "generate_many", "GestureStream", "merge_arms", "correlation_track", "seed_frames",
           "speech_labels", "smooth_motion", "wrist_acceleration", "wrist_position_fn"]
