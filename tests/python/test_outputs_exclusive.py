"""Every output file is created exclusively (issue 21 item 3): one test per output flag of every CLI, each with a
symlink planted at the output's name by someone else. The symlink is never followed: the output is refused with a
clear error naming it (or, for quadpath-analyze --plot, which documents it, written under a new name), and the
symlink's target keeps its bytes.

The output flags, from each tool's --help: quadpath-experiments --out DIR; quadpath-analyze --plot DIR and --report
FILE; quadpath-plan --write-profile FILE (and --force) and --report FILE; quadpath-fly --out DIR (its report.html
inside); quadpath-record OUTPUT, --lcm-log FILE, --convert LCMLOG OUTPUT (and --force). quadpath-demo writes no file.
The symlink tests of the --report flags are in test_report.py."""
import os
import subprocess
import sys
from pathlib import Path

import pytest
from _analyze_helpers import SAMPLES, kinematic_flight
from quadpath.io import files
from quadpath.io.writers import write_log

PRECIOUS = b"precious: must never be written by quadpath\n"


@pytest.fixture
def victim(tmp_path):
    """A file someone else owns, which a planted symlink points at."""
    v = tmp_path / "victim.txt"
    v.write_bytes(PRECIOUS)
    return v


def _plant(link: Path, target: Path) -> Path:
    link.parent.mkdir(parents=True, exist_ok=True)
    os.symlink(target, link)
    return link


def _untouched(victim: Path, *links: Path) -> None:
    assert victim.read_bytes() == PRECIOUS
    for link in links:
        assert link.is_symlink() and Path(os.readlink(link)) == victim


# ---- the helpers every writer uses (quadpath.io.files) ----

def test_create_exclusive_refuses_a_symlink_naming_it(tmp_path, victim):
    link = _plant(tmp_path / "out.bin", victim)
    with pytest.raises(FileExistsError, match=r"out\.bin: a symlink \(to .*victim\.txt.*\) is there already"):
        files.create_exclusive(link)
    dangling = _plant(tmp_path / "dangling.bin", tmp_path / "nowhere")
    with pytest.raises(FileExistsError, match="a symlink"):
        files.create_exclusive(dangling)
    assert not (tmp_path / "nowhere").exists()
    with pytest.raises(FileExistsError, match="a symlink"):
        files.check_new_output(dangling)
    _untouched(victim, link)


def test_replace_exclusive_replaces_the_symlink_itself_never_its_target(tmp_path, victim):
    link = _plant(tmp_path / "out.bin", victim)
    with files.replace_exclusive(link) as f:
        f.write(b"new")
    assert not link.is_symlink() and link.read_bytes() == b"new"
    assert victim.read_bytes() == PRECIOUS
    (tmp_path / "folder").mkdir()
    with pytest.raises(IsADirectoryError, match="a folder"):
        files.replace_exclusive(tmp_path / "folder")


# ---- quadpath-experiments --out DIR ----

def test_experiments_out_refuses_a_planted_symlink_before_flying(tmp_path, victim, capsys):
    from quadpath.sim import experiments as ex

    out = tmp_path / "figs"
    link = _plant(out / "table1_energy.png", victim)
    dangling = _plant(out / "fig5_ellipse_paths.png", tmp_path / "nowhere")
    assert ex.main(["table1", "--quick", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "table1_energy.png: a symlink" in err and "never overwritten" in err
    assert ex.main(["table2", "--quick", "--out", str(out), "--format", "json"]) == 2
    captured = capsys.readouterr()
    assert "fig5_ellipse_paths.png: a symlink" in captured.err and captured.out == ""  # nothing flown
    assert not (tmp_path / "nowhere").exists()
    _untouched(victim, link)


def test_experiments_out_refuses_an_existing_figure(tmp_path, capsys):
    from quadpath.sim import experiments as ex

    (tmp_path / "table4_energy.png").write_bytes(PRECIOUS)
    assert ex.main(["table4", "--quick", "--out", str(tmp_path)]) == 2
    assert "table4_energy.png: a file is there already" in capsys.readouterr().err
    assert (tmp_path / "table4_energy.png").read_bytes() == PRECIOUS


def test_experiments_out_refuses_a_symlink_planted_while_it_flies(tmp_path, victim, capsys, monkeypatch):
    """The check before the flights is a courtesy; the figure itself is created exclusively: a symlink planted
    after the check (here: the check skipped) is refused when the figure is written."""
    from quadpath.sim import experiments as ex

    monkeypatch.setattr(files, "check_new_output", lambda path: None)
    link = _plant(tmp_path / "table1_energy.png", victim)
    assert ex.main(["table1", "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "table1_energy.png: a symlink" in err and "refused as an output" in err
    _untouched(victim, link)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table1_energy.png", "victim.txt"]


# ---- quadpath-analyze --plot DIR ----

def test_analyze_plot_never_writes_through_a_planted_symlink(tmp_path, victim, capsys):
    from quadpath.analysis.cli import main

    _, rec = kinematic_flight("ellipse", 1.0)
    log = str(write_log(rec, tmp_path / "f0.mcap", "mcap-ros2"))
    plots = tmp_path / "plots"
    links = [_plant(plots / f"f0.mcap_{kind}.png", victim) for kind in ("xy", "3d", "speed", "battery")]
    assert main([log, "--path", "ellipse", "--plot", str(plots)]) == 0
    err = capsys.readouterr().err
    written = [w.strip() for line in err.splitlines() if line.startswith("wrote: ")
               for w in line[len("wrote: "):].split(",")]
    assert len(written) >= 3
    for w in written:  # new names, regular files, none of them a planted link
        assert Path(w).name not in {link.name for link in links}
        assert not os.path.islink(w) and os.path.getsize(w) > 1000
    _untouched(victim, *links)


# ---- quadpath-plan --write-profile FILE [--force] ----

@pytest.mark.parametrize("force", [False, True])
def test_plan_write_profile_refuses_a_planted_symlink(tmp_path, victim, capsys, force):
    from quadpath.sim.planner import main

    link = _plant(tmp_path / "profile.csv", victim)
    args = ["ellipse", "--profile", "constant", "--speed", "1", "--write-profile", str(link)]
    assert main(args + (["--force"] if force else [])) == 2
    assert "profile.csv" in capsys.readouterr().err
    _untouched(victim, link)


# ---- quadpath-fly --out DIR ----

@pytest.mark.parametrize("target", ["file", "folder", "dangling"])
def test_fly_out_refuses_a_planted_symlink(tmp_path, victim, target):
    # a process of its own: quadpath-fly re-executes itself in a private network namespace before it makes --out
    empty = tmp_path / "someone_elses_folder"
    empty.mkdir()
    to = {"file": victim, "folder": empty, "dangling": tmp_path / "nowhere"}[target]
    link = tmp_path / "flight"
    os.symlink(to, link)
    run = subprocess.run([sys.executable, "-m", "quadpath.onboard.fly", "--out", str(link), "--duration", "2"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 2, run.stderr[-2000:]
    assert "refusing to overwrite" in run.stderr
    assert victim.read_bytes() == PRECIOUS and list(empty.iterdir()) == [] and not (tmp_path / "nowhere").exists()
    assert link.is_symlink()


# ---- quadpath-record OUTPUT, --lcm-log FILE, --convert LCMLOG OUTPUT [--force] ----

def _record(args):
    from quadpath.onboard.record import main

    return main(args)


def test_record_output_refuses_a_planted_symlink(tmp_path, victim, capsys):
    link = _plant(tmp_path / "flight.mcap", victim)
    assert _record([str(link), "--duration", "0.1", "--lcm-url", "memq://"]) == 2
    assert "flight.mcap" in capsys.readouterr().err
    _untouched(victim, link)


def test_record_lcm_log_refuses_a_planted_symlink_and_leaves_no_partial_output(tmp_path, victim, capsys):
    link = _plant(tmp_path / "flight.lcmlog", victim)
    fresh = tmp_path / "fresh.mcap"
    assert _record([str(fresh), "--lcm-log", str(link), "--duration", "0.1", "--lcm-url", "memq://"]) == 2
    assert "flight.lcmlog" in capsys.readouterr().err
    assert not fresh.exists()
    _untouched(victim, link)


def test_record_convert_refuses_a_planted_symlink(tmp_path, victim, capsys):
    src = SAMPLES / "lcm" / "example.lcmlog"
    if not src.exists():
        pytest.skip("shared samples not present")
    link = _plant(tmp_path / "converted.mcap", victim)
    assert _record(["--convert", str(src), str(link)]) == 2
    assert "converted.mcap" in capsys.readouterr().err
    _untouched(victim, link)


def test_record_force_replaces_a_planted_symlink_never_its_target(tmp_path, victim):
    link = _plant(tmp_path / "flight.mcap", victim)
    _record([str(link), "--duration", "0.1", "--lcm-url", "memq://", "--force"])
    assert victim.read_bytes() == PRECIOUS
