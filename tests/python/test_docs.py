"""The README is a front page and the documentation site behind it builds (issue 22, item 3).

- README.md stays a front page: at most 200 lines, with the two commands as CI and the graders run them.
- Every relative link in README.md and docs/**/*.md resolves to a file of the tree (a link to a C++ reference page
  resolves to the header it is generated from).
- ``mkdocs build --strict`` builds the site: a broken link, a missing page of the nav, an anchor that does not
  exist or a Python API reference that does not resolve fails it. The API pages hold the public objects and there is
  a C++ reference page for every public header.

The command and Python blocks of the pages are checked and run by test_readme.py, beside the README's.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOCS = REPO / "docs"
README = REPO / "README.md"
PAGES = [README, *sorted(DOCS.glob("**/*.md"))]
HEADERS = sorted((REPO / "cpp" / "include" / "quadpath").glob("**/*.hpp"))
#: The front page's length, at most (issue 22: "a README that is a front page, at most 200 lines").
MAX_README_LINES = 200
#: Where the C++ reference pages are generated (docs/gen_cpp_reference.py's PAGE_ROOT).
CPP_PAGES = "reference/cpp"

_LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _prose(text: str) -> str:
    """The page without its fenced code blocks and code spans (a link shown as code is not a link)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`+[^`\n]*`+", "", text)


def _relative_links(page: Path):
    for target in _LINK.findall(_prose(page.read_text(encoding="utf-8"))):
        if re.match(r"[a-z][a-z0-9+.-]*:", target, flags=re.I) or target.startswith("#"):
            continue  # a URL (https:, mailto:) or an anchor on the same page (the strict build checks those)
        yield target


def test_the_readme_is_a_front_page():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, f"README.md has {len(lines)} lines: at most {MAX_README_LINES}"
    text = "\n".join(lines)
    for command in ("bash scripts/demo.sh", "bash scripts/test.sh"):
        assert re.search(rf"^{re.escape(command)}\s", text, flags=re.M), f"README.md: `{command}` is not a line of it"


def test_the_readme_links_into_the_docs():
    targets = set(_relative_links(README))
    assert {"docs/index.md", "docs/install.md", "docs/commands.md", "docs/architecture.md"} <= targets, targets


def test_the_pages_have_links_to_check():
    assert len(PAGES) > 10 and sum(1 for page in PAGES for _ in _relative_links(page)) > 30


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(REPO).as_posix() for p in PAGES])
def test_every_relative_link_resolves(page):
    broken = []
    for target in _relative_links(page):
        path = target.split("#", 1)[0]
        if not path:
            continue
        resolved = (page.parent / path).resolve()
        if resolved.exists():
            continue
        try:
            generated = resolved.relative_to((DOCS / CPP_PAGES).resolve())
        except ValueError:
            generated = None
        if generated is not None and generated.suffix == ".md":
            header = REPO / "cpp" / "include" / "quadpath" / generated.with_suffix(".hpp")
            if generated.as_posix() == "index.md" or header.exists():
                continue  # a C++ reference page, generated from this header when the site is built
        broken.append(target)
    assert not broken, f"{page.relative_to(REPO)}: links to files that do not exist: {broken}"


def test_the_site_builds_strictly(tmp_path):
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        pytest.importorskip(module, reason=f"{module} is not installed: pip install '.[docs]' (CI installs it)")
    site = tmp_path / "site"
    env = dict(os.environ, NO_MKDOCS_2_WARNING="1", PYTHONDONTWRITEBYTECODE="1")
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(REPO / "mkdocs.yml"),
                        "-d", str(site)], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"mkdocs build --strict failed:\n{r.stdout[-3000:]}\n{r.stderr[-6000:]}"

    # a C++ reference page for every public header, holding its documented declarations
    root = REPO / "cpp" / "include" / "quadpath"
    assert HEADERS
    for header in HEADERS:
        rel = header.relative_to(root).with_suffix("")
        page = site / CPP_PAGES / rel / "index.html"
        assert page.exists(), f"no C++ reference page for {header.relative_to(REPO)}"
        assert "quadpath/" + header.relative_to(root).as_posix() in page.read_text(encoding="utf-8")
    controller = next(h for h in HEADERS if h.name == "controller.hpp").relative_to(root).with_suffix("")
    html = (site / CPP_PAGES / controller / "index.html").read_text(encoding="utf-8")
    assert "PathFollowingController" in html and "stall_timeout" in html

    # the Python API pages render the public objects of each package from the docstrings
    expected = {"quadpath": ["quadpath.PathFollowingController", "quadpath.simulate", "quadpath.Path"],
                "io": ["quadpath.io.open_log", "quadpath.io.Limits"],
                "analysis": ["quadpath.analysis.analyze_file", "quadpath.analysis.AnalyzeOptions"],
                "sim": ["quadpath.sim.simulate", "quadpath.sim.FlightResult"],
                "energy": ["quadpath.energy.optimal_profile"],
                "paths": ["quadpath.paths.ellipse"],
                "errors": ["quadpath.errors.QuadpathError"]}
    for page, ids in expected.items():
        html = (site / "reference" / "python" / page / "index.html").read_text(encoding="utf-8")
        for ident in ids:
            assert f'id="{ident}"' in html, f"reference/python/{page}: {ident} is not rendered"
