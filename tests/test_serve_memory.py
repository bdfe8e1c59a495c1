"""Giving freed heap memory back: the call works where glibc is, and the trimmer keeps its pace."""

from __future__ import annotations

import ctypes.util
import sys

import pytest

from gesturegen.serve import memory


def test_release_free_memory_runs_on_glibc():
    if not (sys.platform.startswith("linux") and ctypes.util.find_library("c")):
        pytest.skip("malloc_trim is glibc's")
    assert memory.release_free_memory() is True


def test_trimmer_trims_once_per_period(monkeypatch):
    calls = []
    monkeypatch.setattr(memory, "release_free_memory", lambda: calls.append(1) or True)
    clock = iter([0.0, 10.0, 30.0, 61.0, 62.0, 125.0])
    monkeypatch.setattr(memory.time, "monotonic", lambda: next(clock))
    t = memory.Trimmer(every_s=60.0)            # made at t = 0
    for _ in range(5):                          # at 10, 30, 61, 62, 125 s
        t.maybe()
    assert len(calls) == 2                      # at 61 and at 125


def test_the_server_module_uses_it():
    from gesturegen.serve import hosts, server

    assert server.Trimmer is memory.Trimmer and hosts.Trimmer is memory.Trimmer
