"""What the station writes to its MCAP log: the raw samples it received (enough to replay),
its records and diagnostics, the emulator's truth passed through verbatim, and log lines.

The log's clock is the station's processing clock: the latest sample time delivered so far
(:meth:`Recorder.block` advances it once the block is logged; :meth:`Recorder.advance` lets the
process pass the pipeline's own clock).  Every message is logged at that time, so log times never go back and
a replay of the same samples writes the same log times.  Records and calibration events are
chained into the tamper-evident trail (:mod:`station.trail`); the finished log is sealed with
the site's key.  The file itself is :class:`~protocols.mcaplog.writer.McapLog`: a locked
``.partial`` renamed when finished, chunks written at least every ``[log] flush_period_s``.

For the process that owns a Recorder:

* call :meth:`close` on every way out (normal end, SIGTERM, SIGINT, an I/O error on a link):
  it seals and finishes the log; without it the log stays a ``.partial`` for ``wim recover``;
* a :class:`~protocols.mcaplog.durable.LogWriteError` from any method means the disk failed:
  the log is already finished up to the failure; print ``str(exc)`` (one line), exit non-zero;
* :meth:`check_out` refuses a bad ``--out`` before anything starts (raises UserInputError);
* :meth:`flush` writes what is buffered, e.g. when input pauses.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from protocols.errors import ConfigError
from protocols.mcaplog import sync_log, topics
from protocols.mcaplog.durable import check_out_path
from protocols.mcaplog.provenance import provenance
from protocols.mcaplog.writer import FlushPolicy, McapLog
from protocols.payloads import sample_proto
from protocols.payloads.records import dumps
from protocols.payloads.sample_block import SampleBlock, encode_json
from protocols.site_config import LoadedSite, canonical_json
from station.sampling import VehicleWindowFilter
from station.trail.chain import Chain, Head
from station.trail.keys import site_key
from station.trail.seal import METADATA_NAME, make_seal
from station.trail.software import software_id

CONTROL_TOPIC = topics.CONTROL


def _policy(site: LoadedSite) -> FlushPolicy:
    s = site.config.log
    return FlushPolicy(period_s=s.flush_period_s, fsync=s.fsync, chunk_bytes=s.chunk_bytes,
                       reserve_bytes=s.reserve_bytes)


class Recorder:
    def __init__(self, path: str | Path, site: LoadedSite, role: str = "station",
                 extra: dict[str, str] | None = None, *, key_dir: str | os.PathLike[str] | None = None) -> None:
        self.site = site
        self._key = site_key(site.config.site_id, key_dir)     # a key problem stops us before the file
        self._software = software_id()
        self.chain = Chain()
        self._sealed = Head()
        self.log = McapLog(path, policy=_policy(site), clock_ns=site.config.start_ns,
                           closing_metadata=self._seal, chunk_metadata=self._checkpoint)
        prov = provenance(site, role=role, extra=extra)
        prov["software_sha256"] = self._software["sha256"]
        self.log.metadata("provenance", prov)
        self.log.metadata("site_config", {"toml": site.text, "sha256": site.sha256,
                                          "effective_json": canonical_json(site.config)})
        st = site.config.station
        tables = {}
        for key, rel, name in (("classification_toml", st.classification, "station.classification"),
                               ("limits_toml", st.limits, "station.limits")):
            try:
                tables[key] = site.resolve_file(rel, name).read_text()
            except (OSError, ConfigError):
                pass
        self.log.metadata("station_tables", tables)
        if st.calibration_file:      # the calibration set in force, so a replay uses the same one
            try:
                cal_text = site.resolve(st.calibration_file).read_text()
                self.log.metadata("calibration_set", {"toml": cal_text, "path": st.calibration_file})
            except OSError:
                pass
        self.log.attachment("site.toml", "application/toml", site.text.encode(), site.config.start_ns)
        self.samples = 0
        #: ``[log] samples``: blocks as protobuf (compact; protocols.payloads.sample_proto) or JSON
        self._proto = site.config.log.samples == "protobuf"
        self._sample_topics: set[str] = set()
        lg = site.config.log
        self._window = (VehicleWindowFilter(margin_s=lg.vehicle_margin_s, trickle_period_s=lg.trickle_period_s,
                                            hold_s=lg.sample_hold_s)
                        if lg.samples_around == "vehicles" else None)

    @staticmethod
    def check_out(path: str | Path) -> None:
        """Refuse an output path before anything starts: UserInputError (one line, exit 2) when
        it is unwritable or another writer (or a dead run's unfinished log) holds it."""
        check_out_path(path)

    @property
    def clock_ns(self) -> int:
        """The log clock: the latest sample time delivered so far (site time, ns)."""
        return self.log.clock_ns

    def advance(self, t_ns: int) -> None:
        """Move the log clock forward to ``t_ns`` (the pipeline's latest time); never back."""
        self.log.advance(t_ns)

    def block(self, lane: int, block: SampleBlock) -> None:
        """A received block, logged at the clock before it (the station has not processed it
        yet); then its samples move the clock to the block's end.  With ``[log] samples_around
        = "vehicles"`` the block waits in :class:`~station.sampling.VehicleWindowFilter` and is
        logged later, or counted as skipped."""
        if self._window is None:
            self._write_block(lane, block)
        else:
            for held_lane, held in self._window.push(lane, block):
                self._write_block(held_lane, held)
        self.log.advance(block.end_ns)
        self.samples += 1

    def _write_block(self, lane: int, block: SampleBlock) -> None:
        topic = topics.samples_topic(lane, block.channel)
        if self._proto:
            if topic not in self._sample_topics:
                self._sample_topics.add(topic)
                self.log.declare_binary_topic(topic, sample_proto.SCHEMA_NAME, "protobuf",
                                              sample_proto.schema_data(), sample_proto.MESSAGE_ENCODING)
            data = sample_proto.encode_proto(block)
        else:
            data = encode_json(block)
        self.log.write_bytes(topic, block.t0_ns, data)

    def truth(self, payload: bytes) -> None:
        """Truth is logged as received: the station does not interpret it."""
        try:
            t_ns = int(json.loads(payload)["time"] * 1e9)
        except (ValueError, KeyError, TypeError, OverflowError):
            t_ns = 0
        self.log.write_bytes(topics.TRUTH, t_ns, payload)

    def sync(self, payload: bytes) -> None:
        """A sync report the station is about to consume, logged at the clock among the blocks
        (protocols.mcaplog.sync_log), so a replay consumes it in the same place."""
        self.log.write_bytes(topics.SYNC, self.log.clock_ns, sync_log.encode_report(payload))

    def record(self, rec: dict[str, Any]) -> None:
        """A vehicle record, with its ``trail`` link; ``rec`` itself is not changed."""
        if self._window is not None:
            self._window.on_record(rec)
        trail = self.chain.link(topics.VEHICLES, rec, record=True)
        self.log.write_bytes(topics.VEHICLES, int(rec["time"] * 1e9), dumps({**rec, "trail": trail}),
                             mark=self.chain.head)

    def calibration(self, doc: dict[str, Any]) -> None:
        """A calibration change: an event in the same chain as the records."""
        trail = self.chain.link(topics.CALIBRATION, doc, record=False)
        self.log.write_json(topics.CALIBRATION, int(max(doc.get("time") or 0, 0) * 1e9),
                            {**doc, "trail": trail}, mark=self.chain.head)

    def preselection(self, doc: dict[str, Any]) -> None:
        """A pre-selection decision, at its vehicle's time (station.preselection)."""
        self.log.write_json(topics.PRESELECTION, int(max(doc["time"], 0) * 1e9), doc)

    def diagnostics(self, doc: dict[str, Any]) -> None:
        self.log.write_json(topics.DIAGNOSTICS, int(max(doc["time"], 0) * 1e9), doc)

    def control(self, kind: str, data: dict[str, Any], t_ns: int) -> None:
        self.log.write_json(CONTROL_TOPIC, t_ns, {"kind": kind, **data})

    def text(self, t_ns: int, level: str, message: str) -> None:
        self.log.log(t_ns, level, message)

    def flush(self) -> None:
        """Write the chunk in progress now (the process may call it when input pauses)."""
        self.log.flush()

    def _seal(self, head: Head | None, failed: bool) -> list[tuple[str, dict[str, str]]]:
        """The signed chain head of what is on disk (``head``: the last entry written)."""
        cfg = self.site.config
        seal = make_seal(head or Head(), self._key, site_id=cfg.site_id, site_config_sha256=self.site.sha256,
                         software=self._software,
                         status="finished after a write error" if failed else "finished")
        return [(METADATA_NAME, seal)]

    def _checkpoint(self, head: Head | None) -> list[tuple[str, dict[str, str]]]:
        """After a chunk that took the chain further: a signed checkpoint of the head on disk,
        so that the log of a killed station, once recovered, is still signed up to it."""
        if head is None or head == self._sealed:
            return []
        self._sealed = head
        cfg = self.site.config
        return [(METADATA_NAME, make_seal(head, self._key, site_id=cfg.site_id, site_config_sha256=self.site.sha256,
                                          software=self._software, status="checkpoint"))]

    def close(self) -> None:
        """Seal and finish the log (idempotent; a no-op after a write error finished it)."""
        if self._window is not None and self.log.error is None:
            window, self._window = self._window, None
            for lane, block in window.finish():
                self._write_block(lane, block)
            self.log.metadata("sample_log", window.summary())
        self.log.close()
