"""The import layers of docs/architecture.md run one way: every import in src/ (module-level
and lazy ones inside functions) names a module of its own layer or of one below."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.support import REPO

SRC = REPO / "src"
#: Bottom to top; a module belongs to the longest prefix that names it.
LAYERS = (
    (
        "dmt_core.errors",
        "dmt_core.progress",
        "dmt_core.notes",
        "dmt_core.shape_checks",
    ),
    ("dmt_core.motion",),
    ("dmt_core.data",),
    ("dmt_core.plugin",),
    ("dmt_core.pipeline",),
    ("dmt_core.evaluation",),
    ("dmt_core.testing",),
    ("dmt_core",),  # the package's public face: every layer's names
    ("dmt_plugins",),
    ("dmt_cli",),
    ("dmt_plugins.commands",),
)


def layer_of(module: str) -> int:
    found = [
        (len(prefix), level)
        for level, prefixes in enumerate(LAYERS)
        for prefix in prefixes
        if module == prefix or module.startswith(prefix + ".")
    ]
    assert found, f"{module} is in no layer: add it to LAYERS and docs/architecture.md"
    return max(found)[1]


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(tree: ast.AST) -> list[tuple[str, int]]:
    """(module, line) of every absolute import of dmt's packages."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] if node.module != "dmt_core" else []  # public names: any layer
            found += [(name, node.lineno) for name in names]
        elif isinstance(node, ast.Import):
            found += [(alias.name, node.lineno) for alias in node.names]
    return [(name, line) for name, line in found if name.split(".")[0].startswith("dmt_")]


def test_every_import_points_down_or_sideways() -> None:
    upward = []
    for path in sorted(SRC.rglob("*.py")):
        module = module_name(path)
        if module == "dmt_core":
            continue  # the public face imports from every layer
        level = layer_of(module)
        for name, line in imported(ast.parse(path.read_text())):
            if layer_of(name) > level:
                upward.append(f"{path.relative_to(REPO)}:{line}: {module} imports {name}")
    assert upward == []


def test_a_module_above_is_seen() -> None:
    """The check reads lazy imports too: a function importing upwards is found."""
    tree = ast.parse("def f():\n    from dmt_core.pipeline.runner import run\n")
    assert [(layer_of(n), line) for n, line in imported(tree)] == [
        (layer_of("dmt_core.pipeline"), 2)
    ]
    assert layer_of("dmt_core.pipeline.runner") > layer_of("dmt_core.data.tracks")


def imported_modules(tree: ast.AST, modules: set[str]) -> set[str]:
    """The modules of ``modules`` that ``tree`` imports, module-level and lazy ones alike:
    ``from package import module`` names the module, ``from module import name`` the module."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                inner = f"{node.module}.{alias.name}"
                found.add(inner if inner in modules else node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return found & modules


def import_graph() -> dict[str, set[str]]:
    """Module -> the modules of src/ it imports (itself left out)."""
    paths = {module_name(path): path for path in SRC.rglob("*.py")}
    return {
        module: imported_modules(ast.parse(path.read_text()), set(paths)) - {module}
        for module, path in paths.items()
    }


def test_no_module_imports_itself_round_a_circle() -> None:
    """No import circle anywhere in src/, through lazy imports too: a circle means two modules
    that each need the other, which one concept in one module never does."""
    from graphlib import CycleError, TopologicalSorter

    try:
        TopologicalSorter(import_graph()).prepare()
    except CycleError as error:
        raise AssertionError(f"import circle: {' -> '.join(error.args[1])}") from None


def test_a_circle_through_a_lazy_import_is_seen() -> None:
    modules = {"dmt_a", "dmt_a.one", "dmt_a.two"}
    one = ast.parse("def f():\n    from dmt_a import two\n")
    two = ast.parse("from dmt_a.one import f\n")
    assert imported_modules(one, modules) == {"dmt_a.two"}
    assert imported_modules(two, modules) == {"dmt_a.one"}
