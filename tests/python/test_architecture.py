"""The architecture drawing is the tree (issue 22, item 2): docs/architecture.md's tables against the folders, the
files and the ``#include`` lines of ``cpp/``, and its Python table against tests/python/test_layers.py's.

- Every folder of ``cpp/include/quadpath/``, ``cpp/src/`` and ``cpp/apps/`` is in the doc, and every folder the
  doc names exists; every header is in the layer the doc says, and every file of an app folder is the doc's.
- One header, one source: each ``cpp/src/<layer>/X.cpp`` has its ``cpp/include/quadpath/<layer>/X.hpp``; every
  source is in the build's lists (``CMakeLists.txt``, ``cpp/apps/CMakeLists.txt``).
- A library layer includes only itself and the layers it uses; the private ``common/validation.hpp`` only from
  ``cpp/src``; nothing of the library includes LCM, pybind11, file I/O, clocks, threads or a stdio call.
- An app's folder includes only itself and ``common/``; ``common/`` no program's folder.

Only files are read: nothing is built or imported (no ``_core``), so it runs from the source tree.
"""
from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "architecture.md"
INCLUDE = REPO / "cpp" / "include" / "quadpath"
SRC = REPO / "cpp" / "src"
APPS = REPO / "cpp" / "apps"
#: The library's private internals (cpp/src/common/): a folder of cpp/src that is no public layer.
PRIVATE = "common"
#: The apps' shared toolkit (cpp/apps/common/): every other folder of cpp/apps is one program's.
TOOLKIT = "common"

#: Standard headers the library never includes: file and console I/O, threads, clocks, signals.
FORBIDDEN_STD = {"iostream", "istream", "ostream", "fstream", "filesystem", "thread", "mutex", "shared_mutex",
                 "atomic", "future", "condition_variable", "chrono", "ctime", "csignal", "syncstream", "print"}
#: Third-party headers the library may include (<...> with a '/' or '.h'), with the files allowed to.
ALLOWED_THIRD_PARTY = {"Eigen/": None, "nlohmann/json.hpp": {"cpp/src/core/waypoints.cpp"}}
#: A stdio call or a standard stream: I/O, which the library leaves to its callers (snprintf into a buffer is not).
_IO_CALL = re.compile(r"\b(?:std::)?(?:printf|fprintf|vprintf|vfprintf|puts|fputs|putchar|fputc|fopen|freopen|"
                      r"fclose|fread|fwrite|fgets|fgetc|getchar|scanf|fscanf|perror|fflush|remove|rename|tmpfile)"
                      r"\s*\(|\bstd::(?:cout|cerr|clog|cin)\b")
#: Python layers the drawing shows by their module rather than by the layer's name in test_layers.py.
PYTHON_DRAWN_AS = {"compiled": "_core", "msgs": "quadpath_msgs", "core": "paths"}
_INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]', re.M)
_CODE = re.compile(r"`([^`]+)`")


# ---- the doc's tables ----

def tables(text: str) -> dict[str, list[dict[str, list[str]]]]:
    """Each ``## heading``'s first Markdown table: one dict per row, column -> the code spans of its cell."""
    out: dict[str, list[dict[str, list[str]]]] = {}
    heading = None
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("## "):
            heading = line[3:].strip()
        elif heading and heading not in out and line.startswith("|") and i + 1 < len(lines) \
                and re.match(r"^\|[-| :]+\|$", lines[i + 1]):
            header = [c.strip() for c in line.strip("|").split("|")]
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                cells = [c.strip() for c in row.strip().strip("|").split("|")]
                assert len(cells) == len(header), f"docs/architecture.md: a row of '{heading}' has " \
                                                  f"{len(cells)} cells, the table {len(header)}: {row}"
                rows.append({h: _CODE.findall(c) for h, c in zip(header, cells)})
            out[heading] = rows
    return out


def doc_tables() -> dict[str, list[dict[str, list[str]]]]:
    return tables(DOC.read_text(encoding="utf-8"))


def library_layers(t) -> dict[str, dict[str, object]]:
    """layer -> {folders, uses, headers} from the doc's C++ library table."""
    rows = t["The C++ library, by layer"]
    return {r["layer"][0]: {"folders": r["folders"], "uses": set(r["uses"]), "headers": r["headers"]} for r in rows}


def app_folders(t) -> dict[str, list[str]]:
    """cpp/apps/<folder>/ -> the file stems the doc lists there."""
    return {r["folder"][0]: r["files"] for r in t["The executables"]}


@pytest.fixture(scope="module")
def doc():
    return doc_tables()


def _folders(root: Path) -> set[str]:
    return {p.relative_to(REPO).as_posix() + "/" for p in root.iterdir() if p.is_dir()}


def _files(root: Path, *suffixes: str) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in suffixes)


def _rel(p: Path) -> str:
    return p.relative_to(REPO).as_posix()


# ---- the tree against the drawing ----

def test_the_doc_has_the_tables(doc):
    layers = library_layers(doc)
    assert {"core", "models", "sim", "energy", "policy", PRIVATE} <= set(layers), layers.keys()
    assert TOOLKIT in {f.split("/")[2] for f in app_folders(doc)}
    assert len(doc["The Python layers"]) > 5


def drawing(text: str) -> str:
    """The doc's drawing: its first fenced block."""
    m = re.search(r"^```[a-z]*\n(.*?)^```", text, flags=re.S | re.M)
    assert m, "docs/architecture.md: no drawing (a fenced block)"
    return m.group(1)


def test_the_drawing_names_every_layer_and_program(doc):
    text = drawing(DOC.read_text(encoding="utf-8"))
    for layer in library_layers(doc):
        if layer != PRIVATE:
            assert re.search(rf"\b{layer} \(", text), f"the drawing has no C++ layer '{layer} (...)'"
    for folder in app_folders(doc):
        name = folder.rstrip("/").split("/")[-1] + "/"
        assert re.search(rf"(?<![\w/]){re.escape(name)}", text), f"the drawing does not name {name} ({folder})"
    for name, _, _ in _test_layers().LAYERS:
        drawn_as = PYTHON_DRAWN_AS.get(name, name)
        assert re.search(rf"(?<![\w.]){re.escape(drawn_as)}\b", text), \
            f"the drawing has no Python layer {name} (drawn as {drawn_as})"


def test_every_folder_of_the_tree_is_drawn_and_every_drawn_folder_exists(doc):
    drawn = {f for v in library_layers(doc).values() for f in v["folders"]} | set(app_folders(doc))
    tree = _folders(INCLUDE) | _folders(SRC) | _folders(APPS)
    assert tree - drawn == set(), f"folders in the tree but not in docs/architecture.md: {sorted(tree - drawn)}"
    assert drawn - tree == set(), f"folders in docs/architecture.md but not in the tree: {sorted(drawn - tree)}"
    for layer, v in library_layers(doc).items():
        for f in v["folders"]:
            assert f.rstrip("/").endswith("/" + layer), f"{f}: a folder of layer {layer} is named after it"


def test_no_file_lies_outside_the_layer_folders():
    loose = [_rel(p) for root in (INCLUDE, SRC, APPS) for p in root.iterdir()
             if p.is_file() and p.name not in ("CMakeLists.txt", "README.md")]
    assert loose == [], f"files outside a layer's or a program's folder: {loose}"


def test_every_header_is_in_the_layer_the_doc_says(doc):
    for layer, v in library_layers(doc).items():
        root = (SRC / layer) if layer == PRIVATE else (INCLUDE / layer)
        found = sorted(p.stem for p in root.glob("*.hpp"))
        assert found == sorted(v["headers"]), \
            f"{_rel(root)}/: headers {found}, docs/architecture.md says {sorted(v['headers'])}"


def test_one_source_per_header():
    for src in _files(SRC, ".cpp"):
        layer = src.parent.name
        header = INCLUDE / layer / f"{src.stem}.hpp"
        assert header.exists(), f"{_rel(src)} has no header {_rel(header)}"
    for src in _files(SRC, ".hpp"):
        assert src.parent.name == PRIVATE, f"{_rel(src)}: a private header outside cpp/src/{PRIVATE}/"


def test_every_app_file_is_in_the_folder_the_doc_says(doc):
    for folder, stems in app_folders(doc).items():
        assert (REPO / folder).is_dir(), f"{folder}: in docs/architecture.md, not in the tree"
        found = sorted({p.stem for p in (REPO / folder).iterdir() if p.suffix in (".cpp", ".hpp")})
        assert found == sorted(stems), f"{folder}: files {found}, docs/architecture.md says {sorted(stems)}"


def test_every_source_is_built():
    top = (REPO / "CMakeLists.txt").read_text(encoding="utf-8")
    for src in _files(SRC, ".cpp"):
        assert _rel(src) in top, f"{_rel(src)}: not in CMakeLists.txt's QUADPATH_CORE_SOURCES"
    for listed in re.findall(r"cpp/src/[\w/]+\.cpp", top):
        assert (REPO / listed).exists(), f"CMakeLists.txt lists {listed}, which does not exist"
    apps = (APPS / "CMakeLists.txt").read_text(encoding="utf-8")
    for src in _files(APPS, ".cpp"):
        assert re.search(rf"(?<![\w/]){re.escape(src.relative_to(APPS).as_posix())}\b", apps), \
            f"{_rel(src)}: not in cpp/apps/CMakeLists.txt"


# ---- the includes against the rules ----

def includes(path: Path) -> list[tuple[int, str, str]]:
    """(line, '<' or '"', name) of every #include of a file."""
    text = path.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2)) for m in _INCLUDE.finditer(text)]


def _code_only(text: str) -> str:
    """The text without comments and the contents of string literals (an I/O word in a message is no call)."""
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'"(?:\\.|[^"\\\n])*"', '""', text)
    return re.sub(r"//[^\n]*", "", text)


def library_problems(repo: Path, layers: dict[str, dict[str, object]]) -> list[str]:
    """Every include or call of the library (cpp/include, cpp/src of ``repo``) that breaks the rules."""
    include, src = repo / "cpp" / "include" / "quadpath", repo / "cpp" / "src"
    rules = {name: set(v["uses"]) | {name} for name, v in layers.items()}
    problems = []
    files = [*_files(include, ".hpp"), *_files(src, ".cpp", ".hpp")]
    for f in files:
        rel = f.relative_to(repo).as_posix()
        layer = f.parent.name
        if layer not in rules:
            problems.append(f"{rel}: in no layer of docs/architecture.md")
            continue
        for line, kind, name in includes(f):
            where = f"{rel}:{line}: #include " + (f"<{name}>" if kind == "<" else f'"{name}"')
            if kind == '"':
                m = re.match(r"quadpath/(\w+)/", name)
                if m:
                    target = m.group(1)
                    if target not in rules or target == PRIVATE:
                        problems.append(f"{where}: no public layer {target}")
                    elif target not in rules[layer]:
                        problems.append(f"{where}: layer {layer} may include only {', '.join(sorted(rules[layer]))}")
                    elif not (include / name.split("/", 1)[1]).exists():
                        problems.append(f"{where}: no such header")
                elif name.startswith(f"{PRIVATE}/"):
                    if not rel.startswith("cpp/src/"):
                        problems.append(f"{where}: the private {PRIVATE}/ is for cpp/src only, never a public header")
                    elif not (src / name).exists():
                        problems.append(f"{where}: no such file")
                else:
                    problems.append(f"{where}: the library includes quadpath/<layer>/... and {PRIVATE}/... only "
                                    "(no LCM, quadpath_msgs or app headers)")
            else:
                bare = name.split("/")[0]
                if "/" not in name and not name.endswith(".h"):
                    if bare in FORBIDDEN_STD:
                        problems.append(f"{where}: no file I/O, clocks, threads or signals in the library")
                    continue
                allowed = [files_ for prefix, files_ in ALLOWED_THIRD_PARTY.items()
                           if name == prefix or (prefix.endswith("/") and name.startswith(prefix))]
                if not allowed or (allowed[0] is not None and rel not in allowed[0]):
                    problems.append(f"{where}: the library includes the standard library and Eigen only "
                                    f"(nlohmann/json.hpp in {', '.join(sorted(ALLOWED_THIRD_PARTY['nlohmann/json.hpp']))})")
        for m in _IO_CALL.finditer(_code_only(f.read_text(encoding="utf-8"))):
            problems.append(f"{rel}: {m.group(0).strip()}: no I/O in the library (times and file contents are arguments)")
    return problems


def apps_problems(repo: Path) -> list[str]:
    """Every include of an app's file that reaches into another program's folder."""
    apps = repo / "cpp" / "apps"
    folders = {p.name for p in apps.iterdir() if p.is_dir()}
    problems = []
    for f in _files(apps, ".cpp", ".hpp"):
        own = f.relative_to(apps).parts[0]
        for line, kind, name in includes(f):
            top = name.split("/")[0]
            if kind != '"' or "/" not in name or top not in folders or name == "common/mavlink.h":
                continue  # the library, LCM, quadpath_msgs, MAVLink's generated common/mavlink.h
            if top not in (own, TOOLKIT):
                problems.append(f"{f.relative_to(repo).as_posix()}:{line}: #include \"{name}\": "
                                f"{own}/ may include only {own}/ and {TOOLKIT}/")
            elif not (apps / name).exists():
                problems.append(f"{f.relative_to(repo).as_posix()}:{line}: #include \"{name}\": no such file")
    return problems


def test_the_layers_have_no_loop(doc):
    layers = library_layers(doc)
    order: list[str] = []
    pending = dict(layers)
    while pending:
        ready = [n for n, v in pending.items() if set(v["uses"]) <= set(order)]
        assert ready, f"the layers' uses form a loop among {sorted(pending)}"
        order += sorted(ready)
        for n in ready:
            del pending[n]
    for name, v in layers.items():
        assert set(v["uses"]) <= set(layers), f"layer {name} uses {v['uses'] - set(layers)}: no such layer"
        assert PRIVATE not in v["uses"], f"layer {name}: {PRIVATE} is private, no layer 'uses' it"


def test_the_library_includes_only_what_its_layer_may(doc):
    problems = library_problems(REPO, library_layers(doc))
    assert problems == [], "\n".join(problems)


def test_the_private_internals_include_nothing_of_quadpath():
    for f in _files(SRC / PRIVATE, ".hpp", ".cpp"):
        bad = [n for _, k, n in includes(f) if k == '"']
        assert bad == [], f"{_rel(f)}: includes {bad}"


def test_an_app_includes_only_its_own_folder_and_the_toolkit():
    problems = apps_problems(REPO)
    assert problems == [], "\n".join(problems)


def test_the_bindings_and_the_examples_include_public_headers_only():
    for f in [*_files(REPO / "bindings", ".cpp", ".hpp"), *_files(REPO / "examples", ".cpp")]:
        for line, kind, name in includes(f):
            if kind == '"' and name.startswith("quadpath/"):
                assert (REPO / "cpp" / "include" / name).exists(), f"{_rel(f)}:{line}: {name}: no such header"
            assert not name.startswith(f"{PRIVATE}/"), f"{_rel(f)}:{line}: {name} is the library's private header"


def _plant(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return tmp_path


def test_the_checks_catch_a_planted_violation(doc, tmp_path):
    layers = library_layers(doc)
    repo = _plant(tmp_path, {
        "cpp/include/quadpath/core/path.hpp": '#include "quadpath/models/vehicle.hpp"\n#include <thread>\n',
        "cpp/include/quadpath/models/vehicle.hpp": '#include "common/validation.hpp"\n#include <lcm/lcm.h>\n',
        "cpp/src/common/validation.hpp": "\n",
        "cpp/src/core/path.cpp": '#include "quadpath/core/path.hpp"\n#include <cstdio>\n'
                                 'void f() { std::printf("x"); /* fopen( */ }\n',
        "cpp/src/models/vehicle.cpp": '#include "quadpath/models/vehicle.hpp"\n#include "common/validation.hpp"\n'
                                      '#include <nlohmann/json.hpp>\n',
        "cpp/apps/common/a.hpp": '#include "node/b.hpp"\n',
        "cpp/apps/node/b.hpp": '#include "common/a.hpp"\n#include "common/mavlink.h"\n',
        "cpp/apps/mavlink/c.cpp": '#include "node/b.hpp"\n#include "common/a.hpp"\n',
    })
    problems = library_problems(repo, layers)
    assert any("core/path.hpp:1" in p and "layer core may include only core" in p for p in problems), problems
    assert any("core/path.hpp:2" in p and "<thread>" in p for p in problems), problems
    assert any("models/vehicle.hpp:1" in p and "private" in p for p in problems), problems
    assert any("models/vehicle.hpp:2" in p and "lcm/lcm.h" in p for p in problems), problems
    assert any("core/path.cpp" in p and "printf" in p for p in problems), problems
    assert not any("fopen" in p for p in problems), problems  # a comment is no call
    assert any("models/vehicle.cpp:3" in p and "nlohmann" in p for p in problems), problems
    assert not any("models/vehicle.cpp:2" in p for p in problems), problems  # a source may use common/
    assert len(problems) == 6, problems
    apps = apps_problems(repo)
    assert sorted(p.split(":")[0] for p in apps) == ["cpp/apps/common/a.hpp", "cpp/apps/mavlink/c.cpp"], apps


# ---- the Python table against test_layers.py ----

def _test_layers():
    spec = importlib.util.spec_from_file_location("_quadpath_test_layers", Path(__file__).with_name("test_layers.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_python_table_is_test_layers_table(doc):
    drawn = [(r["layer"][0], r["modules"], set(r["uses"])) for r in doc["The Python layers"]]
    checked = [(name, list(modules), set(uses)) for name, modules, uses in _test_layers().LAYERS]
    assert drawn == checked, ("docs/architecture.md's Python layers differ from tests/python/test_layers.py's LAYERS:\n"
                              + "\n".join(f"  doc {d}\n  test {c}" for d, c in zip(drawn, checked) if d != c)
                              + (f"\n  {len(drawn)} rows in the doc, {len(checked)} layers" if len(drawn) != len(checked)
                                 else ""))
