"""Giving freed heap memory back to the system, for a server that runs for days.

A server allocates and frees many short-lived buffers (audio messages, frame messages, the
frames a slow reader leaves queued). On glibc, freed memory stays in the process's heap
arenas, so the resident size creeps up although nothing is kept: in a 20-minute soak of 20
real-time connections and 5 misbehaving clients it grew by 1.4 MB/min while tracemalloc saw
no Python object left behind. glibc's ``malloc_trim(0)`` returns the free pages; the server
and its worker processes call it about once a minute. Elsewhere (macOS, musl, Windows) it is
a no-op. With it the same load's 10-minute soak stayed between 578 and 593 MB (581 MB after
the first minute, 587 MB at the end), where without it the 20-minute soak grew steadily from
582 to 609 MB.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import time

TRIM_EVERY_S = 60.0

__all__ = ["TRIM_EVERY_S", "release_free_memory", "Trimmer"]


@functools.cache
def _malloc_trim():
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        return ctypes.CDLL(name).malloc_trim
    except (OSError, AttributeError):          # not glibc
        return None


def release_free_memory() -> bool:
    """Return free heap pages to the system (glibc ``malloc_trim(0)``); False where unavailable."""
    fn = _malloc_trim()
    if fn is None:
        return False
    fn(0)
    return True


class Trimmer:
    """Calls :func:`release_free_memory` when ``maybe()`` is called and ``every_s`` have passed."""

    def __init__(self, every_s: float = TRIM_EVERY_S):
        self.every_s = every_s
        self._last = time.monotonic()

    def maybe(self) -> None:
        now = time.monotonic()
        if now - self._last >= self.every_s:
            self._last = now
            release_free_memory()
