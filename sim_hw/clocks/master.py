"""The boards' clocks applied to their blocks, and the site's time master.

:class:`SiteClocks` sits between the virtual site and the transports (``sim_hw.runner``,
``wim.inprocess``): each step it re-stamps every block with its board's clock (t0 from the
board's sample counter, so exact in board time) and runs the time master's exchanges with every
board that fall in the step, as the sync reports the boards send (``protocols.clock_sync``).
The true clock states go on the truth stream ``truth/clocks`` (zenoh ``wim/<site>/truth/clocks``),
which the station never subscribes to.  Delays and jitters are drawn from one seeded generator,
so a run is repeatable.

With ``sync_protocol = "sync"`` the boards on CAN take the CANopen way (:meth:`SiteClocks.canopen`):
on each bus the master's SYNC every ``sync_period_s`` goes through the bus's arbitration model
like every frame, the master stamps the SYNC's end on the bus and each board latches its own
clock then (plus its interrupt jitter) and answers with its latch frame; a TIME frame every
``time_period_s``.  Boards on other links send the JSON report of the same pair.
"""
from __future__ import annotations

import dataclasses
import threading
import zlib
from collections.abc import Collection, Iterable
from typing import Any, Protocol

import numpy as np

from protocols.clock_sync import STREAM
from protocols.errors import ConfigError
from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import SiteConfig

from .config import ClocksSim
from .oscillator import Oscillator

#: the truth stream of the clock states (never sent to the station)
TRUTH_STREAM = "truth/clocks"


class CanopenBus(Protocol):
    """What the master needs of a CAN sink (:class:`protocols.transport.can_sink.CanSink`)."""

    board_offset_ns: Any

    def send_sync(self, ready_ns: int, latch: Any, *, stamp_delay_ns: int = ..., latch_delay_ns: int = ...) -> int: ...

    def send_time(self, t_ns: int) -> None: ...


class SiteClocks:
    def __init__(self, cfg: SiteConfig, clocks: ClocksSim):
        self.cfg = clocks
        self.start_ns = cfg.start_ns
        self.board_of = {ch: s.id for lane in cfg.lanes for s in lane.sensors for ch in s.channels}
        boards = [s.id for lane in cfg.lanes for s in lane.sensors]
        self.rng = np.random.default_rng([cfg.seed, zlib.crc32(b"clocks")])
        self.osc = {b: Oscillator(clocks.boards.get(b, clocks.default),
                                  np.random.default_rng([cfg.seed, zlib.crc32(b.encode())])) for b in boards}
        # exchanges staggered over one period, as a master polling its boards in turn would
        p = clocks.sync_period_s
        self.next_sync = {b: i * p / max(1, len(boards)) for i, b in enumerate(boards)}
        self.seq = dict.fromkeys(boards, 0)
        self.next_truth = 0.0
        self.temperature_c = 20.0
        self.offset_ns: dict[str, int] = {}          # channel -> its board's offset in the current step
        self.next_canopen = 0.0                       # the next SYNC (site time, s)
        self.next_time = 0.0                          # the next TIME frame
        self.boards_off: frozenset[str] = frozenset()   # boards not emulated (a foreign board answers)
        self.can_buses: list[CanopenBus] = []            # the CAN sinks the master sends SYNC on
        self.canopen_boards: frozenset[str] = frozenset()   # boards answering by CAN frames, no JSON report
        # a CAN sink's hold timer may place a SYNC (and read the latches) from its own thread
        self._lock = threading.Lock()

    def _ns(self, t_s: float) -> int:
        return self.start_ns + int(round(t_s * 1e9))

    def stamp(self, t_s: float, blocks: list[tuple[int, SampleBlock]], temperature_c: float
              ) -> list[tuple[int, SampleBlock]]:
        """The step's blocks (starting at true time ``t_s``) with each board's t0."""
        with self._lock:
            self.temperature_c = temperature_c
            for o in self.osc.values():
                o.advance(t_s, temperature_c)
        out = []
        for lane, b in blocks:
            board = self.board_of.get(b.channel)
            if board is None:
                out.append((lane, b))
                continue
            off_ns = int(round(self.osc[board].offset_s * 1e9))
            self.offset_ns[b.channel] = off_ns
            out.append((lane, dataclasses.replace(b, t0_ns=b.t0_ns + off_ns)))
        return out

    def _faulty(self, board: str, t: float) -> bool:
        return any(f.board == board and f.start_s <= t < f.start_s + f.duration_s for f in self.cfg.faults)

    def _delay(self) -> float:
        c = self.cfg
        return max(0.0, c.path_delay_s + (self.rng.normal(0.0, c.delay_jitter_s) if c.delay_jitter_s > 0 else 0.0))

    def channel_offset_ns(self, channel: str) -> int:
        """A channel's board clock minus the site clock in the current step (ns; 0 if unknown)."""
        return self.offset_ns.get(channel, 0)

    def latch(self, board: str, end_ns: int) -> int | None:
        """Board ``board``'s clock (ns) latched at a SYNC whose frame ended at site time ``end_ns``
        (its interrupt jitter included); None when it hears no master (a sync fault) or is off."""
        t = (end_ns - self.start_ns) * 1e-9
        o = self.osc.get(board)
        if o is None or board in self.boards_off or self._faulty(board, t):
            return None
        with self._lock:
            return self._ns(o.read_s(t, self.temperature_c))

    def links(self, sinks: dict[str, Any], board_transport: dict[str, str],
              boards_off: Collection[str] = ()) -> None:
        """The emulator's links (transport spec -> sink) and each board's transport: CAN sinks
        place board-time blocks at site time, and with ``sync_protocol = "sync"`` the boards on
        CAN answer the master's SYNC frames instead of sending JSON reports."""
        self.boards_off = frozenset(boards_off)
        self.can_buses = [sink for spec, sink in sinks.items() if spec.startswith("can:")]
        for bus in self.can_buses:
            self.attach(bus)
        if self.cfg.sync_protocol == "sync":
            self.canopen_boards = frozenset(b for b, t in board_transport.items() if t.startswith("can:"))

    def canopen(self, t_end_s: float, buses: Iterable[CanopenBus] | None = None) -> int:
        """CANopen SYNC (every ``sync_period_s``) and TIME (every ``time_period_s``) due before
        ``t_end_s`` on every bus; returns the SYNCs sent.  Call before the step's blocks are
        sent, so a SYNC competes in arbitration with the frames ready after it."""
        c = self.cfg
        if c.sync_protocol != "sync":
            return 0
        buses = list(self.can_buses if buses is None else buses)
        delay = int(round(c.turnaround_s * 1e9))
        n = 0
        while self.next_canopen < t_end_s:
            t = self.next_canopen
            self.next_canopen += c.sync_period_s
            for bus in buses:
                bus.send_sync(self._ns(t), self.latch, stamp_delay_ns=delay, latch_delay_ns=delay)
            n += 1
        while self.next_time < t_end_s:
            t = self.next_time
            self.next_time += c.time_period_s
            for bus in buses:
                bus.send_time(self._ns(t))
        return n

    def attach(self, bus: CanopenBus) -> None:
        """A CAN sink whose blocks are stamped in board time: place them on the bus at site time."""
        bus.board_offset_ns = self.channel_offset_ns

    def reports(self, t_end_s: float, skip: Collection[str] | None = None) -> list[tuple[str, dict[str, Any]]]:
        """(board, sync report) of every exchange the master completes before ``t_end_s``;
        none for the boards in ``skip`` (default: those on CAN with CANopen SYNC, :meth:`canopen`)."""
        c = self.cfg
        skip = self.canopen_boards if skip is None else skip
        out: list[tuple[str, dict[str, Any]]] = []
        if c.sync_protocol == "none":
            return out
        temp = self.temperature_c
        for board, o in self.osc.items():
            if board in skip:
                continue
            while self.next_sync[board] + 0.01 < t_end_s:
                tm = self.next_sync[board]
                self.next_sync[board] += c.sync_period_s
                if self._faulty(board, tm):
                    continue
                seq = self.seq[board]
                self.seq[board] = (seq + 1) & 0xFFFFFFFF
                if c.sync_protocol == "ptp":
                    t1 = o.read_s(tm, temp)
                    t2 = tm + self._delay()
                    t3 = t2 + c.turnaround_s
                    t4 = o.read_s(t3 + self._delay(), temp)
                    doc = {"board": board, "kind": "ptp", "seq": seq, "t1": self._ns(t1), "t2": self._ns(t2),
                           "t3": self._ns(t3), "t4": self._ns(t4)}
                else:   # CANopen SYNC + the master's time stamp of it: both stamp the same frame end
                    doc = {"board": board, "kind": "sync", "seq": seq, "master_ns": self._ns(tm),
                           "board_ns": self._ns(o.read_s(tm, temp))}
                out.append((board, doc))
        return out

    def truth(self, t_s: float) -> list[dict[str, Any]]:
        """The true clock states, every ``truth_period_s`` (for the truth topic only)."""
        out = []
        while self.next_truth <= t_s:
            t = self.next_truth
            self.next_truth += self.cfg.truth_period_s
            out.append({"time_ns": self._ns(t), "boards": {
                b: {"offset_s": o.offset_at(t, self.temperature_c), "drift_ppm": o.drift_ppm(self.temperature_c),
                    "temperature_c": self.temperature_c} for b, o in self.osc.items()}})
        return out


def check_canopen_load(cfg: SiteConfig, clocks: ClocksSim) -> None:
    """:class:`ConfigError` naming the bus if the CANopen time frames push a CAN bus over its
    budget (the site file's own check cannot count them: their period is set here)."""
    if not clocks.enabled or clocks.sync_protocol != "sync" or cfg.can is None:
        return
    from protocols.can.busload import bus_load, canopen_sync_flows, site_bus_loads
    from protocols.can.plan import build_plans
    plans = build_plans(cfg)
    for name, load in site_bus_loads(cfg).items():
        extra = bus_load(name, cfg.can.buses[name], load.budget,
                         canopen_sync_flows(plans[name], clocks.sync_period_s, clocks.time_period_s)).load
        if load.load + extra > load.budget:
            raise ConfigError(f"can bus {name!r}: CANopen SYNC every {clocks.sync_period_s:g} s adds "
                              f"{100 * extra:.1f} % to {100 * load.load:.1f} %, over the budget of "
                              f"{100 * load.budget:.0f} %; lengthen [sim.clocks] sync_period_s or raise the bit rates")


def site_clocks(cfg: SiteConfig, clocks: ClocksSim) -> SiteClocks | None:
    """The site's clocks, or None when the boards run from the ideal site clock."""
    if not clocks.enabled:
        return None
    check_canopen_load(cfg, clocks)
    return SiteClocks(cfg, clocks)


def stream_of(board: str) -> str:
    """The json stream a board's sync report goes on (zenoh key ``wim/<site>/sync/<board>``)."""
    return f"{STREAM}/{board}"
