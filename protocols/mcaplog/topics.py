"""MCAP topic names and their schemas (contract.md)."""
from __future__ import annotations

from typing import Any

from protocols.payloads.records import TRUTH_VEHICLE_SCHEMA, VEHICLE_RECORD_SCHEMA
from protocols.payloads.sample_block import JSON_SCHEMA as SAMPLE_BLOCK_SCHEMA

VEHICLES = "/wim/vehicles"
TRUTH = "/wim/truth/vehicles"
DIAGNOSTICS = "/wim/diagnostics"
LOG = "/wim/log"
SAMPLES_PREFIX = "/wim/samples/"
CALIBRATION = "/wim/calibration"
CONTROL = "/wim/control"
CAN_PREFIX = "/wim/can/"
PRESELECTION = "/wim/preselection"
#: the boards' clock-sync reports the station consumed, in the order it consumed them
SYNC = "/wim/sync"


def samples_topic(lane: int, channel: str) -> str:
    """The topic of one sample channel."""
    return f"{SAMPLES_PREFIX}{lane}/{channel}"


def parse_samples_topic(topic: str) -> tuple[int, str]:
    """(lane, channel) of a samples topic; ValueError when the lane is not an integer."""
    lane, _, channel = topic[len(SAMPLES_PREFIX):].partition("/")
    return int(lane), channel


DIAGNOSTICS_SCHEMA: dict[str, Any] = {
    "title": "wim.Diagnostics",
    "description": "Station health: per-channel transport statistics, sensor faults, queue state",
    "type": "object",
    "properties": {
        "time": {"type": "number"},
        "final": {"type": "boolean"},
        "channels": {"type": "object"},
        "lanes": {"type": "object"},
        "ingest": {"type": "object"},
        "faults": {"type": "array"},
    },
}

def _level(title: str, value: int) -> dict[str, Any]:
    return {"title": title, "const": value, "description": f"{title.capitalize()} log level"}


# foxglove.Log as Foxglove publishes it (foxglove-sdk schemas/jsonschema/Log.json): the level
# enum 0-5 and the six required fields; Foxglove's Log panel relies on both.
FOXGLOVE_LOG_SCHEMA: dict[str, Any] = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {"type": "object", "title": "time",
                      "properties": {"sec": {"type": "integer", "minimum": 0},
                                     "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
                      "description": "Timestamp of log message"},
        "level": {"title": "foxglove.LogLevel", "description": "Log level",
                  "oneOf": [_level(t, i) for i, t in
                            enumerate(("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"))]},
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}

#: foxglove.LogLevel values by the names the station uses
LOG_LEVELS: dict[str, int] = {"unknown": 0, "debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}

CONTROL_SCHEMA: dict[str, Any] = {
    "title": "wim.Control",
    "description": "Run control notices the station acted on (end of stream, link down)",
    "type": "object",
    "properties": {"kind": {"type": "string"}, "last_seq": {"type": "object"},
                   "end_ns": {"type": "integer"}, "sources": {"type": "array"}},
    "required": ["kind"],
}

#: the ``trail`` object a logged record or calibration event carries (station/trail): its
#: place in the log's hash chain
TRAIL_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": "Tamper-evident trail: sequence number in the chain, the previous entry's hash and "
                   "this entry's SHA-256 over the canonical JSON of the message without 'trail'",
    "properties": {"seq": {"type": "integer", "minimum": 0},
                   "prev": {"type": "string", "pattern": "^[0-9a-f]{64}$"},
                   "hash": {"type": "string", "pattern": "^[0-9a-f]{64}$"}},
    "required": ["seq", "prev", "hash"],
    "additionalProperties": False,
}


def with_trail(schema: dict[str, Any]) -> dict[str, Any]:
    """``schema`` of a message that is logged with a ``trail`` object beside its own fields."""
    out = dict(schema)
    out["properties"] = {**schema.get("properties", {}), "trail": TRAIL_SCHEMA}
    return out


CALIBRATION_SCHEMA: dict[str, Any] = {
    "title": "wim.CalibrationChange",
    "description": "A calibration event (station/calibration, docs/calibration.md): kind 'set' (the "
                   "set in force: version, sha256, factors per sensor, speed and temperature tables), "
                   "'reference' (auto-calibration learned a sensor's reference load), 'factor' (an "
                   "auto-calibration multiplier change of one sensor), 'calibrate' (wim calibrate wrote a "
                   "new set)",
    "type": "object",
    "properties": {"time": {"type": "number"}, "sensor": {"type": "string"},
                   "factor": {"type": "number"}, "source": {"type": "string"},
                   "kind": {"type": "string", "enum": ["set", "reference", "factor", "calibrate"]},
                   "version": {"type": "integer"}, "sha256": {"type": "string"},
                   "lane": {"type": "integer"}, "previous": {"type": "number"},
                   "target": {"type": "number"}, "u_factor": {"type": ["number", "null"]},
                   "reference_kg": {"type": "number"}, "window_mean_kg": {"type": "number"},
                   "window_n": {"type": "integer"}, "limited": {"type": "boolean"},
                   "factors": {"type": "object", "additionalProperties": {"type": "number"}},
                   "speed": {"type": "array"}, "temperature": {"type": "array"}},
    "required": ["time", "kind", "source"],
}

PRESELECTION_SCHEMA: dict[str, Any] = {
    "title": "wim.Preselection",
    "description": "The station's decision per vehicle to send it to a static check (station/preselection.py, "
                   "docs/operations.md): the probability that a load is over its legal limit given the "
                   "measurement tolerance, and the loads that reach the send threshold",
    "type": "object",
    "properties": {"vehicle_id": {"type": "string"}, "lane": {"type": "integer"}, "time": {"type": "number"},
                   "send": {"type": "boolean"}, "probability": {"type": "number"},
                   "criterion": {"type": ["string", "null"]}, "ratio": {"type": ["number", "null"]},
                   "reasons": {"type": "array"}, "confidence": {"type": "string", "enum": ["normal", "low"]},
                   "class": {"type": ["integer", "null"]}, "gvw_kg": {"type": "number"},
                   "limits": {"type": "string"}},
    "required": ["vehicle_id", "lane", "time", "send", "probability"],
}

SYNC_SCHEMA: dict[str, Any] = {
    "title": "wim.SyncReport",
    "description": "A board's clock-sync report as the station received it (protocols/clock_sync.py, "
                   "docs/clocks.md), logged where the station consumed it among the sample blocks so a "
                   "replay feeds it back in the same order: kind 'ptp' (t1..t4) or 'sync' (master_ns, "
                   "board_ns); a payload that was not JSON is kept as base64 in 'invalid_payload'",
    "type": "object",
    "properties": {"board": {"type": "string"}, "kind": {"type": "string"}, "seq": {"type": "integer"},
                   "t1": {"type": "integer"}, "t2": {"type": "integer"}, "t3": {"type": "integer"},
                   "t4": {"type": "integer"}, "master_ns": {"type": "integer"}, "board_ns": {"type": "integer"},
                   "invalid_payload": {"type": "string", "contentEncoding": "base64"}},
}

#: the schema of every fixed topic; read-only by convention: a log that carries another topic
#: (the CAN frames of ``protocols.can.mcap_frames``) declares it on its own writer
#: (:meth:`protocols.mcaplog.writer.McapLog.declare_topic`) instead of patching this table.
SCHEMAS: dict[str, dict[str, Any]] = {
    VEHICLES: with_trail(VEHICLE_RECORD_SCHEMA),
    TRUTH: TRUTH_VEHICLE_SCHEMA,
    DIAGNOSTICS: DIAGNOSTICS_SCHEMA,
    LOG: FOXGLOVE_LOG_SCHEMA,
    CALIBRATION: with_trail(CALIBRATION_SCHEMA),
    CONTROL: CONTROL_SCHEMA,
    PRESELECTION: PRESELECTION_SCHEMA,
    SYNC: SYNC_SCHEMA,
}

#: topics whose messages are entries of the tamper-evident trail, in one chain
TRAIL_TOPICS = (VEHICLES, CALIBRATION)


def schema_for(topic: str) -> dict[str, Any]:
    """The schema of ``topic``; KeyError for a topic this table does not know."""
    if topic.startswith(SAMPLES_PREFIX):
        return SAMPLE_BLOCK_SCHEMA
    return SCHEMAS[topic]
