"""Pictures and the viewer from Python (a pip-only user's figures), the
replay viewer inline in a notebook, and the `formica` command the wheel
installs.

Needs the package installed (`pip install ./crates/py`) and the command
line built (FORMICA_BIN, default target/release/formica) to compare with.
"""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import formica

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-six-robots.toml"
BIN = os.environ.get("FORMICA_BIN", str(ROOT / "target" / "release" / "formica"))


def test_render_from_python_draws_the_figures_and_the_viewer(tmp_path):
    r = formica.run(PAPER, out=tmp_path / "run")
    written = formica.render(tmp_path / "run", gif=False)
    names = {Path(p).name for p in written}
    assert {"trajectories.png", "curves.png", "posture_error.png", "viewer.html"} <= names
    for p in written:
        assert Path(p).stat().st_size > 1000, p
    png = (tmp_path / "run" / "trajectories.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert r.run_dir == str(tmp_path / "run")
    with pytest.raises(ValueError, match="not a run folder"):
        formica.render(tmp_path)


def test_a_result_without_a_folder_writes_one_that_is_the_command_lines(tmp_path):
    subprocess.run([BIN, "run", str(PAPER), "--out", str(tmp_path / "cli"), "-q", "--no-render"],
                   check=True)
    r = formica.run(PAPER)
    assert r.run_dir is None
    written = r.render(tmp_path / "py", gif=False)
    assert written and r.run_dir == str(tmp_path / "py")
    for name in ["trace.csv", "target.csv", "events.csv", "world.json"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    with pytest.raises(ValueError, match="out="):
        formica.run(PAPER).render()


def test_a_driven_run_replays_into_its_folder_with_its_commands(tmp_path):
    sim = formica.Simulation.paper()
    sim.step(40)
    sim.set_commands([3], v=0.0, omega=1.5)
    sim.step(60)
    r = sim.result()
    r.render(tmp_path / "driven", gif=False)
    import csv

    with open(tmp_path / "driven" / "trace.csv", newline="") as f:
        rows = [row for row in csv.DictReader(f) if row["id"] == "3"]
    mine = r.robot(3)
    assert len(rows) == len(mine["x"])
    assert np.allclose([float(row["x"]) for row in rows], mine["x"], rtol=0, atol=1e-9)


def test_the_result_shows_the_replay_viewer_inline():
    r = formica.run()
    html = r._repr_html_()
    assert html.startswith("<iframe srcdoc=") and "paper-six-robots" in html
    page = r.viewer_html()
    assert page.lstrip().lower().startswith("<!doctype html")
    assert "leader_elected" in page  # the run's events are in it


def test_the_wheel_installs_the_formica_command():
    exe = Path(sys.executable).parent / "formica"
    assert exe.exists(), f"no console script beside {sys.executable}"
    out = subprocess.run([str(exe), "validate", str(PAPER)], capture_output=True, text=True)
    assert out.returncode == 0 and "ok (1 squads, 6 robots" in out.stdout
    bad = subprocess.run([str(exe), "run", "--no-such-flag"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--no-such-flag" in bad.stderr
    version = subprocess.run([str(exe), "--version"], capture_output=True, text=True)
    assert version.stdout.strip() == f"formica {formica.__version__}"
