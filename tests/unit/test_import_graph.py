"""The packages of components/ import each other as a DAG, and the tools stay in their folder.

Every import counts, wherever it is written: at the top of a module, inside a
function, under ``TYPE_CHECKING``, relative or absolute; and so do the modules
the launcher imports by name (its table of the built-in peers, whose configs it
checks before it starts them).  An import moved into a function is therefore
no way around a cycle.  A package is a folder of components/; a module at the
top of components/ (``cli.py``, ``listing.py``) is a package of its own.  Modules
import each other without a cycle too (components/, schemas/ and the
``opportune`` package itself, components/entry/), so no module needs an import
moved into a function to load.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path

from opportune.components.launcher.deployment import MODULES
from tests.conftest import ROOT

COMPONENTS = ROOT / "components"
PREFIX = "opportune.components"
TOOLS = "bench"  # components/bench/: every `opportune bench ...`, the chaos test, the fuzzers
# where a module is imported by a name made at run time: a deployment file's own
# layer modules, and the launcher's built-in peers (counted below from MODULES)
DYNAMIC = {"components/launcher/deployment.py"}

Edge = tuple[str, str]


# where each folder installs (pyproject.toml's package-dir); entry/ is `opportune` itself
INSTALLED = {COMPONENTS / "entry": "opportune", COMPONENTS: PREFIX, ROOT / "schemas": "opportune.schemas"}


def module_name(path: Path) -> str:
    folder = next(f for f in INSTALLED if path.is_relative_to(f))
    parts = list(path.relative_to(folder).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join([INSTALLED[folder], *parts])


MODULE_FILES = {module_name(p): p for p in COMPONENTS.rglob("*.py") if not p.is_relative_to(COMPONENTS / "entry")}
EVERY_MODULE = {module_name(p): p for folder in INSTALLED for p in folder.rglob("*.py")}


def package_of(module: str) -> str | None:
    """The folder of components/ (or top-level module) a module belongs to; None outside."""
    if module == "opportune.layer":  # the layer API's public module (components/entry/layer.py)
        return "layer"
    parts = module.split(".")
    if parts[:2] != PREFIX.split(".") or len(parts) < 3:
        return None
    return parts[2]


def imported(path: Path) -> Iterator[tuple[str, int]]:
    """Every module a file imports (anywhere in it), with the line."""
    module = module_name(path)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                source = ".".join([*base, node.module] if node.module else base)
            else:
                source = node.module or ""
            for alias in node.names:
                whole = f"{source}.{alias.name}"  # `from pkg import module` imports the module
                yield (whole if whole in EVERY_MODULE else source), node.lineno


def graph() -> dict[Edge, list[str]]:
    """(package, package) -> where: every import from one package of components/ into another."""
    edges: dict[Edge, list[str]] = defaultdict(list)
    for module, path in {**MODULE_FILES, "opportune.layer": COMPONENTS / "entry" / "layer.py"}.items():
        here = package_of(module)
        for target, line in imported(path):
            there = package_of(target)
            if here and there and there != here:
                edges[(here, there)].append(f"{path.relative_to(ROOT)}:{line}")
    for kind, module in MODULES.items():  # the launcher imports each built-in peer's module by name
        there = package_of(module)
        assert there is not None
        if there != "launcher":
            edges[("launcher", there)].append(f"components/launcher/deployment.py MODULES[{kind!r}]")
    return edges


def cycles(edges: dict[Edge, list[str]] | set[Edge]) -> list[list[str]]:
    """The strongly connected components of more than one package (Tarjan)."""
    out: dict[str, set[str]] = defaultdict(set)
    for a, b in edges:
        out[a].add(b)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(out[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(list(out)):
        if v not in index:
            visit(v)
    return found


def cycle_report(edges: dict[Edge, list[str]]) -> str:
    """Each cycle, with the imports that close it (the first three places of each)."""
    problems = []
    for group in cycles(edges):
        inside = [f"  {a} -> {b}: {', '.join(edges[(a, b)][:3])}" for a in group for b in group if (a, b) in edges]
        problems.append(f"a cycle between {', '.join(group)}:\n" + "\n".join(inside))
    return "\n".join(problems)


def test_the_packages_of_components_import_each_other_without_a_cycle():
    edges = graph()
    assert not cycles(edges), cycle_report(edges)


def module_graph() -> dict[Edge, list[str]]:
    """(module, module) -> where: every import of one module of the product by another."""
    edges: dict[Edge, list[str]] = defaultdict(list)
    for module, path in EVERY_MODULE.items():
        for target, line in imported(path):
            if target in EVERY_MODULE and target != module:
                edges[(module, target)].append(f"{path.relative_to(ROOT)}:{line}")
    return edges


def test_the_modules_import_each_other_without_a_cycle():
    """Not only the packages: within one (launcher/deployment.py and robots.py, attach.py and
    commands.py, bench's commands.py and mornings_bench.py had imports inside functions to
    get round one), wherever the import is written."""
    edges = module_graph()
    assert not cycles(edges), cycle_report(edges)


def test_the_module_walk_counts_the_layer_api_and_imports_inside_functions():
    edges = module_graph()
    assert ("opportune.layer", f"{PREFIX}.layer.api") in edges  # the public module, components/entry/layer.py
    assert (f"{PREFIX}.task.peer", "opportune.layer") in edges
    assert ("opportune.schemas.keys", "opportune.schemas.topics") in edges
    # bench/commands.py imports each bench's module only inside the function that runs it
    assert (f"{PREFIX}.bench.commands", f"{PREFIX}.bench.mornings_bench") in edges


def test_the_walk_sees_imports_inside_functions_and_finds_a_cycle():
    edges = graph()
    # cli.py imports the scheduler only inside the functions of `solve` and `check`
    top = ast.parse((COMPONENTS / "cli.py").read_text(encoding="utf-8")).body
    top_level = {n.module for n in top if isinstance(n, ast.ImportFrom)}
    assert not any(m and m.startswith(f"{PREFIX}.scheduler") for m in top_level)
    assert ("cli", "scheduler") in edges
    assert ("launcher", "recorder") in edges  # from the launcher's table of built-in peers
    assert ("task", "layer") in edges  # through opportune.layer, the layer API's public module
    assert cycles({("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")}) == [["a", "b", "c"]]
    assert cycles({("a", "b"), ("b", "c")}) == []


def test_modules_are_imported_by_name_only_where_the_launcher_loads_peers():
    """An import by a name made at run time would be an edge the walk cannot see."""
    found = []
    for path in MODULE_FILES.values():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
            if name in ("import_module", "__import__"):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert found and all(place.rsplit(":", 1)[0] in DYNAMIC for place in found), found


def test_only_the_command_line_imports_the_tools():
    """No product package depends on a benchmark, the chaos test or a fuzzer."""
    users = sorted({a for (a, b) in graph() if b == TOOLS})
    assert users == ["cli"], users


def test_every_tool_lives_in_the_tools_folder():
    """A benchmark, chaos or fuzz module, or a bench's registration, outside components/bench/ is misplaced."""
    misplaced = []
    for module, path in MODULE_FILES.items():
        if package_of(module) == TOOLS:
            continue
        stem = path.stem
        text = path.read_text(encoding="utf-8")
        if "bench" in stem or "chaos" in stem or "fuzz" in stem or "def register_bench" in text:
            misplaced.append(str(path.relative_to(ROOT)))
    assert not misplaced, misplaced
