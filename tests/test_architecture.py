"""The package's layering, read from its source: floors import downwards only, no import
cycle between modules, no private helper imported from another module, and no hidden
(function-level) import of the package's own modules outside the command line.

The floors (docs/design.md, "Package layout"), lowest first. A unit (a subpackage, or a
module directly under ``gesturegen/``) may import only units on a lower floor; units on the
same floor do not import each other.
"""

from __future__ import annotations

import ast
import re
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "gesturegen"

FLOORS = (
    ("errors", "_version", "_scalar"),  # the error types; the version string; numpy for one float
    ("_atomic", "defaults"),         # atomic writes; where the shipped model and the data live
    ("_folder",),                    # npz + JSON folders (models, corpora)
    ("motion", "audio"),             # BVH and kinematics; speech and Praat prosody
    ("data",),                       # corpus preparation: pairs, segments, labels, features, folds
    ("models",),                     # CRBM, FCRBM, the stack, the stack's training loop
    ("generation",),                 # speech -> motion with a trained model, smoothing
    ("evaluation",),                 # metrics, held-out comparison, model checks
    ("training",),                   # the training recipe: restarts, style models, calibration
    ("render",),                     # videos and plots
    ("study", "serve"),              # the ranking study with people; live generation over the network
    ("cli",),                        # the command line
    ("gesturegen", "__main__"),      # the package root (lazy public names) and python -m
)
FLOOR = {unit: i for i, units in enumerate(FLOORS) for unit in units}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


class _Imports(ast.NodeVisitor):
    """Every import of a package module: (target module, imported name or None, line,
    inside a function, inside ``if TYPE_CHECKING``)."""

    def __init__(self, module: str, is_package: bool):
        self.package = module if is_package else module.rpartition(".")[0]
        self.found: list[tuple[str, str | None, int, bool, bool]] = []
        self._function = 0
        self._type_checking = 0

    def _add(self, base: str, names: list[str | None], line: int) -> None:
        for name in names:
            target = f"{base}.{name}" if name and f"{base}.{name}" in MODULES else base
            if target in MODULES:
                own = None if target != base else name
                self.found.append((target, own, line, self._function > 0, self._type_checking > 0))

    def visit_Import(self, node):
        for alias in node.names:
            if alias.name.split(".")[0] == "gesturegen":
                self._add(alias.name, [None], node.lineno)

    def visit_ImportFrom(self, node):
        if node.level:
            base_parts = self.package.split(".")
            base_parts = base_parts[: len(base_parts) - (node.level - 1)]
            base = ".".join(base_parts + ([node.module] if node.module else []))
        elif node.module and node.module.split(".")[0] == "gesturegen":
            base = node.module
        else:
            return
        self._add(base, [a.name for a in node.names], node.lineno)

    def _scoped(self, node, attr: str):
        setattr(self, attr, getattr(self, attr) + 1)
        self.generic_visit(node)
        setattr(self, attr, getattr(self, attr) - 1)

    def visit_FunctionDef(self, node):
        self._scoped(node, "_function")

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_If(self, node):
        test = node.test
        if (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
                (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"):
            self._scoped(node, "_type_checking")
        else:
            self.generic_visit(node)


def _imports() -> dict[str, list[tuple[str, str | None, int, bool, bool]]]:
    out = {}
    for module, path in MODULES.items():
        visitor = _Imports(module, path.name == "__init__.py")
        visitor.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        out[module] = visitor.found
    return out


IMPORTS = _imports()


def _floor_violations(imports: dict) -> list[str]:
    wrong = []
    for module, found in imports.items():
        for target, _, line, _, _ in found:
            a, b = _unit(module), _unit(target)
            if a != b and not FLOOR[b] < FLOOR[a]:
                wrong.append(f"{module}:{line}: {a} (floor {FLOOR[a]}) imports {target} ({b}, floor {FLOOR[b]})")
    return wrong


def _parse(module: str, source: str, *, is_package: bool = False):
    visitor = _Imports(module, is_package)
    visitor.visit(ast.parse(source))
    return visitor.found


def test_the_checks_see_imports_and_catch_an_upward_one():
    assert any(t == "gesturegen.motion.types" and name == "Motion" and not in_function
               for t, name, _, in_function, _ in IMPORTS["gesturegen.generation.generate"])
    assert len(MODULES) > 50
    # a model that generates itself: models reaching up to generation, inside a function
    upward = _parse("gesturegen.models.model", "def generate(self):\n    from .. import generation\n")
    assert upward == [("gesturegen.generation", None, 2, True, False)]
    assert _floor_violations({"gesturegen.models.model": upward}) != []
    sideways = _parse("gesturegen.audio.plot", "from ..motion.kinematics import joint_positions\n")
    assert _floor_violations({"gesturegen.audio.plot": sideways}) != []
    down = _parse("gesturegen.evaluation.x", "from ..models.model import GestureModel\n")
    assert _floor_violations({"gesturegen.evaluation.x": down}) == []


def test_every_unit_has_a_floor():
    units = {_unit(m) for m in MODULES}
    assert units - set(FLOOR) == set(), "place the new unit on a floor in FLOORS"


def test_floors_import_downwards_only():
    assert _floor_violations(IMPORTS) == []


def _cycles(graph: dict[str, list[str]]) -> list[str]:
    state, stack, cycles = {}, [], []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for t in graph.get(m, []):
            if state.get(t) == "open":
                cycles.append(" -> ".join(stack[stack.index(t):] + [t]))
            elif t not in state:
                visit(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return cycles


def test_the_cycle_check_finds_a_cycle():
    assert _cycles({"a": ["b"], "b": ["c"], "c": ["a"], "d": ["a"]}) == ["a -> b -> c -> a"]
    assert _cycles({"a": ["b", "c"], "b": ["c"], "c": []}) == []


def test_no_import_cycle_between_modules():
    # runtime imports, at module level or in functions (not those for type annotations only);
    # a module imports its own package's __init__ first, which is not a dependency on siblings
    graph = {m: sorted({t for t, _, _, _, type_only in found
                        if not type_only and t != m and not m.startswith(t + ".")})
             for m, found in IMPORTS.items()}
    assert _cycles(graph) == []


def test_no_private_name_is_imported_from_another_module():
    wrong = [f"{MODULES[m].relative_to(ROOT)}:{line}: {name} from {t}"
             for m, found in IMPORTS.items() for t, name, line, _, _ in found
             if name and name.startswith("_") and not name.startswith("__") and t != m]
    assert wrong == []


def test_library_imports_its_own_modules_at_module_level():
    # an import inside a function hides an edge from the reader; only the command line keeps
    # them, so that `gesturegen --help` does not load numpy, scipy, Praat and matplotlib
    hidden = [f"{MODULES[m].relative_to(ROOT)}:{line}: {t}"
              for m, found in IMPORTS.items() if _unit(m) != "cli"
              for t, _, line, in_function, _ in found if in_function]
    assert hidden == []


def test_the_version_is_set_once():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert "version" not in project and "version" in project.get("dynamic", [])
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    assert setuptools["dynamic"]["version"] == {"attr": "gesturegen._version.__version__"}
    assignments = [p for p in MODULES.values() if "__version__ =" in p.read_text(encoding="utf-8")]
    assert assignments == [PACKAGE / "_version.py"]


def test_the_shipped_files_hold_no_path_of_the_machine_they_were_made_on():
    # the package's data files go into the wheel: an absolute path there means nothing on a
    # user's machine (and names the one the model was trained on)
    import json

    absolute = re.compile(r"^(/|[A-Za-z]:[\\/])")
    found = []

    def walk(value, where):
        if isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{where}.{k}")
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(v, f"{where}[{i}]")
        elif isinstance(value, str) and absolute.match(value):
            found.append(f"{where}: {value}")

    files = sorted((ROOT / "src" / "gesturegen").rglob("*.json"))
    assert files
    for path in files:
        walk(json.loads(path.read_text()), str(path.relative_to(ROOT)))
    assert found == []


_MACHINE_ROOTS = ("home", "Users", "Volumes", "work", "root", "mnt", "media", "opt", "srv", "scratch",
                  "data", "shared", "tmp", "var", "private", "nfs", "net")
_LOCK_FILES = {"package-lock.json"}  # npm's lock file: resolved registry URLs only
_DATA_ENV = "GESTUREGEN_DATA"
_DATA_SETTING = "src/gesturegen/defaults.py"


# a slash and a machine root, a tilde home folder (not a dot-folder), a Windows drive
_ABSOLUTE = re.compile(rf"(?<![\w./~%-])(?:/(?:{'|'.join(_MACHINE_ROOTS)})(?![\w.-])|~[\w-]*/(?!\.)|\b[A-Za-z]:\\)")
_CLIMB = re.compile(r"(?<![\w./%-])(?:\.\./)+[\w.-]+/")          # dots, slash, a name, slash: a path that climbs
_JS_IMPORT = re.compile(r"""\b(?:from|import)\s*\(?\s*\\?["']$""")  # what comes before an import's path
_FROM_FILE = (r"Path\(__file__\)(?:\.resolve\(\)|\.absolute\(\))?"
              r"((?:\.parent\b|\.parents\[\d+\])(?:\.parent\b)*)")


def _tracked_text_files():
    """(path relative to the root, text) of every tracked file that is text (not binary, not
    a lock file); skips when this is not a git checkout (an unpacked sdist)."""
    try:
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout: the tracked files are unknown")
    for name in sorted(n for n in listed.decode().split("\0") if n):
        path = ROOT / name
        if Path(name).name in _LOCK_FILES or not path.is_file():
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:
            continue
        try:
            yield name, data.decode("utf-8")
        except UnicodeDecodeError:
            continue


def _function_lines(name: str, function: str) -> set[int]:
    """The lines of a top-level function in a tracked Python file, its decorators included."""
    tree = ast.parse((ROOT / name).read_text(encoding="utf-8"))
    (fn,) = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == function]
    return set(range(min([fn.lineno] + [d.lineno for d in fn.decorator_list]), fn.end_lineno + 1))


def _data_setting_lines() -> set[int]:
    """The lines of gesturegen.defaults.data_dir, the one place that names the data's fallback."""
    return _function_lines(_DATA_SETTING, "data_dir")


def _exempt_lines(name: str) -> set[int]:
    """The data setting, and the table of this rule's own examples (below)."""
    if name == _DATA_SETTING:
        return _data_setting_lines()
    if name == "tests/test_architecture.py":
        return _function_lines(name, "test_the_path_rule_finds_places_outside_and_passes_the_rest")
    return set()


def _steps(chain: str) -> int:
    """Parent steps of a chain of ``.parent`` and ``.parents[N]``."""
    return sum(int(n) + 1 if n else 1 for n in re.findall(r"\.parents?(?:\[(\d+)\])?", chain))


def _places_outside(name: str, text: str) -> list[str]:
    """``file:line: what`` for each place outside the repository that this file names."""
    skip = _exempt_lines(name)
    to_root = len(Path(name).parts)                # parent steps from the file up to the root
    named = {}                                     # NAME = Path(__file__)...: its parent steps
    if name.endswith(".py"):
        named = {m.group(1): _steps(m.group(2)) for m in re.finditer(rf"^\s*(\w+)\s*=\s*{_FROM_FILE}", text, re.M)}
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        if number in skip or (name.endswith(".md") and _DATA_ENV in line):
            continue
        hits = [m.group(0) for m in _ABSOLUTE.finditer(line)]
        hits += [m.group(0) for m in _CLIMB.finditer(line) if not _JS_IMPORT.search(line[:m.start()])]
        if name.endswith(".py"):
            hits += [m.group(0) for m in re.finditer(_FROM_FILE, line) if _steps(m.group(1)) > to_root]
            for var, steps in named.items():
                hits += [m.group(0) for m in re.finditer(rf"\b{var}((?:\.parent\b)+)", line)
                         if steps + _steps(m.group(1)) > to_root]
        found += [f"{name}:{number}: {hit}" for hit in hits]
    return found


def _is_doc(name: str) -> bool:
    return name.endswith(".md")


def test_no_tracked_file_names_a_place_outside_the_repository():
    """No line of the code, tests, scripts, benchmarks, CI or packaging names a path outside
    the checkout: a user's clone has none of those places. The rule, line by line, in every
    tracked text file (binary files and npm's lock file are skipped):

    * an absolute path into a machine's own folders fails: one that starts, at a word
      boundary, with a slash and one of ``_MACHINE_ROOTS`` (home folders, the mount, scratch
      and temporary places), a Windows drive, or a tilde home folder followed by anything but
      a dot-folder (the per-user cache and config folders are the same on every machine).
      The operating system's own interfaces (proc, dev, sys, etc, the programs under usr and
      bin) mean the same on every Linux machine and pass, and so do URLs and the servers'
      routes, which start with none of those roots;
    * a relative path that climbs out fails: two dots and a slash at the start of a path,
      then a folder name and another slash. Two dots and a bare name are a name, not a place
      (the server tests send such names as hostile input); two dots inside a path are a URL
      the servers must refuse; a JavaScript import's path is relative to its own file;
    * in Python, a pathlib path built from ``__file__`` (directly, or through a name assigned from it
      in the same file) that takes more parent steps than the file is deep.

    The one exception is the data setting, ``gesturegen.defaults.data_dir`` (its code and
    docstring), which names the fallback; in Markdown, a line that names its environment
    variable documents it (the documents have a test of their own, below). The table of the
    rule's own examples, below, is not read as paths.
    """
    found = [hit for name, text in _tracked_text_files() if not _is_doc(name) for hit in _places_outside(name, text)]
    assert found == []


def test_no_document_names_a_place_outside_the_repository():
    """The same rule for the Markdown documents (README.md, docs/, examples/), apart so that a
    change to the documents shows here: they say where data goes by naming the setting."""
    found = [hit for name, text in _tracked_text_files() if _is_doc(name) for hit in _places_outside(name, text)]
    assert found == []


def test_the_data_setting_is_read_in_one_place():
    """Only gesturegen.defaults.data_dir reads the data setting from the environment."""
    reads = re.compile(r"""(?:getenv|environ\.get|environ\[)\s*\(?\s*(?:["']GESTUREGEN_DATA["']|DATA_ENV\b)""")
    found = [(name, number) for name, text in _tracked_text_files() if name.endswith(".py")
             for number, line in enumerate(text.splitlines(), 1) if reads.search(line)]
    assert len(found) == 1 and found[0][0] == _DATA_SETTING and found[0][1] in _data_setting_lines(), found


@pytest.mark.parametrize(("name", "line", "hit"), [
    ("tests/t.py", 'p = "/home/me/data/x.bvh"', "/home"),
    ("tests/t.py", 'p = "/work/shared/data"', "/work"),
    ("tests/t.py", "out = '/tmp/x.bvh'", "/tmp"),
    ("tests/t.py", 'p = "~/takes/x.bvh"', "~/"),
    ("tests/t.py", r'p = r"C:\Users\me"', "C:\\"),
    ("scripts/s.py", "default ../shared/data/zeggs", "../shared/"),
    ("README.md", "put the takes in ../data/zeggs", "../data/"),
    ("tests/t.py", 'DATA = Path(__file__).resolve().parents[1].parent / "shared"',
     "Path(__file__).resolve().parents[1].parent"),
    ("tests/t.py", "REPO = Path(__file__).resolve().parents[1]\nX = REPO.parent", "REPO.parent"),
    ("benchmarks/b.py", "HERE = Path(__file__).resolve().parent\nX = HERE.parent.parent", "HERE.parent.parent"),
    ("tests/t.py", 'p = "https://example.org/home/x"', None),
    ("tests/t.py", 'get("/static/../server.py")  # a route the server must refuse', None),
    ("tests/t.py", '{"participant": "../x"}', None),
    ("tests/t.py", "\"import { t } from '../utils/X.js';\"", None),
    (".ci/run", "command -v npm >/dev/null 2>&1; /usr/bin/env bash", None),
    ("tests/t.py", 'Path("/proc/self/status")', None),
    ("src/gesturegen/m.py", "models are cached in ~/.cache/gesturegen", None),
    ("tests/t.py", "ROOT = Path(__file__).resolve().parents[1]\nX = ROOT / 'src'", None),
    ("README.md", "set GESTUREGEN_DATA (else ../shared/data beside the checkout)", None),
])
def test_the_path_rule_finds_places_outside_and_passes_the_rest(name, line, hit):
    found = _places_outside(name, line)
    assert [f.rsplit(": ", 1)[1] for f in found] == ([hit] if hit else [])


# ---------------------------------------------------------------- the stages after the model
STAGES_PACKAGE = "gesturegen.generation.stages"
# the package's two shared modules: the Stage type and what the speech-driven stages read
STAGE_SUPPORT = {f"{STAGES_PACKAGE}.stage", f"{STAGES_PACKAGE}.speech"}
STAGE_MODULES = sorted(m for m in MODULES if m.startswith(STAGES_PACKAGE + ".") and m not in STAGE_SUPPORT)

# what of a stage module other code may use, and why; a stage's settings types
# (``...Config``, ``...Settings``) may be used anywhere
USED_OUTSIDE = {
    ("frame_rate", "at_frame_rate"): "evaluation resamples finished motion of another frame rate to measure it",
    ("smoothing", "smooth_motion"): "the paper's smoothing as a library function, for anyone's motion",
    ("smoothing", "wrist_acceleration"): "a measure (the smoothing's threshold), used by evaluation",
    ("smoothing", "wrist_position_fn"): "the wrists' world positions, for the same measure",
}


def test_every_stage_module_holds_one_stage_whose_parts_live_there_and_the_list_holds_them_all():
    import importlib

    from gesturegen.generation.stages import STAGES

    modules = [importlib.import_module(m) for m in STAGE_MODULES]
    assert modules and all(isinstance(getattr(m, "STAGE", None), type(STAGES[0])) for m in modules)
    assert sorted(id(m.STAGE) for m in modules) == sorted(id(s) for s in STAGES)     # each once, none else
    assert len({s.name for s in STAGES}) == len(STAGES)
    for m in modules:
        parts = [m.STAGE.settings, m.STAGE.offline] + ([m.STAGE.live] if m.STAGE.live is not None else [])
        assert {p.__module__ for p in parts} == {m.__name__}, m.__name__


def test_a_stage_module_imports_no_other_stage_so_only_the_list_orders_them():
    wrong = [f"{m}:{line}: {t}" for m in STAGE_MODULES for t, _, line, _, _ in IMPORTS[m]
             if t == STAGES_PACKAGE or t in STAGE_MODULES]
    assert wrong == []


def _stage_uses_outside(imports: dict) -> list[str]:
    wrong = []
    for module, found in imports.items():
        if module == STAGES_PACKAGE or module.startswith(STAGES_PACKAGE + "."):
            continue
        for target, name, line, _, _ in found:
            if target not in STAGE_MODULES or name is None:
                continue
            short = target.rpartition(".")[2]
            if (short, name) not in USED_OUTSIDE and not name.endswith(("Config", "Settings")):
                wrong.append(f"{module}:{line}: {name} from {short}")
    return wrong


def test_no_stage_is_applied_outside_the_list():
    # a stage's function imported elsewhere would apply it out of the list's order; the list's
    # own runners (run_offline, LiveStages, finish_stream) are the only way in
    assert _stage_uses_outside(IMPORTS) == []
    calls = []
    for module, path in MODULES.items():
        if module == STAGES_PACKAGE:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr in ("offline", "live") and module.startswith("gesturegen."):
                calls.append(f"{module}:{node.lineno}: .{node.func.attr}(...)")
    assert calls == []


def test_the_stage_check_sees_a_stage_applied_elsewhere():
    found = _parse("gesturegen.generation.generate",
                   "from .stages.rest import blend_to_rest, RestConfig\nfrom .stages import run_offline\n")
    assert _stage_uses_outside({"gesturegen.generation.generate": found}) == \
        ["gesturegen.generation.generate:1: blend_to_rest from rest"]


def test_the_design_docs_table_of_stages_is_the_list():
    from gesturegen.generation.stages import stage_table

    assert stage_table() in (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
