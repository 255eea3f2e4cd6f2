"""Load what the report needs from a station log: records, truth and provenance.

Why separate from the report: the report is a pure function of two vehicle lists; the log
file is where user-input errors happen (no such file, no records, no truth, a truncated file),
so they are raised here, each as a one-line :class:`~protocols.errors.UserInputError`.

Every message is checked against its typed model (:class:`~protocols.payloads.records.VehicleRecord`,
:class:`~protocols.payloads.records.TruthVehicle`) first.  One that fails (not an object, a
missing field, a NaN or an infinity) is *rejected*: counted per reason and reported in the
report's ``source``, never silently dropped or half-used.
"""
from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from metrology.vehicles import Vehicle, from_message
from protocols.errors import PayloadError, UserInputError
from protocols.mcaplog.reader import ReadReport, iter_json_messages, read_metadata
from protocols.payloads.records import parse_record, parse_truth, rejection_reason

RECORDS_TOPIC = "/wim/vehicles"
TRUTH_TOPIC = "/wim/truth/vehicles"
PRESELECTION_TOPIC = "/wim/preselection"


@dataclass
class LoadedLog:
    """Vehicles from a log plus how the read went."""

    path: str
    records: list[Vehicle]
    truth: list[Vehicle]
    read: ReadReport
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    unusable_records: int = 0
    unusable_truth: int = 0
    rejected_records: dict[str, int] = field(default_factory=dict)   # reason -> count
    rejected_truth: dict[str, int] = field(default_factory=dict)
    preselection: dict[str, bool] = field(default_factory=dict)      # vehicle_id -> send (station.preselection)

    def rejections(self) -> dict[str, dict[str, object]]:
        """For the report: how many messages of each topic were rejected, and why."""
        return {topic: {"count": sum(by.values()), "by_reason": dict(sorted(by.items()))}
                for topic, by in ((RECORDS_TOPIC, self.rejected_records), (TRUTH_TOPIC, self.rejected_truth))}


def load_log(path: str | os.PathLike[str], need_truth: bool = True) -> LoadedLog:
    """Records and truth vehicles of an MCAP log (truncated files are read up to the cut).

    Raises :class:`UserInputError` when the log holds no vehicle records, or (``need_truth``)
    no truth vehicles.
    """
    p = os.fspath(path)
    rep = ReadReport(p)
    records: list[Vehicle] = []
    truth: list[Vehicle] = []
    bad: dict[bool, Counter[str]] = {False: Counter(), True: Counter()}
    decisions: dict[str, bool] = {}
    for topic, _, msg in iter_json_messages(p, (RECORDS_TOPIC, TRUTH_TOPIC, PRESELECTION_TOPIC), report=rep):
        if topic == PRESELECTION_TOPIC:
            if isinstance(msg, dict) and isinstance(msg.get("vehicle_id"), str) and isinstance(msg.get("send"), bool):
                decisions[msg["vehicle_id"]] = msg["send"]
            continue
        is_truth = topic == TRUTH_TOPIC
        try:
            (parse_truth if is_truth else parse_record)(msg)
        except PayloadError as exc:
            bad[is_truth][rejection_reason(exc)] += 1
            continue
        v = from_message(msg, truth=is_truth)
        if v is None:            # cannot happen after validation; counted all the same
            bad[is_truth]["no lane or time"] += 1
        elif is_truth:
            truth.append(v)
        else:
            records.append(v)
    cut = f" (file truncated: {rep.detail})" if rep.truncated else ""
    if not records:
        raise UserInputError(f"{p}: no vehicle records on {RECORDS_TOPIC}{cut}")
    if need_truth and not truth:
        raise UserInputError(f"{p}: no ground truth on {TRUTH_TOPIC}{cut}; "
                             f"pass --truth FILE.csv")
    try:
        metadata = read_metadata(p)
    except UserInputError:
        metadata = {}
    return LoadedLog(p, records, truth, rep, metadata, sum(bad[False].values()), sum(bad[True].values()),
                     dict(bad[False]), dict(bad[True]), decisions)


def vehicle_documents(path: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The record and truth documents of a log as logged (those that pass their models; a
    failing one is counted by :func:`load_log`, not used here), or of a saved ``.json`` run
    (``{"records": [...], "truth": [...]}``): for the sections that need fields the
    :class:`Vehicle` does not carry (per-sensor readings and truth, averaged loads)."""
    import json
    if path.endswith(".json"):
        with open(path) as fh:
            doc = json.load(fh)
        return list(doc["records"]), list(doc["truth"])
    records: list[dict[str, Any]] = []
    truth: list[dict[str, Any]] = []
    for topic, _, msg in iter_json_messages(path, (RECORDS_TOPIC, TRUTH_TOPIC)):
        is_truth = topic == TRUTH_TOPIC
        try:
            (parse_truth if is_truth else parse_record)(msg)
        except PayloadError:
            continue
        (truth if is_truth else records).append(msg)
    return records, truth
