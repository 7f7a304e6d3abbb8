"""The package's layer map (``r50lib/__init__.py``): data flows one way.

Every module belongs to one layer, and imports at run time (imports for type hints
only, under ``if TYPE_CHECKING:``, do not count) only from the layers above its own. A
new module is added here, where its imports put it.
"""

import ast
import re
from pathlib import Path

import pytest

import r50lib

PACKAGE = Path(r50lib.__file__).resolve().parent
#: The layers of the docstring of r50lib/__init__.py, top first.
LAYERS = (
    ("_numba",),
    ("_validation", "_paths", "digits", "_qp_kernel", "_truth_kernel", "_lq_kernel",
     "_engine_kernel"),
    ("model", "frames", "discretize", "riccati", "qp", "_output"),
    ("trajectories", "limits", "disturbance", "_store", "generic_qp"),
    ("tracking", "metrics", "nonlinear"),
    ("simulation", "derivation", "_engine", "tradeoff", "controller", "sampled", "lq",
     "sensors", "margins", "waypoint"),
    ("bounded", "sweep", "tracker", "flight", "first_example", "exercises",
     "estimation"),
    ("cases", "mpc_tracker", "pole_weights", "lqg"),
    ("plots", "claims", "robustness", "truth_cases"),
    ("reproduce", "sweep_job", "robustness_job", "authority"),
    ("cli",),
    ("__main__",),
)
LAYER = {name: i for i, names in enumerate(LAYERS) for name in names}


def _runtime_imports(path: Path) -> set[str]:
    """The r50lib modules that ``path`` imports outside ``if TYPE_CHECKING:`` blocks."""
    tree = ast.parse(path.read_text())
    typing_only = {id(node) for stmt in ast.walk(tree) if isinstance(stmt, ast.If)
                   and ast.unparse(stmt.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
                   for node in ast.walk(stmt)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and (node.level == 1 or node.module == "r50lib"
                                                  or (node.module or "").startswith("r50lib.")):
            module = (node.module or "").removeprefix("r50lib").lstrip(".")
            if module:
                found.add(module.split(".")[0])
            else:   # from . import a, b
                found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[1] for a in node.names if a.name.startswith("r50lib."))
    return found


def test_every_module_has_a_layer():
    modules = {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    assert modules == set(LAYER)


@pytest.mark.parametrize("name", sorted(LAYER))
def test_imports_go_down_the_layers(name):
    upward = {m: LAYER[m] for m in _runtime_imports(PACKAGE / f"{name}.py")
              if LAYER[m] >= LAYER[name]}
    assert not upward, f"{name} (layer {LAYER[name] + 1}) imports {upward} from its layer or below"


def test_the_docstring_shows_the_same_layers():
    lines = r50lib.__doc__.split("Layers\n------\n")[1].splitlines()
    rules = [i for i, line in enumerate(lines) if line.startswith("====")]
    start = lines[rules[0]].index("=", 4)      # the column of modules
    end = lines[rules[0]].index(" ", start)
    shown: dict[int, list[str]] = {}
    for line in lines[rules[0] + 1:rules[1]]:
        if line[:4].strip():
            layer = int(line[:4])
        shown.setdefault(layer, []).extend(re.findall(r"``(\w+)``", line[start:end]))
    assert [tuple(shown[i]) for i in sorted(shown)] == list(LAYERS)


def test_the_import_parser_sees_relative_imports():
    assert {"model", "_validation", "riccati", "limits"} <= _runtime_imports(PACKAGE / "tracking.py")
    assert "simulation" not in _runtime_imports(PACKAGE / "metrics.py")   # TYPE_CHECKING only


#: A module longer than this says in its docstring which one concept it holds.
LONG_MODULE = 500


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.stem)
def test_a_long_module_names_its_one_concept(path):
    if len(path.read_text().splitlines()) > LONG_MODULE:
        assert "one concept" in (ast.get_docstring(ast.parse(path.read_text())) or "").lower()
