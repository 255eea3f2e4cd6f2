"""Bus load: how much of a CAN bus's time a site's frames occupy.

Frame lengths follow ISO 11898-1:2015, with worst-case dynamic bit stuffing (one stuff bit
per 4 bits after the first, the figure used for schedulability budgets since Tindell and
Davis et al. 2007), so a budget computed here holds for any payload:

* classic, 11-bit id, n bytes: ``47 + 8n + floor((34 + 8n - 1)/4)`` bits
  (SOF, id 11, RTR, IDE, r0, DLC 4, data, CRC 15 stuffed; CRC delimiter, ACK 2, EOF 7, IFS 3).
* CAN FD, 11-bit id: arbitration phase ``SOF, id 11, RRS, IDE, FDF, res, BRS`` (17 bits) at the
  nominal rate; data phase ``ESI, DLC 4, data 8n`` with dynamic stuffing, then the stuff count
  (4), CRC-17 (n <= 16) or CRC-21 and its fixed stuff bits (6 or 7), at the data rate when BRS
  is set; CRC delimiter, ACK, ACK delimiter, EOF 7, IFS 3 (13 bits) at the nominal rate.
  Dynamic stuff bits: ``floor((17 + 5 + 8n - 1)/4)`` in all, ``floor((17 - 1)/4) = 4`` of them in
  the arbitration phase.

A site's bus carries, per board: its sample streams (block transfers cut into 64-byte
fragments, :mod:`protocols.can.transfer`), a heartbeat and a status frame once a second.
The load is the sum over frame flows of (frames per second x time per frame).

Only the standard library and this package's light modules at import: the site configuration
runs the budget check when it loads (python-can's DLC table is imported when a CAN FD frame is
first sized).  The site is typed structurally (:class:`CanSite`, :mod:`protocols.can.site_view`),
so this package does not import :mod:`protocols.site_config`, which imports it.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Literal

from . import transfer
from .config import CanBusConfig
from .dbcgen import CYCLE_MS
from .ids import node_frame_id
from .plan import BusPlan, build_plans
from .site_view import CanSite

Stuffing = Literal["worst", "none"]
_WIRE_HEADER = 25 + 4      # wire v1 header + CRC-32, without channel id and samples
CAN_FD_MAX = 64


def fd_length(n: int) -> int:
    """Payload bytes a CAN FD frame carrying ``n`` bytes occupies (DLC rounding, python-can's table)."""
    if not 0 <= n <= CAN_FD_MAX:
        raise ValueError(f"{n} bytes do not fit a CAN FD frame")
    from can.util import dlc2len, len2dlc  # python-can is heavy; the site config loads this module
    return dlc2len(len2dlc(n))


@dataclass(frozen=True)
class FrameBits:
    nominal: int     # bits at the arbitration bit rate (IFS included)
    data: int        # bits at the data bit rate (0 unless CAN FD with BRS)

    def seconds(self, bitrate: float, data_bitrate: float) -> float:
        return self.nominal / bitrate + (self.data / data_bitrate if self.data else 0.0)


def frame_bits(n: int, *, fd: bool, brs: bool = True, extended: bool = False,
               stuffing: Stuffing = "worst") -> FrameBits:
    """Bits of one data frame carrying ``n`` payload bytes."""
    if not fd:
        if not 0 <= n <= 8:
            raise ValueError(f"classic CAN frame of {n} bytes")
        region = (54 if extended else 34) + 8 * n        # SOF .. end of CRC, stuffed
        stuff = (region - 1) // 4 if stuffing == "worst" else 0
        return FrameBits(region + 13 + stuff, 0)
    n = fd_length(n)
    arb = 36 if extended else 17                          # SOF .. BRS
    dyn = 5 + 8 * n                                       # ESI, DLC, data
    total_stuff = (arb + dyn - 1) // 4 if stuffing == "worst" else 0
    arb_stuff = (arb - 1) // 4 if stuffing == "worst" else 0
    crc = 17 if n <= 16 else 21
    fixed = 6 if crc == 17 else 7
    data_phase = dyn + (total_stuff - arb_stuff) + 4 + crc + fixed
    nominal = arb + arb_stuff + 13
    if brs:
        return FrameBits(nominal, data_phase)
    return FrameBits(nominal + data_phase, 0)


@dataclass(frozen=True)
class FrameFlow:
    """A periodic flow of identical frames on a bus."""

    name: str            # e.g. "SampleFragment L1-A-left"
    frame_id: int
    payload: int         # bytes
    fd: bool
    rate_hz: float       # frames per second
    burst: int = 1       # frames released together each period (a block transfer)

    def frame_time(self, bitrate: float, data_bitrate: float) -> float:
        return frame_bits(self.payload, fd=self.fd, brs=self.fd).seconds(bitrate, data_bitrate)


@dataclass(frozen=True)
class FlowLoad:
    flow: FrameFlow
    frame_time_s: float
    load: float          # fraction of the bus's time


@dataclass(frozen=True)
class BusLoad:
    bus: str
    bitrate: int
    data_bitrate: int
    fd: bool
    budget: float
    flows: tuple[FlowLoad, ...]

    @property
    def load(self) -> float:
        return sum(f.load for f in self.flows)

    @property
    def frames_per_s(self) -> float:
        return sum(f.flow.rate_hz for f in self.flows)

    def dominant(self, k: int = 3) -> list[FlowLoad]:
        return sorted(self.flows, key=lambda f: -f.load)[:k]

    def describe(self) -> str:
        rates = f"{self.bitrate / 1e3:g} kbit/s" + (f" / {self.data_bitrate / 1e6:g} Mbit/s FD" if self.fd else " classic")
        dom = ", ".join(f"{f.flow.name} {100 * f.load:.1f} %" for f in self.dominant())
        return (f"can bus {self.bus!r} ({rates}): load {100 * self.load:.1f} % of budget {100 * self.budget:.0f} %; "
                f"dominant frames: {dom}")


def sample_itemsize(adc_bits: int, sensor_type: str = "", channel: str = "") -> int:
    """Bytes per sample of a channel, as the emulated boards publish it: ADC counts as int16
    up to 16 bits, else int32; a capacitive strip's frequency channel as float32 and its
    drift-loop ``.count`` channel as int16."""
    if channel.endswith(".count"):
        return 2
    if sensor_type == "capacitive_strip":
        return 4
    return 2 if adc_bits <= 16 else 4


def block_wire_bytes(channel: str, n_samples: int, itemsize: int) -> int:
    return _WIRE_HEADER + len(channel.encode()) + n_samples * itemsize


def site_flows(site: CanSite, bus: str, plan: BusPlan) -> list[FrameFlow]:
    """The frame flows one bus of a site carries (``plan`` from :func:`protocols.can.plan.build_plans`)."""
    block_s = site.block_s
    flows: list[FrameFlow] = []
    for sid, board in plan.boards.items():
        n = int(round(block_s * board.sample_rate_hz))
        for ch in board.channels or (sid,):
            body = block_wire_bytes(ch, n, sample_itemsize(board.adc_bits, board.sensor_type, ch))
            frames = transfer.fragment_count(body)
            flows.append(FrameFlow(f"SampleFragment {ch}", plan.sample_id(ch), transfer.FRAME_BYTES, True,
                                   frames / block_s, frames))
        for kind in ("Heartbeat", "BoardStatus"):
            flows.append(FrameFlow(f"{kind} {sid}", node_frame_id(kind, board.node), 8, False,
                                   1000.0 / CYCLE_MS[kind]))
    return flows


def canopen_sync_flows(plan: BusPlan, sync_period_s: float, time_period_s: float = 1.0) -> list[FrameFlow]:
    """The CANopen time frames of one bus (docs/clocks.md): per SYNC period a SYNC (classic, 1
    byte), the master's stamp and each board's latch (CAN FD, 12 bytes); a TIME (classic, 6
    bytes) per ``time_period_s``.  The site's sync period is the emulator's ``[sim.clocks]``
    setting, so the budget check of the site file does not see these; the emulator adds them
    (``sim_hw.clocks.master.check_canopen_load``)."""
    from .ids import KIND_BY_NAME
    rate = 1.0 / sync_period_s
    k = KIND_BY_NAME
    flows = [FrameFlow("Sync", k["Sync"].base, k["Sync"].length, False, rate),
             FrameFlow("SyncStamp", k["SyncStamp"].base, k["SyncStamp"].length, True, rate),
             FrameFlow("Time", k["Time"].base, k["Time"].length, False, 1.0 / time_period_s)]
    for sid, board in plan.boards.items():
        flows.append(FrameFlow(f"SyncLatch {sid}", node_frame_id("SyncLatch", board.node),
                               k["SyncLatch"].length, True, rate))
    return flows


def bus_load(name: str, bus_cfg: CanBusConfig, budget: float, flows: list[FrameFlow]) -> BusLoad:
    out = []
    for f in flows:
        t = f.frame_time(bus_cfg.bitrate, bus_cfg.data_bitrate)
        out.append(FlowLoad(f, t, f.rate_hz * t))
    return BusLoad(name, bus_cfg.bitrate, bus_cfg.data_bitrate, bus_cfg.fd, budget, tuple(out))


def site_bus_loads(site: CanSite) -> dict[str, BusLoad]:
    """Load of every CAN bus of a site (a SiteConfig with a ``can`` section)."""
    plans = build_plans(site)
    return {name: bus_load(name, site.can.buses[name], site.can.budget(name), site_flows(site, name, plan))
            for name, plan in plans.items()}


def check_site(site: CanSite) -> dict[str, BusLoad]:
    """Validate the CAN side of a site; raise ``ValueError`` naming the bus and what is wrong.

    Call from SiteConfig's model validator: an over-budget bus, a classic bus carrying sample
    streams, a sensor on an undeclared bus, too many boards on a bus.
    """
    loads = site_bus_loads(site)
    for name, load in loads.items():
        if not load.fd and any(f.flow.fd for f in load.flows):
            raise ValueError(f"can bus {name!r} is classic CAN but carries sample streams, which need CAN FD "
                             f"(set fd = true)")
        if load.load > load.budget:
            raise ValueError(load.describe().replace(" of budget", " exceeds its budget")
                             + "; raise the bit rates, split the bus or lower sample rates")
    return loads


class LoadMeter:
    """Live bus load from the frames seen, over a sliding window of bus time.

    Frame times use the same worst-case stuffing as the budget, so the live figure is directly
    comparable with the configured one.  ``t`` is the frame's timestamp (s).
    """

    def __init__(self, bitrate: int, data_bitrate: int, window_s: float = 1.0):
        self.bitrate = bitrate
        self.data_bitrate = data_bitrate
        self.window_s = window_s
        self._frames: deque[tuple[float, float]] = deque()
        self._busy = 0.0
        self._cache: dict[tuple[int, bool, bool, bool], float] = {}
        self.total_busy_s = 0.0
        self.first_t: float | None = None
        self.last_t: float | None = None

    def frame_time(self, n: int, fd: bool, brs: bool, extended: bool) -> float:
        key = (n, fd, brs, extended)
        t = self._cache.get(key)
        if t is None:
            t = self._cache[key] = frame_bits(n, fd=fd, brs=brs, extended=extended).seconds(self.bitrate, self.data_bitrate)
        return t

    def add(self, t: float, n: int, fd: bool, brs: bool, extended: bool = False) -> None:
        d = self.frame_time(n, fd, brs and fd, extended)
        self._frames.append((t, d))
        self._busy += d
        self.total_busy_s += d
        if self.first_t is None:
            self.first_t = t
        self.last_t = t if self.last_t is None else max(self.last_t, t)
        cut = self.last_t - self.window_s
        while self._frames and self._frames[0][0] < cut:
            self._busy -= self._frames.popleft()[1]

    @property
    def load(self) -> float:
        """Load over the last window (fraction)."""
        if self.first_t is None or self.last_t is None or self.last_t <= self.first_t:
            return 0.0
        span = min(self.window_s, self.last_t - self.first_t)
        return max(0.0, self._busy) / span

    @property
    def mean_load(self) -> float:
        if self.first_t is None or self.last_t is None or self.last_t <= self.first_t:
            return 0.0
        return self.total_busy_s / (self.last_t - self.first_t)


def required_data_bitrate(load: BusLoad, target: float) -> float | None:
    """Data bit rate at which the bus would sit at ``target`` load (None if the nominal phase alone exceeds it)."""
    nominal = sum(f.flow.rate_hz * frame_bits(f.flow.payload, fd=f.flow.fd, brs=f.flow.fd).nominal / load.bitrate
                  for f in load.flows)
    data_bits = sum(f.flow.rate_hz * frame_bits(f.flow.payload, fd=f.flow.fd, brs=f.flow.fd).data for f in load.flows)
    if nominal >= target:
        return None
    return math.ceil(data_bits / (target - nominal))
