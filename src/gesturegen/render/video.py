"""Preview videos: motions as stick figures side by side, with the speech as the audio track
(the paper's evaluation video, Chiu & Marsella, Fig. 5: "a simple skeleton ... to prevent
other factors that can distract participants").

The frames are drawn with numpy (:mod:`gesturegen.render.draw`) and piped as raw RGB to
the ffmpeg that imageio-ffmpeg bundles, which encodes H.264 (libx264, yuv420p) and AAC into
an MP4. The output is written through :func:`gesturegen._atomic.atomic_path`: a failure
leaves no file behind and an existing file untouched.
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from fractions import Fraction
from pathlib import Path

import numpy as np
import soundfile as sf
from tqdm import tqdm

from .._atomic import atomic_path
from ..audio.load import as_mono, load_audio
from ..errors import AudioError, ConfigError, GestureGenError
from ..motion.bvh import read_bvh
from ..motion.types import Motion
from .draw import disc_coverage, figure_primitives, layout_panels, segment_coverage, to_pixels

__all__ = ["render_video", "render_frames"]

BACKGROUND_RGB = (255, 255, 255)
FIGURE_RGB = (30, 30, 30)
SEPARATOR_RGB = (200, 200, 200)
TITLE_PX = 36              # height of the title strip when titles are shown
TITLE_FONT_PT = 14         # a title's size, unless it must be smaller to fit its panel
HEAD_RADIUS = 0.75         # head disc radius as a fraction of the Head -> child bone
CRF = 20                   # x264 quality (lower = better; 18-23 is visually clean)
# Relative; frame rates closer than this are the same rate. A BVH stores the frame time in
# decimal (0.0333333 s reads as 30.00003 fps), so rates 1e-5 apart are one rate printed
# with six or seven digits.
FPS_TOLERANCE = 1e-4


def _even(n: int) -> int:
    return int(n) + (int(n) % 2)


def _as_motion(m, i: int) -> tuple[Motion, str]:
    if isinstance(m, Motion):
        return m, f"motion {i}"
    if isinstance(m, (str, os.PathLike)):
        return read_bvh(m), os.fspath(m)
    raise ConfigError(f"motion {i}", f"expected a Motion or a BVH path, got {type(m).__name__}")


def _load_audio(audio, sr) -> tuple[np.ndarray, int]:
    if isinstance(audio, (str, os.PathLike)):
        if not Path(audio).is_file():
            raise AudioError(audio, "no such audio file; give the speech WAV with --audio")
        if sr is not None:
            raise AudioError(audio, "sr is only for an array of samples; a file has its own rate")
        return load_audio(audio)
    if sr is None:
        raise AudioError("audio", "an array of samples needs its sample rate: render_video(..., sr=16000)")
    return as_mono(audio, sr=sr, name="audio")


def _sample_positions(pos: np.ndarray, fps_motion: float, times_s: np.ndarray) -> np.ndarray:
    """World positions at arbitrary times by linear interpolation between frames; times
    past the last frame hold the last frame (and before the first, the first)."""
    f = np.round(times_s * fps_motion, 9)
    f = np.clip(f, 0.0, pos.shape[0] - 1)
    i0 = np.floor(f).astype(np.int64)
    i1 = np.minimum(i0 + 1, pos.shape[0] - 1)
    w = (f - i0)[:, None, None]
    return (1.0 - w) * pos[i0] + w * pos[i1]


def _title_strip(titles: list[str], *, panel_size: tuple[int, int]) -> np.ndarray:
    """The titles rendered once with matplotlib's Agg canvas: (TITLE_PX, width, 3) uint8."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, _ = panel_size
    dpi = 100
    fig = Figure(figsize=(w * len(titles) / dpi, TITLE_PX / dpi), dpi=dpi,
                 facecolor=np.array(BACKGROUND_RGB) / 255)
    canvas = FigureCanvasAgg(fig)
    texts = [fig.text((i + 0.5) / len(titles), 0.5, title, ha="center", va="center",
                      fontsize=TITLE_FONT_PT, color=np.array(FIGURE_RGB) / 255) for i, title in enumerate(titles)]
    for _ in range(4):      # a title wider than its panel is set smaller, to fit (hinting: not quite linearly)
        canvas.draw()
        wide = [(t, t.get_window_extent(renderer=canvas.get_renderer()).width) for t in texts]
        wide = [(t, width) for t, width in wide if width > 0.94 * w]
        for text, width in wide:
            text.set_fontsize(text.get_fontsize() * 0.9 * w / width)
        if not wide:
            break
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    strip = np.empty((TITLE_PX, w * len(titles), 3), dtype=np.uint8)
    strip[:] = BACKGROUND_RGB
    rows, cols = min(TITLE_PX, rgba.shape[0]), min(strip.shape[1], rgba.shape[1])
    strip[:rows, :cols] = rgba[:rows, :cols, :3]      # Agg may round the canvas size
    return strip


def render_frames(positions: list[np.ndarray], names: list[list[str]], parents: list[np.ndarray],
                  *, panel_size: tuple[int, int], titles: list[str] | None = None,
                  line_width_px: float | None = None):
    """Yield the video frames for world positions already on the video's time grid.

    Parameters
    ----------
    positions : list of np.ndarray [shape=(n_frames, n_joints_i, 3)], file units
        One array per panel, all with the same number of frames.
    names, parents : list
        Each panel's joint names and parent indices.
    panel_size : (int, int)
        Width and height of one panel in pixels (even numbers).
    titles : list of str, optional
        One title per panel, drawn in a strip at the top.
    line_width_px : float, optional
        Bone thickness; default height / 120 (4 px at 480).

    Yields
    ------
    np.ndarray [shape=(height, n_panels * width, 3), dtype=uint8]
        RGB frames (the same buffer is reused between frames: copy it to keep one).
    """
    w, h = panel_size
    n_panels = len(positions)
    top = TITLE_PX if titles else 0
    half_width = 0.5 * (h / 120.0 if line_width_px is None else float(line_width_px))
    layouts = layout_panels(positions, panel_size=panel_size, top_px=top)
    pixels = [to_pixels(p, lay) for p, lay in zip(positions, layouts)]     # (F, J, 2) each
    prims = [figure_primitives(nm, par) for nm, par in zip(names, parents)]

    base = np.empty((h, w * n_panels, 3), dtype=np.uint8)
    base[:] = BACKGROUND_RGB
    for i in range(1, n_panels):
        base[:, i * w - 1: i * w + 1] = SEPARATOR_RGB
    if titles:
        base[:TITLE_PX] = _title_strip(titles, panel_size=panel_size)
    fg = np.asarray(FIGURE_RGB, dtype=np.float32)

    frame = base.copy()
    flat_frame = frame.reshape(-1, 3)
    flat_base = base.reshape(-1, 3)
    cover = np.zeros((h, w * n_panels), dtype=np.float32)
    flat_cover = cover.reshape(-1)
    touched = np.zeros(0, dtype=np.int64)
    for k in range(positions[0].shape[0]):
        flat_frame[touched] = flat_base[touched]                 # undo the previous figures
        flat_cover[touched] = 0.0
        a_all, b_all, centres, radii = [], [], [], []
        for px, (child, parent, head) in zip(pixels, prims):
            a_all.append(px[k, child])
            b_all.append(px[k, parent])
            if head is not None:
                hj, hc = head
                centres.append(0.5 * (px[k, hj] + px[k, hc]))
                radii.append(HEAD_RADIUS * np.hypot(*(px[k, hc] - px[k, hj])))
        # touched pixels may repeat (where bones meet): blending one twice is harmless
        touched = segment_coverage(np.concatenate(a_all), np.concatenate(b_all), cover,
                                   half_width_px=half_width)
        if centres:
            touched = np.concatenate([touched, disc_coverage(np.array(centres), np.array(radii), cover)])
        c = flat_cover[touched, None]
        flat_frame[touched] = (flat_base[touched] * (1.0 - c) + fg * c + 0.5).astype(np.uint8)
        yield frame


def _ffmpeg_command(out: Path, *, size: tuple[int, int], fps: float, wav: Path | None) -> list[str]:
    import imageio_ffmpeg

    rate = Fraction(fps).limit_denominator(1001)
    cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-hide_banner", "-loglevel", "error",
           "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{size[0]}x{size[1]}",
           "-framerate", f"{rate.numerator}/{rate.denominator}", "-i", "-"]
    if wav is not None:
        cmd += ["-i", os.fspath(wav), "-map", "0:v:0", "-map", "1:a:0",
                "-c:a", "aac", "-b:a", "128k"]
    cmd += ["-c:v", "libx264", "-preset", "veryfast", "-crf", str(CRF), "-pix_fmt", "yuv420p",
            "-movflags", "+faststart", "-f", "mp4", os.fspath(out)]
    return cmd


def render_video(motions: list, out_path: str | os.PathLike, *, audio=None, sr: int | None = None,
                 fps: float | None = None, size: tuple[int, int] = (360, 480),
                 titles: list[str] | None = None, start_s: float = 0.0,
                 duration_s: float | None = None, line_width_px: float | None = None,
                 progress: bool = False) -> Path:
    """Render motions side by side as stick figures into an MP4 with the speech as audio.

    Each motion gets one panel (left to right in list order), seen from the front
    (orthographic camera on +Z looking along −Z: X right, Y up), bones drawn as lines from
    every joint to its parent, the head as a disc. One scale for all panels, so equal
    skeletons are drawn the same size.

    Parameters
    ----------
    motions : list of Motion or path
        The motions (BVH paths are read with :func:`gesturegen.motion.bvh.read_bvh`). Without
        ``fps`` they must share one frame rate (within a relative 1e-4); with it they may
        differ. Motions of different lengths: the video runs to the longest, and a shorter one
        holds its last frame.
    out_path : str or os.PathLike
        The MP4 to write (H.264 yuv420p + AAC, MP4 container whatever the suffix).
    audio : str or os.PathLike or np.ndarray [shape=(n,) or (n, channels)], optional
        The speech: a sound file, or samples with ``sr``. Cut to ``start_s`` …
        ``start_s + duration``; padded with silence when shorter than the video. None: no
        audio track.
    sr : int, optional
        Sample rate in Hz of an ``audio`` array.
    fps : float, optional
        Video frame rate; default the motions' rate. Every motion is sampled at the video's
        frame times, its world positions interpolated linearly between its own frames, so
        motions of different rates can share a video.
    size : (int, int)
        Width and height of one panel in pixels; odd numbers are rounded up to even (the
        yuv420p encoding needs even dimensions).
    titles : list of str, optional
        One label per panel, shown at the top. Off by default (the ranking study shows
        none).
    start_s : float
        Where the video starts in the motions (and the audio), seconds.
    duration_s : float, optional
        Video length in seconds; default up to the end of the longest motion. The video has
        ``round(duration_s * fps)`` frames; frame k shows time ``start_s + k / fps``.
    line_width_px : float, optional
        Bone thickness in pixels; default panel height / 120.
    progress : bool
        Show a tqdm progress bar on stderr.

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    ConfigError
        No motions, frame rates that differ (without ``fps``), a bad size, fps, time window or
        titles.
    AudioError
        Audio that cannot be read, is empty or not finite, or an array without ``sr``.
    GestureGenError
        ffmpeg failed (its message is included).
    """
    out_path = Path(out_path)
    loaded = _motions(motions, out_path, video_fps=fps)
    (w, h), fps_video, titles = _video_settings(loaded, size=size, fps=fps, titles=titles)
    n_frames = _n_video_frames(loaded, start_s=start_s, duration_s=duration_s, fps_video=fps_video)
    clip = None if audio is None else _audio_clip(audio, sr, start_s=start_s, seconds=n_frames / fps_video)

    times_s = start_s + np.arange(n_frames) / fps_video
    positions = [_sample_positions(m.world_positions(), m.fps, times_s) for m, _ in loaded]
    frames = render_frames(positions, [m.skeleton.names for m, _ in loaded],
                           [m.skeleton.parents for m, _ in loaded], panel_size=(w, h),
                           titles=titles, line_width_px=line_width_px)
    _write_video(frames, out_path, n_frames=n_frames, size=(w * len(loaded), h), fps=fps_video, clip=clip,
                 progress=progress)
    return out_path


def _video_settings(loaded: list, *, size, fps, titles) -> tuple[tuple[int, int], float, list[str] | None]:
    """The panel size, the video frame rate and the panel titles, checked."""
    w, h = _panel_size(size)
    fps_video = loaded[0][0].fps if fps is None else float(fps)
    if not np.isfinite(fps_video) or fps_video <= 0:
        raise ConfigError("fps", f"video frame rate must be a positive number, got {fps!r}")
    if titles is not None:
        titles = [str(t) for t in titles]
        if len(titles) != len(loaded):
            raise ConfigError("titles", f"{len(titles)} titles for {len(loaded)} motions; "
                              "give one title per motion")
    return (w, h), fps_video, titles


def _write_video(frames, out_path: Path, *, n_frames: int, size: tuple[int, int], fps: float,
                 clip: tuple[np.ndarray, int] | None, progress: bool) -> None:
    """Encode ``frames`` (and the speech ``clip``) into ``out_path``, replaced only once complete."""
    with tempfile.TemporaryDirectory(prefix="gesturegen-render-") as tmp_dir, \
            atomic_path(out_path) as tmp_out:
        if progress:    # only once the output is known to be writable: no bar before an error line
            frames = tqdm(frames, total=n_frames, desc=f"render {out_path.name}", unit="frame")
        wav = None
        if clip is not None:
            wav = Path(tmp_dir) / "speech.wav"
            sf.write(wav, clip[0], clip[1], subtype="FLOAT")
        _encode(frames, tmp_out, size=size, fps=fps, wav=wav, log=Path(tmp_dir) / "ffmpeg.log")


def _rate(fps: float) -> str:
    return f"{fps:.10g}"          # enough digits to tell 30 from 30.00003


def _motions(motions, out_path: Path, *, video_fps: float | None) -> list[tuple[Motion, str]]:
    """The motions (read from BVH where given as paths) with their names, checked: at least
    one, frames, finite values, and one frame rate unless the video's rate is given (each
    motion is then sampled at the video's frame times)."""
    if not isinstance(motions, (list, tuple)) or len(motions) == 0:
        raise ConfigError(out_path, "no motions to render; give at least one Motion or BVH file")
    loaded = [_as_motion(m, i) for i, m in enumerate(motions)]
    fps_motion = loaded[0][0].fps
    for m, name in loaded[1:]:
        if video_fps is None and abs(m.fps - fps_motion) > FPS_TOLERANCE * fps_motion:
            raise ConfigError(name, f"frame rate {_rate(m.fps)} fps differs from {loaded[0][1]}'s "
                              f"{_rate(fps_motion)} fps; give the video's frame rate (render --fps, "
                              "render_video(fps=...)) and every motion is sampled at it")
    for m, name in loaded:
        if m.n_frames == 0:
            raise ConfigError(name, "motion has no frames")
        if not np.all(np.isfinite(m.values)):
            raise ConfigError(name, "motion has NaN or infinite channel values")
    return loaded


def _panel_size(size) -> tuple[int, int]:
    try:
        w, h = (_even(int(v)) for v in size)
    except (TypeError, ValueError):
        raise ConfigError("size", f"size must be (width, height) in pixels, got {size!r}") from None
    if w < 16 or h < 16:
        raise ConfigError("size", f"panel size {w}x{h} is too small; use at least 16x16, e.g. 360x480")
    return w, h


def _n_video_frames(loaded, *, start_s: float, duration_s: float | None, fps_video: float) -> int:
    """Frames of the video from ``start_s`` for ``duration_s`` (default: to the end of the
    longest motion)."""
    longest_s = max(m.duration_s for m, _ in loaded)
    if not (np.isfinite(start_s) and 0.0 <= start_s < longest_s):
        raise ConfigError("start_s", f"start {start_s!r} s is outside the motions (0 to {longest_s:.3f} s)")
    if duration_s is None:
        duration_s = longest_s - start_s
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ConfigError("duration_s", f"duration must be a positive number of seconds, got {duration_s!r}")
    n_frames = int(round(duration_s * fps_video))
    if n_frames < 1:
        raise ConfigError("duration_s", f"{duration_s} s at {fps_video:g} fps is less than one frame")
    return n_frames


def _audio_clip(audio, sr, *, start_s: float, seconds: float) -> tuple[np.ndarray, int]:
    """The speech from ``start_s`` for ``seconds`` (float32, padded with silence), and its rate."""
    samples, audio_sr = _load_audio(audio, sr)
    first = int(round(start_s * audio_sr))
    n_audio = int(round(seconds * audio_sr))
    clip = np.zeros(n_audio, dtype=np.float32)
    part = samples[first: first + n_audio]
    clip[: part.size] = part
    return clip, audio_sr


def _encode(frames, out: Path, *, size, fps, wav, log: Path) -> None:
    """Pipe RGB frames into ffmpeg; raise with ffmpeg's own message when it fails."""
    with open(log, "wb") as err:
        proc = subprocess.Popen(_ffmpeg_command(out, size=size, fps=fps, wav=wav),
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err)
        try:
            for frame in frames:
                proc.stdin.write(np.ascontiguousarray(frame))     # the buffer itself, no bytes copy
            proc.stdin.close()
            rc = proc.wait()
        except BrokenPipeError:
            rc = proc.wait()
        except BaseException:
            proc.kill()
            proc.wait()
            raise
    if rc != 0:
        lines = log.read_text(errors="replace").strip().splitlines()
        raise GestureGenError(out, f"ffmpeg failed (exit {rc}): {lines[-1] if lines else 'no message'}")
