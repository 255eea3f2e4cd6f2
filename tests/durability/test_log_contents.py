"""What a real station writes: log times, chunk time ranges, schemas (issue 9).

One fixed-seed `wim site run --fast` (emulator and station as separate processes); the log is
read with the stock ``mcap`` reader and every message checked against its own embedded schema.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

from protocols.mcaplog import topics

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def site_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("contents")
    keys = d / "keys"
    keys.mkdir(mode=0o700)
    out = d / "run.mcap"
    env = {**os.environ, "WIM_KEY_DIR": str(keys)}
    p = subprocess.run([sys.executable, "-m", "wim", "site", "run", "--fast", "--duration", "15", "--seed", "3",
                        "--out", str(out), "--json"], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    return out


def test_chunk_time_ranges_do_not_overlap_and_log_times_are_monotone(site_log):
    with open(site_log, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        assert len(chunks) >= 10
        overlaps = [(a.message_end_time, b.message_start_time) for a, b in zip(chunks, chunks[1:])
                    if b.message_start_time < a.message_end_time]
        assert overlaps == []
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert len(times) == summary.statistics.message_count
    assert all(b >= a for a, b in zip(times, times[1:]))


def test_a_record_is_logged_when_written_with_the_vehicle_time_inside(site_log):
    """Log time is the station's clock when the record was made (after the vehicle left the
    sensors), never the vehicle's time; the vehicle's time is in the message and publish_time."""
    with open(site_log, "rb") as f:
        recs = [(m.log_time, m.publish_time, json.loads(m.data)) for _, _, m in
                make_reader(f).iter_messages(topics=[topics.VEHICLES], log_time_order=False)]
    assert recs
    for log_time, publish_time, rec in recs:
        assert publish_time == int(rec["time"] * 1e9)
        assert log_time > publish_time


def test_chunks_are_closed_every_flush_period_of_site_time(site_log):
    """[log] flush_period_s = 1 (default): no chunk spans more than 1 s of log time plus one block."""
    with open(site_log, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    spans = [c.message_end_time - c.message_start_time for c in chunks]
    assert max(spans) <= 1.0e9 + 0.1e9


def _proto_class(schema, _cache={}):  # noqa: B006 - one message class per schema id
    """The message class a generic reader (Foxglove) builds from the log's FileDescriptorSet."""
    if schema.id not in _cache:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
        pool = descriptor_pool.DescriptorPool()
        for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
            pool.Add(fd)
        _cache[schema.id] = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return _cache[schema.id]


def test_every_message_validates_against_its_own_embedded_schema(site_log):
    validators: dict[int, jsonschema.Draft202012Validator] = {}
    seen: dict[str, int] = {}
    with open(site_log, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            assert schema is not None
            if schema.encoding == "protobuf":     # sample blocks (issue 12): decoded by their own schema
                assert channel.topic.startswith(topics.SAMPLES_PREFIX) and channel.message_encoding == "protobuf"
                block = _proto_class(schema).FromString(msg.data)
                assert block.channel == channel.topic.rsplit("/", 1)[1] and len(block.counts) > 0
                seen[channel.topic] = seen.get(channel.topic, 0) + 1
                continue
            assert schema.encoding == "jsonschema"
            v = validators.get(channel.id)
            if v is None:
                doc = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(doc)
                v = validators[channel.id] = jsonschema.Draft202012Validator(doc)
            errors = [e.message for e in v.iter_errors(json.loads(msg.data))]
            assert errors == [], f"{channel.topic}: {errors[:3]}"
            seen[channel.topic] = seen.get(channel.topic, 0) + 1
    for t in (topics.VEHICLES, topics.TRUTH, topics.DIAGNOSTICS, topics.LOG, topics.CONTROL):
        assert seen.get(t, 0) > 0, t


def test_the_log_schema_is_foxglove_s_own(site_log):
    with open(site_log, "rb") as f:
        summary = make_reader(f).get_summary()
    schema = next(s for s in summary.schemas.values() if s.name == "foxglove.Log")
    doc = json.loads(schema.data)
    assert doc["required"] == ["timestamp", "level", "message", "name", "file", "line"]
    assert [(o["title"], o["const"]) for o in doc["properties"]["level"]["oneOf"]] == [
        ("UNKNOWN", 0), ("DEBUG", 1), ("INFO", 2), ("WARNING", 3), ("ERROR", 4), ("FATAL", 5)]
    v = jsonschema.Draft202012Validator(doc)
    assert not v.is_valid({"timestamp": {"sec": 1, "nsec": 0}, "level": 6, "message": "x", "name": "n",
                           "file": "", "line": 0})
    assert not v.is_valid({"timestamp": {"sec": 1, "nsec": 0}, "level": 2, "message": "x"})


def test_the_shared_topic_table_is_not_patched_by_importing_or_logging(tmp_path):
    """Importing the recorder and the CAN frame recorder, and logging CAN frames, leaves the
    shared table as :mod:`protocols.mcaplog.topics` defines it."""
    import can

    before = {k: json.dumps(v, sort_keys=True) for k, v in topics.SCHEMAS.items()}
    import station.recorder  # noqa: F401
    from protocols.can.mcap_frames import FrameRecorder
    from protocols.mcaplog.writer import McapLog

    frames = FrameRecorder(batch=1)
    frames.tap("can0", can.Message(arbitration_id=0x123, data=b"\x01\x02", timestamp=1.0))
    log = McapLog(tmp_path / "frames.mcap")
    assert frames.flush(log, force=True) == 1
    log.close()
    assert {k: json.dumps(v, sort_keys=True) for k, v in topics.SCHEMAS.items()} == before
    with open(tmp_path / "frames.mcap", "rb") as f:
        assert [c.topic for c in make_reader(f).get_summary().channels.values()] == ["/wim/can/can0"]
