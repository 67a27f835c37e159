"""No import cycle (issue 11, point 4): a static import graph of the package, and each module
imported alone in a fresh gbe_warp (a child forked from an interpreter that never imported it).

The modules are every `.py` file of the packages that pyproject.toml ships (`[tool.setuptools]`
`packages` and `package-dir`: `gbe_warp`, `gbe_warp.kernels` = kernels/, `gbe_warp.viewer`, ...),
named as Python names them (kernels/types.py is `gbe_warp.kernels.types`), plus any subfolder
with an `__init__.py` under them.

Rules of the static graph (`build_graph`), read from the source with `ast`; nothing is exempted
beyond what is written here:

* Every import statement counts, wherever it is: at module level (also in a class body, a
  `try`, an `if`), inside a function, and under `if TYPE_CHECKING:`. An import under
  TYPE_CHECKING never runs, and one in a function runs late, but both still say that the
  module depends on the other: a cycle through them is a design cycle, and it fails the test
  like one that breaks `import`. The report labels each edge (top-level, in a function,
  TYPE_CHECKING, dynamic) and says whether a cycle runs entirely at import time.
* Relative and absolute imports are resolved to module names: `import gbe_warp.x` and
  `import gbe_warp.x as y` are an edge to `gbe_warp.x`; `from A import n` is an edge to `A.n`
  where `A.n` is a module (a submodule imported by name), else to `A` itself; `from A import *`
  is an edge to `A`.
* A package is its `__init__.py`. An explicit import of a package -- `import gbe_warp`,
  `from gbe_warp import Name`, `from . import __version__`, `from .kernels import build_x`
  (Name not a submodule) -- is an edge to that `__init__.py`, the usual way into a cycle with
  an `__init__` that re-exports its submodules.
* The implicit import of the parent packages (Python runs gbe_warp/__init__.py, and
  kernels/__init__.py, before it runs gbe_warp.kernels.types) is NOT an edge: otherwise every
  `__init__` that re-exports a submodule would be in a cycle with it. So an `__init__` that
  re-exports its submodules is in a cycle with one of them only when that submodule, directly
  or through others, imports the `__init__` explicitly (as above).
* `importlib.import_module("gbe_warp.x")` / `__import__(...)` with a literal name is an edge
  ("dynamic"). Where the name is computed (cli.py: `import_module(module_name)`), the module
  is taken to import every module of the package whose full dotted name it spells out in a
  string literal (cli.py's PLUGINS table: gbe_warp.viewer).
* A module importing itself is no edge. An internal import that names no module of the
  package fails `test_import_graph_is_not_vacuous`.

Cycles are the strongly connected components (Tarjan) of that graph, each listed with its
elementary cycles as `a -> b -> a` and the file:line of every edge.

Run `python tests/test_imports.py` to print the graph's size and its cycles.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import re
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

TOP_LEVEL = "top-level"
IN_FUNCTION = "in a function"
TYPE_CHECKING_ONLY = "TYPE_CHECKING"
DYNAMIC = "dynamic"


# --------------------------------------------------------------------------- the modules


def package_dirs(repo: Path = REPO) -> dict[str, Path]:
    """{package name: its folder}, from pyproject.toml's [tool.setuptools] packages/package-dir."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: tomli is a dependency there
        import tomli as tomllib
    config = tomllib.loads((repo / "pyproject.toml").read_text())["tool"]["setuptools"]
    mapping = config.get("package-dir", {})
    dirs: dict[str, Path] = {}
    for package in sorted(config["packages"], key=lambda p: p.count(".")):
        parent, _, last = package.rpartition(".")
        if package in mapping:
            dirs[package] = repo / mapping[package]
        elif parent in dirs:
            dirs[package] = dirs[parent] / last
        else:
            dirs[package] = repo / mapping.get("", "") / package.replace(".", "/")
    return dirs


def discover_modules(dirs: dict[str, Path]) -> dict[str, Path]:
    """{module name: source file} for every .py file of the given package folders, and of any
    subfolder with an __init__.py under them (a package is its __init__.py)."""
    modules: dict[str, Path] = {}
    todo = list(dirs.items())
    seen = set(dirs)
    while todo:
        package, folder = todo.pop()
        if not folder.is_dir():
            continue
        for path in sorted(folder.glob("*.py")):
            modules[package if path.stem == "__init__" else f"{package}.{path.stem}"] = path
        for sub in sorted(p for p in folder.iterdir() if p.is_dir() and (p / "__init__.py").is_file()):
            name = f"{package}.{sub.name}"
            if name not in seen:
                seen.add(name)
                todo.append((name, sub))
    return dict(sorted(modules.items()))


# --------------------------------------------------------------------------- the graph


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    path: Path
    line: int
    kind: str  # TOP_LEVEL, IN_FUNCTION, TYPE_CHECKING_ONLY or DYNAMIC


@dataclass
class ImportGraph:
    modules: dict[str, Path]
    edges: list[Edge] = field(default_factory=list)
    unresolved: list[str] = field(default_factory=list)  # internal imports that name no module

    def adjacency(self) -> dict[str, set[str]]:
        adj: dict[str, set[str]] = {m: set() for m in self.modules}
        for e in self.edges:
            adj[e.source].add(e.target)
        return adj

    def edges_between(self, source: str, target: str) -> list[Edge]:
        return sorted((e for e in self.edges if e.source == source and e.target == target),
                      key=lambda e: e.line)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _is_import_call(node: ast.Call) -> bool:
    f = node.func
    name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
    return name in ("import_module", "__import__")


class _ImportCollector(ast.NodeVisitor):
    def __init__(self, graph: ImportGraph, module: str, path: Path):
        self.graph, self.module, self.path = graph, module, path
        self.package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        self.tops = {m.split(".")[0] for m in graph.modules}
        self.kind = TOP_LEVEL
        self.computed_import = False  # import_module(<not a literal>) somewhere in the module
        self.strings: list[tuple[str, int]] = []

    # -- context: function bodies and `if TYPE_CHECKING:` blocks
    def _visit_body(self, body, kind: str) -> None:
        outer, self.kind = self.kind, (TYPE_CHECKING_ONLY if self.kind == TYPE_CHECKING_ONLY else kind)
        for stmt in body:
            self.visit(stmt)
        self.kind = outer

    def visit_FunctionDef(self, node) -> None:
        for expr in [*node.decorator_list, node.args, node.returns]:
            if expr is not None:
                self.visit(expr)  # evaluated where the function is defined
        self._visit_body(node.body, IN_FUNCTION)

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Lambda(self, node) -> None:
        self.visit(node.args)
        self._visit_body([node.body], IN_FUNCTION)

    def visit_If(self, node) -> None:
        self.visit(node.test)
        if _is_type_checking(node.test):
            self._visit_body(node.body, TYPE_CHECKING_ONLY)
        else:
            self._visit_body(node.body, self.kind)
        self._visit_body(node.orelse, self.kind)

    # -- the imports
    def _internal(self, name: str) -> bool:
        return name.split(".")[0] in self.tops

    def _add(self, target: str, line: int, kind: str | None = None) -> None:
        found = target
        while found and found not in self.graph.modules:
            found = found.rpartition(".")[0]
        if found != target:
            self.graph.unresolved.append(
                f"{self.path}:{line}: {self.module} imports {target!r}, which is no module of the package"
            )
        if found and found != self.module:
            self.graph.edges.append(Edge(self.module, found, self.path, line, kind or self.kind))

    def _relative(self, level: int, name: str | None, line: int) -> str | None:
        base = self.package
        for _ in range(level - 1):
            base = base.rpartition(".")[0]
        if not base:
            self.graph.unresolved.append(f"{self.path}:{line}: relative import beyond the top-level package")
            return None
        return f"{base}.{name}" if name else base

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            if self._internal(alias.name):
                self._add(alias.name, node.lineno)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = self._relative(node.level, node.module, node.lineno) if node.level else node.module
        if base is None or not self._internal(base):
            return
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            self._add(sub if alias.name != "*" and sub in self.graph.modules else base, node.lineno)

    def visit_Call(self, node: ast.Call) -> None:
        if _is_import_call(node) and node.args:
            arg = node.args[0]
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                name = arg.value
                if name.startswith("."):
                    level = len(name) - len(name.lstrip("."))
                    name = self._relative(level, name.lstrip(".") or None, node.lineno) or ""
                if name and self._internal(name):
                    self._add(name, node.lineno, DYNAMIC)
            else:
                self.computed_import = True
        self.generic_visit(node)

    def visit_Constant(self, node: ast.Constant) -> None:
        if isinstance(node.value, str):
            self.strings.append((node.value, node.lineno))


def build_graph(dirs: dict[str, Path]) -> ImportGraph:
    """The import graph of every module under `dirs` ({package name: folder}); see the rules above."""
    graph = ImportGraph(discover_modules(dirs))
    for module, path in graph.modules.items():
        tree = ast.parse(path.read_bytes(), filename=str(path))
        collector = _ImportCollector(graph, module, path)
        collector.visit(tree)
        if collector.computed_import:  # import_module(name): the module names it spells out
            for text, line in collector.strings:
                if text in graph.modules and text != module:
                    graph.edges.append(Edge(module, text, path, line, DYNAMIC))
    graph.edges = sorted(set(graph.edges), key=lambda e: (e.source, e.target, e.line, e.kind))
    return graph


# --------------------------------------------------------------------------- cycles


def strongly_connected_components(adj: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative; each component sorted, in discovery order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for root in sorted(adj):
        if root in index:
            continue
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        work = [(root, iter(sorted(adj[root])))]
        while work:
            v, successors = work[-1]
            for w in successors:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(adj[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    u = work[-1][0]
                    low[u] = min(low[u], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    components.append(sorted(component))
    return components


def elementary_cycles(adj: dict[str, set[str]], component: list[str], limit: int = 40) -> tuple[list[list[str]], bool]:
    """The simple cycles inside one component (each starting at its smallest name), shortest
    first; at most `limit` of them. Returns (cycles, complete)."""
    rank = {v: i for i, v in enumerate(sorted(component))}
    cycles: list[list[str]] = []
    steps = 0
    for start in sorted(component):
        def successors(v: str) -> list[str]:
            return sorted(w for w in adj[v] if w in rank and (w == start or rank[w] > rank[start]))

        path, on_path = [start], {start}
        work = [iter(successors(start))]
        while work:
            steps += 1
            if len(cycles) >= limit or steps > 200_000:
                return sorted(cycles, key=len), False
            for w in work[-1]:
                if w == start:
                    cycles.append(path + [start])
                elif w not in on_path:
                    path.append(w)
                    on_path.add(w)
                    work.append(iter(successors(w)))
                    break
            else:
                work.pop()
                on_path.discard(path.pop())
    return sorted(cycles, key=lambda c: (len(c), c)), True


def find_cycles(graph: ImportGraph) -> list[list[str]]:
    """The components with a cycle (more than one module: self-imports are no edge)."""
    return [c for c in strongly_connected_components(graph.adjacency()) if len(c) > 1]


def format_cycles(graph: ImportGraph, components: list[list[str]], root: Path = REPO) -> str:
    adj = graph.adjacency()

    def where(e: Edge) -> str:
        try:
            shown = e.path.relative_to(root)
        except ValueError:
            shown = e.path
        return f"{shown}:{e.line} ({e.kind})"

    lines = [f"{len(components)} import cycle(s) (strongly connected components of the static import graph; "
             "every import counts, also in functions and under TYPE_CHECKING: see tests/test_imports.py)"]
    for n, component in enumerate(components, 1):
        cycles, complete = elementary_cycles(adj, component)
        lines.append("")
        lines.append(f"component {n}: {len(component)} modules: {', '.join(component)}")
        for k, cycle in enumerate(cycles, 1):
            pairs = list(zip(cycle, cycle[1:]))
            runs_at_import = all(any(e.kind == TOP_LEVEL for e in graph.edges_between(a, b)) for a, b in pairs)
            note = "  [every edge top-level: breaks at import time]" if runs_at_import else ""
            lines.append(f"  cycle {n}.{k}: {' -> '.join(cycle)}{note}")
            width = max(len(f"{a} -> {b}") for a, b in pairs)
            for a, b in pairs:
                places = ", ".join(where(e) for e in graph.edges_between(a, b))
                lines.append(f"      {f'{a} -> {b}':<{width}}  {places}")
        if not complete:
            lines.append(f"  (listing stopped after {len(cycles)} cycles)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- fresh interpreters


DIRS = package_dirs()
MODULES = discover_modules(DIRS)
DEPENDENCIES = set()
try:
    import tomllib as _toml
except ModuleNotFoundError:
    import tomli as _toml
for _req in _toml.loads((REPO / "pyproject.toml").read_text())["project"].get("dependencies", []):
    DEPENDENCIES.add(re.split(r"[<>=!~;\[ ]", _req, maxsplit=1)[0].strip().lower().replace("-", "_"))

_MISSING = re.compile(r"^ModuleNotFoundError: No module named '([^']+)'")


@dataclass
class FreshImport:
    module: str
    returncode: int
    seconds: float
    stdout: str
    stderr: str

    @property
    def last_line(self) -> str:
        lines = [line for line in self.stderr.strip().splitlines() if line.strip()]
        return lines[-1] if lines else "(nothing on stderr)"

    @property
    def missing_dependency(self) -> str | None:
        """The missing third-party module when the import failed only for want of it."""
        m = _MISSING.match(self.last_line)
        if self.returncode and m and m.group(1).split(".")[0] not in {n.split(".")[0] for n in MODULES}:
            return m.group(1)
        return None


@dataclass
class FreshImports:
    results: dict[str, FreshImport]
    jobs: int
    wall: float
    origin_root: Path


#: One interpreter imports the third-party packages every module needs, then forks a child per
#: module that imports it: each child's gbe_warp is as fresh as a new interpreter's (the parent
#: never imports it), without paying Python's, NumPy's and Warp's start-up 78 times (45 s of the
#: suite's wall before). Each line out: the module, its exit code, its seconds, its __file__ or
#: its stderr's last line.
FORKING_IMPORTER = r"""
import io, json, os, sys, time, traceback
import numpy, warp  # the start-up the children share; never gbe_warp
for module in sys.argv[1:]:
    read_out, write_out = os.pipe()
    started = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        os.close(read_out)
        err = io.StringIO()
        sys.stderr = err
        try:
            code, text = 0, __import__(module, fromlist=["_"]).__file__
        except BaseException:
            traceback.print_exc(file=err)
            code, text = 1, err.getvalue()
        os.write(write_out, json.dumps([code, text]).encode())
        os.close(write_out)
        os._exit(code)
    os.close(write_out)
    chunks = []
    while chunk := os.read(read_out, 65536):
        chunks.append(chunk)
    os.close(read_out)
    _, status = os.waitpid(pid, 0)
    code, text = json.loads(b"".join(chunks) or b'[-1, "the child died without a word"]')
    print(json.dumps([module, os.waitstatus_to_exitcode(status) if code == 0 else code,
                      time.perf_counter() - started, text]), flush=True)
"""


def _import_forked(modules: list[str], cwd: Path) -> list[FreshImport]:
    """Each of `modules` imported by a child forked from one interpreter (FORKING_IMPORTER)."""
    try:
        done = subprocess.run([sys.executable, "-c", FORKING_IMPORTER, *modules], cwd=cwd, capture_output=True,
                              text=True, timeout=300)
        lines, failure = done.stdout.splitlines(), done.stderr.strip() or f"exited {done.returncode}"
    except subprocess.TimeoutExpired as exc:
        lines, failure = (exc.stdout or b"").decode().splitlines(), f"timed out after {exc.timeout} s"
    results = {}
    for line in lines:
        module, code, seconds, text = json.loads(line)
        results[module] = FreshImport(module, code, seconds, text if code == 0 else "", "" if code == 0 else text)
    return [results.get(m) or FreshImport(m, -1, 0.0, "", f"the importer stopped first: {failure[-300:]}")
            for m in modules]


@pytest.fixture(scope="module")
def fresh_imports() -> FreshImports:
    """Every module imported alone in a fresh gbe_warp (FORKING_IMPORTER), the modules split over
    a few importers (GBE_IMPORT_JOBS, default 2), from the folder the test process takes gbe_warp
    from."""
    spec = importlib.util.find_spec("gbe_warp")
    assert spec is not None and spec.origin, "gbe_warp is not importable"
    origin_root = Path(spec.origin).resolve().parents[1]
    jobs = int(os.environ.get("GBE_IMPORT_JOBS") or 2)
    names = list(MODULES)
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        parts = list(pool.map(lambda j: _import_forked(names[j::jobs], origin_root), range(jobs)))
    results = {r.module: r for part in parts for r in part}
    return FreshImports(results, jobs, time.perf_counter() - start, origin_root)


@pytest.mark.parametrize("module", list(MODULES))
def test_module_imports_in_a_fresh_interpreter(module, fresh_imports):
    """Each module alone, in a new interpreter: a cycle that runs at import time fails here
    with "partially initialized module". Warp's warnings on stderr (no CUDA driver) are no failure."""
    r = fresh_imports.results[module]
    missing = r.missing_dependency
    if missing is not None:
        declared = " (a declared dependency of gbe-warp!)" if missing.split(".")[0].lower() in DEPENDENCIES else ""
        pytest.skip(f"{module} needs {missing!r}, which is not installed{declared}")
    if r.returncode != 0:
        pytest.fail(f"python -c 'import {module}' exited {r.returncode}: {r.last_line}", pytrace=False)
    if fresh_imports.origin_root == REPO:  # the source checkout: the graph parsed what Python imports
        imported = Path(r.stdout.strip().splitlines()[-1]).resolve()
        assert imported == MODULES[module].resolve(), (
            f"{module}: the static graph parsed {MODULES[module]}, Python imported {imported}"
        )


def test_the_forked_importer_sees_a_cycle_and_a_missing_package(tmp_path):
    """The fresh imports are not vacuous: a package whose modules import each other at import time
    fails with Python's own message, a missing third-party package is told apart, a clean module
    passes, and a child that kills itself is a failure too."""
    package = tmp_path / "cyclepkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from cyclepkg.b import B\nA = 1\n")
    (package / "b.py").write_text("from cyclepkg.a import A\nB = 2\n")
    (package / "needs.py").write_text("import no_such_package_gbe\n")
    (package / "fine.py").write_text("X = 1\n")
    (package / "dies.py").write_text("import os\nos._exit(3)\n")
    cycle, missing, fine, dies = _import_forked(["cyclepkg.a", "cyclepkg.needs", "cyclepkg.fine", "cyclepkg.dies"],
                                                tmp_path)
    assert cycle.returncode != 0 and "partially initialized module" in cycle.last_line, cycle
    assert missing.returncode != 0 and missing.missing_dependency == "no_such_package_gbe", missing
    assert fine.returncode == 0 and Path(fine.stdout).resolve() == (package / "fine.py").resolve(), fine
    assert dies.returncode != 0, dies


def test_fresh_interpreter_timing(fresh_imports, capsys):
    """Reports the wall time of the fresh-interpreter imports (shown in the pytest output)."""
    results = list(fresh_imports.results.values())
    slowest = max(results, key=lambda r: r.seconds)
    line = (f"\n[test_imports] {len(results)} modules imported in fresh interpreters, {fresh_imports.jobs} at a time: "
            f"{fresh_imports.wall:.1f} s wall, {sum(r.seconds for r in results):.1f} s summed, "
            f"slowest {slowest.module} {slowest.seconds:.2f} s (from {fresh_imports.origin_root})")
    with capsys.disabled():
        print(line)
    assert len(results) == len(MODULES)


# --------------------------------------------------------------------------- the static graph


@pytest.fixture(scope="module")
def graph() -> ImportGraph:
    return build_graph(DIRS)


def test_no_import_cycle(graph):
    """No cycle in the static import graph (rules: this file's docstring)."""
    cycles = find_cycles(graph)
    if cycles:
        pytest.fail(format_cycles(graph, cycles), pytrace=False)


def test_import_graph_is_not_vacuous(graph):
    """The real graph is big enough to mean something, and every internal import resolved."""
    assert {"gbe_warp", "gbe_warp.kernels", "gbe_warp.viewer"} <= set(graph.modules)
    pairs = {(e.source, e.target) for e in graph.edges}
    assert len(graph.modules) > 30, sorted(graph.modules)
    assert len(pairs) > 30, sorted(pairs)
    assert any(t.startswith("gbe_warp.kernels.") for _, t in pairs), "no edge into kernels/: package-dir mapping?"
    assert not graph.unresolved, "\n".join(graph.unresolved)


def _write_package(root: Path, files: dict[str, str]) -> dict[str, Path]:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)
    return {"pkg": root / "pkg"}


def test_cycle_detector_finds_a_function_level_cycle(tmp_path):
    """a -> b through an import inside a function, b -> a at top level: one cycle, reported
    with the file:line of both edges (so test_no_import_cycle cannot pass vacuously)."""
    dirs = _write_package(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a.py": "def f():\n    from . import b\n    return b.VALUE\n",
        "pkg/b.py": "import pkg.a\n\nVALUE = 1\n",
    })
    graph = build_graph(dirs)
    cycles = find_cycles(graph)
    assert cycles == [["pkg.a", "pkg.b"]]
    message = format_cycles(graph, cycles, root=tmp_path)
    assert "pkg.a -> pkg.b -> pkg.a" in message, message
    assert "pkg/a.py:2 (in a function)" in message, message
    assert "pkg/b.py:1 (top-level)" in message, message


def test_cycle_detector_rules(tmp_path):
    """The rules of the docstring on a synthetic package: an __init__ that re-exports a
    submodule is no cycle with it; `from . import NAME` (not a submodule) is an edge to the
    __init__ and closes a cycle; TYPE_CHECKING imports count; `from .sub import mod` is an
    edge to the submodule pkg.sub.mod; a computed import_module(name) follows name literals."""
    dirs = _write_package(tmp_path, {
        "pkg/__init__.py": "from .plain import X\nfrom .versioned import Y\nVERSION = '1'\n",
        "pkg/plain.py": "X = 1\n",
        "pkg/versioned.py": "Y = 2\n\ndef version():\n    from . import VERSION\n    return VERSION\n",
        "pkg/typed_a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .typed_b import B\nA = 1\n",
        "pkg/typed_b.py": "from .typed_a import A\nB = 2\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/mod.py": "import importlib\nNAMES = ['pkg.user']\n\ndef load(n):\n    return importlib.import_module(n)\n",
        "pkg/user.py": "from .sub import mod\n",
    })
    graph = build_graph(dirs)
    pairs = {(e.source, e.target): e.kind for e in graph.edges}
    assert pairs[("pkg.user", "pkg.sub.mod")] == TOP_LEVEL
    assert ("pkg.user", "pkg.sub") not in pairs
    assert pairs[("pkg.versioned", "pkg")] == IN_FUNCTION
    assert pairs[("pkg.typed_a", "pkg.typed_b")] == TYPE_CHECKING_ONLY
    assert pairs[("pkg.sub.mod", "pkg.user")] == DYNAMIC
    assert sorted(find_cycles(graph)) == [
        ["pkg", "pkg.versioned"],
        ["pkg.sub.mod", "pkg.user"],
        ["pkg.typed_a", "pkg.typed_b"],
    ]
    assert not any("pkg.plain" in c for c in find_cycles(graph))  # re-exported, never imports pkg
    assert not graph.unresolved


if __name__ == "__main__":
    g = build_graph(DIRS)
    print(f"{len(g.modules)} modules, {len({(e.source, e.target) for e in g.edges})} edges "
          f"({len(g.edges)} import sites)")
    found = find_cycles(g)
    print(format_cycles(g, found) if found else "no import cycle")
    sys.exit(1 if found else 0)
