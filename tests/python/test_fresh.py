"""examples/worlds/fresh.py (issue #15's worlds drawn fresh from the
schema), run as a user runs it, from another folder: every world it draws
is a valid scenario, each is run with its claims checked, and the rate is
reported per family; bad arguments end with a message, not a traceback.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "examples" / "worlds" / "fresh.py"
BIN = os.environ.get("FORMICA_BIN", str(ROOT / "target" / "release" / "formica"))


def fresh(tmp_path, *args):
    return subprocess.run(
        [sys.executable, str(SCRIPT), "--formica", str(Path(BIN).resolve()), "--out", str(tmp_path / "runs"), *args],
        capture_output=True, text=True, cwd=tmp_path,
    )


def test_every_family_draws_valid_worlds_that_are_run_and_judged(tmp_path):
    r = fresh(tmp_path, "--worlds", "1", "--seed", "3")
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    for fam in ["rooms", "clutter", "stars", "multi", "params"]:
        assert any(re.fullmatch(rf"{fam}\s+[01]/1", l) for l in lines), r.stdout
    assert re.search(r"^all\s+\d/5$", r.stdout, re.M), r.stdout
    worlds = sorted((tmp_path / "runs" / "worlds").glob("*.toml"))
    assert len(worlds) == 5
    for w in worlds:
        v = subprocess.run([BIN, "validate", str(w)], capture_output=True, text=True)
        assert v.returncode == 0, (w.name, v.stderr)
        assert (tmp_path / "runs" / "runs" / w.stem / "summary.json").exists(), w.stem


def test_bad_arguments_end_with_a_message(tmp_path):
    r = fresh(tmp_path, "--families", "rooms,x")
    assert r.returncode != 0 and "expected some of rooms,clutter,stars,multi,params" in r.stderr
    assert "Traceback" not in r.stderr
