"""The Python package: API round trip, the trace identical to the command
line's, driving robots from Python, bad input raising.

Needs the package installed (`pip install ./crates/py`) and the command
line built (FORMICA_BIN, default target/release/formica).
"""
import csv
import json
import math
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import formica

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "paper-six-robots.toml"
BIN = os.environ.get("FORMICA_BIN", str(ROOT / "target" / "release" / "formica"))

FLOAT_COLUMNS = [
    "t", "x", "y", "theta", "v", "omega", "scale", "rotation", "slot_x", "slot_y",
    "goal_x", "goal_y", "xe", "ye", "thetae", "lyapunov", "gap_x", "gap_y",
]


def cli(*args, check=True):
    return subprocess.run([BIN, *args], capture_output=True, text=True, check=check)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows


def same(a, b):
    """Equal bit for bit, NaN where both are NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


def test_run_returns_the_summary_and_the_trace_as_numpy_columns():
    r = formica.run()  # the paper's scenario, built in
    s = r.summary
    assert s["scenario"] == "paper-six-robots"
    assert s["caught"] is True and s["collisions"] == 0
    n = len(r.trace["t"])
    assert n == 6 * (s["steps"] + 1)  # every step, and the last state
    for k, col in r.trace.items():
        assert isinstance(col, np.ndarray) and len(col) == n, k
    assert set(np.unique(r.trace["role"])) <= set(formica.ROLES)
    assert "triangle" in set(r.trace["formation"])
    # Rows come six per time, in id order, time increasing by dt.
    t = r.trace["t"].reshape(-1, 6)
    assert np.all(t == t[:, :1])
    assert np.allclose(np.diff(t[:, 0]), 0.05)
    assert list(r.trace["id"][:6]) == list(range(6))
    # The leader is the robot nearest the target at the start (step B).
    lead = r.trace["id"][(r.trace["role"] == "leader") & (r.trace["t"] == 0)]
    first = r.targets["t"] == 0
    tx, ty = r.targets["x"][first][0], r.targets["y"][first][0]
    d = np.hypot(r.trace["x"][:6] - tx, r.trace["y"][:6] - ty)
    assert lead[0] == int(np.argmin(d))
    assert r.events[0][3] == "leader_elected"
    assert "caught at" in repr(r)


def test_the_trace_is_the_command_lines_bit_for_bit(tmp_path):
    out = tmp_path / "cli"
    cli("run", str(PAPER), "--seed", "7", "--out", str(out), "-q", "--no-render")
    r = formica.run(PAPER, seed=7)
    rows = read_csv(out / "trace.csv")
    assert len(rows) == len(r.trace["t"])
    for k in FLOAT_COLUMNS:
        want = [float(row[k]) if row[k] != "" else math.nan for row in rows]
        assert same(r.trace[k], want), k
    for k in ["squad", "id"]:
        assert np.array_equal(r.trace[k], [int(row[k]) for row in rows]), k
    for k in ["role", "formation"]:
        assert list(r.trace[k]) == [row[k] for row in rows], k
    targets = read_csv(out / "target.csv")
    assert same(r.targets["x"], [float(row["x"]) for row in targets])
    cli_summary = json.loads((out / "summary.json").read_text())
    for k, v in r.summary.items():
        if k != "wall_time_s":
            assert cli_summary[k] == v, k


def test_run_with_out_writes_the_command_lines_files(tmp_path):
    cli("run", str(PAPER), "--out", str(tmp_path / "cli"), "-q", "--no-render")
    formica.run(PAPER, out=tmp_path / "py")
    for name in ["trace.csv", "target.csv", "events.csv", "world.json"]:
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    summary = json.loads((tmp_path / "py" / "summary.json").read_text())
    assert summary["caught"] is True
    assert not list((tmp_path / "py").glob("*.tmp"))
    # The command line judges the Python run's folder as its own.
    assert cli("check", str(tmp_path / "py"), "-q").returncode == 0


def test_stepping_by_hand_gives_the_same_run():
    whole = formica.run(PAPER)
    sim = formica.Simulation.from_file(PAPER)
    assert sim.time == 0 and sim.steps == 0 and not sim.done
    assert sim.step(0) == 0
    assert sim.step(10) == 10
    assert sim.steps == 10 and sim.time == pytest.approx(0.5)
    taken = 10
    while not sim.done:
        taken += sim.step(37)
    assert taken == whole.summary["steps"]
    assert sim.step(5) == 0  # over: no more steps
    trace = sim.trace()
    for k in FLOAT_COLUMNS:
        assert same(trace[k], whole.trace[k]), k
    assert sim.summary()["catch_time"] == whole.summary["catch_time"]


def test_toml_text_and_dict_give_the_file_run():
    text = PAPER.read_text()
    a = formica.Simulation.from_file(PAPER).run()
    b = formica.Simulation.from_toml(text).run()
    c = formica.Simulation.from_dict(tomllib.loads(text)).run()
    for r in (b, c):
        assert same(r.trace["x"], a.trace["x"]) and same(r.trace["theta"], a.trace["theta"])
    # A dict may carry numpy values.
    d = tomllib.loads(text)
    d["seed"] = np.int64(3)
    d["sim"]["dt"] = np.float64(0.05)
    e = formica.Simulation.from_dict(d).run()
    f = formica.run(PAPER, seed=3)
    assert same(e.trace["y"], f.trace["y"])


def test_state_has_positions_headings_roles_slots():
    sim = formica.Simulation.paper()
    st = sim.state()
    assert st["x"].shape == (6,) and st["theta"].shape == (6,)
    assert list(st["id"]) == list(range(6))
    sim.step(40)
    st = sim.state()
    leader = int(st["leaders"][0])
    assert st["role"][leader] == "leader"
    assert np.isnan(st["slot_x"][leader])
    followers = st["role"] == "follower"
    assert followers.sum() == 5 and np.all(np.isfinite(st["slot_x"][followers]))
    assert set(st["targets"]) >= {"x", "y", "theta"}
    # A snapshot: stepping does not change arrays already taken.
    x = st["x"].copy()
    sim.step()
    assert np.array_equal(st["x"], x)
    assert not np.array_equal(sim.state()["x"], x)


def test_a_robot_driven_from_python_does_what_it_is_told():
    sim = formica.Simulation.paper()
    sim.step(20)
    r = 4
    before = sim.state()
    for _ in range(10):
        sim.set_commands([r], v=0.2, omega=0.0, safety=False)
        sim.step()
    after = sim.state()
    assert after["v"][r] == 0.2 and after["omega"][r] == 0.0
    # Ten steps straight ahead at 0.2 m/s: 0.1 m along its heading.
    th = before["theta"][r]
    assert after["theta"][r] == th
    dx, dy = after["x"][r] - before["x"][r], after["y"][r] - before["y"][r]
    assert dx == pytest.approx(0.1 * math.cos(th), abs=1e-12)
    assert dy == pytest.approx(0.1 * math.sin(th), abs=1e-12)
    # The others went on under their controllers.
    sim.step()
    assert sim.state()["v"][r] != 0.2


def ram(safety):
    """Robot 1 driven at full speed at robot 0 for 6 s."""
    sim = formica.Simulation.paper()
    closest = math.inf
    radius = sim.world()["robot_radius"]
    for _ in range(120):
        st = sim.state()
        heading = math.atan2(st["y"][0] - st["y"][1], st["x"][0] - st["x"][1])
        turn = math.remainder(heading - st["theta"][1], 2 * math.pi)
        sim.set_commands(1, v=1.0, omega=4.0 * turn, safety=safety)
        sim.step()
        st = sim.state()
        closest = min(closest, math.hypot(st["x"][0] - st["x"][1], st["y"][0] - st["y"][1]))
    return closest - 2 * radius, sim.summary()


def test_the_safety_layer_still_applies_unless_turned_off():
    gap, summary = ram(True)
    assert gap >= 0.0 and summary["collisions"] == 0
    gap, summary = ram(False)
    assert gap < 0.0 and summary["collisions"] > 0


def test_bad_scenarios_raise_with_the_command_lines_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace("duration", "duraton", 1))
    with pytest.raises(formica.ScenarioError) as e:
        formica.Simulation.from_file(bad)
    p = cli("validate", str(bad), check=False)
    assert p.returncode == 2
    assert str(e.value) in p.stderr
    assert "did you mean `duration`?" in str(e.value)
    with pytest.raises(formica.ScenarioError, match="cannot read"):
        formica.run(tmp_path / "missing.toml")
    with pytest.raises(formica.ScenarioError, match=r"squads\[0\]\.robots"):
        d = tomllib.loads(PAPER.read_text())
        d["squads"][0]["robots"] = 0
        formica.run(d)
    with pytest.raises(formica.ScenarioError, match="None"):
        formica.Simulation.from_dict({"seed": None})
    with pytest.raises(formica.ScenarioError):
        formica.Simulation.from_toml("seed = = 1")
    assert issubclass(formica.ScenarioError, ValueError)


def test_bad_commands_raise_and_change_nothing():
    sim = formica.Simulation.from_file(ROOT / "scenarios" / "lost-follower.toml")
    with pytest.raises(formica.CommandError, match="no such robot"):
        sim.set_commands([0, 99], [0.1, 0.1], [0.0, 0.0])
    with pytest.raises(formica.CommandError, match="finite"):
        sim.set_commands([0], math.nan, 0.0)
    with pytest.raises(formica.CommandError, match="one entry per robot"):
        sim._sim.set_commands([0, 1], [0.1], [0.0])
    with pytest.raises(ValueError):
        sim.set_commands([0, 1], [0.1, 0.2, 0.3], 0.0)
    # Nothing was set by the refused calls: the run is the untouched one.
    untouched = formica.Simulation.from_file(ROOT / "scenarios" / "lost-follower.toml")
    sim.step(5)
    untouched.step(5)
    assert np.array_equal(sim.state()["x"], untouched.state()["x"])
    while sim.time < 9.0:  # robot 3 stops at t = 8 s
        sim.step()
    assert sim.state()["role"][3] == "lost"
    with pytest.raises(formica.CommandError, match="lost"):
        sim.set_commands(3, 0.1, 0.0)


def test_recording_can_be_thinned_or_turned_off():
    every5 = formica.run(PAPER, record_every=5)
    full = formica.run(PAPER)
    steps = full.summary["steps"]
    assert len(every5.trace["t"]) == 6 * (len(range(0, steps, 5)) + 1)
    assert same(every5.trace["x"][:6], full.trace["x"][:6])
    off = formica.Simulation.from_file(PAPER, record_every=0).run()
    assert off.trace == {} and off.summary["caught"]


def test_pandas_is_an_optional_convenience():
    r = formica.run(PAPER, record_every=50)
    try:
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="pip install pandas"):
            r.to_pandas()
    else:
        df = r.to_pandas()
        assert list(df.columns) == list(r.trace) and len(df) == len(r.trace["t"])


def test_the_example_script_runs_and_plots(tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", FORMICA_EXAMPLE_OUT=str(tmp_path))
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "paper.py")],
        capture_output=True, text=True, env=env, cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr
    assert "caught" in p.stdout
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        assert "matplotlib is not installed" in p.stdout
    else:
        assert (tmp_path / "paper.png").stat().st_size > 10_000


def elf_sections(data):
    """The section names of a 64-bit little-endian ELF file."""
    import struct
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum, shstrndx = struct.unpack_from("<HHH", data, 0x3A)
    def header(k):
        name, _type, _flags, _addr, offset, size = struct.unpack_from("<IIQQQQ", data, shoff + k * shentsize)
        return name, offset, size
    _, stroff, strsize = header(shstrndx)
    names = data[stroff:stroff + strsize]
    return [names[n:names.index(b"\0", n)].decode() for n, _, _ in map(header, range(shnum))]


def test_the_installed_extension_is_stripped_of_debug_info():
    # pyproject's [tool.maturin] strip: the release profile's line tables
    # (kept for profiling the command line) stay out of the wheel.
    so = Path(formica._formica.__file__)
    data = so.read_bytes()
    if not data.startswith(b"\x7fELF\x02\x01"):
        pytest.skip("not a 64-bit little-endian ELF extension")
    sections = elf_sections(data)
    assert ".text" in sections, sections
    assert not [s for s in sections if s.startswith(".debug")], (so, sections)
