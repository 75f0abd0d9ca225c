"""examples/traffic/crossings.py (issue #16's squads-crossing families),
run as a user runs it, from another folder: it generates the worlds, runs
each together and each squad alone, and reports the slowest squad's
ratio; bad arguments end with a message, not a traceback.
"""
from pathlib import Path

from example_run import run_example


def crossings(tmp_path, *args):
    return run_example(Path("examples/traffic/crossings.py"), tmp_path, *args)


def test_one_world_at_right_angles_is_judged_against_each_squad_alone(tmp_path):
    r = crossings(tmp_path, "--worlds", "1", "--families", "right", "--robots", "filter")
    assert r.returncode == 0, r.stderr
    line = r.stdout.splitlines()[0]
    assert "filter" in line and "right" in line and "1 caught" in line and "0 with contact" in line, line
    # The world and each squad alone were written and run.
    runs = sorted(p.name for p in (tmp_path / "runs" / "filter").iterdir() if p.is_dir())
    assert len(runs) == 3 and any(n.endswith(".all") for n in runs), runs
    for n in runs:
        assert (tmp_path / "runs" / "filter" / n / "summary.json").exists()


def test_bad_arguments_end_with_a_message(tmp_path):
    r = crossings(tmp_path, "--families", "headon,x")
    assert r.returncode != 0 and "expected some of headon, right, many, gap, narrow" in r.stderr and "(not x)" in r.stderr
    r = crossings(tmp_path, "--worlds", "1", "--families", "right", "--robots", "nonsense")
    assert r.returncode != 0 and "safety.robots" in r.stderr and "Traceback" not in r.stderr
