"""Replay: run the station again on the samples a log recorded, through the same pipeline.

The site configuration comes from the log itself (metadata ``site_config``), the samples from
``/wim/samples/...`` in file order, the end of stream from ``/wim/control``, all through
the one driver (:mod:`station.driver`) the live station uses.  A log whose writer
never finished is read as far as it goes.  ``check`` compares the replayed records with the
recorded ones field by field (exact equality: the station is deterministic).
"""
from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from protocols.clock_sync import STREAM as SYNC_STREAM
from protocols.errors import PayloadError, UserInputError
from protocols.mcaplog import sync_log, topics
from protocols.mcaplog.reader import ReadReport, iter_log_messages, read_metadata
from protocols.payloads.events import BlockEvent, ControlEvent, Event, JsonEvent
from protocols.payloads.records import dumps, rejection_reason, validate_record
from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import LoadedSite, site_from_json, site_from_text
from station.calibration.model import calibration_from_text
from station.calibration.runtime import StationCalibration
from station.classify.limits import limits_from_text
from station.classify.scheme import scheme_from_text
from station.driver import StationDriver
from station.outputs import CollectSink, NullSink, OutputSink
from station.pipeline import Output, Station
from station.recorder import CONTROL_TOPIC


@dataclass
class ReplayResult:
    records: list[dict[str, Any]] = field(default_factory=list)
    recorded: list[dict[str, Any]] = field(default_factory=list)
    diagnostics: dict[str, Any] = field(default_factory=dict)
    blocks: int = 0
    site_time_s: float = 0.0
    bad_blocks: int = 0
    sync_reports: int = 0         # recorded clock-sync reports fed back (/wim/sync)
    bad_sync: int = 0             # ... and /wim/sync messages that are not reports this log wrote
    control_rejected: int = 0     # recorded control notices the driver refused
    bad_records: int = 0          # recorded /wim/vehicles messages that are not records
    bad_record_reasons: dict[str, int] = field(default_factory=dict)   # ... counted per reason
    report: ReadReport | None = None
    site: LoadedSite | None = None
    decisions: dict[str, dict[str, Any]] = field(default_factory=dict)           # replayed pre-selection
    recorded_decisions: dict[str, dict[str, Any]] = field(default_factory=dict)  # ... as logged
    #: the log ends where its writer died (truncated, or finished by ``wim recover``): what the
    #: live station emitted after the cut is not in it, so only the first records are compared
    cut_short: bool = False
    after_cut: int = 0            # replayed records beyond the recorded ones of a cut-short log

    def differences(self) -> list[str]:
        """Human-readable differences between replayed and recorded records (empty: equal).

        A cut-short log holds the first records the live station emitted, in emission order;
        the replay emits the same ones first (the station is deterministic) and then those the
        cut took away, which are counted in ``after_cut``, not compared."""
        key = lambda r: (r["lane"], r["time"])  # noqa: E731
        replayed = self.records
        if self.cut_short and len(replayed) >= len(self.recorded):
            self.after_cut = len(replayed) - len(self.recorded)
            replayed = replayed[:len(self.recorded)]
        a = sorted(replayed, key=key)
        b = sorted(self.recorded, key=key)
        out: list[str] = []
        if len(a) != len(b):
            out.append(f"{len(a)} replayed records vs {len(b)} recorded")
        for ra, rb in zip(a, b):
            if dumps(ra) != dumps(rb):
                fields = sorted(k for k in set(ra) | set(rb) if ra.get(k) != rb.get(k))
                out.append(f"{rb.get('vehicle_id')}: differs in {', '.join(fields)}")
                if len(out) > 20:
                    break
        if self.recorded_decisions:      # logs from before /wim/preselection have none
            for vid, doc in self.recorded_decisions.items():
                if self.decisions.get(vid) != doc:
                    out.append(f"{vid}: pre-selection decision differs")
                    if len(out) > 20:
                        break
        return out


def site_of_log(path: str | Path) -> tuple[LoadedSite, dict[str, Any]]:
    """The effective site configuration a log was recorded with, and the station tables
    (classification scheme, legal limits) embedded beside it."""
    md = read_metadata(path)
    sc = md.get("site_config", {})
    if "effective_json" in sc:
        site = site_from_json(sc["effective_json"], f"{path} [site_config]", sc.get("toml", ""))
    elif "toml" in sc:
        site = site_from_text(sc["toml"], f"{path} [site_config]")
    else:
        raise UserInputError(f"{path}: no site configuration in the log (metadata 'site_config' missing)")
    tables: dict[str, Any] = {}
    t = md.get("station_tables", {})
    if "classification_toml" in t:
        tables["scheme"] = scheme_from_text(t["classification_toml"], f"{path} [classification]")
    if "limits_toml" in t:
        tables["limits"] = limits_from_text(t["limits_toml"], f"{path} [limits]")
    if "toml" in md.get("calibration_set", {}):
        tables["calibration"] = StationCalibration(
            calibration_from_text(md["calibration_set"]["toml"], f"{path} [calibration_set]"), site.config)
    return site, tables


def log_events(path: Path, res: ReplayResult, rep: ReadReport,
               on_progress: Callable[[float], None] | None, station: Station) -> Iterator[Event]:
    """The station's input as the log recorded it: sample blocks in file order and the end of
    stream where the station acted on it; the recorded records are kept for ``check``."""
    for topic, _log_time, msg in iter_log_messages(path, None, report=rep):
        if topic.startswith(topics.SAMPLES_PREFIX):
            try:
                lane, _ = topics.parse_samples_topic(topic)
            except ValueError:
                res.bad_blocks += 1
                continue
            if not isinstance(msg, SampleBlock):      # a PayloadError: refused by its decoder
                res.bad_blocks += 1
                continue
            block = msg
            res.blocks += 1
            yield BlockEvent(lane, block, "replay")
            if on_progress and res.blocks % 500 == 0:
                on_progress(station._latest_s)
        elif topic == topics.SYNC:
            report = sync_log.decode_report(msg)
            if report is None:
                res.bad_sync += 1
            else:
                res.sync_reports += 1
                yield JsonEvent(SYNC_STREAM, report)
        elif topic == topics.TRUTH:
            yield JsonEvent("truth", json.dumps(msg, separators=(",", ":")).encode())
        elif topic == topics.VEHICLES:
            try:
                res.recorded.append(validate_record(msg))   # typed VehicleRecord: NaN/inf refused too
            except PayloadError as exc:        # counted per reason, reported, never compared
                res.bad_records += 1
                why = rejection_reason(exc)
                res.bad_record_reasons[why] = res.bad_record_reasons.get(why, 0) + 1
        elif topic == topics.PRESELECTION and isinstance(msg, dict) and isinstance(msg.get("vehicle_id"), str):
            res.recorded_decisions[msg["vehicle_id"]] = msg
        elif topic == CONTROL_TOPIC and isinstance(msg, dict) and msg.get("kind") == "eos":
            yield ControlEvent("eos", {k: v for k, v in msg.items() if k != "kind"})


def replay(path: str | Path, *, site: LoadedSite | None = None,
           on_record: Callable[[dict[str, Any]], None] | None = None,
           on_progress: Callable[[float], None] | None = None,
           sinks: Sequence[OutputSink] = (),
           sinks_for: Callable[[LoadedSite], Sequence[OutputSink]] | None = None) -> ReplayResult:
    """Run the station on the samples of the log at ``path`` (through the one driver);
    ``sinks`` get what a live station's sinks would, and so do those ``sinks_for(site)``
    makes once the log's site is known (a new log of the replayed run)."""
    p = Path(path)
    if not p.exists():
        raise UserInputError(f"{p}: no such file")
    if site is None:
        site, tables = site_of_log(p)
    else:
        tables = {}
    station = Station(site, **tables)
    res = ReplayResult(site=site)
    rep = ReadReport(str(p))
    res.report = rep
    collect = CollectSink()
    hooks: list[OutputSink] = [_RecordHook(on_record)] if on_record else []
    hooks.append(_DecisionSink(res.decisions))
    extra = list(sinks_for(site)) if sinks_for is not None else []
    driver = StationDriver(station, [*sinks, *extra, collect, *hooks])
    try:
        driver.run(log_events(p, res, rep, on_progress, station), consume_all=True)
    finally:
        driver.close()
    res.records = collect.records
    res.diagnostics = collect.diagnostics
    res.control_rejected = driver.counts.controls_rejected
    res.site_time_s = max(station._latest_s - site.config.start_ns * 1e-9, 0.0)
    res.cut_short = rep.truncated or "recovered" in read_metadata(p)
    return res


class _DecisionSink(NullSink):
    """Keeps the replayed pre-selection decisions by vehicle id (compared in ``differences``)."""

    def __init__(self, into: dict[str, dict[str, Any]]) -> None:
        self.into = into

    def on_output(self, out: Output) -> None:
        for d in out.preselection:
            self.into[d["vehicle_id"]] = d


class _RecordHook(NullSink):
    """Calls ``on_record`` with each record as it is produced (a line per vehicle)."""

    def __init__(self, on_record: Callable[[dict[str, Any]], None]) -> None:
        self.on_record = on_record

    def on_output(self, out: Output) -> None:
        for r in out.records:
            self.on_record(r)
