"""The package's layering, read from its source: floors import downwards only, no import
cycle between modules, no private helper imported from another module, and no hidden
(function-level) import of the package's own modules outside the command line.

The floors (docs/design.md, "Package layout"), lowest first. A unit (a subpackage, or a
module directly under ``gesturegen/``) may import only units on a lower floor; units on the
same floor do not import each other.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "gesturegen"

FLOORS = (
    ("errors", "_version", "_scalar"),  # the error types; the version string; numpy for one float
    ("_atomic", "defaults"),         # atomic writes; where the shipped model lives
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
    import re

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
