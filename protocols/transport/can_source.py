"""The station side of the CAN transport: :class:`CanSource` (a live bus) and
:class:`CanLogSource` (a python-can log file played as a bus).

One reader thread per bus calls ``deliver`` (it may block: back-pressure reaches the hub's
socket).  ``stats()`` gives the counts and the live bus load for diagnostics; ``on_frame``
(optional) sees every raw frame, for recording CAN in the MCAP log; ``send_command`` commands
boards (start, stop, zero, set gain).  A bus that goes away delivers one
``ControlEvent("link_down")`` and ends the reader; ``close()`` never raises and never waits
more than a bounded time.
"""
from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from protocols.can import ids
from protocols.can.busload import LoadMeter
from protocols.can.codec import load_codec
from protocols.can.config import CanBusConfig
from protocols.can.decoder import FrameDecoder
from protocols.errors import ConfigError
from protocols.payloads.events import ControlEvent, RejectEvent

from .base import Deliver
from .can_bus import COMMANDS, CanLinkDown, is_link_error, log, open_bus, shutdown_bus

FrameTap = Callable[[str, can.Message], None]
#: receive errors that are not obviously a dead link, tolerated before the link counts as down
MAX_RECEIVE_ERRORS = 20


class _FrameSourceBase:
    """Shared by the live and the log source: frames -> decoder -> deliver, with statistics."""

    eos_follows_data = True        # one bus: the end of stream is sent after the last frame

    def __init__(self, name: str, bus_cfg: CanBusConfig, on_frame: FrameTap | None,
                 boards: dict[int, str] | None = None):
        self.name = name
        self.cfg = bus_cfg
        # boards: node -> sensor id (the site's node plan), naming the sync reports of CANopen SYNC latches
        self.decoder = FrameDecoder(name, site_timestamps=bus_cfg.timestamps == "site", boards=boards)
        self.meter = LoadMeter(bus_cfg.bitrate, bus_cfg.data_bitrate)
        self.on_frame = on_frame
        self._deliver: Deliver | None = None
        self._thread: threading.Thread | None = None
        self._running = False
        self.link_errors = 0
        self._wall0 = time.monotonic()

    def _handle(self, msg: can.Message, deliver: Deliver) -> None:
        if self.on_frame is not None:
            self.on_frame(self.name, msg)
        ts = msg.timestamp if msg.timestamp else time.time()
        if not msg.is_error_frame:
            self.meter.add(ts, len(msg.data), msg.is_fd, msg.bitrate_switch, msg.is_extended_id)
        try:
            events = self.decoder.feed(msg.arbitration_id, msg.data, is_fd=msg.is_fd,
                                       is_extended=msg.is_extended_id, is_remote=msg.is_remote_frame,
                                       is_error=msg.is_error_frame, timestamp=msg.timestamp or None)
        except Exception as exc:   # a decoder bug must not kill the bus thread
            log.exception("can %s: decoder failed on frame 0x%X", self.name, msg.arbitration_id)
            events = [RejectEvent(f"can:{self.name}", f"0x{msg.arbitration_id:X}: decoder error: {exc}")]
        for ev in events:
            deliver(ev)

    def stats(self) -> dict[str, Any]:
        """Counts and live load for the station's diagnostics."""
        return {"bus": self.name, "interface": self.cfg.interface, **self.decoder.snapshot(),
                "load": round(self.meter.load, 4), "load_mean": round(self.meter.mean_load, 4),
                "link_errors": self.link_errors}


class CanSource(_FrameSourceBase):
    """Station side: every frame of one CAN bus, decoded, delivered from a reader thread.

    The bus is opened in the constructor so that no frame sent after ``open_source`` returns is
    missed (a CAN bus does not store frames for absent receivers).
    """

    def __init__(self, name: str, bus_cfg: CanBusConfig, site: str, *, bus: can.BusABC | None = None,
                 on_frame: FrameTap | None = None, boards: dict[int, str] | None = None):
        super().__init__(name, bus_cfg, on_frame, boards)
        self.site = site
        self.bus = bus if bus is not None else open_bus(bus_cfg)
        self._own_bus = bus is None
        self._tokens = 0
        self._alive: dict[int, int] = {}
        self._send_lock = threading.Lock()
        #: why the bus went away (one ``link_down`` event was delivered), None while it is up
        self.down: CanLinkDown | None = None

    def start(self, deliver: Deliver) -> None:
        self._deliver = deliver
        self._running = True
        self._thread = threading.Thread(target=self._run, name=f"can-source-{self.name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deliver = self._deliver
        assert deliver is not None
        while self._running:
            try:
                msg = self.bus.recv(0.1)
            except Exception as exc:
                self.link_errors += 1
                if not self._running:
                    return
                if is_link_error(exc) or self.link_errors > MAX_RECEIVE_ERRORS:
                    down = CanLinkDown(self.name, self.cfg.channel, exc)
                    self.down = down
                    log.debug("can source %s: %s", self.name, down)
                    deliver(ControlEvent("link_down", {"bus": self.name, "channel": self.cfg.channel,
                                                       "error": down.cause}))
                    return
                deliver(RejectEvent(f"can:{self.name}", f"bus receive failed: {exc}"))
                time.sleep(0.05)
                continue
            if msg is not None:
                self._handle(msg, deliver)

    def send_command(self, command: str, node: int = 0, channel: int = 255, gain: float = 0.0) -> int:
        """Send start/stop/zero/set_gain to board ``node`` (0: every board); returns the token
        the boards echo in their CommandAck (delivered as JsonEvent ``can/CommandAck``)."""
        if command not in COMMANDS:
            raise ValueError(f"command {command!r}: one of {', '.join(COMMANDS)}")
        fid = 0 if node == 0 else ids.KIND_BY_NAME["BoardCommand"].base + node
        if node:
            ids.node_frame_id("BoardCommand", node)
        with self._send_lock:
            self._tokens = (self._tokens + 1) & 0xFF
            counter = self._alive.get(fid, -1) + 1
            self._alive[fid] = counter
            data = load_codec().encode(fid, {"Command": COMMANDS[command], "Channel": channel, "Gain": gain,
                                             "Token": self._tokens}, counter)
            msg = can.Message(arbitration_id=fid, data=data, is_extended_id=False, is_fd=False, timestamp=time.time())
            try:
                self.bus.send(msg)
            except Exception as exc:
                if is_link_error(exc):
                    raise CanLinkDown(self.name, self.cfg.channel, exc) from None
                raise
            return self._tokens

    def close(self) -> None:
        """Stop the reader (bounded wait) and release the bus; never raises, even on a dead link."""
        self._running = False
        if self._thread is not None:
            self._thread.join(2)
        if self._own_bus:
            shutdown_bus(self.bus, self.name)


class CanLogSource(_FrameSourceBase):
    """Station side: a recorded python-can log (.asc, .blf, .csv, .log, ...) played as a bus.

    As fast as the station takes it by default; ``realtime`` paces it with ``can.MessageSync``
    on the recorded timestamps.  Ends with ``ControlEvent("eos")`` if the log holds none.
    """

    def __init__(self, path: str | Path, site: str, *, name: str = "log", bus_cfg: CanBusConfig | None = None,
                 realtime: bool = False, on_frame: FrameTap | None = None, boards: dict[int, str] | None = None):
        super().__init__(name, bus_cfg or CanBusConfig(interface="virtual", channel="log", hub=False), on_frame,
                         boards)
        self.path = Path(path)
        if not self.path.exists():
            raise ConfigError(f"CAN log {self.path}: no such file")
        self.site = site
        self.realtime = realtime
        self.done = threading.Event()

    def start(self, deliver: Deliver) -> None:
        self._deliver = deliver
        self._running = True
        self._thread = threading.Thread(target=self._run, name=f"can-log-{self.name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        deliver = self._deliver
        assert deliver is not None
        try:
            with can.LogReader(self.path) as reader:
                messages = can.MessageSync(reader, timestamps=True, skip=1.0) if self.realtime else reader
                for msg in messages:
                    if not self._running:
                        return
                    self._handle(msg, deliver)
        except Exception as exc:
            self.link_errors += 1
            deliver(RejectEvent(f"can:{self.name}", f"log {self.path.name} unreadable: {exc}"))
        finally:
            if self._running and not self.decoder.eos_seen:
                deliver(ControlEvent("eos", {"source": str(self.path), "reason": "end of CAN log"}))
            self.done.set()

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(2)


