"""The house without circles: the import graph of ``src/appell`` has no cycle, and no
module imports another module's private names.

The graph is read from the source (``ast``), not from a running interpreter, so that
it sees every import a module can make: module-level imports, and also the imports
inside functions and under ``if TYPE_CHECKING:``.  A lazy import inside a function
only moves a circle from import time to call time; it does not remove it, so it
counts like any other.

An edge goes to the module an import names: ``from .a import b`` is an edge to
``a`` (and to ``a.b`` when that is a module of its own); importing ``a.b`` is not
counted as an edge to the package ``a`` as well, since Python runs a package's
``__init__`` while the package is still being imported without that being a
circle between modules.
"""
from __future__ import annotations

import ast
import importlib
import re
import textwrap
from dataclasses import dataclass
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"


def module_files(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` under ``root``, by dotted name (a package's
    ``__init__.py`` under the package's own name)."""
    modules = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


@dataclass(frozen=True)
class Import:
    """One import statement's view of one module: what it names and where."""
    target: str            # the dotted module imported from
    names: tuple[str, ...]  # the names taken from it (``from x import a, b``); () for ``import x``
    line: int


def _base(module: str, is_package: bool, level: int, name: str | None) -> str:
    """The absolute module of a (possibly relative) ``from`` import."""
    if level == 0:
        return name or ""
    parts = module.split(".")
    if not is_package:
        parts.pop()                           # a module's level 1 is its package
    parts = parts[:len(parts) - (level - 1)] if level > 1 else parts
    return ".".join(parts + ([name] if name else []))


def imports_of(module: str, path: Path, is_package: bool) -> list[Import]:
    """Every import in the file, at any depth (functions, classes, ``if`` blocks)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.extend(Import(alias.name, (), node.lineno) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _base(module, is_package, node.level, node.module)
            found.append(Import(base, tuple(a.name for a in node.names), node.lineno))
    return found


def import_graph(root: Path, package: str) -> dict[str, dict[str, int]]:
    """module -> {imported module of the same package: the first line importing it}."""
    modules = module_files(root, package)
    packages = {name for name, path in modules.items() if path.name == "__init__.py"}
    graph: dict[str, dict[str, int]] = {name: {} for name in modules}
    for module, path in modules.items():
        for imp in imports_of(module, path, module in packages):
            targets = []
            if imp.target in modules:
                # ``from pkg import sub`` where ``sub`` is a module: the edge is to ``sub``;
                # where every name is a submodule, the package's own names are not used
                subs = [f"{imp.target}.{n}" for n in imp.names if f"{imp.target}.{n}" in modules]
                targets.extend(subs)
                if len(subs) < len(imp.names) or not imp.names:
                    targets.append(imp.target)
            for target in targets:
                if target != module:
                    graph[module].setdefault(target, imp.line)
    return graph


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle through each strongly connected component of more than one module (or a
    module importing itself), each as ``[a, b, ..., a]``, sorted for a stable message."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components = []

    def connect(v: str) -> None:                   # Tarjan's algorithm, iterative
        work = [(v, iter(sorted(graph[v])))]
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.add(w)
                        if w == node:
                            break
                    if len(component) > 1 or node in graph[node]:
                        components.append(component)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return sorted(_cycle_in(graph, component) for component in components)


def _cycle_in(graph: dict[str, dict[str, int]], component: set[str]) -> list[str]:
    """A shortest cycle through the component's first module (breadth first)."""
    start = min(component)
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for child in sorted(graph[node]):
                if child not in component:
                    continue
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if child not in previous:
                    previous[child] = node
                    following.append(child)
        frontier = following
    raise AssertionError(f"no cycle in component {sorted(component)}")


def describe(graph: dict[str, dict[str, int]], cycle: list[str]) -> str:
    """``a (line 3) -> b (line 9) -> a``: where each module imports the next."""
    steps = [f"{a} (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:])]
    return " -> ".join([*steps, cycle[-1]])


@dataclass(frozen=True)
class PrivateUse:
    """``module`` uses ``name`` (dotted: the owning module and the private name)."""
    module: str
    line: int
    name: str

    def __str__(self):
        return f"{self.module} line {self.line}: {self.name}"


def private_imports(root: Path, package: str) -> list[PrivateUse]:
    """Every use of another module's private name: ``from x import _y``, and ``m._y``
    where ``m`` was bound by importing a module of the package."""
    modules = module_files(root, package)
    packages = {name for name, path in modules.items() if path.name == "__init__.py"}
    found = []
    for module, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        bound: dict[str, str] = {}              # local name -> module of the package
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = _base(module, module in packages, node.level, node.module)
                if base != package and not base.startswith(package + "."):
                    continue
                for alias in node.names:
                    if f"{base}.{alias.name}" in modules:
                        bound[alias.asname or alias.name] = f"{base}.{alias.name}"
                    elif _private(alias.name) and base != module:
                        found.append(PrivateUse(module, node.lineno, f"{base}.{alias.name}"))
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in modules and alias.asname:
                        bound[alias.asname] = alias.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in bound and _private(node.attr)
                    and bound[node.value.id] != module):
                found.append(PrivateUse(module, node.lineno,
                                        f"{bound[node.value.id]}.{node.attr}"))
    return found


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


# -- the package itself -------------------------------------------------------------------

def test_no_import_cycle_in_src():
    graph = import_graph(SRC, "appell")
    assert len(graph) > 50 and graph["appell.cli"], "the walker read the package"
    found = cycles(graph)
    assert not found, "import cycles:\n" + "\n".join(describe(graph, c) for c in found)


def test_no_module_imports_another_modules_private_names():
    found = list(private_imports(SRC, "appell"))
    assert not found, "private names used across modules:\n" + "\n".join(map(str, found))


def test_the_names_the_documents_give_still_resolve():
    """A module split keeps every dotted name the README and docs cite (``appell.robots.
    spec.with_slope``) importable from where they cite it."""
    refs = set()
    for path in [ROOT / "README.md", ROOT / "BENCHMARKS.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for m in re.finditer(r"`[^`\n]*?\b(appell(?:\.[A-Za-z_]\w*)+)", path.read_text("utf-8")):
            refs.add(m.group(1))
    assert len(refs) > 30 and "appell.robots.spec.with_slope" in refs
    missing = []
    for ref in sorted(refs):
        parts = ref.split(".")
        for i in range(len(parts), 0, -1):      # the longest prefix that is a module
            try:
                obj = importlib.import_module(".".join(parts[:i]))
                break
            except ImportError:
                continue
        try:
            for name in parts[i:]:
                obj = getattr(obj, name)
        except AttributeError:
            missing.append(ref)
    assert not missing, f"cited in the documents, not importable: {missing}"


# -- the walker can fail ------------------------------------------------------------------

def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return tmp_path


def test_a_cycle_through_a_function_level_import_is_found(tmp_path):
    root = _package(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "from .sub.b import thing\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/b.py": """
            def thing():
                from ..c import other       # lazy: still a circle
                return other
            """,
        "pkg/c.py": "import pkg.a\nother = 1\n",
        "pkg/d.py": "from . import a, c\n",      # imports into the circle, not part of it
    })
    graph = import_graph(root, "pkg")
    assert graph["pkg.d"] == {"pkg.a": 1, "pkg.c": 1}
    assert cycles(graph) == [["pkg.a", "pkg.sub.b", "pkg.c", "pkg.a"]]
    assert describe(graph, cycles(graph)[0]) == \
        "pkg.a (line 1) -> pkg.sub.b (line 3) -> pkg.c (line 1) -> pkg.a"


def test_a_package_importing_its_own_init_back_is_a_cycle(tmp_path):
    root = _package(tmp_path, {
        "pkg/__init__.py": "from .m import f\nVERSION = 1\n",
        "pkg/m.py": "from . import VERSION\nfrom .n import g\n",
        "pkg/n.py": "import os\n",
    })
    graph = import_graph(root, "pkg")
    assert cycles(graph) == [["pkg", "pkg.m", "pkg"]]


def test_a_graph_without_cycles_passes(tmp_path):
    root = _package(tmp_path, {
        "pkg/__init__.py": "from .a import f\n",
        "pkg/a.py": "from .b import g\nfrom . import c\n",
        "pkg/b.py": "import json\n",
        "pkg/c.py": "from .b import g\n",
    })
    assert cycles(import_graph(root, "pkg")) == []


def test_private_names_across_modules_are_found(tmp_path):
    root = _package(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "_hidden = 1\npublic = 2\n",
        "pkg/b.py": "from .a import public, _hidden\n",
        "pkg/c.py": """
            from . import a
            import pkg.a as alias
            def f():
                return a._hidden + alias._hidden + a.public + a.__name__.count('x')
            """,
        "pkg/d.py": "_own = 1\ndef f(self):\n    return self._own\n",
    })
    assert [str(use) for use in private_imports(root, "pkg")] == [
        "pkg.b line 1: pkg.a._hidden",
        "pkg.c line 5: pkg.a._hidden",
        "pkg.c line 5: pkg.a._hidden",
    ]
