"""Write ``protocols/can/wim.dbc`` with cantools from the identifier plan and the signal layouts below.

The DBC is the contract with everything outside this repository (bus analysers, python-can
logs decoded with cantools, real board firmware); it is checked in, and a test fails if it
drifts from this generator.  Regenerate with::

    python -m protocols.can.dbcgen > protocols/can/wim.dbc

A DBC lists concrete identifiers, so every node-addressed message appears once per node
(``Heartbeat_N01`` .. ``Heartbeat_N31``): tools without identifier masks decode every frame.
"""
from __future__ import annotations

import sys
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from cantools.database.can import Database, Message, Node, Signal
from cantools.database.can.formats.dbc import DbcSpecifics
from cantools.database.can.formats.dbc.dbc_attribute import DbcAttribute
from cantools.database.can.formats.dbc.dbc_attribute_definition import DbcAttributeDefinition
from cantools.database.conversion import BaseConversion

from .ids import KINDS, MAX_NODE, FrameKind, message_name


@dataclass(frozen=True)
class Sig:
    name: str
    start: int
    length: int
    signed: bool = False
    factor: float = 1.0
    offset: float = 0.0
    minimum: float | None = None
    maximum: float | None = None
    unit: str = ""
    comment: str = ""
    choices: tuple[tuple[int, str], ...] = ()

    def bounds(self) -> tuple[float, float]:
        """Physical range of the raw range (integers stay exact: a 64-bit signal's maximum is
        2**64 - 1, which a float would round up to 2**64)."""
        if self.signed:
            lo, hi = -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        else:
            lo, hi = 0, (1 << self.length) - 1

        def phys(raw: int) -> float:
            if self.factor == 1 and self.offset == 0:
                return raw
            v = raw * self.factor + self.offset
            return int(v) if float(v).is_integer() else round(v, 10)
        return (self.minimum if self.minimum is not None else phys(lo),
                self.maximum if self.maximum is not None else phys(hi))


_E2E = (Sig("Crc", 0, 8, comment="CRC-8 SAE J1850 over the frame id (2 bytes LE) and bytes 1..7"),
        Sig("Counter", 8, 4, comment="alive counter, +1 per frame of this identifier, mod 16"))
_CHANNEL4 = Sig("Channel", 12, 4, comment="channel (sample stream) of the board")

COMMANDS = ((1, "START"), (2, "STOP"), (3, "ZERO"), (4, "SET_GAIN"))
ACK_RESULTS = ((0, "OK"), (1, "REJECTED"), (2, "UNSUPPORTED"), (3, "BUSY"))
STATES = ((0, "BOOT"), (4, "STOPPED"), (5, "OPERATIONAL"), (127, "PRE_OPERATIONAL"))

_COMMAND = _E2E + (
    Sig("Command", 16, 8, choices=COMMANDS),
    Sig("Channel", 24, 8, comment="channel the command applies to; 255 = every channel"),
    Sig("Gain", 32, 24, factor=1e-6, unit="1", comment="SET_GAIN: new gain factor"),
    Sig("Token", 56, 8, comment="chosen by the station, echoed in CommandAck"),
)

_PAYLOAD = tuple(Sig(f"Payload{i}", 24 + 64 * i, 64 if i < 7 else 40,
                     comment="transfer bytes, little-endian") for i in range(8))
_FRAGMENT = (Sig("Xfer", 0, 8, comment="transfer counter on this identifier, mod 256"),
             Sig("Frag", 8, 16, comment="fragment index within the transfer, from 0")) + _PAYLOAD

LAYOUTS: dict[str, tuple[Sig, ...]] = {
    "BoardCommandAll": _COMMAND,
    "BoardCommand": _COMMAND,
    "AxleEvent": _E2E + (
        _CHANNEL4,
        Sig("TimeUs", 16, 32, unit="us", comment="site time of the peak, microseconds mod 2**32"),
        Sig("Peak", 48, 16, signed=True, unit="count", comment="peak amplitude above baseline, ADC counts"),
    ),
    "CommandAck": _E2E + (
        Sig("Command", 16, 8, choices=COMMANDS),
        Sig("Channel", 24, 8),
        Sig("Result", 32, 8, choices=ACK_RESULTS),
        Sig("Token", 56, 8),
    ),
    "SampleFragment": _FRAGMENT,
    "FmCounter": _E2E + (
        _CHANNEL4,
        Sig("Count", 16, 28, unit="cycles", comment="divided oscillator cycles counted during the gate"),
        Sig("Gate", 44, 16, factor=1e-5, unit="s", comment="gate time, 10 us steps"),
        Sig("Dac", 60, 4, comment="drift-loop counter driving the DAC (V = 15 - 2*count)"),
    ),
    "Temperature": _E2E + (
        _CHANNEL4,
        Sig("SensorTemp", 16, 16, signed=True, factor=0.01, unit="degC"),
        Sig("BoardTemp", 32, 16, signed=True, factor=0.01, unit="degC"),
        Sig("Humidity", 48, 8, factor=0.5, maximum=100, unit="%"),
    ),
    "BoardStatus": _E2E + (
        Sig("Status", 16, 16, comment="SampleBlock STATUS_* bits: 1 saturated, 2 self-test fail, 4 overrun, 8 warm-up"),
        Sig("TxErrors", 32, 8, comment="CAN transmit error counter"),
        Sig("RxErrors", 40, 8, comment="CAN receive error counter"),
        Sig("Overruns", 48, 8, comment="blocks lost on the board since the last status, saturating"),
        Sig("TxQueue", 56, 8, comment="frames waiting in the transmit queue"),
    ),
    "Heartbeat": _E2E + (
        Sig("State", 16, 8, choices=STATES),
        Sig("UptimeS", 24, 32, unit="s"),
        Sig("Streams", 56, 4, comment="sample streams the board publishes"),
    ),
    "SimTransfer": _FRAGMENT,
    # CANopen (CiA 301): SYNC with its counter (object 1019h > 1), TIME as TIME_OF_DAY
    "Sync": (Sig("SyncCounter", 0, 8, minimum=1, maximum=240,
                 comment="SYNC counter, 1 .. the overflow value (240 here), then 1 again"),),
    "Time": (Sig("Ms", 0, 28, maximum=86_399_999, unit="ms", comment="milliseconds after midnight (UTC)"),
             Sig("Days", 32, 16, unit="d", comment="days since 1984-01-01")),
    "SyncStamp": _E2E + (
        Sig("SyncCounter", 16, 8, minimum=1, maximum=240, comment="the counter of the SYNC this stamp belongs to"),
        Sig("MasterTimeNs", 32, 64, unit="ns",
            comment="time master's clock at the end of that SYNC frame, ns since the Unix epoch"),
    ),
    "SyncLatch": _E2E + (
        Sig("SyncCounter", 16, 8, minimum=1, maximum=240, comment="the counter of the SYNC latched"),
        Sig("BoardTimeNs", 32, 64, unit="ns",
            comment="the board's clock when that SYNC arrived, ns since the Unix epoch (board time)"),
    ),
}

#: nominal cycle of the periodic frames (ms), written as GenMsgCycleTime
CYCLE_MS = {"Heartbeat": 1000, "BoardStatus": 1000, "Temperature": 10000, "Time": 1000,
            # nominal SYNC cycle (the site's sync_period_s sets the real one, docs/clocks.md)
            "Sync": 250, "SyncStamp": 250, "SyncLatch": 250}


def _boards() -> list[str]:
    return [f"BOARD{n:02d}" for n in range(1, MAX_NODE + 1)]


def _nodes() -> list[str]:
    return ["STATION", "EMULATOR"] + _boards() + ["TIMEMASTER"]


def _endpoints(kind: FrameKind, node: int) -> tuple[str, list[str]]:
    board = f"BOARD{node:02d}" if node else "Vector__XXX"
    if kind.sender == "station":
        return "STATION", [board] if kind.addressing == "node" else _boards()
    if kind.sender == "master":
        return "TIMEMASTER", ["STATION"] + _boards()
    if kind.sender == "emulator":
        return "EMULATOR", ["STATION"]
    return board, ["STATION"]


def _signal(s: Sig, receivers: list[str], comment: bool) -> Signal:
    lo, hi = s.bounds()
    return Signal(s.name, s.start, s.length, byte_order="little_endian", is_signed=s.signed,
                  conversion=BaseConversion.factory(scale=s.factor, offset=s.offset,
                                                    choices=OrderedDict(s.choices) if s.choices else None),
                  minimum=lo, maximum=hi, unit=s.unit or None, receivers=receivers,
                  comment=(s.comment or None) if comment else None)


def _definitions() -> OrderedDict[str, Any]:
    frame_formats = ["StandardCAN", "ExtendedCAN", "reserved", "J1939PG"] + ["reserved"] * 10 + [
        "StandardCAN_FD", "ExtendedCAN_FD"]
    defs: OrderedDict[str, Any] = OrderedDict()
    defs["BusType"] = DbcAttributeDefinition("BusType", default_value="CAN FD", type_name="STRING")
    defs["VFrameFormat"] = DbcAttributeDefinition("VFrameFormat", default_value="StandardCAN", kind="BO_",
                                                  type_name="ENUM", choices=frame_formats)
    defs["CANFD_BRS"] = DbcAttributeDefinition("CANFD_BRS", default_value="0", kind="BO_", type_name="ENUM",
                                               choices=["0", "1"])
    defs["GenMsgCycleTime"] = DbcAttributeDefinition("GenMsgCycleTime", default_value=0, kind="BO_",
                                                     type_name="INT", minimum=0, maximum=65535)
    return defs


def database() -> Database:
    """The whole CAN plan as a cantools database (what ``wim.dbc`` is written from)."""
    defs = _definitions()
    messages: list[Message] = []
    for kind in KINDS:
        layout = LAYOUTS[kind.name]
        for fid in kind.ids():
            node = (fid >> 2) & 0x1F if kind.addressing == "stream" else (fid - kind.base if kind.addressing == "node" else 0)
            sender, receivers = _endpoints(kind, node)
            first = fid == kind.ids()[0]           # signal comments once per kind, as before
            attrs: OrderedDict[str, Any] = OrderedDict()
            if kind.fd:
                attrs["CANFD_BRS"] = DbcAttribute(1, defs["CANFD_BRS"])
            messages.append(Message(fid, message_name(fid), kind.length,
                                    [_signal(s, receivers, first) for s in layout],
                                    comment=kind.comment, senders=[sender], cycle_time=CYCLE_MS.get(kind.name),
                                    is_fd=kind.fd, dbc_specifics=DbcSpecifics(attributes=attrs), strict=True))
    attrs = OrderedDict([("BusType", DbcAttribute("CAN FD", defs["BusType"]))])
    return Database(messages=messages, nodes=[Node(n) for n in _nodes()], version="wim-can 1",
                    dbc_specifics=DbcSpecifics(attributes=attrs, attribute_definitions=defs), strict=True)


def generate() -> str:
    """The text of ``wim.dbc``, written by cantools."""
    return database().as_dbc_string().replace("\r\n", "\n")     # LF: a text file in git


if __name__ == "__main__":
    sys.stdout.write(generate())
