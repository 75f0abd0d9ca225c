"""examples/worlds/fresh.py (issue #15's worlds drawn fresh from the
schema), run as a user runs it, from another folder: every world it draws
is a valid scenario, each is run with its claims checked, and the rate is
reported per family; bad arguments end with a message, not a traceback.
"""
import re
import subprocess
from pathlib import Path

from example_run import BIN, run_example


def fresh(tmp_path, *args):
    return run_example(Path("examples/worlds/fresh.py"), tmp_path, *args)


FAMILIES = ["rooms", "clutter", "stars", "multi", "params", "corridors", "funnels"]


def test_every_family_draws_valid_worlds_that_are_run_and_judged(tmp_path):
    r = fresh(tmp_path, "--worlds", "1", "--seed", "3", "--keep-all")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    for fam in FAMILIES:
        assert any(re.fullmatch(rf"{fam}\s+[01]/1", l) for l in lines), r.stdout
    assert re.search(rf"^all\s+\d/{len(FAMILIES)}$", r.stdout, re.M), r.stdout
    worlds = sorted((tmp_path / "runs" / "worlds").glob("*.toml"))
    assert len(worlds) == len(FAMILIES)
    for w in worlds:
        v = subprocess.run([BIN, "validate", str(w)], capture_output=True, text=True)
        assert v.returncode == 0, (w.name, v.stderr)
        assert (tmp_path / "runs" / "runs" / w.stem / "summary.json").exists(), w.stem


def test_only_the_failed_runs_are_kept_by_default(tmp_path):
    r = fresh(tmp_path, "--worlds", "1", "--seed", "3", "--families", "corridors,funnels")
    assert r.returncode == 0, r.stderr
    failed = set(re.findall(r"^  ([a-z]+-\d+):", r.stdout, re.M))
    kept = {p.name for p in (tmp_path / "runs" / "runs").glob("*")}
    assert kept == failed, (kept, r.stdout)
    assert len(list((tmp_path / "runs" / "worlds").glob("*.toml"))) == 2


def test_bad_arguments_end_with_a_message(tmp_path):
    r = fresh(tmp_path, "--families", "rooms,x")
    assert r.returncode != 0 and "expected some of " + ",".join(FAMILIES) in r.stderr
    assert "Traceback" not in r.stderr
