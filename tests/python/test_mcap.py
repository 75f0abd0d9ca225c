"""run.mcap read back with the `mcap` Python package (FORMICA_RUN: a run
folder written with `formica run --mcap`; without it, the test writes one
with the command line, FORMICA_BIN or target/release/formica)."""
import json
import os
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("FORMICA_BIN", str(ROOT / "target" / "release" / "formica"))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    given = os.environ.get("FORMICA_RUN")
    if given:
        return given
    out = tmp_path_factory.mktemp("mcap") / "run"
    subprocess.run([BIN, "run", "--out", str(out), "-q", "--no-render", "--mcap"], check=True)
    return str(out)


def test_topics_schemas_and_counts(run_dir):
    run = run_dir
    with open(os.path.join(run, "run.mcap"), "rb") as f:
        reader = make_reader(f)
        counts = Counter()
        schemas = {}
        last = {}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] += 1
            schemas[channel.topic] = schema.name
            assert message.log_time >= last.get(channel.topic, 0)
            last[channel.topic] = message.log_time
            json.loads(message.data)
    with open(os.path.join(run, "trace.csv")) as f:
        frames = len({line.split(",")[0] for line in list(f)[1:]})
    assert counts["/metrics"] == frames
    assert schemas["/scene"] == "foxglove.SceneUpdate"
    assert schemas["/robots/0/pose"] == "foxglove.PoseInFrame"
    assert counts["/robots/0/pose"] == frames
    assert counts["/scene"] > 10


def test_chunks_are_compressed_and_the_leaders_scans_are_there(run_dir):
    with open(os.path.join(run_dir, "run.mcap"), "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        chunks = summary.chunk_indexes
        assert chunks and all(c.compression == "lz4" for c in chunks)
        assert sum(c.compressed_size for c in chunks) * 3 < sum(c.uncompressed_size for c in chunks)
        scans = [
            json.loads(m.data)
            for s, c, m in reader.iter_messages()
            if s.name == "foxglove.LaserScan"
        ]
    world = json.load(open(os.path.join(run_dir, "world.json")))
    assert len(scans) > 100
    assert all(len(s["ranges"]) == world["sensor"]["rays"] for s in scans)
    assert all(0.0 <= r <= world["sensor"]["range"] for s in scans for r in s["ranges"])
