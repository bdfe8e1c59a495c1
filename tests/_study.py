"""A tiny real study folder and a study server running in a thread, for the server and
browser tests."""

from __future__ import annotations

import contextlib
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np

from gesturegen.study.build import balanced_positions
from gesturegen.study.server import make_server
from gesturegen.study.store import Clip, write_manifest


def make_study(root: Path, n_clips: int = 3, *, seed: int = 7) -> Path:
    """A study folder with tiny real mp4 clips (ffmpeg test pattern + a 440 Hz tone, 1 s)."""
    import imageio_ffmpeg

    study = root / "study"
    (study / "videos").mkdir(parents=True)
    first = study / "videos" / "clip01.mp4"
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-y",
                    "-f", "lavfi", "-i", "testsrc=size=240x80:rate=15:duration=1",
                    "-f", "lavfi", "-i", "sine=frequency=440:duration=1",
                    "-c:v", "libx264", "-pix_fmt", "yuv420p", "-c:a", "aac", "-shortest",
                    "-movflags", "+faststart", str(first)], check=True)
    layouts = balanced_positions(n_clips, rng=np.random.default_rng(seed))
    clips = []
    for k, layout in enumerate(layouts):
        cid = f"clip{k + 1:02d}"
        if k:
            shutil.copy(first, study / "videos" / f"{cid}.mp4")
        clips.append(Clip(id=cid, video=f"videos/{cid}.mp4", positions=layout,
                          source={"start_s": float(k), "end_s": k + 1.0}))
    write_manifest(study, clips, seed=seed)
    return study


@contextlib.contextmanager
def running_server(study: Path):
    """Serve ``study`` on a free local port; yields the base URL, shuts the server down after."""
    srv = make_server(study, host="127.0.0.1", port=0, quiet=True)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{srv.server_address[1]}"
    finally:
        srv.shutdown()
        srv.server_close()
