"""The import graph of the orchestrator and the FMU-side packages, read from the sources (every
``import`` statement, at module level or inside a function): no cycle; the FMU side never imports
the orchestrator; the master's parts never import the facade that re-exports them."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The orchestrator and the packages that run inside the FMUs.
PACKAGES = ("orchestrator", "plant_fmu", "controller_fmu", "fmu_glue")
FMU_SIDE = ("plant_fmu", "controller_fmu", "fmu_glue")


def module_files(root: Path, packages: tuple[str, ...]) -> dict[str, Path]:
    """Dotted module name -> source file, for every ``.py`` under the packages."""
    mods = {}
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            rel = f.relative_to(root).with_suffix("")
            mods[".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)] = f
    return mods


def import_graph(root: Path, packages: tuple[str, ...]) -> dict[str, dict[str, int]]:
    """Module -> {module it imports: line of the first such import}, among the modules of ``packages``.

    ``from package import name`` is an import of the submodule ``package.name`` where that is a
    module, else of ``package``; an import of a name inside a module is one of that module.
    """
    mods = module_files(root, packages)
    graph: dict[str, dict[str, int]] = {m: {} for m in mods}
    for mod, path in mods.items():
        package = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package[: len(package) - node.level + 1]
                    base = ".".join([*parts, node.module] if node.module else parts)
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
                targets = subs if len(subs) == len(node.names) else [base, *subs]
            else:
                continue
            for target in targets:
                while target and target not in mods:
                    target = target.rpartition(".")[0]
                if target and target != mod:
                    graph[mod].setdefault(target, node.lineno)
    return graph


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """One cycle ``[a, b, ..., a]`` through each strongly connected group of modules (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def strong(v: str) -> None:  # recursion depth: at most the number of modules
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return [_cycle_through(graph, set(group), group[0]) for group in groups]


def _cycle_through(graph: dict[str, dict[str, int]], group: set[str], start: str) -> list[str]:
    """The shortest path ``start -> ... -> start`` inside ``group`` (breadth first)."""
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v]):
                if w not in group:
                    continue
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, v, start]
                if w not in came_from:
                    came_from[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start} in {sorted(group)}")


def describe(graph: dict[str, dict[str, int]], files: dict[str, Path], cycle: list[str], root: Path) -> str:
    """``a -> b -> a`` and where each of those imports is (file and line)."""
    hops = [f"{files[a].relative_to(root)}:{graph[a][b]} imports {b}" for a, b in zip(cycle, cycle[1:])]
    return f"import cycle {' -> '.join(cycle)} ({'; '.join(hops)})"


def test_the_orchestrator_and_the_fmu_side_have_no_import_cycle():
    graph = import_graph(ROOT, PACKAGES)
    files = module_files(ROOT, PACKAGES)
    assert {m.split(".")[0] for m in graph} == set(PACKAGES)
    # an import inside a function
    assert "orchestrator.cosim.exchange.ssp.reader" in graph["orchestrator.cosim.scenarios"]
    found = [describe(graph, files, c, ROOT) for c in cycles(graph)]
    assert not found, "\n".join(found)


def test_nothing_on_the_fmu_side_imports_the_orchestrator():
    graph = import_graph(ROOT, PACKAGES)
    files = module_files(ROOT, PACKAGES)
    wrong = [f"{files[m].relative_to(ROOT)}:{line} imports {t}" for m, targets in graph.items()
             if m.split(".")[0] in FMU_SIDE for t, line in targets.items() if t.split(".")[0] == "orchestrator"]
    assert not wrong, "\n".join(wrong)


def test_the_masters_parts_never_import_its_facade():
    """``orchestrator.cosim.master`` re-exports its parts; inside ``orchestrator.cosim`` everything
    imports the parts (an import of the facade there would make a cycle through it)."""
    graph = import_graph(ROOT, PACKAGES)
    files = module_files(ROOT, PACKAGES)
    facade = "orchestrator.cosim.master"
    wrong = [f"{files[m].relative_to(ROOT)}:{graph[m][facade]}" for m in graph
             if m.startswith("orchestrator.cosim") and m != facade and facade in graph[m]]
    assert not wrong, "import the part, not the facade: " + ", ".join(wrong)
    assert {"orchestrator.cosim.execution", "orchestrator.cosim.loaders", "orchestrator.cosim.workarounds"} <= set(
        graph[facade])


@pytest.mark.parametrize("level", ["module", "function"])
def test_a_cycle_is_found_and_named_at_module_and_function_level(tmp_path, level):
    """The checker itself, on a package made for it: a -> b -> c -> a (c's import of a at ``level``),
    and d importing a without being in the cycle."""
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.b import thing\n")
    (pkg / "b.py").write_text("from . import c\nthing = 1\n")
    back = "from .a import x\n" if level == "module" else "def f():\n    from pkg import a\n    return a\n"
    (pkg / "c.py").write_text(back)
    (pkg / "d.py").write_text("import pkg.a\n")
    graph = import_graph(tmp_path, ("pkg",))
    assert graph["pkg.d"] == {"pkg.a": 1} and graph["pkg.b"] == {"pkg.c": 1}
    found = cycles(graph)
    assert found == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
    text = describe(graph, module_files(tmp_path, ("pkg",)), found[0], tmp_path)
    line = 1 if level == "module" else 2
    assert text == (f"import cycle pkg.a -> pkg.b -> pkg.c -> pkg.a (pkg/a.py:1 imports pkg.b; pkg/b.py:1 imports "
                    f"pkg.c; pkg/c.py:{line} imports pkg.a)")
    (pkg / "c.py").write_text("")  # the cycle broken
    assert cycles(import_graph(tmp_path, ("pkg",))) == []


def test_the_master_never_imports_the_fmu_build_and_the_build_uses_only_the_fmu_lookup_of_the_master():
    """Making FMUs (``orchestrator.fmubuild``) is a room of its own: nothing in the master's folder
    (``orchestrator.cosim``, its exchange with other tools included) imports it, and of the master it
    uses only where FMUs are found (``orchestrator.cosim.fmu_lookup``)."""
    graph = import_graph(ROOT, PACKAGES)
    files = module_files(ROOT, PACKAGES)
    into_build = [f"{files[m].relative_to(ROOT)}:{line} imports {t}" for m, targets in graph.items()
                  if m.startswith("orchestrator.cosim") for t, line in targets.items()
                  if t.startswith("orchestrator.fmubuild")]
    assert not into_build, "\n".join(into_build)
    of_master = {t for m, targets in graph.items() if m.startswith("orchestrator.fmubuild")
                 for t in targets if t.startswith("orchestrator.cosim")}
    assert of_master <= {"orchestrator.cosim", "orchestrator.cosim.fmu_lookup"}, sorted(of_master)
    assert "orchestrator.cosim.fmu_lookup" in graph["orchestrator.fmubuild.inventory"]


#: The packages of the bundle whose modules a reader reads (the rooms of README "Where things are").
PACKAGES = ("orchestrator", "fmu_glue", "plant_fmu", "controller_fmu")


def test_no_module_of_the_bundle_is_longer_than_600_lines():
    long = {str(p.relative_to(ROOT)): n for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 600}
    assert long == {}


def test_the_master_keeps_to_20_modules_beside_its_exchange_room():
    modules = sorted(p.name for p in (ROOT / "orchestrator" / "cosim").glob("*.py"))
    assert 0 < len(modules) <= 20, modules
