"""The library's layers read from its imports (issue 37, 5): every module imports manip's own
modules at its top, none of a higher layer, and no two import each other; an import inside a
function stays only where start-up needs it, with its reason on the line (``# start-up:``).
docs/conventions.md draws these layers."""

from __future__ import annotations

import ast
from pathlib import Path

import manip

LIBRARY = Path(manip.__file__).parent

#: bottom to top: a module imports its own layer's and those below (docs/conventions.md)
LAYERS = (
    ("manip", "manip.errors", "manip.files", "manip.folders", "manip.constants", "manip.robots"),
    ("manip.model",),
    ("manip.motion",),
    ("manip.control",),
    ("manip.sim",),
    ("manip.arm",),
    ("manip.run",),
    ("manip.movements", "manip.analysis"),
    ("manip.bringup",),
)


def layer_of(module: str) -> int:
    best, found = -1, -1
    for i, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, found = len(prefix), i
    assert found >= 0, f"{module} is in no layer: add it to LAYERS and to docs/conventions.md"
    return found


def modules() -> dict[str, Path]:
    found = {}
    for path in LIBRARY.rglob("*.py"):
        parts = path.relative_to(LIBRARY.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def imports(name: str, path: Path, known: dict[str, Path]) -> tuple[set[str], list[tuple[int, str]], set[str]]:
    """manip's modules ``name`` imports at its top; those it imports inside functions (line,
    module) without a ``# start-up:`` reason on the line; and every one it imports."""
    text = path.read_text()
    lines = text.splitlines()
    top: set[str] = set()
    inner: list[tuple[int, str]] = []
    every: set[str] = set()

    def targets(node) -> list[str]:
        if isinstance(node, ast.Import):
            return [a.name for a in node.names]
        base = node.module or ""
        if node.level:
            package = name if path.name == "__init__.py" else name.rpartition(".")[0]
            for _ in range(node.level - 1):
                package = package.rpartition(".")[0]
            base = f"{package}.{base}" if base else package
        return [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]

    def walk(node, in_function: bool, type_checking: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import | ast.ImportFrom):
                for target in targets(child):
                    if target.split(".")[0] != "manip" or type_checking:
                        continue
                    every.add(target)
                    if not in_function:
                        top.add(target)
                    elif "# start-up:" not in lines[child.lineno - 1]:
                        inner.append((child.lineno, target))
            elif isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                walk(child, True, type_checking)
            elif isinstance(child, ast.If) and getattr(child.test, "id", "") == "TYPE_CHECKING":
                walk(child, in_function, True)
            else:
                walk(child, in_function, type_checking)

    walk(ast.parse(text), False, False)
    return top, inner, every


def graph() -> tuple[dict[str, set[str]], dict[str, list[tuple[int, str]]], dict[str, set[str]]]:
    """manip's modules' imports at their tops (name -> modules), the function-level ones
    without a reason, and every import, wherever it is."""
    known = modules()
    edges, inner, every = {}, {}, {}
    for name, path in known.items():
        top, lazy, anywhere = imports(name, path, known)
        edges[name] = {t for t in top if t in known and t != name}
        every[name] = {t for t in anywhere if t in known and t != name}
        if lazy:
            inner[name] = lazy
    return edges, inner, every


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_module_imports_one_of_a_higher_layer():
    _, _, edges = graph()  # inside a function too
    upward = [
        f"{a} (layer {layer_of(a)}) imports {b} (layer {layer_of(b)})"
        for a, targets in sorted(edges.items())
        for b in sorted(targets)
        if layer_of(b) > layer_of(a)
    ]
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    assert cycles(graph()[0]) == []


def test_an_import_inside_a_function_says_why_start_up_needs_it():
    _, inner, _ = graph()
    said = [f"{name}:{line} imports {target}" for name, lazy in sorted(inner.items()) for line, target in lazy]
    assert not said, "import these at the top, or say why start-up needs them here (# start-up: ...):\n" + "\n".join(
        said
    )


def test_the_checks_see_what_they_check():
    """The graph is manip's own: the layers' bottom and top modules are in it, with edges."""
    edges, _, _ = graph()
    assert {"manip.errors", "manip.model.params", "manip.bringup.sequence"} <= set(edges)
    assert "manip.model.params" in edges["manip.bringup.sequence"] or any(
        "manip.model" in t for t in edges["manip.bringup.sequence"]
    )
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
