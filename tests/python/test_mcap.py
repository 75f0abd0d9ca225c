"""run.mcap read back with the `mcap` Python package (FORMICA_RUN: a run
folder written with `formica run --mcap`)."""
import json
import os
from collections import Counter

from mcap.reader import make_reader

RUN = os.environ.get("FORMICA_RUN", "runs/browser-test")


def test_topics_schemas_and_counts():
    with open(os.path.join(RUN, "run.mcap"), "rb") as f:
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
    with open(os.path.join(RUN, "trace.csv")) as f:
        frames = len({line.split(",")[0] for line in list(f)[1:]})
    assert counts["/metrics"] == frames
    assert schemas["/scene"] == "foxglove.SceneUpdate"
    assert schemas["/robots/0/pose"] == "foxglove.PoseInFrame"
    assert counts["/robots/0/pose"] == frames
    assert counts["/scene"] > 10
