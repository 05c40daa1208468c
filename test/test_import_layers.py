"""No import circles in ``lightplace_ros`` (issue 30), and the core stays below ROS.

The import graph is read from the source with ``ast``; nothing is imported. Every ``import`` and
``from ... import`` counts, at module level or inside a function, except under
``if TYPE_CHECKING:``. ``from . import x`` is resolved against the importing package, and
``from pkg import name`` imports the submodule ``pkg.name`` when there is one (else ``pkg``).
Two kinds of graph must have no circle (a strongly connected component of more than one node):
the modules', and in every package its children's, a subpackage counting as one node (so
``cli`` may use ``bench`` only if nothing in ``bench`` uses ``cli``). A failure names the
component's members and the imports between them.

Run as a script (``python test/test_import_layers.py``) it prints the circles it finds."""
from __future__ import annotations

import ast
import functools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "lightplace_ros"
#: top-level modules the core never imports: ROS and its messages
ROS_MODULES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "rosidl_runtime_py", "rosbag2_py",
               "launch", "launch_ros", "lightplace_msgs"}


def module_files(root: Path = ROOT, package: str = PACKAGE) -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the package."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None) if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _import_nodes(node: ast.AST):
    """Every Import/ImportFrom under ``node``, leaving out the bodies of ``if TYPE_CHECKING:``."""
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
    for child in node.orelse if _type_checking(node) else ast.iter_child_nodes(node):
        yield from _import_nodes(child)


@functools.cache
def imported_names(name: str, path: Path) -> set[tuple[str, str | None]]:
    """(module, name imported from it or None) of every import of module ``name``, relative
    imports resolved."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = set()
    for node in _import_nodes(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out |= {(alias.name, None) for alias in node.names}
            continue
        base = package[:len(package) - node.level + 1] if node.level else []
        source = ".".join(base + ([node.module] if node.module else []))
        out |= {(source, alias.name) for alias in node.names}
    return out


@functools.cache
def module_graph(root: Path = ROOT, package: str = PACKAGE) -> dict[str, set[str]]:
    """Module -> the package's own modules it imports (read once per root)."""
    files = module_files(root, package)
    graph = {}
    for name, path in files.items():
        targets = set()
        for source, item in imported_names(name, path):
            if item and f"{source}.{item}" in files:
                targets.add(f"{source}.{item}")
            elif source in files:
                targets.add(source)
        graph[name] = targets - {name}
    return graph


def package_graph(modules: dict[str, set[str]], package: str) -> dict[str, set[str]]:
    """The imports between the children of ``package``, a subpackage standing for all its
    modules (imports of ``package``'s own ``__init__`` left out)."""
    depth = package.count(".") + 2

    def child(module: str) -> str | None:
        return ".".join(module.split(".")[:depth]) if module.startswith(package + ".") else None

    out: dict[str, set[str]] = {}
    for name, targets in modules.items():
        if child(name):
            out.setdefault(child(name), set()).update(
                child(t) for t in targets if child(t) and child(t) != child(name))
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan's, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> tuple[str, object]:
        index[node] = low[node] = len(index)
        stack.append(node)
        return node, iter(sorted(graph.get(node, ())))

    for start in sorted(graph):
        if start in index:
            continue
        work = [visit(start)]
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    component = stack[stack.index(node):]
                    del stack[stack.index(node):]
                    if len(component) > 1:
                        found.append(sorted(component))
            elif child not in index:
                work.append(visit(child))
            elif child in stack:
                low[node] = min(low[node], index[child])
    return sorted(found)


def report(graph: dict[str, set[str]]) -> str:
    """One line per circle of the graph: its members and the imports between them."""
    lines = []
    for component in cycles(graph):
        edges = [f"{a} -> {b}" for a in component for b in sorted(graph[a] & set(component))]
        lines.append(f"import circle of {', '.join(component)}: {'; '.join(edges)}")
    return "\n".join(lines)


def all_reports(root: Path = ROOT, package: str = PACKAGE) -> tuple[str, str]:
    """(the module graph's circles, every package's children's circles)."""
    modules = module_graph(root, package)
    packages = [name for name, path in module_files(root, package).items()
                if path.name == "__init__.py"]
    return report(modules), "\n".join(filter(None, (report(package_graph(modules, p))
                                                     for p in packages)))


def test_no_module_imports_a_module_that_imports_it_back():
    circles = all_reports()[0]
    assert not circles, ("move what both modules use into a module below them:\n" + circles)


def test_no_package_imports_a_package_that_imports_it_back():
    circles = all_reports()[1]
    assert not circles, ("a package (folder) must stand above the packages it uses:\n" + circles)


def test_core_imports_neither_ros_nor_the_layers_above_it():
    core = f"{PACKAGE}.core"
    files = module_files()
    for name, targets in module_graph().items():
        if name == core or name.startswith(core + "."):
            above = sorted(t for t in targets if not (t == core or t.startswith(core + ".")))
            assert not above, f"{name} imports {above}: the core imports only the core"
            ros = sorted({source for source, _ in imported_names(name, files[name])
                          if source.split(".")[0] in ROS_MODULES or source.endswith("_msgs")})
            assert not ros, f"{name} imports {ros}: the core never imports ROS"


def _write(root: Path, files: dict[str, str]) -> None:
    for relative, text in files.items():
        (root / relative).parent.mkdir(parents=True, exist_ok=True)
        (root / relative).write_text(text)


def test_the_scan_sees_lazy_relative_and_submodule_imports_and_skips_type_checking(tmp_path):
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/a/__init__.py": "",
        "pkg/a/one.py": "def f():\n    from pkg.b import two\n",      # lazy, submodule
        "pkg/a/low.py": "import os\n",
        "pkg/b/__init__.py": "",
        "pkg/b/two.py": "from ..a import low\n",                       # relative
        "pkg/b/three.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                          "    from pkg.c import four\n",              # ignored
        "pkg/c/__init__.py": "from .four import g\n",
        "pkg/c/four.py": "from pkg.b import three\ndef g():\n    import pkg.c\n",
    })
    graph = module_graph(tmp_path, "pkg")
    assert graph["pkg.a.one"] == {"pkg.b.two"}
    assert graph["pkg.b.two"] == {"pkg.a.low"}
    assert graph["pkg.b.three"] == set()
    assert graph["pkg.c"] == {"pkg.c.four"}
    assert cycles(graph) == [["pkg.c", "pkg.c.four"]]
    assert cycles(package_graph(graph, "pkg")) == [["pkg.a", "pkg.b"]]
    modules, packages = all_reports(tmp_path, "pkg")
    assert modules == "import circle of pkg.c, pkg.c.four: pkg.c -> pkg.c.four; pkg.c.four -> pkg.c"
    assert packages.splitlines()[0] == \
        "import circle of pkg.a, pkg.b: pkg.a -> pkg.b; pkg.b -> pkg.a"


def test_the_scan_reads_the_real_package():
    graph = module_graph()
    assert len(graph) > 100
    assert f"{PACKAGE}.core.decision.planner_baselines" in graph[f"{PACKAGE}.core.decision.planner"]
    assert f"{PACKAGE}.core.light.scenario" in graph[f"{PACKAGE}.cli.scenario"]   # lazy import
    assert f"{PACKAGE}.bench" in package_graph(graph, PACKAGE)[f"{PACKAGE}.cli"]


if __name__ == "__main__":
    print("\n".join(filter(None, all_reports())) or "no import circles")
