"""The Python package's layers point one way (issue 22, item 1): an AST walk over every import of
``python/quadpath`` (module level, function level and ``if TYPE_CHECKING:`` alike: a lazy import does not make a
cycle legal) that fails on any import cycle between modules and on any import from a higher layer, naming the
file, the line and the rule.

The table below is the one place the layers are written down. Only files are parsed: nothing is imported, so the
source tree (which has no ``_core`` in CI) is enough.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGE = REPO / "python" / "quadpath"

#: The layers, lowest first: (name, modules, the layers it may import besides itself). A module is named exactly
#: ("quadpath.errors") or with its submodules ("quadpath.io.*"); the most specific name wins. Every module of the
#: package must be in a layer, and a layer may only use layers above it in this list (checked), so the rules
#: cannot form a loop.
LAYERS: list[tuple[str, list[str], list[str]]] = [
    # The whole exception tree: imports nothing of quadpath.
    ("errors", ["quadpath.errors"], []),
    # The C++ core, the pybind11 module: no Python of quadpath in it.
    ("compiled", ["quadpath._core"], []),
    # The classes lcm-gen generates from lcm_types/ (a top-level package, not in this tree).
    ("msgs", ["quadpath_msgs.*"], []),
    # The path grammar's Python face on the core.
    ("core", ["quadpath.paths"], ["errors", "compiled"]),
    # io's own bottom: reading limits, bounded reads and exclusive writes, used by every layer that touches a file.
    ("files", ["quadpath.io.limits", "quadpath.io.files"], ["errors"]),
    # One reader / writer / detector per log format: nothing of quadpath but the errors, its own limits and files,
    # the generated LCM classes (the LCM writers take them from quadpath_msgs, not from quadpath.onboard) and the
    # compiled core (only for the column layout of its simulate_flight record, io.writers.record_from_simulation).
    ("io", ["quadpath.io.*"], ["errors", "compiled", "msgs", "files"]),
    # Many independent tasks (serially, on an executor, on Dask), the forked isolated runner and the progress bar.
    ("parallel", ["quadpath.parallel"], ["errors", "files"]),
    # Post-flight analysis: reads logs through io, computes on the core; its own figures of one log.
    ("analysis", ["quadpath.analysis.*"], ["errors", "compiled", "core", "files", "io", "parallel"]),
    # Simulation on the core (flights, sweeps, the result types the figures draw); files only for its inputs.
    ("sim", ["quadpath.sim.*"], ["errors", "compiled", "core", "files", "parallel"]),
    # The energy-optimal speed profile and speed tables: uses sim to fly them.
    ("energy", ["quadpath.energy"], ["errors", "compiled", "core", "files", "sim"]),
    # The onboard side from Python (message helpers, network namespace): uses analysis, io and sim.
    ("onboard", ["quadpath.onboard.*"], ["errors", "compiled", "msgs", "core", "files", "io", "parallel",
                                         "analysis", "sim", "energy"]),
    # Figures and HTML reports: draw the data types defined below them; never imported by those layers.
    ("drawing", ["quadpath.plotting", "quadpath.report"], ["errors", "compiled", "msgs", "core", "files", "io",
                                                           "parallel", "analysis", "sim", "energy", "onboard"]),
    # On top: the package root (the facade that re-exports the API), the CLIs and every console-script module
    # (pyproject's [project.scripts], checked below); nothing in the package imports them except each other.
    ("entry", ["quadpath", "quadpath.analysis.cli", "quadpath.analysis.fit", "quadpath.sim.demo",
               "quadpath.sim.experiments", "quadpath.sim.planner", "quadpath.onboard.apps", "quadpath.onboard.fly",
               "quadpath.onboard.record"],
     ["errors", "compiled", "msgs", "core", "files", "io", "parallel", "analysis", "sim", "energy", "onboard",
      "drawing"]),
]

#: Compiled modules of the package (no .py file to parse; named so that ``from quadpath import _core`` resolves).
COMPILED = ("quadpath._core",)


def module_names(root: Path) -> dict[str, Path]:
    """Every module of the package in ``root`` (a folder named after it), by dotted name."""
    out = {}
    for f in sorted(root.rglob("*.py")):
        parts = list(f.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = f
    return out


def _targets(node: ast.AST, module: str, is_package: bool, known: set[str]) -> list[str]:
    """The modules an import statement imports (``from P import n`` is the module P.n when it is one)."""
    def known_prefix(name: str) -> str:
        parts = name.split(".")
        while len(parts) > 1 and ".".join(parts) not in known:
            parts.pop()
        return ".".join(parts)

    if isinstance(node, ast.Import):
        return [known_prefix(a.name) for a in node.names]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        source = ".".join(base + ([node.module] if node.module else []))
    else:
        source = node.module or ""
    out = []
    for a in node.names:
        sub = f"{source}.{a.name}"
        out.append(sub if sub in known else known_prefix(source))
    return out


def imports(root: Path) -> list[tuple[str, str, Path, int]]:
    """(importer, imported, file, line) for every import of one of the package's modules (or of quadpath_msgs)
    anywhere in a file: module level, in a function, under ``if TYPE_CHECKING:``."""
    mods = module_names(root)
    pkg = root.name
    known = set(mods) | {f"{pkg}.{c.split('.', 1)[1]}" for c in COMPILED}
    out = []
    for module, f in mods.items():
        tree = ast.parse(f.read_text(encoding="utf-8"), filename=str(f))
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for target in _targets(node, module, f.name == "__init__.py", known):
                top = target.split(".")[0]
                if top in (pkg, "quadpath_msgs") and target != module:
                    out.append((module, target, f, node.lineno))
    return out


def layer_of(module: str, layers=LAYERS) -> str | None:
    """The layer of a module: its exact name, else its longest ``pkg.*`` prefix."""
    best, best_len = None, -1
    for name, patterns, _ in layers:
        for p in patterns:
            if p == module:
                return name
            if p.endswith(".*") and (module == p[:-2] or module.startswith(p[:-1])) and len(p) > best_len:
                best, best_len = name, len(p)
    return best


def cycles(edges) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    graph: dict[str, set[str]] = {}
    for a, b, *_ in edges:
        graph.setdefault(a, set()).add(b)
        graph.setdefault(b, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []

    def visit(v: str) -> None:  # recursive: the package's import depth is small
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def check(root: Path, layers=LAYERS) -> list[str]:
    """Every violation in the package at ``root``, one line each: an unplaced module, an import from a higher
    layer (file:line, the rule), an import cycle (its modules and the imports that close it)."""
    problems = []
    names = [n for n, _, _ in layers]
    for i, (name, _, uses) in enumerate(layers):
        for u in uses:
            if u not in names[:i]:
                problems.append(f"layer table: {name} may use {u}, which is not a layer below it")
    rules = {n: set(uses) | {n} for n, _, uses in layers}
    for module in module_names(root):
        if layer_of(module, layers) is None:
            problems.append(f"{module}: in no layer (add it to LAYERS in tests/python/test_layers.py)")
    edges = imports(root)
    for a, b, f, line in edges:
        la, lb = layer_of(a, layers), layer_of(b, layers)
        if la is None or lb is None:
            continue
        if lb not in rules[la]:
            problems.append(f"{f.relative_to(root.parent)}:{line}: {a} ({la}) imports {b} ({lb}); "
                            f"rule: {la} may import only {', '.join(sorted(rules[la]))}")
    first: dict[tuple[str, str], str] = {}  # (importer, imported) -> the first file:line that imports it
    for a, b, f, line in edges:
        first.setdefault((a, b), f"{f.relative_to(root.parent)}:{line}")
    for comp in cycles(edges):
        loop = _a_loop(comp, first)
        problems.append(f"import cycle between {', '.join(comp)}: "
                        + "; ".join(f"{first[a, b]} {a} -> {b}" for a, b in zip(loop, loop[1:])))
    return problems


def _a_loop(comp: list[str], first: dict) -> list[str]:
    """One shortest loop through comp[0] inside the component (breadth first): [m0, m1, ..., m0]."""
    inside = set(comp)
    start = comp[0]
    came: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for (a, b) in first:
                if a != v or b not in inside:
                    continue
                if b == start:
                    loop = [start]
                    while v != start:
                        loop.append(v)
                        v = came[v]
                    return [start] + loop[:0:-1] + [start] if len(loop) > 1 else [start, start]
                if b not in came:
                    came[b] = v
                    nxt.append(b)
        frontier = nxt
    return [start]


def test_the_package_imports_only_down_and_has_no_cycle():
    problems = check(PACKAGE)
    assert not problems, "\n".join(problems)


def test_every_console_script_is_in_the_entry_layer():
    text = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    section = text.split("[project.scripts]", 1)[1].split("\n[", 1)[0]
    scripts = re.findall(r'^\s*[\w-]+\s*=\s*"([\w.]+):\w+"', section, re.M)
    assert scripts, "no console scripts found in pyproject.toml"
    for module in scripts:
        assert layer_of(module) == "entry", f"{module} (a console script) is in layer {layer_of(module)}"


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        f = root / "quadpath" / name
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
    return root / "quadpath"


def test_the_checker_catches_an_upward_import_and_a_lazy_cycle(tmp_path):
    pkg = _tree(tmp_path, {
        "__init__.py": "",
        "errors.py": "",
        "io/__init__.py": "",
        "io/files.py": "from ..errors import QuadpathError\n",
        "io/reader.py": "from .files import x\n\n\ndef f():\n    from ..analysis.flight import Flight\n",
        "analysis/__init__.py": "",
        "analysis/flight.py": "from quadpath.io import reader\n",
        "sim/__init__.py": "",
        "sim/a.py": "import quadpath.sim.b\n",
        "sim/b.py": "def g():\n    from . import a\n",
    })
    problems = check(pkg)
    upward = [p for p in problems if "imports quadpath.analysis.flight" in p]
    assert len(upward) == 1 and upward[0].startswith("quadpath/io/reader.py:5: quadpath.io.reader (io)")
    assert "rule: io may import only compiled, errors, files, io, msgs" in upward[0]
    assert any(p.startswith("import cycle between quadpath.analysis.flight, quadpath.io.reader") for p in problems)
    lazy = [p for p in problems if p.startswith("import cycle between quadpath.sim.a, quadpath.sim.b")]
    assert lazy and "quadpath/sim/b.py:2 quadpath.sim.b -> quadpath.sim.a" in lazy[0]
    assert len(problems) == 3, problems


def test_the_checker_names_an_unplaced_module_and_a_rule_that_points_up(tmp_path):
    pkg = _tree(tmp_path, {"__init__.py": "", "errors.py": "", "stray.py": ""})
    layers = [("errors", ["quadpath.errors"], ["entry"]), ("entry", ["quadpath"], ["errors"])]
    problems = check(pkg, layers)
    assert "layer table: errors may use entry, which is not a layer below it" in problems
    assert "quadpath.stray: in no layer (add it to LAYERS in tests/python/test_layers.py)" in problems


@pytest.mark.parametrize("module, layer", [("quadpath.io.ulog", "io"), ("quadpath.io.limits", "files"),
                                           ("quadpath.io", "io"), ("quadpath", "entry"),
                                           ("quadpath.sim.planner", "entry"), ("quadpath.sim.sweep", "sim"),
                                           ("quadpath_msgs", "msgs"), ("quadpath._core", "compiled"),
                                           ("quadpath.paths", "core")])
def test_the_most_specific_layer_name_wins(module, layer):
    assert layer_of(module) == layer
