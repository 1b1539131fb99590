"""The package's import graph: no cycle between modules, and the runtime never imports the
simulator.

The graph is read from the source with `ast`, not from `sys.modules`, so that every import
counts wherever it is written: at module level, inside a function (a lazy import is still a
dependency) and under `if TYPE_CHECKING:` (a cycle hidden from the interpreter is still one in
the design). An edge goes to the most specific module an import names: `from avoidd.x import
y` is an edge to `avoidd.x.y` when y is a submodule, else to `avoidd.x`.

The runtime is every module outside `avoidd/sim/`. One module may import the simulator:
`avoidd.cli`, the command line, whose `sim` and `demo` subcommands start it. It does so inside
the functions those subcommands run (the drone installs no simulator extras, and `avoidd
run` must work without them); that laziness is checked by test_install.py.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "avoidd"
PACKAGE_DIR = Path(__file__).resolve().parents[1] / PACKAGE
SIMULATOR = f"{PACKAGE}.sim"
# Runtime modules allowed to import the simulator (see the module docstring).
SIMULATOR_IMPORTERS = frozenset({f"{PACKAGE}.cli"})


def module_names(package_dir: Path, package: str) -> dict[str, Path]:
    """Every module of the package by its dotted name (a package by its `__init__`)."""
    names = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = list(path.relative_to(package_dir).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        names[".".join([package, *parts])] = path
    return names


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The longest prefix of a dotted name that is a module of the package, if any."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def _base_of(module: str, path: Path, level: int) -> str:
    """The package a relative import of this level starts from."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    parts = package.split(".")
    if level - 1 > len(parts) - 1:
        raise ImportError(f"{module}: relative import beyond the top-level package")
    return ".".join(parts[: len(parts) - (level - 1)])


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that this module imports, anywhere in its source."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                start = _base_of(module, path, node.level)
                base = f"{start}.{base}" if base else start
            targets = [f"{base}.{alias.name}" for alias in node.names]
        else:
            continue
        for target in targets:
            resolved = _resolve(target, modules)
            if resolved is not None and resolved != module:
                found.add(resolved)
    return found


def import_graph(package_dir: Path, package: str) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    modules = module_names(package_dir, package)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Cycles as chains of modules ending where they start: per strongly connected component
    of more than one module (Tarjan's algorithm, iterative), enough shortest cycles that each
    of its modules is in one."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, successors = work[-1]
            for succ in successors:
                if succ not in index:
                    index[succ] = low[succ] = len(index)
                    stack.append(succ)
                    on_stack.add(succ)
                    work.append((succ, iter(sorted(graph.get(succ, ())))))
                    break
                if succ in on_stack:
                    low[node] = min(low[node], index[succ])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        component.append(member)
                        if member == node:
                            break
                    if len(component) > 1:
                        components.append(sorted(component))
    chains = []
    for component in sorted(components):
        covered: set[str] = set()
        for start in component:  # a chain through every member, so none goes unnamed
            if start not in covered:
                chain = _chain(start, set(component), graph)
                covered.update(chain)
                chains.append(chain)
    return chains


def _chain(start: str, members: set[str], graph: dict[str, set[str]]) -> list[str]:
    """A shortest cycle through `start` inside its component (breadth-first)."""
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for succ in sorted(graph[node] & members):
                if succ == start:
                    chain = [start]
                    while node != start:
                        chain.append(node)
                        node = previous[node]
                    return [start, *reversed(chain[1:]), start]
                if succ not in previous:
                    previous[succ] = node
                    following.append(succ)
        frontier = following
    raise AssertionError(f"no cycle through {start} in its component")


def part_of(module: str) -> str:
    """The part of the package a module belongs to: its subpackage, or itself when it sits
    at the top (`avoidd.mavlink.session` -> `avoidd.mavlink`, `avoidd.config` itself)."""
    return ".".join(module.split(".")[:2])


def part_graph(graph: dict[str, set[str]]) -> dict[str, dict[str, list[str]]]:
    """Part -> the parts it imports -> the module imports that make each edge."""
    parts: dict[str, dict[str, list[str]]] = {part_of(m): {} for m in graph}
    for importer, targets in sorted(graph.items()):
        for target in sorted(targets):
            a, b = part_of(importer), part_of(target)
            if a != b:
                parts[a].setdefault(b, []).append(f"{importer} -> {target}")
    return parts


def _format(chains: list[list[str]]) -> str:
    return "\n".join(" -> ".join(chain) for chain in chains)


def test_the_package_has_no_import_cycle():
    found = cycles(import_graph(PACKAGE_DIR, PACKAGE))
    assert not found, f"import cycles:\n{_format(found)}"


def test_the_package_parts_import_each_other_one_way():
    """Layers, not only modules: mavlink -> mission -> mavlink through two different modules
    of each is no module cycle, but it ties the two packages into one."""
    parts = part_graph(import_graph(PACKAGE_DIR, PACKAGE))
    found = cycles({part: set(targets) for part, targets in parts.items()})
    lines = []
    for chain in found:
        lines.append(" -> ".join(chain))
        lines.extend(f"    {edge}" for a, b in zip(chain, chain[1:]) for edge in parts[a][b])
    assert not found, "import cycles between parts of the package:\n" + "\n".join(lines)


def simulator_importers(graph: dict[str, set[str]], simulator: str,
                        allowed: frozenset[str]) -> dict[str, list[str]]:
    """Modules outside the simulator (and the allow-list) -> the simulator's modules they
    import."""
    def inside(name: str) -> bool:
        return name == simulator or name.startswith(simulator + ".")

    offenders = {
        importer: sorted(t for t in targets if inside(t))
        for importer, targets in sorted(graph.items())
        if not inside(importer) and importer not in allowed
    }
    return {importer: targets for importer, targets in offenders.items() if targets}


def test_the_runtime_imports_nothing_from_the_simulator():
    graph = import_graph(PACKAGE_DIR, PACKAGE)
    offenders = simulator_importers(graph, SIMULATOR, SIMULATOR_IMPORTERS)
    assert not offenders, "runtime modules importing the simulator:\n" + "\n".join(
        f"{importer} imports {', '.join(targets)}" for importer, targets in offenders.items())


def test_the_allowed_simulator_importers_exist_and_still_need_to():
    """An exception left in the allow-list after its import went would hide the next one."""
    graph = import_graph(PACKAGE_DIR, PACKAGE)
    for importer in SIMULATOR_IMPORTERS:
        assert any(t.startswith(SIMULATOR) for t in graph[importer]), importer


def _write(root: Path, files: dict[str, str]) -> Path:
    for relative, text in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_a_cycle_through_relative_lazy_and_submodule_imports_is_reported(tmp_path):
    package = _write(tmp_path / "pkg", {
        "__init__.py": "",
        "a.py": "from pkg.sub import b\n",                 # b is a submodule: edge to pkg.sub.b
        "sub/__init__.py": "",
        "sub/b.py": "def f():\n    from ..c import thing\n",  # lazy and relative
        "c.py": "import typing\nif typing.TYPE_CHECKING:\n    import pkg.a\nthing = 1\n",
        "d.py": "from pkg import c\n",                     # not in the cycle
    })
    graph = import_graph(package, "pkg")
    assert graph["pkg.a"] == {"pkg.sub.b"}
    assert graph["pkg.sub.b"] == {"pkg.c"}
    assert graph["pkg.d"] == {"pkg.c"}
    assert cycles(graph) == [["pkg.a", "pkg.sub.b", "pkg.c", "pkg.a"]]


def test_a_cycle_between_parts_is_found_where_modules_have_none(tmp_path):
    package = _write(tmp_path / "pkg", {
        "__init__.py": "", "link/__init__.py": "", "plan/__init__.py": "",
        "link/session.py": "from pkg.plan.items import Item\n",
        "link/codec.py": "",
        "plan/items.py": "from pkg.link import codec\n",
    })
    graph = import_graph(package, "pkg")
    assert cycles(graph) == []
    parts = part_graph(graph)
    assert parts["pkg.link"] == {"pkg.plan": ["pkg.link.session -> pkg.plan.items"]}
    assert cycles({part: set(targets) for part, targets in parts.items()}) == [
        ["pkg.link", "pkg.plan", "pkg.link"]]


def test_an_acyclic_package_reports_nothing(tmp_path):
    package = _write(tmp_path / "pkg", {
        "__init__.py": "from .a import x\n",
        "a.py": "from . import b\nx = b.y\n",
        "b.py": "y = 1\n",
    })
    assert cycles(import_graph(package, "pkg")) == []


def test_a_relative_import_resolves_from_a_package_init(tmp_path):
    package = _write(tmp_path / "pkg", {
        "__init__.py": "",
        "sub/__init__.py": "from . import leaf\nfrom .. import top\n",
        "sub/leaf.py": "",
        "top.py": "",
    })
    assert import_graph(package, "pkg")["pkg.sub"] == {"pkg.sub.leaf", "pkg.top"}


@pytest.mark.parametrize("importer", ["pkg/runtime.py", "pkg/deep/runtime.py"])
def test_a_runtime_module_importing_the_simulator_is_named(tmp_path, importer):
    package = _write(tmp_path / "pkg", {
        "__init__.py": "", "deep/__init__.py": "", "sim/__init__.py": "", "sim/world.py": "",
        "sim/cli.py": "from pkg.deep import runtime\n",
        "cli.py": "def sim():\n    from pkg.sim import cli\n",
        importer.removeprefix("pkg/"): "def f():\n    from pkg.sim.world import World\n",
    })
    graph = import_graph(package, "pkg")
    name = importer.removesuffix(".py").replace("/", ".")
    assert simulator_importers(graph, "pkg.sim", frozenset({"pkg.cli"})) == {
        name: ["pkg.sim.world"]}
    assert set(simulator_importers(graph, "pkg.sim", frozenset())) == {name, "pkg.cli"}


# --- the live view's extra: foxglove is imported at one edge, and only when asked ----------

VIEW_EXTRA = ("foxglove", "mcap")
VIEW_EDGE = f"{PACKAGE}.view.publisher"


def _imported_names(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom) and not node.level and node.module:
        return [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
    return []


def _top_level(tree: ast.Module) -> list[ast.AST]:
    """The module's statements run at import: its body, into if/try/with blocks, not into
    functions or classes' methods."""
    out, todo = [], list(tree.body)
    while todo:
        node = todo.pop()
        out.append(node)
        if isinstance(node, (ast.If, ast.Try, ast.With)):
            for name in ("body", "orelse", "finalbody", "handlers"):
                todo.extend(getattr(node, name, []))
        elif isinstance(node, ast.ExceptHandler):
            todo.extend(node.body)
    return out


def importers_of(package_dir: Path, package: str, names: tuple[str, ...],
                 at_import_only: bool) -> dict[str, set[str]]:
    """Module -> which of `names` (top-level packages or dotted modules) it imports:
    anywhere, or only in the statements run at import."""
    found: dict[str, set[str]] = {}
    for module, path in module_names(package_dir, package).items():
        tree = ast.parse(path.read_text(), filename=str(path))
        nodes = _top_level(tree) if at_import_only else ast.walk(tree)
        for node in nodes:
            for name in _imported_names(node):
                hit = {n for n in names if name == n or name.startswith(n + ".")}
                if hit:
                    found.setdefault(module, set()).update(hit)
    return found


def test_only_the_view_publisher_imports_foxglove():
    found = importers_of(PACKAGE_DIR, PACKAGE, VIEW_EXTRA, at_import_only=False)
    assert set(found) == {VIEW_EDGE}, found


def test_the_view_publisher_is_imported_only_inside_a_function():
    """So the daemon without the extra never loads it (avoidd.app imports it only when
    view.enabled is true)."""
    lazy = importers_of(PACKAGE_DIR, PACKAGE, (VIEW_EDGE,), at_import_only=False)
    eager = importers_of(PACKAGE_DIR, PACKAGE, (VIEW_EDGE,), at_import_only=True)
    assert set(lazy) == {f"{PACKAGE}.app"} and not eager, (lazy, eager)


def test_an_eager_import_of_the_extra_is_told_from_a_lazy_one(tmp_path):
    package = _write(tmp_path / "pkg", {
        "__init__.py": "",
        "edge.py": "import foxglove\n",
        "app.py": "def start():\n    from pkg.edge import thing\n",
        "eager.py": "try:\n    from pkg import edge\nexcept ImportError:\n    edge = None\n",
        "other.py": "import foxglove_utils\nimport mcap.reader\n",
    })
    assert importers_of(package, "pkg", ("foxglove", "mcap"), False) == {
        "pkg.edge": {"foxglove"}, "pkg.other": {"mcap"}}
    assert importers_of(package, "pkg", ("pkg.edge",), False) == {
        "pkg.app": {"pkg.edge"}, "pkg.eager": {"pkg.edge"}}
    assert importers_of(package, "pkg", ("pkg.edge",), True) == {"pkg.eager": {"pkg.edge"}}
