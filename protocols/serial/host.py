"""The board side of a serial URL on the loopback: a port the board (the emulator) hosts.

A real roadside board on serial sits behind a serial device server: the station opens
``socket://HOST:PORT`` (raw TCP) or ``rfc2217://HOST:PORT`` (Telnet COM-port control, RFC 2217)
and reads what the board writes.  :class:`HostedPort` is that device server for an emulated
board: it listens on 127.0.0.1 only, takes one client at a time (the station), and a write waits
(bounded) until a client is there.  For ``rfc2217://`` the Telnet and COM-port negotiation is
pyserial's own :class:`serial.rfc2217.PortManager` (the client's baud-rate and line settings
are accepted and ignored: the "wire" is the TCP stream), data bytes are IAC-escaped by it.
What the client sends back (the station's acknowledgements, protocols.serial.arq) goes to
:attr:`HostedPort.on_receive`.
"""
from __future__ import annotations

import socket
import threading
from collections.abc import Callable
from typing import Any

import serial
import serial.rfc2217
from serial.urlhandler.protocol_loop import Serial as LoopSerial

from protocols.serial_url import LOOPBACK, network_address


class _Writer:
    """What PortManager calls to answer the client's negotiation."""

    def __init__(self, conn: socket.socket, lock: threading.Lock):
        self.conn, self.lock = conn, lock

    def write(self, data: bytes) -> None:
        with self.lock:
            try:
                self.conn.sendall(data)
            except OSError:
                pass


class _NegotiatedPort(LoopSerial):  # type: ignore[misc]
    """The "serial port" behind PortManager: settings land here and are ignored.  pyserial's
    client ends its opening by purging its receive buffer, then the transmit buffer (RFC 2217
    PURGE-DATA, in that order): data arriving before the first purge would be thrown away by
    the client, so writes wait for the second request (the first is done by then)."""

    def __init__(self, ready: threading.Event):
        self.ready = ready
        self.armed = False
        super().__init__("loop://")     # opening purges too: not the client's request
        self.armed = True

    def reset_output_buffer(self) -> None:
        super().reset_output_buffer()
        if self.armed:
            self.ready.set()


class HostedPort:
    """A listening serial endpoint with the part of pyserial's port interface a sink uses."""

    def __init__(self, url: str, *, connect_timeout_s: float = 60.0):
        addr = network_address(url)
        if addr is None or addr[1] not in LOOPBACK or not 0 < addr[2] < 65536:
            raise serial.SerialException(f"{url!r}: not a loopback socket:// or rfc2217:// URL")
        self.url = url
        self.rfc2217 = addr[0] == "rfc2217"
        self.timeout_s = connect_timeout_s
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._srv.bind(("127.0.0.1", addr[2]))
        self._srv.listen(1)
        self._lock = threading.Lock()
        self._ready = threading.Condition()
        self._conn: socket.socket | None = None
        self._pm: Any = None
        self._closed = False
        self.stats = {"connections": 0, "bytes": 0, "received_bytes": 0}
        #: the client's data bytes (the reverse direction: the station's ACKs and NAKs,
        #: protocols.serial.arq), called from the reader thread; None: ignored
        self.on_receive: Callable[[bytes], None] | None = None
        threading.Thread(target=self._accept, name=f"serial-host-{addr[2]}", daemon=True).start()

    def _accept(self) -> None:
        while not self._closed:
            try:
                conn, _ = self._srv.accept()
            except OSError:
                return
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            pm = None
            if self.rfc2217:
                negotiated = threading.Event()
                pm = serial.rfc2217.PortManager(_NegotiatedPort(negotiated), _Writer(conn, self._lock))
                threading.Thread(target=self._read, args=(conn, pm), daemon=True).start()
                if not negotiated.wait(10.0):     # not an RFC 2217 client
                    conn.close()
                    continue
            else:
                threading.Thread(target=self._read, args=(conn, None), daemon=True).start()
            with self._ready:
                old, self._conn, self._pm = self._conn, conn, pm
                self.stats["connections"] += 1
                self._ready.notify_all()
            if old is not None:
                old.close()

    def _read(self, conn: socket.socket, pm: Any) -> None:
        """The client's bytes: negotiation for RFC 2217 (answered by PortManager, which hands
        back the data bytes, IAC-unescaped), the data to ``on_receive``."""
        while True:
            try:
                data = conn.recv(4096)
            except OSError:
                data = b""
            if not data:
                with self._ready:
                    if self._conn is conn:
                        self._conn = None
                return
            if pm is not None:
                data = b"".join(pm.filter(data))
            if data:
                self.stats["received_bytes"] += len(data)
                if self.on_receive is not None:
                    self.on_receive(data)

    def write(self, data: bytes) -> int:
        with self._ready:
            if self._conn is None and not self._ready.wait_for(lambda: self._conn is not None or self._closed,
                                                                 self.timeout_s):
                raise serial.SerialTimeoutException(f"{self.url}: no client connected within {self.timeout_s:g} s")
            conn, pm = self._conn, self._pm
        if conn is None:
            raise serial.SerialException(f"{self.url}: closed")
        payload = b"".join(pm.escape(data)) if pm is not None else data
        with self._lock:
            try:
                conn.sendall(payload)
            except OSError as exc:
                raise serial.SerialException(f"{self.url}: client gone ({exc})") from None
        self.stats["bytes"] += len(data)
        return len(data)

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._closed = True
        with self._ready:
            self._ready.notify_all()
            conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.shutdown(socket.SHUT_WR)     # the client reads to the end, then sees EOF
            except OSError:
                pass
            conn.close()
        self._srv.close()
