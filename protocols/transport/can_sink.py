"""The board side of the CAN transport: :class:`CanSink`.

Every sample block becomes one transfer of 64-byte CAN FD frames with bit-rate switching on its
stream's identifier; the frames pass through the arbitration model
(:class:`protocols.can.arbitration.BusScheduler`) and carry its modelled end-of-transmission
time (site clock) as their timestamp.  The model needs every frame ready before a time to
place frames after it, so frames are held until a later block arrives, ``flush()`` is called,
a control message is sent, or ``hold_s`` of wall time passes.  Json documents and controls go
on the emulator-only side channel (SimTransfer), flushing first so that ``eos`` follows the
last block.  The boards' housekeeping frames (heartbeat, status, temperature) follow the site
time of their blocks (:mod:`protocols.can.housekeeping`).

The site's time master (CANopen SYNC/TIME, :mod:`protocols.can.canopen`) is emulated here too:
``send_sync`` queues a SYNC; once arbitration has placed it, the master's stamp of its end and
every board's latch of it follow as frames of their own (``send_time``: a TIME frame).  Blocks
stamped in a board's own time are placed on the bus at their true time when
``board_offset_ns`` (board minus site clock, per channel) is set.

A dead link (:class:`~protocols.transport.can_bus.CanLinkDown`) is raised once, by the public
call that meets it (or the next one, if the hold timer met it); ``close()`` never raises.
"""
from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

import can

from protocols.can import ids
from protocols.can import transfer as tr
from protocols.can.arbitration import BusScheduler, Sent
from protocols.can.canopen import next_sync_counter, time_of_day
from protocols.can.codec import load_codec
from protocols.can.config import CanBusConfig
from protocols.can.housekeeping import Environment, Housekeeping
from protocols.can.plan import BoardNode, BusPlan
from protocols.errors import ConfigError, PayloadError
from protocols.payloads.sample_block import SampleBlock, encode_wire

from .can_bus import COMMAND_FILTER, CanLinkDown, is_link_error, log, open_bus, shutdown_bus


class CanSink:
    """Board side: sample blocks, board frames and emulator documents onto one CAN bus."""

    def __init__(self, name: str, bus_cfg: CanBusConfig, site: str, plan: BusPlan | None = None, *,
                 bus: can.BusABC | None = None, sim_sender: int = 0, hold_s: float = 0.02,
                 on_command: Callable[[dict[str, Any]], int | None] | None = None,
                 housekeeping: bool | None = None, environment: Environment | None = None):
        """``housekeeping``: the boards send their heartbeat, status (and, with ``environment``,
        temperature) frames at the DBC's rates; default on when the node plan comes from a site
        (``plan``), off for an ad-hoc sink that numbers its channels itself."""
        self.name = name
        self.site = site
        self.cfg = bus_cfg
        self.codec = load_codec()
        self.plan = plan if plan is not None else BusPlan(name, {})
        self._auto = plan is None
        self.sim_id = ids.sim_frame_id(sim_sender)
        self.bus = bus if bus is not None else open_bus(bus_cfg, can_filters=COMMAND_FILTER)
        self._own_bus = bus is None
        self.model = bus_cfg.timestamps == "site"
        self.scheduler: BusScheduler[tuple[int, bytes, bool]] = BusScheduler(bus_cfg.bitrate, bus_cfg.data_bitrate)
        self.hold_s = hold_s
        self._lock = threading.RLock()
        self._timer: threading.Timer | None = None
        self._xfer: dict[int, int] = {}
        self._alive: dict[int, int] = {}
        self._last_ready_ns = 0
        self.stats = {"blocks": 0, "frames": 0, "documents": 0, "controls": 0, "commands": 0, "send_errors": 0,
                      "syncs": 0}
        self._on_command = on_command
        self.housekeeping = Housekeeping(environment) if (plan is not None if housekeeping is None
                                                          else housekeeping) else None
        #: channel -> its board's clock minus the site clock now (ns): blocks and housekeeping
        #: frames stamped in board time go on the bus at site time (None: the boards share it)
        self.board_offset_ns: Callable[[str], int] | None = None
        self._sync_counter = 0
        self._closed = False
        self._down: CanLinkDown | None = None
        self._reader: threading.Thread | None = None
        if self._own_bus:
            self._reader = threading.Thread(target=self._read_commands, name=f"can-sink-{name}", daemon=True)
            self._reader.start()

    # -------------------------------------------------------------- public API
    @property
    def link_down(self) -> CanLinkDown | None:
        """The error the bus went away with, or None while it is up."""
        return self._down

    def send_block(self, lane: int, block: SampleBlock) -> None:
        self._check()
        if not self.cfg.fd:
            raise ConfigError(f"can bus {self.name!r} is classic CAN; sample blocks need CAN FD")
        fid = self._sample_id(lane, block.channel)
        stream = tr.stream_bytes(tr.KIND_BLOCK, lane, encode_wire(block))
        shift = self.board_offset_ns(block.channel) if self.board_offset_ns is not None else 0
        with self._lock:
            self._queue_transfer(fid, stream, block.end_ns - shift)
            self.stats["blocks"] += 1
            if self.housekeeping is not None:
                self._housekeeping(block, shift)
            self._release(block.end_ns - shift)

    def send_json(self, stream: str, payload: dict[str, Any]) -> None:
        self._check()
        body = tr.named_to_body(stream, json.dumps(payload, separators=(",", ":")).encode())
        with self._lock:
            self._queue_transfer(self.sim_id, tr.stream_bytes(tr.KIND_JSON, 0, body), self._last_ready_ns)
            self.stats["documents"] += 1
            self._release(self._last_ready_ns)

    def send_control(self, kind: str, data: dict[str, Any]) -> None:
        self._check()
        body = tr.named_to_body(kind, json.dumps(data, separators=(",", ":")).encode())
        with self._lock:
            self._queue_transfer(self.sim_id, tr.stream_bytes(tr.KIND_CONTROL, 0, body), self._last_ready_ns)
            self.stats["controls"] += 1
            self.flush()

    def send_frame(self, kind: str, node: int, signals: dict[str, Any], t_ns: int | None = None) -> None:
        """A small board frame (``Heartbeat``, ``BoardStatus``, ``AxleEvent``, ``FmCounter``,
        ``Temperature``, ``CommandAck``) through the DBC, ready at site time ``t_ns``."""
        self._check()
        with self._lock:
            ready = self._last_ready_ns if t_ns is None else t_ns
            self._submit_small(kind, node, signals, ready)
            self._release(ready)

    def send_sync(self, ready_ns: int, latch: Callable[[str, int], int | None], *,
                  stamp_delay_ns: int = 50_000, latch_delay_ns: int = 100_000) -> int:
        """The time master's SYNC, ready at site time ``ready_ns``; returns its counter (1..240).

        When arbitration has placed the SYNC (its last bit at ``end``), the master sends its stamp
        ``end`` (it timestamps its own transmission, object 1013h) ``stamp_delay_ns`` later, and
        every board of the bus sends ``latch(board id, end)`` (its clock when the SYNC arrived;
        None: that board heard no SYNC) ``latch_delay_ns`` later.  A SYNC's end is the same
        instant for every node of a bus (propagation over tens of metres: ~0.2 µs, neglected)."""
        self._check()
        with self._lock:
            self._sync_counter = counter = next_sync_counter(self._sync_counter)
            fid = ids.KIND_BY_NAME["Sync"].base

            def answered(sent: Sent[tuple[int, bytes, bool]]) -> None:
                end = sent.end_ns
                self._submit_small("SyncStamp", 0, {"SyncCounter": counter, "MasterTimeNs": end}, end + stamp_delay_ns)
                for sid, board in self.plan.boards.items():
                    board_ns = latch(sid, end)
                    if board_ns is not None:
                        self._submit_small("SyncLatch", board.node, {"SyncCounter": counter, "BoardTimeNs": board_ns},
                                           end + latch_delay_ns)
                self.stats["syncs"] += 1

            data = self.codec.encode(fid, {"SyncCounter": counter}, 0)
            self.scheduler.submit(max(ready_ns, 0), fid, len(data), False, (fid, data, False), brs=False, then=answered)
            self._last_ready_ns = max(self._last_ready_ns, ready_ns)
            self._release(ready_ns)
            return counter

    def send_time(self, t_ns: int) -> None:
        """A CANopen TIME frame ready at site time ``t_ns``, carrying that time (TIME_OF_DAY, ms)."""
        self._check()
        with self._lock:
            self._submit_small("Time", 0, time_of_day(t_ns), t_ns)
            self._release(t_ns)

    def flush(self) -> None:
        """Send every held frame now."""
        self._check()
        with self._lock:
            if self._timer is not None:
                self._timer.cancel()
                self._timer = None
            self._send(self.scheduler.release())

    def close(self) -> None:
        """Send what is held (unless the link is down) and release the bus; never raises."""
        if self._closed:
            return
        try:
            self.flush()
        except CanLinkDown:
            pass                      # already reported to the caller that met it
        self._closed = True
        if self._timer is not None:
            self._timer.cancel()
        if self._reader is not None:
            self._reader.join(2)
        if self._own_bus:
            shutdown_bus(self.bus, self.name)

    def _check(self) -> None:
        if self._down is not None:
            raise self._down

    def _went_down(self, exc: BaseException) -> CanLinkDown:
        if self._down is None:
            self._down = exc if isinstance(exc, CanLinkDown) else CanLinkDown(self.name, self.cfg.channel, exc)
            log.debug("can sink %s: %s", self.name, self._down)
        return self._down

    # -------------------------------------------------------------- internals
    def _sample_id(self, lane: int, channel: str) -> int:
        try:
            return self.plan.sample_id(channel)
        except KeyError:
            if not self._auto:
                raise ConfigError(f"channel {channel!r} is not a board on CAN bus {self.name!r}") from None
        used = {b.node for b in self.plan.boards.values()}
        node = next((n for n in range(1, ids.MAX_NODE + 1) if n not in used), None)
        if node is None:
            raise ConfigError(f"can bus {self.name!r}: more than {ids.MAX_NODE} channels without a node plan")
        self.plan.boards[channel] = BoardNode(channel, lane, node, 0.0, 16)
        return self.plan.sample_id(channel)

    def _submit_small(self, kind: str, node: int, signals: dict[str, Any], ready_ns: int) -> None:
        k = ids.KIND_BY_NAME[kind]
        fid = ids.node_frame_id(kind, node) if k.addressing == "node" else k.base
        counter = self._alive.get(fid, -1) + 1
        self._alive[fid] = counter
        self._submit(fid, self.codec.encode(fid, signals, counter), k.fd, max(ready_ns, 0))

    def _housekeeping(self, block: SampleBlock, shift_ns: int = 0) -> None:
        """The heartbeat/status/temperature frames the block's board owes by the block's end."""
        assert self.housekeeping is not None
        board = self.plan.board_of(block.channel)
        if board is None:
            return
        streams = len(board.channels) or 1
        for kind, node, signals, t_ns in self.housekeeping.due(board.node, streams, block.t0_ns, block.end_ns,
                                                               block.status, self.scheduler.pending):
            self._submit_small(kind, node, signals, t_ns - shift_ns)

    def _queue_transfer(self, fid: int, stream: bytes, ready_ns: int) -> None:
        xfer = self._xfer.get(fid, -1) + 1 & 0xFF
        self._xfer[fid] = xfer
        for frag in tr.fragments(stream, xfer):
            self._submit(fid, self.codec.encode_fragment(fid, frag), True, ready_ns)

    def _submit(self, fid: int, data: bytes, fd: bool, ready_ns: int) -> None:
        # (id, data, fd): the frame becomes a can.Message (or a hub payload) when it is sent
        self.scheduler.submit(ready_ns, fid, len(data), fd, (fid, data, fd), brs=fd)
        self._last_ready_ns = max(self._last_ready_ns, ready_ns)

    def _release(self, horizon_ns: int) -> None:
        self._send(self.scheduler.release(horizon_ns))
        if self.scheduler.pending and self._timer is None and self.hold_s > 0:
            self._timer = threading.Timer(self.hold_s, self._timer_flush)
            self._timer.daemon = True
            self._timer.start()

    def _timer_flush(self) -> None:
        with self._lock:
            self._timer = None
            if not self._closed and self._down is None:
                try:
                    self._send(self.scheduler.release())
                except CanLinkDown:
                    pass              # raised by the next public call, from the caller's thread

    def _send(self, sent: list[Any]) -> None:
        if not sent:
            return
        try:
            self._send_frames(sent)
        except CanLinkDown:
            raise
        except Exception as exc:
            if not is_link_error(exc):
                raise
            raise self._went_down(exc) from None

    def _send_frames(self, sent: list[Any]) -> None:
        send_frames = getattr(self.bus, "send_frames", None)
        if send_frames is not None:   # the fast hub client: a burst of frames in one system call
            model = self.model
            send_frames([(s.end_ns * 1e-9 if model else time.time(), *s.item) for s in sent])
            self.stats["frames"] += len(sent)
            return
        for s in sent:
            fid, data, fd = s.item
            msg = can.Message(arbitration_id=fid, data=data, is_fd=fd, bitrate_switch=fd, is_extended_id=False,
                              timestamp=s.end_ns * 1e-9 if self.model else time.time())
            for attempt in range(50):
                try:
                    self.bus.send(msg, timeout=1.0)
                    break
                except can.CanOperationError as exc:   # e.g. socketcan ENOBUFS: tx queue full
                    if attempt == 49:
                        self.stats["send_errors"] += 1
                        log.warning("can bus %s: dropping frame 0x%03X: %s", self.name, msg.arbitration_id, exc)
                    time.sleep(0.002)
            self.stats["frames"] += 1

    def _read_commands(self) -> None:
        """Drain the board side's receive path; answer commands addressed to our boards."""
        nodes = set(self.plan.nodes())
        while not self._closed:
            try:
                msg = self.bus.recv(0.1)
            except Exception as exc:   # link gone: the next send raises CanLinkDown
                if not self._closed:
                    self._went_down(exc)
                return
            if msg is None or msg.is_extended_id or msg.arbitration_id > 0x1F:
                continue
            node = msg.arbitration_id
            if node and node not in nodes and not self._auto:
                continue
            try:
                d = self.codec.decode(msg.arbitration_id, msg.data, is_fd=msg.is_fd)
            except PayloadError:
                continue
            self.stats["commands"] += 1
            cmd = {"node": node, **d.signals}
            result = self._on_command(cmd) if self._on_command else 2   # 2 = UNSUPPORTED
            targets = [node] if node else sorted(nodes)
            for n in targets:
                try:
                    self.send_frame("CommandAck", n, {"Command": d.signals["Command"], "Channel": d.signals["Channel"],
                                                      "Result": 0 if result is None else int(result),
                                                      "Token": d.signals["Token"]})
                    self.flush()
                except Exception as exc:  # pragma: no cover - closing races
                    log.debug("can sink %s: ack failed: %s", self.name, exc)


