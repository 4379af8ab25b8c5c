"""Every module imports on its own, the project's modules import each other without cycles, and
imports inside functions are only the few listed here.

An import cycle between modules works or fails depending on which module is imported first, so
the first test imports each module of ``planner`` and ``app`` first thing: one interpreter imports
them in turn, removing every ``planner``/``app`` module from ``sys.modules`` before each (third-party
libraries stay loaded, so the whole check costs one interpreter's start-up). The second reads the
module-level imports of every module with :mod:`ast` and fails on any cycle among them. The
third fails on an import of a project module inside a function that is not on
:data:`FUNCTION_LEVEL_IMPORTS` (such an import hides a cycle or a dependency from the second).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planner", "app")


def project_modules(root: Path = ROOT, packages=PACKAGES) -> dict[str, Path]:
    """Dotted module name → file, for every ``.py`` file of ``packages`` under ``root``."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def module_level_imports(name: str, path: Path) -> set[str]:
    """Dotted names a module imports when it is loaded: its module-level ``import`` and
    ``from … import …`` statements (also inside module-level ``if``/``try``, except
    ``if TYPE_CHECKING``), relative imports resolved; ``from m import x`` gives ``m`` and ``m.x``."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found: set[str] = set()

    def visit(body):
        for node in body:
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package[: len(package) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module
                found.add(target)
                found.update(f"{target}.{a.name}" for a in node.names)
            elif isinstance(node, ast.If):
                if "TYPE_CHECKING" not in ast.unparse(node.test):
                    visit(node.body)
                    visit(node.orelse)
            elif isinstance(node, ast.Try):
                visit(node.body)
                for handler in node.handlers:
                    visit(handler.body)
                visit(node.orelse)
                visit(node.finalbody)

    visit(ast.parse(path.read_text(encoding="utf-8")).body)
    return found


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module → the project modules it imports at module level. Importing ``a.b.c`` also loads
    the packages ``a`` and ``a.b``, except those the importing module is itself inside."""
    graph = {}
    for name, path in modules.items():
        parts = name.split(".")
        own = {".".join(parts[:k]) for k in range(1, len(parts) + 1)}
        deps = set()
        for target in module_level_imports(name, path):
            if target not in modules or target in own:  # its own package is loading already
                continue
            deps.add(target)
            t = target.split(".")
            deps.update(a for a in (".".join(t[:k]) for k in range(1, len(t))) if a in modules and a not in own)
        graph[name] = deps - {name}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each as a cycle
    ``[a, b, …, a]`` found in it, sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        components.append(set(comp))
    return sorted(_cycle_in(graph, comp) for comp in components)


def _cycle_in(graph, comp: set[str]) -> list[str]:
    """One cycle through the smallest module of a strongly connected component (breadth-first)."""
    start = min(comp)
    parent = {start: None}
    queue = [start]
    for v in queue:
        for w in sorted(graph[v]):
            if w == start:
                path = [v]
                while parent[path[-1]] is not None:
                    path.append(parent[path[-1]])
                return path[::-1] + [start]
            if w in comp and w not in parent:
                parent[w] = v
                queue.append(w)
    raise AssertionError("not a strongly connected component")


# --------------------------------------------------------------------------------- tests
_IMPORT_EACH = textwrap.dedent(
    """
    import importlib, json, sys, traceback
    packages = tuple(json.loads(sys.argv[2]))
    results = {}
    for name in json.loads(sys.argv[1]):
        for loaded in [m for m in sys.modules if m.split(".")[0] in packages]:
            del sys.modules[loaded]  # the project starts afresh; third-party libraries stay loaded
        try:
            importlib.import_module(name)
            msg = ""
        except ModuleNotFoundError as e:  # an optional third-party dependency is a skip
            third_party = e.name and e.name.split(".")[0] not in packages
            msg = "skip: " + str(e) if third_party else traceback.format_exc()
        except BaseException:
            msg = traceback.format_exc()
        results[name] = msg
    print(json.dumps(results))
    """
)


def import_each_first(names, root: Path = ROOT, packages=PACKAGES) -> dict[str, str]:
    """Module → "" when it imports as the first project module loaded, else the traceback (or
    "skip: …" for a missing third-party dependency); one interpreter for all of them."""
    out = subprocess.run(
        [sys.executable, "-c", _IMPORT_EACH, json.dumps(list(names)), json.dumps(list(packages))],
        cwd=root, capture_output=True, text=True, timeout=600, check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_every_module_imports_first():
    names = sorted(project_modules())
    results = import_each_first(names)
    assert set(results) == set(names)
    failed = {n: msg for n, msg in results.items() if msg and not msg.startswith("skip: ")}
    assert not failed, "\n".join(f"{n}:\n{msg}" for n, msg in failed.items())


def test_the_import_check_finds_a_module_that_fails_first(tmp_path):
    files = {
        "pkg/__init__.py": "",
        "pkg/a.py": "from .b import g\ndef f(): pass\n",
        "pkg/b.py": "from .a import f\ndef g(): pass\n",  # works after a, fails first
        "pkg/c.py": "import not_a_module_anywhere\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    res = import_each_first(["pkg.a", "pkg.b", "pkg.c"], tmp_path, ("pkg",))
    assert "ImportError" in res["pkg.a"] and "ImportError" in res["pkg.b"]  # a → b → a, either way
    assert res["pkg.c"].startswith("skip: ")
    (tmp_path / "pkg/b.py").write_text("def g(): pass\n")
    res = import_each_first(["pkg.b", "pkg.a"], tmp_path, ("pkg",))
    assert res == {"pkg.b": "", "pkg.a": ""}


def test_no_import_cycles():
    cycles = import_cycles(import_graph(project_modules()))
    assert not cycles, "import cycles: " + "; ".join(" → ".join(c) for c in cycles)


def test_the_cycle_check_finds_cycles(tmp_path):
    files = {
        "pkg/__init__.py": "",
        "pkg/a.py": "from .b import f\n",
        "pkg/b.py": "import numpy\nfrom . import c\n",
        "pkg/c.py": "from pkg.a import g\n",
        "pkg/d.py": "def late():\n    from .a import g\n",  # inside a function: not followed
        "pkg/e.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .d import late\n",
        "pkg/sub/__init__.py": "from .x import y\n",  # a package importing its own module: no cycle
        "pkg/sub/x.py": "from ..a import f\nfrom . import z\n",
        "pkg/sub/z.py": "",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    graph = import_graph(project_modules(tmp_path, ("pkg",)))
    assert graph["pkg.sub.x"] == {"pkg.a", "pkg.sub.z"}
    assert graph["pkg.d"] == graph["pkg.e"] == set()
    assert import_cycles(graph) == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
    (tmp_path / "pkg/d.py").write_text("from .e import x\n")
    (tmp_path / "pkg/e.py").write_text("import pkg.d\n")
    cycles = import_cycles(import_graph(project_modules(tmp_path, ("pkg",))))
    assert cycles == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"], ["pkg.d", "pkg.e", "pkg.d"]]


# ------------------------------------------------------------------- function-level imports
#: The only imports of project modules inside functions, (importing module, imported module) →
#: why. Everything else is imported at module level. Third-party imports
#: inside functions are for heavy optional dependencies only: matplotlib (render), ezdxf
#: (fabrication DXF), viser (viewer, animation HTML), uvicorn (serve).
FUNCTION_LEVEL_IMPORTS = {
    ("app.cli", "app.server"): "FastAPI, uvicorn and viser cost ~0.4 s: only `selffold serve` pays it",
    ("app.server", "app.viewer"): "viser (~0.3 s, a websocket server) only when serving, not in create_app",
    ("planner.pipeline", "planner.formats.mesh"): "trimesh (~0.2 s) only when output files are built",
    ("planner.families", "planner.user_motion"): "cycle: user_motion → continuous → families "
    "(continuous re-exports the simple-fold generator)",
}


def function_level_imports(name: str, path: Path, modules) -> set[tuple[str, str]]:
    """(module, project module) for every import of a project module inside a function."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = package[: len(package) - (node.level - 1)] if node.level else []
                t = ".".join(base + ([node.module] if node.module else []))
                targets = [f"{t}.{a.name}" for a in node.names] + [t]
            else:
                continue
            hit = next((t for t in targets if t in modules), None)
            if hit is not None:
                found.add((name, hit))
    return found


def test_project_imports_inside_functions_are_only_the_listed_ones():
    modules = project_modules()
    found = set().union(*(function_level_imports(n, p, modules) for n, p in modules.items()))
    unlisted = sorted(found - set(FUNCTION_LEVEL_IMPORTS))
    assert not unlisted, "imports inside functions (move them to the module's top): " + "; ".join(
        f"{a} imports {b}" for a, b in unlisted
    )
    stale = sorted(set(FUNCTION_LEVEL_IMPORTS) - found)
    assert not stale, "FUNCTION_LEVEL_IMPORTS lists imports that are gone: " + "; ".join(f"{a} → {b}" for a, b in stale)


def test_the_function_import_check_finds_them(tmp_path):
    files = {
        "pkg/__init__.py": "",
        "pkg/a.py": "import json\ndef f():\n    from . import b\n    import numpy\n",
        "pkg/b.py": "class C:\n    def m(self):\n        from .a import f\n",
        "pkg/sub/__init__.py": "async def g():\n    from ..b import C\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    modules = project_modules(tmp_path, ("pkg",))
    found = set().union(*(function_level_imports(n, p, modules) for n, p in modules.items()))
    assert found == {("pkg.a", "pkg.b"), ("pkg.b", "pkg.a"), ("pkg.sub", "pkg.b")}
