"""``gesturegen view`` without a browser: bad input is one line and exit 2, the server's answers
(the motion's frames, the speech with HTTP ranges, the pages' files and their policy), and the
install step that copies three.js into the package."""

from __future__ import annotations

import base64
import hashlib
import json
import posixpath
import re
import struct
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from _pages import moving_motion
from _scripts import load_script
from test_bad_input import assert_error, cli

from gesturegen.errors import GLTFError
from gesturegen.motion.bvh import read_bvh, write_bvh
from gesturegen.motion.gltf import write_gltf
from gesturegen.serve.view import ViewServer, check_audio, load_view_motion
from gesturegen.serve.web import has_three, static_files

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def files(tmp_path_factory, shipped_model):
    d = tmp_path_factory.mktemp("viewfiles")
    write_bvh(d / "m.bvh", moving_motion(shipped_model, n_frames=20))
    sf.write(d / "s.wav", np.zeros(8000, np.float32) + 0.01, 16000)
    (d / "garbled.bvh").write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n", encoding="utf-8")
    (d / "text.wav").write_text("not audio", encoding="utf-8")
    (d / "wrong.glb").write_bytes(b"GLTF" + bytes(40))
    doc = json.dumps({"asset": {"version": "2.0"}, "nodes": [{"name": "Hips"}]}).encode()
    doc += b" " * (-len(doc) % 4)
    glb = struct.pack("<III", 0x46546C67, 2, 20 + len(doc)) + struct.pack("<II", len(doc), 0x4E4F534A) + doc
    (d / "ok.glb").write_bytes(glb)
    (d / "short.glb").write_bytes(glb[:-3])
    return d


@pytest.mark.parametrize("argv, names", [
    (["missing.bvh"], ["missing.bvh"]),
    (["s.wav"], ["s.wav"]),                                  # not a motion file
    (["garbled.bvh"], ["garbled.bvh"]),
    (["wrong.glb"], ["wrong.glb"]),
    (["short.glb"], ["short.glb"]),
    (["m.bvh", "--compare", "garbled.bvh"], ["garbled.bvh"]),
    (["m.bvh", "--audio", "text.wav"], ["text.wav"]),
    (["m.bvh", "--audio", "missing.wav"], ["missing.wav"]),
    (["m.bvh", "--audio", "m.bvh"], ["m.bvh"]),              # not audio the page plays
    (["m.bvh", "--port", "70000"], ["--port"]),
])
def test_bad_input_is_one_line_and_exit_2(files, capsys, argv, names):
    argv = [str(files / a) if a.endswith((".bvh", ".glb", ".wav")) else a for a in argv]
    rc, _, err = cli(capsys, "view", *argv, "--no-open")
    assert_error(rc, err, *names)


def _get(url: str, headers: dict | None = None) -> tuple[int, dict, bytes]:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, dict(r.headers), r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def test_the_server_answers_frames_speech_and_pages(files):
    motion = read_bvh(files / "m.bvh")
    server = ViewServer([load_view_motion(files / "m.bvh"), load_view_motion(files / "ok.glb")],
                        audio=check_audio(files / "s.wav")).start()
    try:
        base = server.url
        assert base.startswith("http://127.0.0.1:")
        status, _, body = _get(base + "api/view")
        info = json.loads(body)
        assert status == 200 and info["three"] == has_three(server.static)
        bvh, glb = info["motions"]
        assert (bvh["kind"], bvh["fps"], bvh["n_frames"]) == ("bvh", pytest.approx(30.0), 20)
        assert [j["name"] for j in bvh["skeleton"]["joints"]] == motion.skeleton.names
        assert bvh["skeleton"]["joints"][0]["channels"] == list(motion.skeleton.channels[0])
        assert (glb["kind"], glb["animations"]) == ("gltf", 0)
        # the frames: float32 little-endian, the BVH's values to float32 precision
        _, _, data = _get(base + bvh["url"].lstrip("/"))
        frames = np.frombuffer(data, "<f4").reshape(20, motion.skeleton.n_channels)
        np.testing.assert_allclose(frames, motion.values, rtol=1e-6, atol=1e-4)
        _, headers, data = _get(base + glb["url"].lstrip("/"))
        assert data == (files / "ok.glb").read_bytes() and headers["Content-Type"] == "model/gltf-binary"
        # the speech: whole, or the range the audio element asks for when it seeks
        wav = (files / "s.wav").read_bytes()
        status, headers, data = _get(base + "audio")
        assert status == 200 and data == wav and headers["Accept-Ranges"] == "bytes"
        status, headers, data = _get(base + "audio", {"Range": "bytes=100-199"})
        assert status == 206 and data == wav[100:200] and headers["Content-Range"] == f"bytes 100-199/{len(wav)}"
        status, _, data = _get(base + "audio", {"Range": "bytes=-10"})
        assert status == 206 and data == wav[-10:]
        assert _get(base + "audio", {"Range": f"bytes={len(wav)}-"})[0] == 416
        # the page: nothing from elsewhere; its import map, an inline script, allowed by its hash
        status, headers, page = _get(base)
        assert status == 200 and b'src="/static/view.js"' in page
        importmap = re.search(rb'<script type="importmap">(.*?)</script>', page, re.S).group(1)
        digest = base64.b64encode(hashlib.sha256(importmap).digest()).decode()
        csp = headers["Content-Security-Policy"]
        assert f"'sha256-{digest}'" in csp and csp.startswith("default-src 'self'") and "http" not in csp
        assert json.loads(importmap)["imports"]["three"] == "/static/vendor/three.module.js"
        for name in ("view.js", "body3d.js", "skeleton.js", "style.css"):
            assert _get(base + "static/" + name)[0] == 200
        three = _get(base + "static/vendor/three.module.js")[0]
        assert three == (200 if has_three(server.static) else 404)
        assert _get(base + "static/../view.py")[0] == 404
        assert _get(base + "motion/2")[0] == 404
    finally:
        server.stop()


def test_a_gltf_file_is_checked_and_served_as_it_is(files, shipped_model, tmp_path):
    write_gltf(tmp_path / "m.glb", moving_motion(shipped_model, n_frames=5))
    m = load_view_motion(tmp_path / "m.glb")
    assert (m.kind, m.info, m.data) == ("gltf", {"animations": 1}, (tmp_path / "m.glb").read_bytes())
    (tmp_path / "empty.gltf").write_text(json.dumps({"asset": {"version": "2.0"}}), encoding="utf-8")
    with pytest.raises(GLTFError, match="no nodes"):
        load_view_motion(tmp_path / "empty.gltf")


def _vendor_script():
    return load_script(ROOT / "scripts" / "vendor_three.py", "vendor_three")


def test_vendor_script_follows_relative_imports(tmp_path):
    vendor = _vendor_script()
    pkg = tmp_path / "three"
    files = {
        "build/three.module.js": "import { A } from './three.core.js';\nexport { B } from './three.core.js';",
        "build/three.core.js": "export const A = 1, B = 2;",
        "examples/jsm/controls/OrbitControls.js": "import { A } from 'three';",
        "examples/jsm/loaders/GLTFLoader.js": "import { A } from 'three';\nimport { t } from '../utils/X.js';\n"
                                              "import { c } from \"../utils/Y.js\";",
        "examples/jsm/utils/X.js": "import './Z.js';",
        "examples/jsm/utils/Y.js": "const m = import('./X.js');",
        "examples/jsm/utils/Z.js": "",
        "examples/jsm/utils/unused.js": "",
    }
    for rel, text in files.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text, encoding="utf-8")
    needed = vendor.files_needed(pkg)
    assert needed == sorted(set(files) - {"examples/jsm/utils/unused.js"})
    assert sorted(vendor.vendor_path(r) for r in needed) == [
        "addons/controls/OrbitControls.js", "addons/loaders/GLTFLoader.js", "addons/utils/X.js", "addons/utils/Y.js",
        "addons/utils/Z.js", "three.core.js", "three.module.js"]
    assert vendor.relative_imports("import * as T from 'three'; import x from 'three/addons/a.js';") == []


def test_vendored_three_is_the_pinned_version_and_complete():
    static = static_files()
    if not has_three(static):
        pytest.skip("three.js is not installed in the package (npm ci && python3 scripts/vendor_three.py)")
    vendor = _vendor_script()
    pinned = json.loads((ROOT / "package.json").read_text(encoding="utf-8"))["dependencies"]["three"]
    assert f"REVISION = '{pinned.split('.')[1]}'" in static["vendor/three.core.js"].decode("utf-8")
    lock = json.loads((ROOT / "package-lock.json").read_text(encoding="utf-8"))
    assert lock["packages"]["node_modules/three"]["version"] == pinned
    # every relative import of every vendored file is vendored too
    for name, body in static.items():
        if name.startswith("vendor/"):
            for imp in vendor.relative_imports(body.decode("utf-8")):
                assert posixpath.normpath(posixpath.join(posixpath.dirname(name), imp)) in static, (name, imp)
