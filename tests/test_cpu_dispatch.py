"""The same numbers on every CPU (docs/design.md, "The same numbers on every CPU").

A live stream runs a few steps in Python floats where offline generation runs numpy, and
promises the same bits. numpy chooses its kernels for the CPU it finds (on CPUs with
AVX-512, its own vectorised sine, arc tangent, exponential, ...), and those can differ in
the last bit from the C library's that Python's ``math`` calls. Two guards, so that a
machine of one kind catches what would fail on another:

- the source: no module calls ``math``'s transcendental functions, whose last bits depend on
  the C library, except where no numpy path has to match (listed below, with the reason);
  the plain-float paths call numpy's own kernels through ``gesturegen._scalar``;
- the tests marked ``bitwise`` run a second time with numpy's dispatch limited to its
  baseline (``NPY_DISABLE_CPU_FEATURES``, numpy's documented run-time switch), so that on a
  CPU with features above the baseline both kinds of kernel are exercised.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "gesturegen"

# math functions whose results are not exactly rounded (IEEE fixes only + - * / and sqrt)
TRANSCENDENTAL = {"sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh",
                  "acosh", "atanh", "exp", "exp2", "expm1", "log", "log2", "log10", "log1p", "pow", "hypot",
                  "erf", "erfc", "gamma", "lgamma", "cbrt", "dist"}

# (module, function): why a math function there has no numpy path to match
ALLOWED = {
    ("gesturegen/generation/stages/emphasis.py", "exp"): "one smoothing coefficient per run, shared offline and live",
}


def _math_calls(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    return [(node.lineno, node.func.attr) for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
            and isinstance(node.func.value, ast.Name) and node.func.value.id == "math"
            and node.func.attr in TRANSCENDENTAL]


def test_no_library_transcendental_where_numpy_must_be_matched():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).as_posix()
        found += [f"{rel}:{line}: math.{name}" for line, name in _math_calls(path) if (rel, name) not in ALLOWED]
    assert not found, "use gesturegen._scalar (numpy's kernels) instead:\n" + "\n".join(found)
    # the allow list names only what is still there
    present = {(path.relative_to(PACKAGE.parent).as_posix(), name)
               for path in PACKAGE.rglob("*.py") for _, name in _math_calls(path)}
    assert set(ALLOWED) <= present


def test_scalar_functions_are_numpys_kernels_bit_for_bit(rng):
    from gesturegen import _scalar

    x = np.concatenate([rng.uniform(-7.0, 7.0, 4000), rng.normal(0.0, 1e-6, 50), [0.0, -0.0, np.pi, 1.0, -1.0]])
    u = np.clip(x / 7.0, -1.0, 1.0)
    y = rng.uniform(-7.0, 7.0, x.size)
    for name, f, args in (("sin", np.sin, (x,)), ("cos", np.cos, (x,)), ("tanh", np.tanh, (x,)),
                          ("asin", np.arcsin, (u,)), ("atan2", np.arctan2, (y, x))):
        one = np.array([getattr(_scalar, name)(*v) for v in zip(*(a.tolist() for a in args))])
        np.testing.assert_array_equal(one, f(*args), err_msg=name)
        # and from any place in an array: the vectorised paths call numpy on strided views
        np.testing.assert_array_equal(f(*(np.stack([a, a], axis=1)[:, 1] for a in args)), f(*args), err_msg=name)


def _features_above_baseline() -> list[str]:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def test_bitwise_tests_pass_with_numpys_dispatch_limited(tmp_path):
    found = _features_above_baseline()
    if not found:
        pytest.skip("numpy finds no CPU feature above its baseline here: one kind of kernel only")
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=" ".join(found))
    check = subprocess.run([sys.executable, "-c", "import numpy as np; "
                            "from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__; "
                            "print(' '.join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)))"],
                           env=env, capture_output=True, text=True, check=True)
    assert check.stdout.strip() == "", f"the dispatch was not limited: {check.stdout!r} {check.stderr!r}"
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-m", "bitwise", "-p", "no:cacheprovider",
                          "--basetemp", str(tmp_path / "t"), str(ROOT / "tests")],
                         env=env, capture_output=True, text=True, cwd=ROOT)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert " passed" in run.stdout
