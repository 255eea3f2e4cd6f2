"""CAN identifier plan: which 11-bit identifier every frame of the system uses.

CAN arbitrates on the identifier (the lowest value wins the bus), so the plan *is* the
priority order.  Frames are grouped by function, highest priority first::

    0x000            BoardCommandAll      station -> every board (start/stop/zero/set gain)
    0x001..0x01F     BoardCommand_Nnn     station -> board nn
    0x080            Sync                 time master -> all, CANopen SYNC (CiA 301, COB-ID 80h)
    0x080 + nn       AxleEvent_Nnn        board -> station, time-critical trigger/axle event
    0x0C0            SyncStamp            time master -> all, when the last SYNC was sent (1013h)
    0x0C0 + nn       SyncLatch_Nnn        board -> station, its clock when that SYNC arrived
    0x100            Time                 time master -> all, CANopen TIME (COB-ID 100h)
    0x100 + nn       CommandAck_Nnn       board -> station, answer to a command
    0x200 | nn<<2 | c  SampleFragment_Nnn_Cc  board -> station, CAN FD 64 bytes + BRS, one
                                          sample stream (channel c of board nn)
    0x300 + nn       FmCounter_Nnn        board -> station, FM counter reading
    0x380 + nn       Temperature_Nnn      board -> station
    0x400 + nn       BoardStatus_Nnn      board -> station, status bits and error counters
    0x700 + nn       Heartbeat_Nnn        board -> station (CANopen-style 0x700 + node)
    0x7F8 + k        SimTransfer_Kk       emulator -> station only: truth documents and run
                                          control, fragmented like samples, lowest priority

Node numbers ``nn`` are 1..31 (5 bits) per bus; node 0 is the station.  A board has up to 4
sample streams (2 bits).  Commands outrank everything because a stop must get through a
saturated bus; axle events outrank samples because their value is their timing; samples
outrank slow housekeeping; the emulator-only side channel never disturbs real traffic.

Sync and Time are CANopen's own objects at their default COB-IDs, so a CANopen analyser reads
them; they carry no E2E bytes (``FrameKind.e2e`` False: their layouts are the standard's).
SyncStamp and SyncLatch are this plan's (docs/clocks.md).

Standard (11-bit) identifiers only: an extended identifier costs 20 more arbitration bits per
frame at the slow nominal bit rate, about 10 % of a 64-byte CAN FD frame at 500 kbit/s.

This module imports nothing heavy: the site configuration validates node plans with it.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

MAX_NODE = 31
STREAMS_PER_NODE = 4
MAX_SIM_SENDERS = 8
STATION_NODE = 0

Addressing = Literal["broadcast", "node", "stream", "sim"]
Sender = Literal["station", "board", "emulator", "master"]


@dataclass(frozen=True)
class FrameKind:
    """One function of the plan: a contiguous block of identifiers."""

    name: str            # message-name stem in the DBC
    base: int            # first identifier of the block
    addressing: Addressing
    sender: Sender
    fd: bool             # CAN FD frame (with bit-rate switch) or classic
    length: int          # payload bytes (DLC-coded length)
    comment: str
    e2e: bool = True     # CRC-8 and alive counter in bytes 0..1 (False: CANopen's own layouts)

    def ids(self) -> list[int]:
        """Every identifier this kind can use."""
        if self.addressing == "broadcast":
            return [self.base]
        if self.addressing == "node":
            return [self.base + n for n in range(1, MAX_NODE + 1)]
        if self.addressing == "stream":
            return [self.base | n << 2 | c for n in range(1, MAX_NODE + 1) for c in range(STREAMS_PER_NODE)]
        return [self.base + k for k in range(MAX_SIM_SENDERS)]


KINDS: tuple[FrameKind, ...] = (
    FrameKind("BoardCommandAll", 0x000, "broadcast", "station", False, 8,
              "Command to every board of the bus: start, stop, zero, set gain."),
    FrameKind("BoardCommand", 0x000, "node", "station", False, 8,
              "Command to one board: start, stop, zero, set gain."),
    FrameKind("Sync", 0x080, "broadcast", "master", False, 1,
              "CANopen SYNC (CiA 301): the time master's cycle; the counter runs 1..240.", e2e=False),
    FrameKind("AxleEvent", 0x080, "node", "board", False, 8,
              "Trigger/axle event detected on the board: time of the peak and its amplitude."),
    FrameKind("SyncStamp", 0x0C0, "broadcast", "master", True, 12,
              "The time master's high-resolution time stamp of the SYNC with this counter (object 1013h "
              "semantics, ns since the Unix epoch): when that SYNC's frame ended on the bus."),
    FrameKind("SyncLatch", 0x0C0, "node", "board", True, 12,
              "A board's clock latched when the SYNC with this counter arrived (ns since the Unix epoch, "
              "board time)."),
    FrameKind("Time", 0x100, "broadcast", "master", False, 6,
              "CANopen TIME (CiA 301): TIME_OF_DAY, ms after midnight and days since 1984-01-01.", e2e=False),
    FrameKind("CommandAck", 0x100, "node", "board", False, 8,
              "Answer of a board to a command."),
    FrameKind("SampleFragment", 0x200, "stream", "board", True, 64,
              "One fragment of a sample-block transfer (see docs/can.md): transfer counter, "
              "fragment index, 61 payload bytes."),
    FrameKind("FmCounter", 0x300, "node", "board", False, 8,
              "FM capacitance board: oscillator cycles counted in one gate, gate time, drift-loop DAC count."),
    FrameKind("Temperature", 0x380, "node", "board", False, 8,
              "Temperature of the sensor/pavement and of the board electronics."),
    FrameKind("BoardStatus", 0x400, "node", "board", False, 8,
              "Board status bits (SampleBlock STATUS_*), error counters, transmit queue."),
    FrameKind("Heartbeat", 0x700, "node", "board", False, 8,
              "Board alive and its state, once a second."),
    FrameKind("SimTransfer", 0x7F8, "sim", "emulator", True, 64,
              "Emulator-only side channel (truth documents, run control), fragmented like "
              "sample blocks. Never sent by real boards."),
)

KIND_BY_NAME = {k.name: k for k in KINDS}


def check_plan(kinds: Iterable[FrameKind] = KINDS) -> None:
    """Raise ``ValueError`` if two kinds share an identifier or one leaves the 11-bit range.

    Run at import time: a plan edit that collides fails every test and every program at once.
    """
    owner: dict[int, str] = {}
    for kind in kinds:
        for fid in kind.ids():
            if not 0 <= fid <= 0x7FF:
                raise ValueError(f"{kind.name}: identifier 0x{fid:X} is outside the 11-bit range")
            if fid in owner:
                raise ValueError(f"identifier 0x{fid:03X} used by both {owner[fid]} and {kind.name}")
            owner[fid] = kind.name


check_plan()


def _check_node(node: int) -> None:
    if not 1 <= node <= MAX_NODE:
        raise ValueError(f"node {node}: must be 1..{MAX_NODE}")


def node_frame_id(kind: str, node: int) -> int:
    """Identifier of a node-addressed frame (``AxleEvent``, ``Heartbeat``, ...)."""
    k = KIND_BY_NAME[kind]
    if k.addressing != "node":
        raise ValueError(f"{kind} is not node-addressed")
    _check_node(node)
    return k.base + node


def sample_frame_id(node: int, stream: int) -> int:
    """Identifier of the sample fragments of stream ``stream`` (0..3) of board ``node``."""
    _check_node(node)
    if not 0 <= stream < STREAMS_PER_NODE:
        raise ValueError(f"stream {stream}: must be 0..{STREAMS_PER_NODE - 1}")
    return KIND_BY_NAME["SampleFragment"].base | node << 2 | stream


def sim_frame_id(sender: int) -> int:
    """Identifier of the emulator side channel of sender ``sender`` (0..7)."""
    if not 0 <= sender < MAX_SIM_SENDERS:
        raise ValueError(f"sim sender {sender}: must be 0..{MAX_SIM_SENDERS - 1}")
    return KIND_BY_NAME["SimTransfer"].base + sender


@dataclass(frozen=True)
class ParsedId:
    kind: FrameKind
    node: int        # 0 for broadcast and sim frames
    index: int       # stream of a sample fragment, sender of a sim transfer, else 0


_BY_ID: dict[int, ParsedId] = {}
for _k in KINDS:
    for _fid in _k.ids():
        if _k.addressing == "stream":
            _BY_ID[_fid] = ParsedId(_k, (_fid >> 2) & 0x1F, _fid & 0x3)
        elif _k.addressing == "sim":
            _BY_ID[_fid] = ParsedId(_k, 0, _fid - _k.base)
        elif _k.addressing == "node":
            _BY_ID[_fid] = ParsedId(_k, _fid - _k.base, 0)
        else:
            _BY_ID[_fid] = ParsedId(_k, 0, 0)


def parse_frame_id(frame_id: int, is_extended: bool = False) -> ParsedId | None:
    """What a received identifier means, or None if the plan does not use it."""
    if is_extended:
        return None
    return _BY_ID.get(frame_id)


def message_name(frame_id: int) -> str:
    """DBC message name of a planned identifier."""
    p = _BY_ID[frame_id]
    if p.kind.addressing == "broadcast":
        return p.kind.name
    if p.kind.addressing == "stream":
        return f"{p.kind.name}_N{p.node:02d}_C{p.index}"
    if p.kind.addressing == "sim":
        return f"{p.kind.name}_K{p.index}"
    return f"{p.kind.name}_N{p.node:02d}"


def all_frame_ids() -> list[int]:
    return sorted(_BY_ID)
