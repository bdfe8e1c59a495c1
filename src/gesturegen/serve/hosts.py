"""Where the streams run: worker processes (the default) or threads of the server process.

A :class:`~gesturegen.generation.GestureStream` is CPU-bound Python (5 Gibbs steps per frame
over small matrices), so most of its time holds the GIL: threads of one process share one
core for it, worker processes use as many cores as there are workers
(``docs/streaming-protocol.md``, "Threads or processes", has the measurements). Both hosts
offer the same coroutines to the server, one stream per connection key:

``await open(key, model, settings)``   make the stream; returns its delay (s)
``await push(key, data, fmt)``          audio bytes -> the frames that became final
``await finish(key)``                   the remaining frames; the stream is gone
``discard(key)``                        forget the stream (the connection went away)

Each connection awaits one call before the next, so a stream's calls run in order; streams of
different connections run concurrently. A failed call raises :class:`StreamFailure`.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import multiprocessing as mp
import os
import queue
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from multiprocessing.connection import wait

import numpy as np

from ..errors import ConfigError, GestureGenError
from ..generation import GestureStream
from ..models import GestureModel
from .memory import Trimmer
from .protocol import SAMPLE_FORMATS

log = logging.getLogger("gesturegen.serve")


class StreamFailure(Exception):
    """A stream call failed. ``kind``: "input" (the client's settings or audio, with a message
    to send back), or "internal" (a server fault)."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind
        self.message = message


def load_models(model_dirs: dict[str, str]) -> dict:
    """name -> GestureModel for name -> model folder."""
    return {name: GestureModel.load(path) for name, path in model_dirs.items()}


class StreamTable:
    """The streams of one host, by connection key; runs in a worker thread or process."""

    def __init__(self, models: dict):
        self.models = models
        self.streams: dict = {}

    def call(self, op: str, key, arg):
        """Run one operation; returns ("ok", value) or ("error", kind, message)."""
        try:
            if op == "open":
                return "ok", self._open(key, *arg)
            if op == "discard":
                self.streams.pop(key, None)
                return "ok", None
            stream = self.streams.get(key)
            if stream is None:
                return "error", "internal", f"no stream for connection {key}"
            if op == "push":
                data, fmt = arg
                out = stream.push(np.frombuffer(data, dtype=SAMPLE_FORMATS[fmt]))
            else:                               # "finish"
                del self.streams[key]
                out = stream.close()
            return "ok", out.astype(np.float32)
        except GestureGenError as exc:
            self.streams.pop(key, None)
            return "error", "input", exc.message
        except Exception as exc:  # noqa: BLE001 - reported to the connection as an internal error
            self.streams.pop(key, None)
            log.exception("stream %s: %s failed", key, op)
            return "error", "internal", f"{type(exc).__name__}: {exc}"

    def _open(self, key, model: str, settings: dict) -> float:
        stream = GestureStream(self.models[model], **settings)
        self.streams[key] = stream
        return stream.delay_s


def _result(reply):
    if reply[0] == "ok":
        return reply[1]
    raise StreamFailure(reply[1], reply[2])


# ----------------------------------------------------------------------------- threads
class ThreadHost:
    """Streams in a thread of the server process (``--workers 0``): no second process, and the
    event loop stays free; one core at most.

    One thread, not several: with two, a soak run left the server unable to exit, both threads
    waiting on a futex inside the generation step (the generation loop sets numpy's BLAS thread
    count on every call, and threads of one process share that setting).
    """

    kind = "threads"

    def __init__(self, models: dict, *, threads: int = 1):
        self.table = StreamTable(models)
        self.n_workers = max(1, int(threads))
        self._pool = ThreadPoolExecutor(max_workers=self.n_workers, thread_name_prefix="gesture-stream")
        self._busy: dict = {}                  # key -> the call running for it

    async def start(self) -> None:
        pass

    async def _run(self, op, key, arg=None):
        cf = self._pool.submit(self.table.call, op, key, arg)
        self._busy[key] = cf
        cf.add_done_callback(lambda f: self._busy.pop(key, None) if self._busy.get(key) is f else None)
        return _result(await asyncio.wrap_future(cf))

    async def open(self, key, model: str, settings: dict) -> float:
        return await self._run("open", key, (model, settings))

    async def push(self, key, data: bytes, fmt: str) -> np.ndarray:
        return await self._run("push", key, (data, fmt))

    async def finish(self, key) -> np.ndarray:
        return await self._run("finish", key)

    def discard(self, key) -> None:
        # a call still running in its thread (its connection went away meanwhile) may yet make
        # the stream: forget it when that call ends
        cf = self._busy.pop(key, None)
        if cf is not None:
            cf.add_done_callback(lambda _: self.table.streams.pop(key, None))
        self.table.streams.pop(key, None)

    def cpu_seconds(self) -> float:
        return time.process_time()

    def pids(self) -> list[int]:
        return [os.getpid()]

    async def aclose(self) -> None:
        self._pool.shutdown(wait=False, cancel_futures=True)


# ----------------------------------------------------------------------------- processes
def _worker_main(conn, model_dirs: dict[str, str]) -> None:
    """A worker process: load the models, then answer (seq, op, key, arg) requests in order."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C stops the server, which stops us
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)                              # one core per worker; the matrices are small
    table = StreamTable(load_models(model_dirs))
    trim = Trimmer()
    conn.send(("ready", os.getpid(), time.process_time()))
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            break
        if msg is None:
            break
        seq, op, key, arg = msg
        reply = table.call(op, key, arg)
        if op != "discard":
            conn.send((seq, reply, time.process_time()))
        if op in ("finish", "discard"):            # a stream is gone: give its memory back now and then
            trim.maybe()


class _Worker:
    """One worker process, its pipe, a thread that sends requests and one that reads replies."""

    def __init__(self, ctx, model_dirs: dict[str, str], index: int):
        self.index = index
        self.n_streams = 0
        self.cpu_s = 0.0               # CPU time of the worker process, as of its last reply
        self.cpu_before_s = 0.0        # CPU time of the workers that ran in this slot before it
        self.generation = 0            # how many times the worker was started again
        self.pid = None
        self._ctx, self._model_dirs = ctx, model_dirs
        self._pending: dict[int, asyncio.Future] = {}
        self._outbox: queue.SimpleQueue = queue.SimpleQueue()
        self._seq = itertools.count()
        self._stopping = False
        self._spawn()

    def _spawn(self) -> None:
        self.conn, child = self._ctx.Pipe(duplex=True)
        self.process = self._ctx.Process(target=_worker_main, args=(child, self._model_dirs),
                                         name=f"gesturegen-worker-{self.index}", daemon=True)
        self.process.start()
        child.close()

    def wait_ready(self, timeout_s: float) -> None:
        """Block until the worker has loaded its models (ConfigError if it died or took too long)."""
        ready = wait([self.conn, self.process.sentinel], timeout=timeout_s)
        if self.conn not in ready:
            self.process.join(timeout=1.0)
            how = f"exit code {self.process.exitcode}" if ready else f"not ready after {timeout_s:g} s"
            raise ConfigError("--workers", f"generation worker {self.index} did not start ({how}; its error, if "
                                           "any, is printed above); --workers 0 runs the streams in threads instead")
        _, self.pid, self.cpu_s = self.conn.recv()

    def start_threads(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        threading.Thread(target=self._send_loop, name=f"worker-{self.index}-send", daemon=True).start()
        threading.Thread(target=self._read_loop, name=f"worker-{self.index}-read", daemon=True).start()

    def request(self, op: str, key, arg) -> asyncio.Future | None:
        if op == "discard":
            self._outbox.put((-1, op, key, arg))
            return None
        seq = next(self._seq)
        fut = self._loop.create_future()
        self._pending[seq] = fut
        self._outbox.put((seq, op, key, arg))
        return fut

    def _send_loop(self) -> None:
        while True:
            msg = self._outbox.get()
            if msg is None:
                try:
                    self.conn.send(None)
                except (OSError, ValueError):
                    pass
                return
            try:
                self.conn.send(msg)
            except (OSError, ValueError):    # the worker died: this call fails like those in flight
                self._loop.call_soon_threadsafe(self._resolve, msg[0], (
                    "error", "internal", f"generation worker {self.index} stopped"), self.cpu_s)

    def _read_loop(self) -> None:
        while True:
            ready = wait([self.conn, self.process.sentinel])
            if self.conn in ready:
                try:
                    seq, reply, cpu = self.conn.recv()
                except (EOFError, OSError):
                    ready = [self.process.sentinel]
                else:
                    self._loop.call_soon_threadsafe(self._resolve, seq, reply, cpu)
                    continue
            # the worker process is gone
            self.process.join()
            if self._stopping:
                return
            log.error("generation worker %d (pid %s) stopped with exit code %s; starting another",
                      self.index, self.pid, self.process.exitcode)
            self._loop.call_soon_threadsafe(self._fail_all)
            self.cpu_before_s += self.cpu_s
            self.generation += 1
            self._spawn()
            try:
                self.wait_ready(120.0)
            except ConfigError as exc:
                log.error("%s", exc)
                return

    def _resolve(self, seq: int, reply, cpu: float) -> None:
        self.cpu_s = cpu
        fut = self._pending.pop(seq, None)
        if fut is not None and not fut.done():
            fut.set_result(reply)

    def _fail_all(self) -> None:
        pending, self._pending = self._pending, {}
        for fut in pending.values():
            if not fut.done():
                fut.set_result(("error", "internal", f"generation worker {self.index} stopped"))

    def stop(self) -> None:
        self._stopping = True
        self._outbox.put(None)
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()


class ProcessHost:
    """Streams in ``workers`` processes; each connection stays on the worker it was given
    (the one with the fewest streams), since a stream's state lives there."""

    kind = "processes"

    def __init__(self, model_dirs: dict[str, str], *, workers: int, start_timeout_s: float = 120.0):
        self._model_dirs = {k: str(v) for k, v in model_dirs.items()}
        self.n_workers = max(1, int(workers))
        self._start_timeout_s = start_timeout_s
        self._workers: list[_Worker] = []
        self._of: dict = {}

    async def start(self) -> None:
        """Start the workers and wait until each has loaded the models."""
        ctx = mp.get_context("spawn")          # no fork of a process with an event loop and threads
        self._workers = [_Worker(ctx, self._model_dirs, i) for i in range(self.n_workers)]
        loop = asyncio.get_running_loop()
        for w in self._workers:
            await loop.run_in_executor(None, w.wait_ready, self._start_timeout_s)
            w.start_threads(loop)

    async def _call(self, key, op: str, arg=None):
        index, generation = self._of[key]
        w = self._workers[index]
        if w.generation != generation:
            raise StreamFailure("internal", f"generation worker {index} stopped; the stream was lost with it")
        return _result(await w.request(op, key, arg))

    async def open(self, key, model: str, settings: dict) -> float:
        w = min(self._workers, key=lambda w: w.n_streams)
        w.n_streams += 1
        self._of[key] = (w.index, w.generation)
        try:
            return await self._call(key, "open", (model, settings))
        except BaseException:
            self._release(key)
            raise

    async def push(self, key, data: bytes, fmt: str) -> np.ndarray:
        return await self._call(key, "push", (data, fmt))

    async def finish(self, key) -> np.ndarray:
        try:
            return await self._call(key, "finish")
        finally:
            self._release(key)

    def discard(self, key) -> None:
        if key in self._of:
            w = self._workers[self._of[key][0]]
            if w.generation == self._of[key][1]:
                w.request("discard", key, None)
            self._release(key)

    def _release(self, key) -> None:
        where = self._of.pop(key, None)
        if where is not None:
            self._workers[where[0]].n_streams -= 1

    def cpu_seconds(self) -> float:
        return time.process_time() + sum(w.cpu_before_s + w.cpu_s for w in self._workers)

    def pids(self) -> list[int]:
        return [os.getpid()] + [w.pid for w in self._workers if w.pid is not None]

    async def aclose(self) -> None:
        loop = asyncio.get_running_loop()
        await asyncio.gather(*(loop.run_in_executor(None, w.stop) for w in self._workers))
