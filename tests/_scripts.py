"""The repository's scripts and benchmarks as modules, for the tests that call their functions
(they are files, not a package: each is loaded from its path)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from _models_synthetic import TINY

ROOT = Path(__file__).resolve().parents[1]
# the command-line settings that train scripts/cross_validate.py's models in seconds
TINY_SETS = [x for k, v in {**TINY, "crbm.epochs": 2, "fcrbm.epochs": 2}.items() for x in ("--set", f"{k}={v}")]


def load_script(path: str | Path, name: str | None = None):
    """The file at ``path`` (relative to the repository, or absolute) as a module named
    ``name`` (default: the file's stem)."""
    path = ROOT / path
    spec = importlib.util.spec_from_file_location(name or path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
