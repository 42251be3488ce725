"""The package's layer order: no module imports one of a higher layer, and no import cycle.

Every import counts, the ones inside functions too (a lazy import that dodges a cycle is still
a dependency); only imports under ``if TYPE_CHECKING:`` (annotations) are left out. A new
module must be given its layer here.
"""

from __future__ import annotations

import ast
from pathlib import Path

import spacepeg

ROOT = Path(spacepeg.__file__).resolve().parent

LAYERS: list[tuple[str, set[str]]] = [
    ("foundation", {"errors", "paper", "_validate", "_geometry", "_io", "_linalg",
                    "_stiffness_kernel", "servo"}),
    ("environment model", {"contact"}),
    ("compiled kernels", {"_plant_kernels", "_control_kernels", "_first_run"}),
    ("model", {"dh", "model", "floating", "sensor", "trajectory"}),
    ("analysis", {"stiffness", "critic", "task", "impact"}),
    ("plant and controllers", {"plant", "control", "optimize", "predictors"}),
    ("closed loop", {"simulate", "free_flight"}),
    ("scenarios", {"scenarios", "arms"}),
    ("set-up", {"experiment_setup"}),
    ("experiments", {"experiments", "critic_fits"}),
    ("campaigns", {"campaign", "campaign_plots", "study"}),
    ("views", {"viz", "meshcat_server"}),
    ("interfaces", {"gym", "cli", "__main__", ""}),
]  # fmt: skip
"""Lowest first; "" is the package's ``__init__``. A sub-package takes its parent's layer."""

LAYER = {name: i for i, (_, names) in enumerate(LAYERS) for name in names}


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, text: str | None = None) -> set[str]:
    """The package's own modules that `path` (or `text` as that module) imports at run time."""
    module = _module(path)
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found: set[str] = set()

    class Visitor(ast.NodeVisitor):
        def visit_If(self, node: ast.If) -> None:
            test = node.test
            name = getattr(test, "id", getattr(test, "attr", None))
            if name == "TYPE_CHECKING":
                for child in node.orelse:
                    self.visit(child)
                return
            self.generic_visit(node)

        def visit_Import(self, node: ast.Import) -> None:
            for alias in node.names:
                if alias.name.startswith("spacepeg."):
                    found.add(alias.name.removeprefix("spacepeg."))

        def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
            if node.level == 0:
                if node.module and node.module.startswith("spacepeg."):
                    found.add(node.module.removeprefix("spacepeg."))
                return
            base = package[: len(package) - (node.level - 1)]
            if node.module:
                found.add(".".join([*base, node.module]))
            else:
                found.update(".".join([*base, alias.name]) for alias in node.names)
            found.discard("")

    Visitor().visit(ast.parse(path.read_text() if text is None else text))
    found.discard(module)
    return {name.strip(".") for name in found if name.strip(".") != "__version__"}


def _graph() -> dict[str, set[str]]:
    return {_module(p): _imports(p) for p in sorted(ROOT.rglob("*.py"))}


def _layer(module: str) -> int:
    top = module.split(".")[0]
    assert top in LAYER, f"module {module!r} has no layer in tests/test_layers.py"
    return LAYER[top]


def test_every_module_has_a_layer():
    for module in _graph():
        _layer(module)


def test_no_module_imports_a_higher_layer():
    wrong = [
        f"{module} ({LAYERS[_layer(module)][0]}) imports {dep} ({LAYERS[_layer(dep)][0]})"
        for module, deps in _graph().items()
        for dep in sorted(deps)
        if _layer(dep) > _layer(module)
    ]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    graph = _graph()
    known = set(graph)
    # an import of a package's name reaches its __init__; of a module's attribute, the module
    edges = {
        module: {d if d in known else d.rsplit(".", 1)[0] for d in deps}
        for module, deps in graph.items()
    }
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for dep in sorted(edges.get(node, ())):
            if state.get(dep) == 1:
                cycle = [*path[path.index(dep) :], dep]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if dep not in state:
                visit(dep)
        path.pop()
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node)


def test_the_layer_test_sees_a_violation():
    """The checker itself: a lazy import of a higher layer inside a function is found, and a
    type-only one is not."""
    module = ROOT / "plant" / "state.py"
    text = module.read_text()
    assert "simulate" not in _imports(module, text)
    late = text + "\n\ndef _late():\n    from ..simulate import ClosedLoop\n"
    assert "simulate" in _imports(module, late)
    assert _layer("simulate") > _layer("plant.state")
    typed = text + "\nif TYPE_CHECKING:\n    from ..simulate import ClosedLoop\n"
    assert "simulate" not in _imports(module, typed)
