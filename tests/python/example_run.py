"""Runs one of examples/ as a user runs it: the script by path, from
another folder (`tmp_path`), with the formica binary (FORMICA_BIN or
target/release/formica) and `--out` under that folder."""
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FORMICA_BIN", str(ROOT / "target" / "release" / "formica"))


def run_example(script, tmp_path, *args):
    return subprocess.run(
        [sys.executable, str(ROOT / script), "--formica", str(Path(BIN).resolve()), "--out", str(tmp_path / "runs"), *args],
        capture_output=True, text=True, cwd=tmp_path,
    )
