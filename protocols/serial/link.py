"""Serial transport for the FM-counter board: SampleSink / SampleSource over a pyserial URL.

Any URL ``serial.serial_for_url`` opens: a device (``/dev/ttyUSB0``, a pty slave
``/dev/pts/5``), ``socket://127.0.0.1:PORT`` (a serial device server, raw TCP), ``loop://``
(loopback, tests).  Sentences are :mod:`protocols.serial.fm_report`.  Register as a transport
scheme with ``"serial": "protocols.serial.link"``; the spec is the URL, optionally followed by
``@BAUD`` (default 115200), e.g. ``serial:socket://127.0.0.1:7600`` or ``serial:/dev/pts/5@460800``.

The source reads lines in its own thread and delivers BlockEvent (``WIMBK``), JsonEvent
``serial/FmCounter`` (``WIMFM`` readings), JsonEvent / ControlEvent (``WIMJS`` / ``WIMCT``) and a
RejectEvent for every line that does not parse; a line cut by a reconnect is just one reject.

Sample boards on serial (issue 15: ``transport = "serial:<URL>"`` per sensor): the board side of
a ``socket://`` or ``rfc2217://`` URL on the loopback *hosts* it (:class:`~protocols.serial.host.HostedPort`,
a device server for the emulated board), the station side connects, retrying while the board
is not up yet (the emulator starts its boards once it sees the station).  Framing: one
``$...*HH`` sentence per line (XOR checksum) carrying a wire-v1 block (CRC-32); a damaged
sentence is rejected and counted (``bad_frames``), and the reader resynchronises at the next
``$`` or line end, so garbage costs only the sentences it touches.
"""
from __future__ import annotations

import json
import socket
import threading
import time
from dataclasses import asdict
from typing import Any, cast

import serial

from protocols.errors import PayloadError
from protocols.payloads.events import BlockEvent, ControlEvent, JsonEvent, RejectEvent
from protocols.payloads.sample_block import SampleBlock
from protocols.serial_url import network_address
from protocols.transport.base import Deliver
from protocols.transport.context import TransportContext

from . import fm_report as fm
from .arq import ArqReceiver, ArqSender, is_arq, parse_line

DEFAULT_BAUD = 115200
#: a station connecting to a board's network port retries this long (the board comes up later)
CONNECT_RETRY_S = 60.0
#: bytes asked of the port per read
READ_CHUNK = 65536
#: a board closing its line waits this long for the station to acknowledge its last frames
DRAIN_S = 30.0


def split_spec(spec: str) -> tuple[str, int]:
    """``URL[@BAUD]`` -> (url, baud)."""
    url, at, baud = spec.rpartition("@")
    if at and baud.isdigit():
        return url, int(baud)
    return spec, DEFAULT_BAUD


class RawSocketPort:
    """A ``socket://`` client that keeps every byte: pyserial's own raises on the peer's close
    and drops the bytes its current read had gathered (the end of a board's stream)."""

    def __init__(self, url: str, timeout: float):
        addr = network_address(url)
        assert addr is not None
        self.sock = socket.create_connection((addr[1], addr[2]), timeout=5.0)
        self.sock.settimeout(timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    @property
    def in_waiting(self) -> int:
        return 0

    def read(self, size: int = 1) -> bytes:
        try:
            data = self.sock.recv(size)
        except TimeoutError:
            return b""
        except OSError as exc:
            raise serial.SerialException(f"read failed: {exc}") from None
        if not data:
            raise serial.SerialException("read failed: socket disconnected")
        return data

    def write(self, data: bytes) -> int:
        self.sock.sendall(data)
        return len(data)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.sock.close()


def open_port(url: str, baudrate: int = DEFAULT_BAUD, timeout: float = 0.1,
              write_timeout: float | None = 2.0) -> serial.SerialBase:
    """Open a pyserial URL with the timeouts every user here wants (reads never hang)."""
    if url.startswith("socket://") and "?" not in url:
        return cast(serial.SerialBase, RawSocketPort(url, timeout))
    if url.startswith("rfc2217://"):      # pyserial's RFC 2217 client has no write timeout
        write_timeout = None
    port = serial.serial_for_url(url, baudrate=baudrate, timeout=timeout, write_timeout=write_timeout)
    return port


class SerialSink:
    """Board side: reports as sentences on a serial line.

    ``arq``: cut every sentence into short numbered frames and repeat the damaged ones on the
    station's request (:mod:`protocols.serial.arq`); needs a port that hands back what the
    station sends (:class:`~protocols.serial.host.HostedPort`, ``on_receive``).  Without it
    (a tty, ``loop://``): one sentence per message, as a board without a reverse channel."""

    def __init__(self, spec: str, site: str, port: serial.SerialBase | None = None, *, arq: bool = False):
        url, baud = split_spec(spec)
        self.site = site
        self.port = port if port is not None else open_port(url, baud)
        self._lock = threading.Lock()
        self.arq: ArqSender | None = None
        self._reverse = bytearray()
        if arq:
            if not hasattr(self.port, "on_receive"):
                raise ValueError(f"{spec!r}: ARQ needs a port that reads the station's replies")
            self.arq = ArqSender(self._write)
            cast(Any, self.port).on_receive = self._on_reverse

    @property
    def stats(self) -> dict[str, int]:
        """The ARQ counters of this link (frames, retransmissions, give-ups...), if any."""
        return dict(self.arq.stats) if self.arq is not None else {}

    def _write(self, data: bytes) -> None:
        with self._lock:
            self.port.write(data)

    def _emit(self, sentence: bytes) -> None:
        if self.arq is None:
            self._write(sentence)
        else:
            self.arq.send(fm.body_of(sentence))

    def _on_reverse(self, data: bytes) -> None:
        """The station's ACK / NAK lines (one reader thread calls this)."""
        assert self.arq is not None
        buf = self._reverse
        buf += data
        while (i := buf.find(b"\n")) >= 0:
            line_ = bytes(buf[:i + 1])
            del buf[:i + 1]
            if line_.strip():
                self.arq.on_line(line_)
        if len(buf) > 4096:           # garbage without a line end
            buf.clear()

    def send_block(self, lane: int, block: SampleBlock) -> None:
        self._emit(fm.encode_block(lane, block))

    def send_reading(self, reading: fm.FmReading) -> None:
        self._emit(fm.encode_reading(reading))

    def send_json(self, stream: str, payload: dict[str, Any]) -> None:
        self._emit(fm.encode_doc(stream, payload))

    def send_control(self, kind: str, data: dict[str, Any]) -> None:
        self._emit(fm.encode_doc(kind, data, control=True))

    def close(self) -> None:
        """Wait (bounded) until the station has every frame, then close the line."""
        try:
            if self.arq is not None:
                self.arq.drain(DRAIN_S)
            self.port.flush()
        finally:
            self.port.close()


class SerialSource:
    """Station side: sentences from a serial line -> events."""

    eos_follows_data = True        # one line: the end of stream is the last sentence

    def __init__(self, spec: str, site: str, port: serial.SerialBase | None = None):
        url, baud = split_spec(spec)
        self.url = url
        self.baud = baud
        self.site = site
        # a network port is opened in the reader thread, retrying (the board is not up yet)
        self.port: serial.SerialBase | None = port if port is not None or network_address(url) else open_port(url, baud)
        self._running = False
        self._thread: threading.Thread | None = None
        self.stats = {"lines": 0, "blocks": 0, "readings": 0, "documents": 0, "rejects": 0,
                      "bad_frames": 0, "garbage_bytes": 0}
        # ARQ frames (protocols.serial.arq): answered only once the board sends them, so a
        # board without a reverse channel (one sentence per message) is never written to
        self.arq = ArqReceiver(self._reply)
        self.stats.update(self.arq.stats)
        self.arq.stats = self.stats

    def start(self, deliver: Deliver) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._run, args=(deliver,), name="serial-source", daemon=True)
        self._thread.start()

    def handle_line(self, line: bytes, deliver: Deliver) -> None:
        self.stats["lines"] += 1
        try:
            if is_arq(line):
                bodies = self.arq.on_line(parse_line(line))
                self.arq.tick()
                for body in bodies:
                    self._report(fm.parse_body(body), deliver)
                return
            r = fm.parse(line)
        except PayloadError as exc:
            self.stats["rejects"] += 1
            self.stats["bad_frames"] += 1
            deliver(RejectEvent(f"serial:{self.url}", str(exc)))
            return
        self._report(r, deliver)

    def _reply(self, data: bytes) -> None:
        """An ACK / NAK to the board, on the line's reverse direction."""
        if self.port is not None:
            self.port.write(data)

    def _report(self, r: fm.Report, deliver: Deliver) -> None:
        if isinstance(r, fm.BlockReport):
            self.stats["blocks"] += 1
            deliver(BlockEvent(r.lane, r.block, "serial"))
        elif isinstance(r, fm.FmReading):
            self.stats["readings"] += 1
            deliver(JsonEvent("serial/FmCounter", json.dumps(asdict(r), separators=(",", ":")).encode()))
        elif r.control:
            self.stats["documents"] += 1
            deliver(ControlEvent(r.name, json.loads(r.payload)))
        else:
            self.stats["documents"] += 1
            deliver(JsonEvent(r.name, r.payload))

    def _connect(self, deliver: Deliver) -> serial.SerialBase | None:
        """Open a network port, retrying until the board is up (bounded); link_down if never."""
        end = time.monotonic() + CONNECT_RETRY_S
        while self._running:
            try:
                return open_port(self.url, self.baud)
            except (serial.SerialException, OSError, ValueError, NotImplementedError) as exc:
                if time.monotonic() > end:
                    deliver(ControlEvent("link_down", {"url": self.url, "error": f"cannot connect: {exc}"}))
                    return None
                time.sleep(0.05)
        return None

    def _run(self, deliver: Deliver) -> None:
        if self.port is None:
            self.port = self._connect(deliver)
            if self.port is None:
                return
        buf = bytearray()
        while self._running:
            try:
                # what is waiting (a tty, RFC 2217: pyserial discards a partial read when the
                # link closes); a raw socket returns whatever came, up to a chunk
                raw = isinstance(self.port, RawSocketPort)
                chunk = self.port.read(READ_CHUNK if raw else max(1, self.port.in_waiting or 1))
            except (serial.SerialException, OSError) as exc:
                if self._running:
                    self.stats["rejects"] += 1
                    deliver(RejectEvent(f"serial:{self.url}", f"port failed: {exc}"))
                    deliver(ControlEvent("link_down", {"url": self.url, "error": str(exc)}))
                return
            if not chunk:
                self.arq.idle()          # a quiet line: acknowledge, ask again for what is missing
                continue
            buf += chunk
            while True:
                i = buf.find(b"\n")
                j = buf.rfind(b"$", 1, i) if i >= 0 else -1
                if j > 0:           # a sentence starts inside: what is before it is a broken one
                    self._garbage(bytes(buf[:j]), deliver)
                    del buf[:j]
                    continue
                if i < 0:
                    if len(buf) > fm.MAX_LINE:       # no line end in sight: garbage, drop it
                        self.stats["lines"] += 1
                        self.stats["rejects"] += 1
                        deliver(RejectEvent(f"serial:{self.url}", f"{len(buf)} bytes without a line end"))
                        buf.clear()
                    break
                line = bytes(buf[:i + 1])
                del buf[:i + 1]
                if line.strip():
                    self.handle_line(line, deliver)

    def _garbage(self, data: bytes, deliver: Deliver) -> None:
        self.stats["garbage_bytes"] += len(data)
        if data.strip():
            self.stats["lines"] += 1
            self.stats["rejects"] += 1
            self.stats["bad_frames"] += 1
            deliver(RejectEvent(f"serial:{self.url}", f"{len(data)} bytes of a broken sentence"))

    def close(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(2)
        if self.port is not None:
            self.port.close()


def open_sink(spec: str, ctx: TransportContext, *, arq: bool = True) -> SerialSink:
    """The board side: a loopback network URL is hosted here (the board is the device server),
    with short frames and retransmission (``arq``); any other URL gets plain sentences."""
    url, _ = split_spec(spec)
    if network_address(url) is not None:
        from .host import HostedPort
        return SerialSink(spec, ctx.site_id, port=cast(serial.SerialBase, HostedPort(url)), arq=arq)
    return SerialSink(spec, ctx.site_id)


def open_source(spec: str, ctx: TransportContext) -> SerialSource:
    return SerialSource(spec, ctx.site_id)
