"""``gesturegen serve`` over real WebSockets on 127.0.0.1: the frames equal the stream's, several
connections at once beside misbehaving clients, a worker that dies, the limits, the token, the
HTTP side, the command line and the example client."""

from __future__ import annotations

import asyncio
import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from _scripts import load_script
from _serve import running_server, stream_when_admitted, until

from gesturegen.audio.load import load_audio
from gesturegen.generation import GestureStream
from gesturegen.serve.client import encode, stream_speech

REPO = Path(__file__).resolve().parents[1]
HELLO = REPO / "examples" / "hello.wav"
# Bad clients of the benchmark, reused here (one home for them)
bench_serve = load_script(REPO / "benchmarks" / "bench_serve.py", "bench_serve")

LIMITS = dict(idle_timeout_s=3.0, send_timeout_s=2.0, max_message_bytes=64 * 1024, max_queued_s=2.0,
              socket_buffer_bytes=8192, close_timeout_s=3.0)


@pytest.fixture(scope="module")
def model(shipped_model):
    return shipped_model


@pytest.fixture(scope="module")
def speech():
    x, sr = load_audio(HELLO)
    return x[: 5 * sr], sr


@pytest.fixture(scope="module")
def server(model):
    """Two worker processes, short timeouts and a small message limit."""
    with running_server(workers=2, **LIMITS) as srv:
        yield srv


def reference(model, samples, sr, seed, **kw):
    """What a GestureStream makes of the same samples (pushed in 100 ms pieces)."""
    from gesturegen.generation import GestureStream

    st = GestureStream(model, sr=sr, seed=seed, **kw)
    out = [st.push(samples[a:a + sr // 10]) for a in range(0, samples.shape[0], sr // 10)]
    return np.concatenate(out + [st.close()])


@pytest.mark.parametrize("fmt", ["float32", "int16"])
def test_frames_over_the_socket_equal_the_streams(server, model, speech, fmt):
    x, sr = speech
    wire = encode(x, fmt)
    # pieces of 0.37 s, sent as fast as the server takes them: the cuts do not change the motion
    res = asyncio.run(stream_when_admitted(server.urls[1], wire, sr, sample_format=fmt, chunk_s=0.37,
                                    hello={"seed": 11, "correlation": 0.3}))
    ref = reference(model, wire, sr, 11, correlation=0.3)
    assert res.complete and res.close_code == 1000 and res.error is None
    assert res.values.shape == ref.shape == (round(x.shape[0] / sr * model.fps), model.skeleton.n_channels)
    np.testing.assert_allclose(res.values, ref, rtol=2**-23, atol=1e-5)          # float32 of the same values
    np.testing.assert_allclose(res.times_s, np.arange(ref.shape[0]) / model.fps, rtol=1e-6)
    sk = res.skeleton
    delay = GestureStream(model, sr=sr, seed=0).delay_s
    assert sk["seed"] == 11 and sk["fps"] == model.fps and sk["delay_s"] == pytest.approx(delay)
    assert res.end["frames"] == ref.shape[0] and res.end["duration_s"] == pytest.approx(x.shape[0] / sr)


def test_connections_at_once_beside_misbehaving_clients(server, model, speech):
    """Four streams sent faster than real time and the kinds of bad client at the same time:
    every stream gets all its frames in order (one checked against the stream itself); every
    bad client gets its close code; the server is as it was afterwards."""
    x, sr = speech
    wire = encode(x, "float32")
    url = server.urls[1]
    before = dict(server.stats.closes)

    async def main():
        good = [stream_when_admitted(url, wire, sr, chunk_s=0.05 + 0.05 * i, hello={"seed": 20 + i}) for i in range(4)]
        bad = [bench_serve.run_bad(kind, url, samples=wire, sr=sr, max_message_bytes=LIMITS["max_message_bytes"],
                                   send_timeout_s=LIMITS["send_timeout_s"])
               for kind in ("garbage", "wrong format", "oversized", "idle", "leaves midway", "slow reader")]
        text_garbage = _raw_exchange(url, "{not json")
        return await asyncio.gather(asyncio.gather(*good), asyncio.gather(*bad), text_garbage)

    good, bad, text_garbage = asyncio.run(main())
    n = round(x.shape[0] / sr * model.fps)
    for i, r in enumerate(good):
        assert r.complete and r.values.shape[0] == n, (i, r.close_code, r.close_reason, r.indices.shape)
    np.testing.assert_allclose(good[2].values, reference(model, wire, sr, 22), rtol=2**-23, atol=1e-5)
    assert all(np.abs(a.values - b.values).max() > 1.0 for a, b in zip(good, good[1:]))   # own seeds
    got = {b["kind"]: (b["code"], b["reason"]) for b in bad}
    assert got["garbage"][0] == 1003 and "hello" in got["garbage"][1]
    assert got["wrong format"][0] == 1008 and "int24" in got["wrong format"][1]
    assert got["oversized"][0] == 1009
    assert got["idle"][0] == 4000 and "no message for 3 s" in got["idle"][1]
    assert got["slow reader"][0] == 1006         # it read nothing, so not the close frame either (4001 below)
    assert text_garbage[0]["type"] == "error" and text_garbage[1:] == (1007, text_garbage[0]["message"])
    closes = {k: v - before.get(k, 0) for k, v in server.stats.closes.items()}
    assert closes.get(1000) == 4 and closes.get(4001) == 1 and closes.get(1006, 0) >= 1   # 1006: left midway
    assert server.stats.connections_open == 0
    again = asyncio.run(stream_when_admitted(url, wire[: sr], sr, hello={"seed": 1}))
    assert again.complete, (again.close_code, again.close_reason)


async def _raw_exchange(url, first):
    """Send one text message; return the messages received and the close code and reason."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    async with connect(url) as ws:
        got = []
        try:
            await ws.send(first)
        except ConnectionClosed:            # the server may have closed already (a full server)
            pass
        try:
            async for m in ws:              # what it sent before closing is still there to read
                got.append(json.loads(m))
        except ConnectionClosed:
            pass
    return (*got, ws.close_code, ws.close_reason)


def test_a_stream_whose_worker_dies_is_closed_and_the_server_goes_on(server, speech):
    x, sr = speech
    wire = encode(x, "float32")
    url = server.urls[1]

    async def main():
        task = asyncio.create_task(stream_when_admitted(url, np.tile(wire, 4), sr, realtime=True, hello={"seed": 3}))
        await until(lambda: server.stats.frames_sent > frames_before or task.done(), what="the stream's first frames")
        assert not task.done(), task.result()
        worker = next(w for w in server.host._workers if w.n_streams)
        os.kill(worker.pid, signal.SIGKILL)
        return await asyncio.wait_for(task, 300)

    frames_before = server.stats.frames_sent
    res = asyncio.run(main())
    assert res.close_code == 1011 and "worker" in res.close_reason and not res.complete
    after = asyncio.run(stream_when_admitted(url, wire[: 2 * sr], sr, hello={"seed": 4}))    # a new one works
    assert after.complete, (after.close_code, after.close_reason)


def test_limits_token_origin_and_pages(speech):
    x, sr = speech
    wire = encode(x[: sr], "int16")
    with running_server(workers=0, max_connections=2, token="s3cret", **LIMITS) as srv:
        base, url = srv.urls
        from websockets.asyncio.client import connect
        from websockets.exceptions import InvalidStatus

        async def status(u, **kw):
            try:
                async with connect(u, **kw):
                    return 101
            except InvalidStatus as exc:
                return exc.response.status_code

        async def main():
            codes = [await status(url), await status(url + "?token=wrong"),
                     await status(url, additional_headers={"Authorization": "Bearer s3cret"}),
                     await status(url + "?token=s3cret", origin="http://evil.example"),
                     await status(url + "?token=s3cret", origin=base.rstrip("/"))]
            # two connections open, the third is refused with 1013 and a reason
            async with connect(url + "?token=s3cret"), connect(url + "?token=s3cret"):
                await until(lambda: srv.stats.connections_open >= 2, what="two open connections", every_s=0.02)
                third = await _raw_exchange(url + "?token=s3cret", json.dumps({"type": "hello"}))
            ok = await stream_speech(url + "?token=s3cret", wire, sr, sample_format="int16", hello={"seed": 0})
            return codes, third, ok

        codes, third, ok = asyncio.run(main())
        assert codes == [401, 401, 101, 403, 101]
        assert third[0]["type"] == "error" and third[1] == 1013 and "maximum of 2 connections" in third[2]
        assert ok.complete

        def get(path):
            try:
                with urllib.request.urlopen(base.rstrip("/") + path, timeout=30) as r:
                    return r.status, r.headers, r.read()
            except urllib.error.HTTPError as err:
                return err.code, err.headers, err.read()

        for path, ctype in [("/", "text/html"), ("/static/app.js", "text/javascript"),
                            ("/static/mic-worklet.js", "text/javascript"), ("/static/style.css", "text/css")]:
            code, headers, body = get(path)
            assert code == 200 and headers["Content-Type"].startswith(ctype), path
            assert b"http://" not in body and b"https://" not in body, path      # nothing from elsewhere
            assert "default-src 'self'" in headers["Content-Security-Policy"]
        code, _, body = get("/api/info")
        info = json.loads(body)
        styles = list(srv.models["default"].styles)
        assert code == 200 and info["token_required"] and info["models"]["default"]["styles"] == styles
        assert info["limits"]["max_connections"] == 2
        assert get("/api/stats")[0] == 401 and get("/api/stats?token=s3cret")[0] == 200
        # a site whose name points at 127.0.0.1 is not the server's own page (DNS rebinding)
        host = f"evil.example:{srv.port}"
        conn = http.client.HTTPConnection("127.0.0.1", srv.port, timeout=30)
        conn.putrequest("GET", "/stream?token=s3cret", skip_host=True)
        for k, v in [("Host", host), ("Origin", f"http://{host}"), ("Upgrade", "websocket"),
                     ("Connection", "Upgrade"), ("Sec-WebSocket-Key", "dGhlIHNhbXBsZSBub25jZQ=="),
                     ("Sec-WebSocket-Version", "13")]:
            conn.putheader(k, v)
        conn.endheaders()
        assert conn.getresponse().status == 403
        conn.close()
        assert get("/stream?token=s3cret")[0] in (400, 426)     # a plain GET of the socket's path
        assert get("/static/../server.py")[0] == 404 and get("/nope")[0] == 404


def test_the_command_line_refuses_bad_settings_in_one_line(tmp_path, capsys):
    from gesturegen.cli import main

    for argv, where in [(["serve", "--workers", "-1"], "--workers"),
                        (["serve", "--model", str(tmp_path / "none")], str(tmp_path / "none")),
                        (["serve", "--idle-timeout", "0"], "--idle-timeout")]:
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"error: {where}: "), err
    with pytest.raises(SystemExit) as info:
        main(["serve", "--port", "x"])
    err = capsys.readouterr().err.strip().splitlines()
    assert info.value.code == 2 and len(err) == 1 and err[0].startswith("error: gesturegen serve: ")
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        assert main(["serve", "--workers", "0", "--quiet", "--port", str(taken.getsockname()[1])]) == 2
    finally:
        taken.close()
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: 127.0.0.1:") and "cannot listen there" in err[-1]


def test_the_example_client_writes_the_bvh(server, model, speech, tmp_path):
    import soundfile as sf

    from gesturegen.motion.bvh import read_bvh

    x, sr = speech
    wav = tmp_path / "two.wav"
    sf.write(wav, x[: 2 * sr], sr, subtype="PCM_16")
    out = tmp_path / "two.bvh"
    run = subprocess.run([sys.executable, str(REPO / "examples" / "stream_client.py"), server.urls[1], str(wav),
                          "-o", str(out), "--seed", "5", "--correlation", "0.2"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert "wrote" in run.stdout and "seed 5" in run.stdout
    motion = read_bvh(out)
    pcm, _ = sf.read(wav, dtype="int16")
    np.testing.assert_allclose(motion.values, reference(model, pcm, sr, 5, correlation=0.2), rtol=1e-6, atol=1e-4)
    bad = subprocess.run([sys.executable, str(REPO / "examples" / "stream_client.py"), server.urls[1], str(wav),
                          "-o", str(tmp_path / "x.bvh"), "--style", "calm"], capture_output=True, text=True,
                         timeout=300)
    assert bad.returncode == 2 and "unknown style" in bad.stderr and not (tmp_path / "x.bvh").exists()
