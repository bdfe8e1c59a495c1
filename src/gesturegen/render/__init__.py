"""Preview videos: stick figures side by side with the speech (``gesturegen render``)."""

from __future__ import annotations

from .video import render_frames, render_video

__all__ = ["render_video", "render_frames"]
