"""The house's rule: imports run one way, downward, and never in a circle (issue 21).

The import graph is read from the source with ``ast``: every ``import`` and ``from ... import`` of
a lamic module, at the top of a module, inside a function (the lazy imports of a fast start) or
under ``if TYPE_CHECKING:`` (an annotation is a dependency a reader must follow too).

A *room* is a package under pipeline/ (pipeline.core, pipeline.store, ...), a top-level module
(pipeline.verdicts, ...) or the CLI. Each room stands on a *floor*; an import may reach its own
room or a room on a lower floor, never a higher one. Rooms on one floor may import each other,
but no set of modules or rooms may import each other in a circle.

``python tests/test_layers.py [ROOT]`` prints the rooms, floors, back edges and circles of the
checkout at ROOT (this one by default), e.g. of an older commit for comparison.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("pipeline", "cli")

# The floors, bottom first, and the rooms on each (DESIGN.md, "Layers").
FLOORS: tuple[tuple[str, ...], ...] = (
    ("pipeline", "pipeline.errors", "pipeline.names", "pipeline.userfile", "pipeline.codehash", "pipeline.compiled",
     "pipeline.core"),
    ("pipeline.store", "pipeline.config", "pipeline.verdicts", "pipeline.paper", "pipeline.robots", "pipeline.clearance",
     "pipeline.progress", "pipeline.provenance"),
    ("pipeline.report",),
    ("pipeline.stages",),
    ("pipeline.experiments",),
    ("cli",),
)
FLOOR = {room: level for level, rooms in enumerate(FLOORS) for room in rooms}
# Where the rooms of the layout before issue 21 stand by what they do, so that `python
# tests/test_layers.py OLD_CHECKOUT` counts that layout's back edges by the same rule.
BEFORE_ISSUE_21 = {"pipeline.artifacts": 1, **{f"pipeline.{m}": 4 for m in (
    "runner", "cache", "codehash", "sweep", "catalog", "summary", "export", "baseline", "compare")}}


def modules(root: Path) -> dict[str, Path]:
    """Every lamic module under ``root``: dotted name -> file."""
    found = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def imports(root: Path) -> dict[str, set[str]]:
    """module -> the lamic modules it imports (a name imported from a module counts as the module;
    a relative import is resolved against the importing module's package)."""
    known = modules(root)
    graph: dict[str, set[str]] = {name: set() for name in known}
    for name, path in known.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
            else:
                continue
            for target in targets:
                while target and target not in known:  # pipeline.config.Config -> pipeline.config
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def room(module: str) -> str:
    """The room a module belongs to: its package under pipeline/, or itself if it is a top-level
    module; everything under cli/ is the CLI."""
    parts = module.split(".")
    if parts[0] == "cli":
        return "cli"
    return ".".join(parts[:2])


def back_edges(graph: dict[str, set[str]], floor: dict[str, int] = FLOOR) -> list[str]:
    """Each import that reaches a room on a higher floor, or a room that has no floor, as text."""
    FLOOR = floor  # noqa: N806
    found = []
    for source in sorted(graph):
        for target in sorted(graph[source]):
            a, b = room(source), room(target)
            if a == b:
                continue
            if a not in FLOOR or b not in FLOOR:
                found.append(f"{source} -> {target}: room {a if a not in FLOOR else b} stands on no floor (tests/test_layers.py)")
            elif FLOOR[b] > FLOOR[a]:
                found.append(f"{source} (floor {FLOOR[a]}, {a}) imports {target} (floor {FLOOR[b]}, {b}): an import that runs back up")
    return found


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan's algorithm): each a set of
    nodes that import each other in a circle, sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def room_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    rooms: dict[str, set[str]] = defaultdict(set)
    for source, targets in graph.items():
        rooms[room(source)]
        for target in targets:
            if room(target) != room(source):
                rooms[room(source)].add(room(target))
    return dict(rooms)


def _without_package_inits(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """The module graph less the edges into a package's own ``__init__`` from inside the package:
    importing pipeline.store.read runs pipeline/store/__init__.py, which re-exports from
    pipeline.store.read; that is Python's package mechanism, not a circle of ideas."""
    return {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in graph.items()}


# --- the tests ----------------------------------------------------------------------------------

GRAPH = imports(REPO)


def test_the_graph_is_read_lazy_and_type_checking_imports_included():
    # a lazy import inside a function and a TYPE_CHECKING import are both seen
    assert "pipeline.experiments.pipeline_run" in GRAPH["cli.main"]
    assert "pipeline.config" in GRAPH["pipeline.stages.base"]
    # and the checker would see a back edge, with a message naming it
    planted = {**GRAPH, "pipeline.core.dmp": GRAPH["pipeline.core.dmp"] | {"pipeline.stages.base"}}
    assert any(e.startswith("pipeline.core.dmp (floor 0, pipeline.core) imports pipeline.stages.base") for e in back_edges(planted))
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_room_stands_on_a_floor():
    rooms = {room(m) for m in GRAPH}
    assert rooms <= set(FLOOR), f"rooms with no floor: {sorted(rooms - set(FLOOR))}"


def test_no_import_runs_back_up():
    assert back_edges(GRAPH) == []


def test_no_circle_between_rooms():
    assert circles(room_graph(GRAPH)) == []


def test_no_circle_between_modules():
    assert circles(_without_package_inits(GRAPH)) == []


def test_core_imports_nothing_of_lamic_but_core():
    """pipeline.compiled is numba's njit with its cache keyed on the code; it computes nothing."""
    outside = {f"{m} -> {t}" for m, ts in GRAPH.items() if room(m) == "pipeline.core" for t in ts
               if room(t) not in ("pipeline.core", "pipeline.compiled")}
    assert outside == set()


def test_the_store_knows_no_stage_and_the_cli_reads_no_hdf5():
    for module, targets in GRAPH.items():
        if room(module) == "pipeline.store":
            assert not {t for t in targets if room(t) not in ("pipeline", "pipeline.errors", "pipeline.names",
                                                             "pipeline.userfile", "pipeline.store")}, module
        if room(module) == "cli":
            assert not {t for t in targets if room(t) == "pipeline.store"}, module
            tree = ast.parse(modules(REPO)[module].read_text())
            named = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
            named |= {(node.module or "").split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
            assert "h5py" not in named, module


def summary(root: Path) -> str:
    """Rooms, floors, back edges and circles of the checkout at ``root``, as text."""
    graph = imports(root)
    rooms = room_graph(graph)
    floor = {**FLOOR, **BEFORE_ISSUE_21}
    edges = back_edges(graph, floor)
    lines = [f"{len(graph)} modules in {len(rooms)} rooms on {len({floor.get(r) for r in rooms})} floors"]
    for level in range(len(FLOORS)):
        present = sorted(r for r in rooms if floor.get(r) == level)
        lines.append(f"  floor {level}: {', '.join(present)}")
    unplaced = sorted(r for r in rooms if r not in floor)
    if unplaced:
        lines.append(f"  on no floor: {', '.join(unplaced)}")
    lines.append(f"{len(edges)} back edges" + "".join(f"\n  {e}" for e in edges))
    room_circles, module_circles = circles(rooms), circles(_without_package_inits(graph))
    lines.append(f"{len(room_circles)} circles between rooms" + "".join(f"\n  {' <-> '.join(c)}" for c in room_circles))
    lines.append(f"{len(module_circles)} circles between modules" + "".join(f"\n  {' <-> '.join(c)}" for c in module_circles))
    return "\n".join(lines)


if __name__ == "__main__":
    print(summary(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO))
