"""Received CAN frames -> transport events, for one bus.

The one place where frames from a live bus, a python-can log file or a test become the events
every transport delivers (:mod:`protocols.payloads.events`):

* sample fragments are reassembled (:mod:`protocols.can.transfer`) into a SampleBlock
  -> :class:`BlockEvent`;
* emulator side-channel transfers -> :class:`JsonEvent` (truth documents) or
  :class:`ControlEvent` (end of stream...);
* the time objects (``Sync``, ``Time``, ``SyncStamp``, ``SyncLatch``, :mod:`protocols.can.canopen`)
  -> the boards' sync reports, :class:`JsonEvent` on stream ``sync`` as zenoh delivers them,
  once a latch is paired with its stamp;
* small frames (heartbeat, status, FM counter, axle event, temperature, command/ack) are
  decoded through the DBC -> :class:`JsonEvent` on stream ``can/<Kind>`` with the decoded
  signals, node and bus;
* everything that does not decode -> :class:`RejectEvent` naming the identifier and why.

``feed`` never raises on frame content; the counters in ``stats`` are what the station puts in
its diagnostics.
"""
from __future__ import annotations

import json
from collections import Counter
from typing import Any

from protocols.errors import PayloadError
from protocols.payloads.events import BlockEvent, ControlEvent, Event, JsonEvent, RejectEvent
from protocols.payloads.sample_block import decode_wire

from . import transfer as tr
from .canopen import STREAM as SYNC_STREAM
from .canopen import SyncPairer
from .codec import Codec, Decoded, load_codec
from .ids import parse_frame_id

_FRAGMENT_KIND = {"SampleFragment": (tr.KIND_BLOCK,), "SimTransfer": (tr.KIND_JSON, tr.KIND_CONTROL)}
_TIME_KINDS = {"Sync", "Time", "SyncStamp", "SyncLatch"}


class FrameDecoder:
    """Stateful decoder of one bus's frames (reassembly state, alive counters, statistics)."""

    def __init__(self, bus: str, codec: Codec | None = None, *, site_timestamps: bool = True,
                 boards: dict[int, str] | None = None):
        """``boards``: node -> board (sensor) id of this bus, naming the boards' sync reports."""
        self.bus = bus
        self.sync = SyncPairer(bus, dict(boards or {}))
        self.codec = codec or load_codec()
        self.reassembler = tr.Reassembler()
        self.site_timestamps = site_timestamps
        self._alive: dict[int, int] = {}
        self.stats: dict[str, Any] = {
            "frames": 0, "blocks": 0, "documents": 0, "controls": 0, "small_frames": 0,
            "rejects": 0, "counter_gaps": 0, "latency_max_s": 0.0, "latency_sum_s": 0.0,
        }
        self.reject_reasons: Counter[str] = Counter()
        self.eos_seen = False

    def _reject(self, fid: int, reason: str, category: str) -> RejectEvent:
        # One source per bus (the identifier goes in the reason): the station counts and
        # rate-limits its log lines per source, and random identifiers must not defeat that.
        self.stats["rejects"] += 1
        self.reject_reasons[category] += 1
        return RejectEvent(f"can:{self.bus}", f"0x{fid:03X}: {reason}")

    def feed(self, frame_id: int, data: bytes | bytearray, *, is_fd: bool = False, is_extended: bool = False,
             is_remote: bool = False, is_error: bool = False, timestamp: float | None = None) -> list[Event]:
        self.stats["frames"] += 1
        if is_error:
            return [self._reject(frame_id, "error frame", "error_frame")]
        if is_remote:
            return [self._reject(frame_id, "remote frame (not used by this plan)", "remote_frame")]
        p = parse_frame_id(frame_id, is_extended)
        if p is None:
            kind = "extended " if is_extended else ""
            return [self._reject(frame_id, f"{kind}identifier 0x{frame_id:X} is not in the CAN plan", "unknown_id")]
        try:
            if p.kind.name in _FRAGMENT_KIND:
                return self._fragment(frame_id, p.kind.name, data, is_fd, timestamp)
            if bool(is_fd) != p.kind.fd or len(data) != p.kind.length:     # as for fragments: its own reason
                return [self._reject(frame_id, f"{'FD' if is_fd else 'classic'} frame of {len(data)} bytes, "
                                               f"{p.kind.name} is {'FD' if p.kind.fd else 'classic'} "
                                               f"{p.kind.length}", "wrong_length")]
            return self._small(frame_id, data, is_fd, timestamp)
        except PayloadError as exc:
            return [self._reject(frame_id, str(exc), "bad_frame")]

    # ------------------------------------------------------------------ fragments
    def _fragment(self, fid: int, kind: str, data: bytes | bytearray, is_fd: bool,
                  timestamp: float | None) -> list[Event]:
        if not is_fd or len(data) != tr.FRAME_BYTES:
            self.reassembler.stats["fragments"] += 1
            return [self._reject(fid, f"fragment frame: {'FD' if is_fd else 'classic'} with {len(data)} bytes, "
                                      f"expected CAN FD {tr.FRAME_BYTES}", "wrong_length")]
        xfer, frag, chunk = self.codec.decode_fragment(fid, data, is_fd=True)
        done, reason = self.reassembler.feed_fragment(fid, xfer, frag, chunk)
        events: list[Event] = []
        if reason is not None:
            events.append(self._reject(fid, reason, "transfer"))
        if done is None:
            return events
        if done.kind not in _FRAGMENT_KIND[kind]:
            events.append(self._reject(fid, f"transfer kind {tr.KINDS[done.kind]} not allowed on {kind}", "transfer"))
            return events
        try:
            if done.kind == tr.KIND_BLOCK:
                block = decode_wire(done.body)
                self.stats["blocks"] += 1
                if timestamp is not None and self.site_timestamps:
                    lat = timestamp - block.end_ns * 1e-9
                    self.stats["latency_sum_s"] += lat
                    self.stats["latency_max_s"] = max(self.stats["latency_max_s"], lat)
                events.append(BlockEvent(done.lane, block, f"can:{self.bus}"))
            else:
                name, payload = tr.body_to_named(done.body)
                if done.kind == tr.KIND_JSON:
                    self.stats["documents"] += 1
                    events.append(JsonEvent(name, payload))
                else:
                    data_obj = json.loads(payload)
                    if not isinstance(data_obj, dict):
                        raise PayloadError("control payload is not a json object")
                    self.stats["controls"] += 1
                    if name == "eos":
                        self.eos_seen = True
                    events.append(ControlEvent(name, data_obj))
        except (PayloadError, ValueError) as exc:
            events.append(self._reject(fid, f"transfer {xfer}: {exc}", "bad_payload"))
        return events

    # ------------------------------------------------------------------ small frames
    def _small(self, fid: int, data: bytes | bytearray, is_fd: bool, timestamp: float | None) -> list[Event]:
        d = self.codec.decode(fid, data, is_fd=is_fd)
        self.stats["small_frames"] += 1
        if d.kind in _TIME_KINDS:
            return self._time(fid, d)
        self._check_alive(fid, int(d.signals["Counter"]))
        doc = {"bus": self.bus, "message": d.name, "node": d.node, "t": timestamp,
               "signals": {k: v for k, v in d.signals.items() if k not in ("Crc",)}}
        return [JsonEvent(f"can/{d.kind}", json.dumps(doc, separators=(",", ":")).encode())]

    def _check_alive(self, fid: int, counter: int) -> None:
        last = self._alive.get(fid)
        if last is not None and (counter - last) % 16 != 1:
            self.stats["counter_gaps"] += 1
        self._alive[fid] = counter

    def _time(self, fid: int, d: Decoded) -> list[Event]:
        """A CANopen time frame: counted; a latch or stamp may complete sync reports."""
        sig = d.signals
        if d.kind == "Sync":
            self.sync.on_sync(int(sig["SyncCounter"]))
            return []
        if d.kind == "Time":
            self.sync.on_time(int(sig["Ms"]), int(sig["Days"]))
            return []
        self._check_alive(fid, int(sig["Counter"]))
        if d.kind == "SyncStamp":
            docs = self.sync.on_stamp(int(sig["SyncCounter"]), int(sig["MasterTimeNs"]))
        else:
            docs = self.sync.on_latch(d.node, int(sig["SyncCounter"]), int(sig["BoardTimeNs"]))
        return [JsonEvent(SYNC_STREAM, json.dumps(doc, separators=(",", ":")).encode()) for doc in docs]

    def snapshot(self) -> dict[str, Any]:
        """Statistics for diagnostics (json-serialisable)."""
        s = dict(self.stats)
        blocks = s.pop("latency_sum_s")
        s["latency_mean_s"] = blocks / self.stats["blocks"] if self.stats["blocks"] else 0.0
        s["reject_reasons"] = dict(self.reject_reasons)
        s["fragments"] = dict(self.reassembler.stats)
        s["canopen_sync"] = self.sync.snapshot()
        return s
