"""Serial report format of the FM-counter (capacitive strip) board.

The FM board (physics brief §9) counts its divided oscillator during a gate; the frequency is
``count / gate``.  Over a serial line it reports in NMEA-0183-style ASCII sentences, one per
line, so any terminal shows them and any line-oriented client parses them::

    $WIMFM,<board>,<ch>,<seq>,<t_us>,<gate_us>,<count>,<dac>,<status>*HH<CR><LF>
    $WIMBK,<lane>,<base64 wire-v1 sample block>*HH<CR><LF>
    $WIMJS,<stream>,<base64 json>*HH<CR><LF>       (emulator only: truth documents)
    $WIMCT,<kind>,<base64 json>*HH<CR><LF>         (emulator only: run control, e.g. eos)

``WIMFM`` — one counter reading: board (sensor) id; channel; per-board reading counter (u32,
wraps); site time at the end of the gate in microseconds since the Unix epoch; gate length in
microseconds; cycles counted; the drift-loop counter (0..15) that drives the DAC; the board's
status bits in hex (SampleBlock ``STATUS_*``).

``WIMBK`` — a whole sample block of the board's frequency stream (the station's input), in
the wire v1 encoding (its own CRC-32 inside), base64.  A 0.1 s block of a 1 kHz int32 stream is
about 550 characters: 115200 baud carries it with room to spare.

``*HH`` is the XOR of every character between ``$`` and ``*``, as two upper-case hex digits.
"""
from __future__ import annotations

import base64
import binascii
import json
from dataclasses import dataclass
from typing import Any

from protocols.errors import PayloadError
from protocols.payloads.sample_block import SampleBlock, decode_wire, encode_wire

MAX_LINE = 400_000       # a 65535-sample int32 block in base64, with room
_ID_OK = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.-")


def _cs(body: str) -> str:
    c = 0
    for b in body.encode("ascii"):
        c ^= b
    return f"{c:02X}"


def sentence(fields: list[str]) -> bytes:
    body = ",".join(fields)
    return f"${body}*{_cs(body)}\r\n".encode("ascii")


def _check_id(text: str, what: str) -> str:
    if not text or not set(text) <= _ID_OK:
        raise PayloadError(f"{what} {text!r}: letters, digits, '_', '.', '-' only")
    return text


@dataclass(frozen=True)
class FmReading:
    board: str
    channel: int
    seq: int
    t_us: int
    gate_us: int
    count: int
    dac: int
    status: int = 0

    @property
    def frequency_hz(self) -> float:
        return self.count / (self.gate_us * 1e-6)


@dataclass(frozen=True)
class BlockReport:
    lane: int
    block: SampleBlock


@dataclass(frozen=True)
class DocReport:
    control: bool
    name: str
    payload: bytes


Report = FmReading | BlockReport | DocReport


def encode_reading(r: FmReading) -> bytes:
    if not (0 <= r.channel < 16 and 0 <= r.seq < 2**32 and r.gate_us > 0 and r.count >= 0 and 0 <= r.dac < 16
            and 0 <= r.status < 2**16):
        raise PayloadError(f"FM reading out of range: {r}")
    return sentence(["WIMFM", _check_id(r.board, "board"), str(r.channel), str(r.seq), str(r.t_us),
                     str(r.gate_us), str(r.count), str(r.dac), f"{r.status:04X}"])


def encode_block(lane: int, block: SampleBlock) -> bytes:
    return sentence(["WIMBK", str(int(lane)), base64.b64encode(encode_wire(block)).decode()])


def encode_doc(name: str, payload: dict[str, Any], control: bool = False) -> bytes:
    data = json.dumps(payload, separators=(",", ":")).encode()
    return sentence(["WIMCT" if control else "WIMJS", _check_id(name, "stream"), base64.b64encode(data).decode()])


def parse(line: bytes | str) -> Report:
    """Parse one sentence; :class:`PayloadError` on anything malformed."""
    if isinstance(line, bytes):
        if len(line) > MAX_LINE:
            raise PayloadError(f"serial line of {len(line)} bytes is too long")
        try:
            line = line.decode("ascii")
        except UnicodeDecodeError as exc:
            raise PayloadError("serial line: not ASCII") from exc
    line = line.strip("\r\n")
    if not line.startswith("$") or len(line) < 4 or line[-3] != "*":
        raise PayloadError(f"serial line {line[:40]!r}: not a $...*HH sentence")
    body, cs = line[1:-3], line[-2:]
    if _cs(body) != cs.upper():
        raise PayloadError(f"serial line {line[:40]!r}: checksum {cs} != {_cs(body)}")
    return parse_body(body)


def body_of(line: bytes) -> str:
    """The text between ``$`` and ``*`` of a sentence this module made (what an ARQ frame
    carries: protocols.serial.arq checks each fragment with its own CRC-16)."""
    return line[1:-5].decode("ascii")


def parse_body(body: str) -> Report:
    """Parse the text of a sentence between ``$`` and ``*`` (checksum already checked)."""
    f = body.split(",")
    try:
        if f[0] == "WIMFM":
            if len(f) != 9:
                raise PayloadError(f"WIMFM: {len(f) - 1} fields, expected 8")
            r = FmReading(_check_id(f[1], "board"), int(f[2]), int(f[3]), int(f[4]), int(f[5]), int(f[6]),
                          int(f[7]), int(f[8], 16))
            encode_reading(r)     # range check
            return r
        if f[0] == "WIMBK" and len(f) == 3:
            return BlockReport(int(f[1]), decode_wire(base64.b64decode(f[2], validate=True)))
        if f[0] in {"WIMJS", "WIMCT"} and len(f) == 3:
            payload = base64.b64decode(f[2], validate=True)
            json.loads(payload)
            return DocReport(f[0] == "WIMCT", _check_id(f[1], "stream"), payload)
    except (ValueError, binascii.Error) as exc:
        if isinstance(exc, PayloadError):
            raise
        raise PayloadError(f"{f[0]}: {exc}") from exc
    raise PayloadError(f"serial line: unknown sentence {f[0]!r} with {len(f) - 1} fields")
