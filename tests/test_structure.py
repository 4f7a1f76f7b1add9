"""The package's shape: no import cycles between shoal's modules, a schema that imports no
domain module, and no compiled-simulation function beyond the size limits."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SOURCE = Path(__file__).resolve().parents[1] / "src" / "shoal"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SOURCE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imported_module(node: ast.ImportFrom, package: str) -> str:
    """The absolute name of the module a ``from ... import`` in ``package`` imports from."""
    base = node.module or ""
    if node.level:
        anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
        base = ".".join([*anchor, base] if base else anchor)
    return base


def _top_level_imports(path: Path, modules: set[str]) -> set[str]:
    """The shoal modules that ``path`` imports at its top level, for running or for type
    checking (``if TYPE_CHECKING``); imports inside functions are left out."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    body = list(ast.parse(path.read_text()).body)
    while body:
        node = body.pop()
        if isinstance(node, ast.If):
            body += node.body + node.orelse
        elif isinstance(node, ast.Try):
            body += node.body
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name in modules}
        elif isinstance(node, ast.ImportFrom):
            base = _imported_module(node, package)
            for alias in node.names:  # `from .pkg import module` imports the module itself
                candidate = f"{base}.{alias.name}"
                found.add(candidate if candidate in modules else base)
    return {m for m in found if m in modules and m != name}


def _graph() -> dict[str, set[str]]:
    paths = {_module_name(p): p for p in SOURCE.rglob("*.py")}
    modules = set(paths)
    return {name: _top_level_imports(path, modules) for name, path in paths.items()}


def test_no_import_cycles() -> None:
    graph = _graph()
    assert {"shoal.formation", "shoal.config"} <= graph["shoal.scenario"]  # the parse works
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(module: str, trail: list[str]) -> None:
        state[module] = 1
        for other in sorted(graph[module]):
            if state.get(other) == 1:
                cycle = [*trail[trail.index(other) :], other] if other in trail else [other]
                pytest.fail("import cycle: " + " -> ".join([*cycle]))
            if other not in state:
                visit(other, [*trail, other])
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


def test_the_schema_imports_no_domain_module() -> None:
    assert _graph()["shoal.config"] == set()


def test_the_domain_reads_settings_from_the_schema_only() -> None:
    graph = _graph()
    for module in ("shoal.formation", "shoal.geometry", "shoal.fish", "shoal.controllers.lpsi"):
        assert "shoal.scenario" not in graph[module], module


def _functions(path: Path) -> list[tuple[str, int, int]]:
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            arguments = node.args
            count = len(arguments.posonlyargs) + len(arguments.args) + len(arguments.kwonlyargs)
            out.append((node.name, node.end_lineno - node.lineno + 1, count))  # type: ignore[operator]
    return out


def test_simulation_functions_are_small_and_take_few_parameters() -> None:
    too_big = []
    for path in sorted((SOURCE / "sim").glob("*.py")):
        for name, lines, parameters in _functions(path):
            if lines > 80 or parameters > 12:
                too_big.append(f"{path.name}:{name} ({lines} lines, {parameters} parameters)")
    assert not too_big, too_big


def test_simulate_is_a_thin_wrapper() -> None:
    sizes = {name: lines for name, lines, _ in _functions(SOURCE / "sim" / "loop.py")}
    assert sizes["simulate"] <= 60


def _is_kernel(node: ast.FunctionDef) -> bool:
    """Whether ``node`` is compiled: decorated with numba's ``njit`` or shoal's ``inner_kernel``."""
    return any(
        "njit" in ast.unparse(d) or "inner_kernel" in ast.unparse(d) for d in node.decorator_list
    )


def _inner_kernels() -> dict[str, set[str]]:
    """For each module, the names it defines with ``@inner_kernel``."""
    found: dict[str, set[str]] = {}
    for path in SOURCE.rglob("*.py"):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.FunctionDef):
                if any(ast.unparse(d) == "inner_kernel" for d in node.decorator_list):
                    found.setdefault(_module_name(path), set()).add(node.name)
    return found


def _python_uses(path: Path, local: set[str]) -> list[str]:
    """Where the code of ``path`` that Python runs (outside its kernels) names one of ``local``."""
    uses: list[str] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef) and _is_kernel(child):
                continue
            if isinstance(child, ast.Name) and child.id in local:
                uses.append(f"{path.name}:{child.lineno} {child.id}")
            visit(child)

    visit(ast.parse(path.read_text()))
    return uses


def test_no_python_code_of_shoal_calls_an_inner_kernel() -> None:
    """An inner kernel (shoal.compiling.inner_kernel) has no entry point for Python: called from
    Python it raises. No code of shoal outside its kernels names one, defined in its module or
    imported into it, so no run of shoal can reach such a call."""
    inner = _inner_kernels()
    assert len({name for names in inner.values() for name in names}) >= 50  # the parse works
    uses = []
    for path in sorted(SOURCE.rglob("*.py")):
        name = _module_name(path)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        local = set(inner.get(name, set()))
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = _imported_module(node, package)
                local |= {a.asname or a.name for a in node.names if a.name in inner.get(base, ())}
        uses += _python_uses(path, local)
    assert not uses, uses
