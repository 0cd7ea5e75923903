"""The front end's imports run one way (docs: /work/shared design ARCHITECTURE, "Import one way").

Read with ``ast`` from the source tree, not by importing, so a cycle that Python would tolerate
(a function-local import, a module imported half-initialised) still fails here:

- no cycle among the package's module-level imports;
- no function-local import of one of vsplan's own modules (the optional extras -- mujoco,
  dask, matplotlib, plotly, scipy -- are third-party and may stay lazy);
- no ``_private`` name imported from, or used on, another vsplan module. Private *modules*
  (``_core``, the engine; ``_xacro_safe``, the reader behind ``urdf``) are the package's own
  and may be imported by it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "python" / "vsplan"

# vsplan modules that may be imported inside a function, with the reason. MuJoCo, Dask, SciPy,
# Plotly and PIL are third-party and imported where they are used; of our own modules only the
# figures, which import matplotlib.
LAZY_ALLOWED: dict[str, str] = {
    "vsplan.figures": "matplotlib stays out of `import vsplan`; only a command that draws loads it",
}

# The layers, lowest first (python/vsplan, ARCHITECTURE "Python front end"): a module imports
# only from its own layer or a lower one. A new module must be placed here.
LAYERS: dict[str, list[str]] = {
    "engine": ["vsplan._core"],
    "configuration": ["vsplan.files", "vsplan.toml_edit", "vsplan._xacro_safe", "vsplan.urdf", "vsplan.models",
                      "vsplan.stats", "vsplan.scenario"],
    "report": ["vsplan.report", "vsplan.figures"],
    "control": ["vsplan.control"],
    "arms": ["vsplan.arm_base", "vsplan.mujoco_arm", "vsplan.arm", "vsplan.execution"],
    "analysis": ["vsplan.pipeline", "vsplan.calibrate", "vsplan.optimization", "vsplan.mapping",
                 "vsplan.validation", "vsplan.replanning", "vsplan.experiment"],
    "commands": ["vsplan.api"],
    "cli": ["vsplan.cli", "vsplan.__main__"],
    "package": ["vsplan"],
}
RANK = {m: i for i, (_, mods) in enumerate(LAYERS.items()) for m in mods}


def _modules() -> dict[str, ast.Module]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = ast.parse(path.read_text(encoding="utf-8"), str(path))
    return out


MODULES = _modules()
EXTENSIONS = {"vsplan._core"}          # compiled: imports nothing of ours


def _is_module(name: str) -> bool:
    return name in MODULES or name in EXTENSIONS


def _absolute(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = module.split(".") if module in MODULES and _is_package(module) else module.split(".")[:-1]
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _is_package(module: str) -> bool:
    return (PACKAGE.parent / module.replace(".", "/") / "__init__.py").exists()


def _targets(module: str, node: ast.AST) -> list[tuple[str, str | None]]:
    """(imported vsplan module, imported name or None) for an import node."""
    out: list[tuple[str, str | None]] = []
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name == "vsplan" or alias.name.startswith("vsplan."):
                out.append((alias.name, None))
    elif isinstance(node, ast.ImportFrom):
        source = _absolute(module, node)
        if source == "vsplan" or source.startswith("vsplan."):
            for alias in node.names:
                full = f"{source}.{alias.name}"
                out.append((full, None) if _is_module(full) else (source, alias.name))
    return out


def _walk_scoped(tree: ast.AST):
    """(node, inside_function) for every node."""
    stack = [(tree, False)]
    while stack:
        node, inside = stack.pop()
        yield node, inside
        for child in ast.iter_child_nodes(node):
            stack.append((child, inside or isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))))


def _graph() -> dict[str, set[str]]:
    """Module -> the vsplan modules it imports, wherever the import stands (a function-local
    import hides a cycle from Python, not from this graph)."""
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for module, tree in MODULES.items():
        for node, inside in _walk_scoped(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            if isinstance(node, ast.ImportFrom) and node.module == "__future__":
                continue
            for target, _ in _targets(module, node):
                if target in MODULES and target != module:
                    graph[module].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    found: list[list[str]] = []
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                found.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    return found


def test_the_package_is_found():
    assert "vsplan" in MODULES and "vsplan.scenario" in MODULES


def test_no_import_cycle():
    graph = _graph()
    # The package's own modules never import the package root: `import vsplan` inside the
    # package is a back edge to __init__, which imports everything.
    back = sorted(m for m, targets in graph.items() if m != "vsplan" and "vsplan" in targets)
    assert not back, f"modules importing the vsplan package root: {back}"
    cycles = _cycles(graph)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_no_function_local_import_of_vsplan():
    bad = []
    for module, tree in MODULES.items():
        for node, inside in _walk_scoped(tree):
            if inside and isinstance(node, (ast.Import, ast.ImportFrom)):
                for target, _ in _targets(module, node):
                    if target not in LAZY_ALLOWED:
                        bad.append(f"{module}:{node.lineno} imports {target}")
    assert not bad, "function-local imports of vsplan modules:\n" + "\n".join(bad)


def test_every_module_has_a_layer():
    assert sorted(set(MODULES) - set(RANK)) == []


def test_imports_run_down_the_layers():
    names = list(LAYERS)
    bad = []
    for module, targets in _graph().items():
        for target in sorted(targets):
            if module in RANK and target in RANK and RANK[target] > RANK[module]:
                bad.append(f"{module} ({names[RANK[module]]}) imports {target} ({names[RANK[target]]})")
    assert not bad, "imports up the layers:\n" + "\n".join(bad)


def _module_aliases(module: str, tree: ast.Module) -> dict[str, str]:
    """Local names bound to a vsplan module anywhere in ``module``."""
    aliases: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name == "vsplan" or alias.name.startswith("vsplan."):
                    if alias.asname:
                        aliases[alias.asname] = alias.name
                    else:
                        aliases["vsplan"] = "vsplan"
        elif isinstance(node, ast.ImportFrom):
            source = _absolute(module, node)
            for alias in node.names:
                full = f"{source}.{alias.name}"
                if _is_module(full):
                    aliases[alias.asname or alias.name] = full
    return aliases


def test_no_private_name_across_modules():
    bad = []
    for module, tree in MODULES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                for target, name in _targets(module, node):
                    if name is not None and name.startswith("_") and target != module:
                        bad.append(f"{module}:{node.lineno} imports {target}.{name}")
        aliases = _module_aliases(module, tree)
        for node in ast.walk(tree):
            if not isinstance(node, ast.Attribute) or not node.attr.startswith("_"):
                continue
            if node.attr.startswith("__") and node.attr.endswith("__"):
                continue
            # resolve a chain such as vsplan.api._x or F._save
            chain = []
            value = node.value
            while isinstance(value, ast.Attribute):
                chain.append(value.attr)
                value = value.value
            if not isinstance(value, ast.Name) or value.id not in aliases:
                continue
            owner = ".".join([aliases[value.id]] + chain[::-1])
            full = f"{owner}.{node.attr}"
            if _is_module(full):
                continue                   # a private module (vsplan._core), not a name
            if owner in MODULES or owner in EXTENSIONS:
                if owner != module:
                    bad.append(f"{module}:{node.lineno} uses {full}")
    assert not bad, "private names used across modules:\n" + "\n".join(bad)


@pytest.mark.parametrize("text, expect", [
    ("def f():\n    from vsplan import files\n", "function"),
    ("from vsplan.files import _hidden\n", "private"),
])
def test_the_checks_see_what_they_forbid(text, expect):
    tree = ast.parse(text)
    if expect == "function":
        assert any(inside and isinstance(n, ast.ImportFrom) for n, inside in _walk_scoped(tree))
    else:
        node = tree.body[0]
        assert _targets("vsplan.x", node) == [("vsplan.files", "_hidden")]
