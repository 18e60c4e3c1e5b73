"""The README's commands are true: every tool it names exists, every flag it gives that tool is one the tool's
own --help lists, and the commands that run on files shipped beside the repository print what the README says.
(Issue 9: every example in the README and --help texts runs.) The documentation site's pages (docs/**/*.md, issue
22) are held to the same: their command blocks are checked and their Python blocks run, as the README's."""
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from _analyze_helpers import SAMPLES, needs_samples

REPO = Path(__file__).resolve().parents[2]
#: The documentation site's pages (the C++ reference pages are generated at build time and hold no commands).
DOCS = sorted((REPO / "docs").glob("**/*.md"))
READMES = [REPO / "README.md", REPO / "cpp" / "apps" / "README.md", REPO / "examples" / "README.md",
           REPO / "calibration" / "README.md", *DOCS]
#: The page that holds the quadpath-plan examples (moved there from the README's "Beyond the paper").
PLAN_PAGE = REPO / "docs" / "energy.md"


def _tool(name: str) -> str:
    found = shutil.which(name) or str(Path(sys.executable).with_name(name))
    assert Path(found).exists(), f"{name}: not installed"
    return found


def _code_commands():
    """(readme, tool, argv) for every line of a fenced code block that starts with a quadpath tool."""
    out = []
    for readme in READMES:
        inside = False
        for line in readme.read_text().splitlines():
            if line.startswith("```"):
                inside = not inside
                continue
            cmd = line.split(" #")[0].strip().rstrip("&").strip()
            if inside and re.match(r"quadpath-[a-z-]+ ", cmd + " "):
                try:
                    argv = shlex.split(cmd)
                except ValueError:
                    continue
                out.append((readme.relative_to(REPO).as_posix(), argv[0], argv[1:]))
    return out


COMMANDS = _code_commands()
TOOLS = sorted({t for _, t, _ in COMMANDS} | {"quadpath-analyze", "quadpath-plan", "quadpath-fly", "quadpath-node",
                                             "quadpath-mavlink", "quadpath-sim-vehicle", "quadpath-experiments",
                                             "quadpath-record", "quadpath-demo"})
_HELP: dict = {}


def _help(tool: str) -> str:
    if tool not in _HELP:
        r = subprocess.run([_tool(tool), "--help"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, f"{tool} --help: exit {r.returncode}\n{r.stderr}"
        _HELP[tool] = r.stdout
    return _HELP[tool]


def test_the_readmes_show_commands():
    assert len(COMMANDS) > 20 and {"quadpath-analyze", "quadpath-node", "quadpath-plan"} <= {t for _, t, _ in COMMANDS}


def test_the_docs_pages_are_covered():
    """The pages the README's text moved to are read here: a docs folder without its pages would pass vacuously."""
    names = {p.relative_to(REPO / "docs").as_posix() for p in DOCS}
    assert {"index.md", "analysis.md", "energy.md", "python.md", "onboard.md"} <= names, names
    docs_tools = {t for r, t, _ in COMMANDS if r.startswith("docs/")}
    assert {"quadpath-analyze", "quadpath-node", "quadpath-plan", "quadpath-mavlink", "quadpath-fly"} <= docs_tools


@pytest.mark.parametrize("tool", TOOLS)
def test_every_tool_has_help(tool):
    assert "usage" in _help(tool).lower() or "--" in _help(tool)


@pytest.mark.parametrize("readme, tool, argv", COMMANDS, ids=[f"{r}:{t} {' '.join(a)[:40]}" for r, t, a in COMMANDS])
def test_every_flag_a_readme_gives_is_in_the_tools_help(readme, tool, argv):
    text = _help(tool)
    for arg in argv:
        if arg.startswith("--") and len(arg) > 2:
            flag = arg.split("=")[0]
            assert re.search(re.escape(flag) + r"(?![\w-])", text), f"{readme}: {tool} {flag} is not in its --help"


def _run(*argv, cwd=REPO):
    return subprocess.run([_tool(argv[0]), *argv[1:]], capture_output=True, text=True, timeout=600, cwd=cwd)


@needs_samples
def test_the_crazyflie_csv_command_runs():
    f = SAMPLES / "crazyflie" / "flown" / "Real_path_1.csv"
    r = _run("quadpath-analyze", str(f), "--rate", "100", "--battery", "1s240")
    assert r.returncode == 0, r.stderr
    assert "Real_path_1.csv" in r.stdout


def test_the_table4_plan_prints_what_the_readme_says():
    readme = PLAN_PAGE.read_text()
    said = re.search(r"quadpath-plan ellipse --profile eq22 --vmax 2 --distance 500 +# the paper's Table IV flight: "
                     r"([\d.]+) % SOC, FITS", readme)
    assert said, f"{PLAN_PAGE.relative_to(REPO)}: the Table IV plan line changed: update this test"
    r = _run("quadpath-plan", "ellipse", "--profile", "eq22", "--vmax", "2", "--distance", "500")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "FITS" in r.stdout and said.group(1) in r.stdout, r.stdout


def test_the_plan_that_empties_the_battery_exits_1_and_says_where():
    r = _run("quadpath-plan", "ellipse", "--distance", "1500", "--start-voltage", "12.0")
    assert r.returncode == 1, r.stdout + r.stderr
    assert "DOES NOT FIT" in r.stdout


def _python_blocks():
    """The Python blocks of README.md and the docs pages, each text once (the front page repeats an example)."""
    blocks = []
    for page in [REPO / "README.md", *DOCS]:
        for block in re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.S | re.M):
            if block not in blocks:
                blocks.append(block)
    return blocks


def test_the_readmes_python_blocks_run(tmp_path):
    """Every README and docs Python block that stands alone runs as shown, in a folder holding the flight.mcap it
    reads (a simulated flight written by the real writer). A fragment that uses names it does not define (s, v, path:
    the user's own arrays) is left out, and named here so that a new block is not skipped by accident."""
    import quadpath as qp
    from quadpath.io.writers import record_from_simulation, write_log

    flight = qp.simulate(qp.paths.ellipse(), 1.5, duration=10.0)
    write_log(record_from_simulation(flight.record, qp.paths.ellipse()), tmp_path / "flight.mcap", "mcap-ros2")
    blocks = _python_blocks()
    fragments = [b for b in blocks if "qp.speed_table(s, v)" in b]
    assert len(blocks) >= 4 and len(fragments) == 1
    for block in blocks:
        if block in fragments:
            continue
        r = subprocess.run([sys.executable, "-c", block], capture_output=True, text=True, timeout=600, cwd=tmp_path)
        assert r.returncode == 0, f"README/docs block failed:\n{block}\n{r.stderr[-3000:]}"
