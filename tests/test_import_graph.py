"""The house's shape: no import cycles in ``silowf/`` and ``cg/``, every module importable on its own, and no
Python module over 600 lines (issue #20).

The graph is built from the import statements each module executes when it is imported (module level,
including ``if``/``try`` blocks and class bodies; imports inside functions run later and are not edges). An
import of ``a.b.c`` from outside the package ``a.b`` also executes ``a/__init__.py`` and ``a/b/__init__.py``,
so it is an edge to those too.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("silowf", "cg")
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    """Every module of the packages by dotted name (``__main__`` modules, which run a command, left out)."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT)
            if "__pycache__" in rel.parts or any(p.startswith(".") for p in rel.parts) or path.stem == "__main__":
                continue
            parts = list(rel.with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _executed_imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """Import statements run when the module is imported (not those inside functions or TYPE_CHECKING)."""
    found: list[ast.Import | ast.ImportFrom] = []

    def walk(body: list[ast.stmt]) -> None:
        for node in body:
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                found.append(node)
            elif isinstance(node, ast.If):
                if "TYPE_CHECKING" not in ast.unparse(node.test):
                    walk(node.body)
                walk(node.orelse)
            elif isinstance(node, ast.Try):
                walk(node.body)
                for h in node.handlers:
                    walk(h.body)
                walk(node.orelse)
                walk(node.finalbody)
            elif isinstance(node, (ast.With, ast.ClassDef)):
                walk(node.body)

    walk(tree.body)
    return found


def _targets(module: str, path: Path, node: ast.Import | ast.ImportFrom) -> set[str]:
    """The modules of this project that ``node`` imports (each with the packages it executes on the way)."""
    names: set[str] = set()
    if isinstance(node, ast.Import):
        names = {a.name for a in node.names}
    else:
        if node.level:
            package = module if path.name == "__init__.py" else module.rpartition(".")[0]
            for _ in range(node.level - 1):
                package = package.rpartition(".")[0]
            base = f"{package}.{node.module}" if node.module else package
        else:
            base = node.module or ""
        names = {base} | {f"{base}.{a.name}" for a in node.names}
    out = set()
    for name in names:
        while name and name not in MODULES:  # `import a.b.c` of a non-module attribute: its module
            name = name.rpartition(".")[0]
        if not name or module.startswith(name + "."):  # its own package: already being imported
            continue
        out.add(name)
        parent = name.rpartition(".")[0]
        while parent:  # the packages executed on the way, unless the importer is inside them
            if not (module == parent or module.startswith(parent + ".")):
                out.add(parent)
            parent = parent.rpartition(".")[0]
    out.discard(module)
    return out


def import_graph() -> dict[str, set[str]]:
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        graph[module] = set().union(*(_targets(module, path, n) for n in _executed_imports(tree)))
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * len(graph)))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_the_graph_sees_relative_and_package_imports():
    graph = import_graph()
    assert "silowf.rundir" in graph["silowf.runner"]                 # from .rundir import …
    assert "silowf.campaign.spec" in graph["silowf.campaign"]        # a package's __init__ and its module
    assert {"silowf.campaign.keys", "silowf.campaign"} <= graph["silowf.validate"] or \
        "silowf.campaign" not in graph["silowf.validate"]            # imported inside a function: no edge
    assert "silowf.engines.lammps.runtime" in graph["silowf.engines.lammps"]


def test_no_import_cycles():
    found = cycles(import_graph())
    assert not found, "import cycles (module-level imports): " + "; ".join(" → ".join(c) for c in found)


@pytest.mark.slow  # about a minute: every module's imports executed again for each module
def test_every_module_imports_on_its_own():
    """Each module imported first, in one interpreter with the project's pure-Python modules dropped before
    each import (compiled extensions stay loaded): an import that only works after another module fails."""
    code = f"""
import importlib, json, sys
failed = {{}}
for name in {sorted(MODULES)!r}:
    for k in [k for k in sys.modules if k.split('.')[0] in {PACKAGES!r}]:
        if str(getattr(sys.modules[k], '__file__', '') or '').endswith('.py'):
            del sys.modules[k]
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as e:
        if (e.name or '').split('.')[0] in {PACKAGES!r}:
            failed[name] = repr(e)
    except BaseException as e:
        failed[name] = f"{{type(e).__name__}}: {{e}}"
print("SILOWF_IMPORTS " + json.dumps(failed))
"""
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=600)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("SILOWF_IMPORTS ")), None)
    assert line is not None, proc.stderr[-2000:]
    failed = json.loads(line.split(" ", 1)[1])
    assert not failed, failed


def _long_modules() -> dict[str, int]:
    return {str(p.relative_to(ROOT)): n for p in MODULES.values()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}


def test_no_module_over_600_lines():
    offenders = _long_modules()
    assert not offenders, f"modules over {MAX_LINES} lines: {offenders}"
