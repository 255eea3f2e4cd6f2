"""CANopen SYNC/TIME on the CAN buses (issue 15): the frames of wim.dbc against known values, the
station's pairing of latches with stamps, the SYNC's place on the bus, and a short drifting-clocks
run over CAN whose offset estimates match the emulator's truth (docs/clocks.md)."""
from __future__ import annotations

import bisect
import json
from datetime import UTC, datetime
from typing import Any

import cantools
import pytest

from protocols.can.canopen import EPOCH_1984_NS, SyncPairer, next_sync_counter, time_of_day, time_of_day_ns
from protocols.can.codec import DBC_PATH, load_codec
from protocols.can.config import CanBusConfig
from protocols.can.decoder import FrameDecoder
from protocols.can.ids import node_frame_id
from protocols.can.plan import BoardNode, BusPlan
from protocols.clock_sync import parse_report
from protocols.errors import ConfigError, PayloadError
from protocols.payloads.events import JsonEvent, RejectEvent
from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import load_site_config
from protocols.transport.can_sink import CanSink
from sim_hw.can_loop import _Wire, can_site_events
from sim_hw.clocks.master import site_clocks
from sim_hw.site.site import VirtualSite
from sim_hw.truth.overlay import emulated
from station.driver import StationDriver
from station.outputs.base import NullSink
from station.pipeline import Station

SYNC, STAMP, TIME = 0x080, 0x0C0, 0x100
T0 = int(datetime(2026, 6, 1, 8, 0, 0, tzinfo=UTC).timestamp()) * 1_000_000_000


# ------------------------------------------------------------------ frames against known values
def test_time_of_day_of_a_known_date_in_the_dbc_layout():
    # 1984-01-01 is 441 763 200 s after the Unix epoch (14 years with 3 leap days)
    assert EPOCH_1984_NS == 441_763_200 * 10**9
    assert time_of_day(EPOCH_1984_NS) == {"Ms": 0, "Days": 0}
    t = T0 + 123_456_789                            # 2026-06-01T08:00:00.123456789Z
    tod = time_of_day(t)
    assert tod == {"Ms": 8 * 3_600_000 + 123, "Days": 15492}   # days from 1984-01-01 to 2026-06-01
    data = load_codec().encode(TIME, tod, 0)
    assert len(data) == 6
    # CiA 301 TIME_OF_DAY: ms in bits 0..27, 4 reserved bits, days in bits 32..47 (little-endian)
    assert int.from_bytes(data[:4], "little") == 28_800_123
    assert int.from_bytes(data[4:6], "little") == 15492
    assert time_of_day_ns(**{k.lower(): v for k, v in tod.items()}) == t - 456_789
    # a plain cantools reader of the shipped DBC sees the same
    db = cantools.database.load_file(str(DBC_PATH))
    assert db.decode_message(TIME, data) == {"Ms": 28_800_123, "Days": 15492}
    assert db.get_message_by_frame_id(SYNC).name == "Sync" and db.get_message_by_frame_id(SYNC).length == 1


def test_sync_counter_runs_1_to_240_and_the_codec_refuses_others():
    c = load_codec()
    assert c.encode(SYNC, {"SyncCounter": 5}, 0) == b"\x05"          # no E2E bytes: CiA 301's layout
    assert c.decode(SYNC, b"\xf0").signals == {"SyncCounter": 240}
    for bad in (b"\x00", b"\xf1"):
        with pytest.raises(PayloadError):
            c.decode(SYNC, bad)
    assert [next_sync_counter(k) for k in (0, 1, 239, 240)] == [1, 2, 240, 1]


def test_stamp_and_latch_carry_u64_ns_exactly_and_are_e2e_protected():
    c = load_codec()
    ns = 1_780_300_800_123_456_789
    data = c.encode(STAMP, {"SyncCounter": 7, "MasterTimeNs": ns}, 3)
    assert len(data) == 12 and int.from_bytes(data[4:12], "little") == ns and data[2] == 7
    assert c.decode(STAMP, data, is_fd=True).signals["MasterTimeNs"] == ns
    fid = node_frame_id("SyncLatch", 3)
    latch = bytearray(c.encode(fid, {"SyncCounter": 7, "BoardTimeNs": ns + 1}, 0))
    latch[11] ^= 0x01                                 # one bit flipped on the way
    dec = FrameDecoder("lane1", boards={3: "L1-A-left"})
    ev = dec.feed(fid, bytes(latch), is_fd=True)
    assert isinstance(ev[0], RejectEvent) and "E2E" in ev[0].reason
    assert dec.reject_reasons["bad_frame"] == 1 and dec.sync.stats["latches"] == 0
    assert isinstance(dec.feed(fid, bytes(latch[:8]), is_fd=False)[0], RejectEvent)     # wrong length


# ------------------------------------------------------------------ pairing
def test_latch_and_stamp_pair_in_either_order_into_the_sync_report():
    c = load_codec()
    dec = FrameDecoder("lane1", boards={3: "L1-A-left", 4: "L1-A-right"})
    l3, l4 = node_frame_id("SyncLatch", 3), node_frame_id("SyncLatch", 4)
    assert dec.feed(SYNC, c.encode(SYNC, {"SyncCounter": 1}, 0)) == []
    assert dec.feed(l3, c.encode(l3, {"SyncCounter": 1, "BoardTimeNs": T0 + 500}, 0), is_fd=True) == []
    ev = dec.feed(STAMP, c.encode(STAMP, {"SyncCounter": 1, "MasterTimeNs": T0}, 0), is_fd=True)
    ev += dec.feed(l4, c.encode(l4, {"SyncCounter": 1, "BoardTimeNs": T0 - 700}, 0), is_fd=True)
    assert all(isinstance(e, JsonEvent) and e.stream == "sync" for e in ev)
    pairs = [parse_report(json.loads(e.payload)) for e in ev]       # what station.sync parses
    assert [(p.board, p.seq, p.master_ns, p.board_ns) for p in pairs] == [
        ("L1-A-left", 0, T0, T0 + 500), ("L1-A-right", 0, T0, T0 - 700)]
    assert dec.snapshot()["canopen_sync"]["pairs"] == 2


def test_unmatched_and_late_ones_are_counted_and_buffers_stay_bounded():
    p = SyncPairer("lane1", {1: "b"}, keep=4)
    for k in range(1, 11):                 # ten latches whose stamps never come
        assert p.on_latch(1, k, T0 + k) == []
    assert p.stats["unmatched_latches"] == 6 and p.snapshot()["held"] == 4
    assert p.on_stamp(2, T0) == []         # the stamp of a latch given up: late
    assert p.stats["late_stamps"] == 1
    assert len(p.on_stamp(9, T0 + 9)) == 1          # a held one still pairs
    for k in range(20, 30):                # stamps of SYNCs no board answered yet
        p.on_stamp(k, T0 + k)
    assert len(p.stamps) == 4
    assert p.on_latch(1, 21, T0) == [] and p.stats["late_latches"] == 1   # its stamp was given up
    assert len(p.on_latch(1, 29, T0)) == 1
    p.on_sync(5)
    p.on_sync(7)                           # a SYNC lost between
    assert p.stats["sync_counter_gaps"] == 1


# ------------------------------------------------------------------ the SYNC on the bus
def test_sync_waits_for_the_frame_on_the_bus_and_the_stamp_says_when_it_went():
    wire = _Wire()
    plan = BusPlan("b", {"s1": BoardNode("s1", 1, 1, 5000.0, 16, ("s1",))})
    sink = CanSink("b", CanBusConfig(interface="virtual", channel="x", hub=False), "site", plan,
                   bus=wire, hold_s=0.0, housekeeping=False)   # type: ignore[arg-type]
    import numpy as np
    block = SampleBlock("s1", 0, T0, 200_000, np.zeros(500, np.int16))    # 0.1 s at 5 kHz, ends T0 + 0.1 s
    sink.send_block(1, block)
    end = block.end_ns
    latched: list[int] = []

    def latch(board: str, t_ns: int) -> int:
        latched.append(t_ns)
        return t_ns + 1_000_000                  # a board 1 ms ahead
    # the SYNC is ready 1 us after the block's first fragment started: it must wait for it
    sink.send_sync(end + 1_000, latch, stamp_delay_ns=50_000, latch_delay_ns=50_000)
    sink.flush()
    frames = wire.take()
    ids = [f[1] for f in frames]
    k = ids.index(SYNC)
    sync_end_ns = round(frames[k][0] * 1e9)
    assert sync_end_ns > end + 1_000 + 130_000 - 1_000      # waited, then 130 us of frame
    c = load_codec()
    stamp = next(c.decode(STAMP, f[2], is_fd=True) for f in frames if f[1] == STAMP)
    lat = next(c.decode(f[1], f[2], is_fd=True) for f in frames if f[1] == node_frame_id("SyncLatch", 1))
    assert abs(stamp.signals["MasterTimeNs"] - sync_end_ns) < 1_000         # the stamp is the SYNC's end
    assert latched == [stamp.signals["MasterTimeNs"]]
    assert lat.signals["BoardTimeNs"] == stamp.signals["MasterTimeNs"] + 1_000_000
    assert stamp.signals["SyncCounter"] == lat.signals["SyncCounter"] == 1
    assert ids.index(STAMP) > k and frames[ids.index(STAMP)][0] >= frames[k][0] + 50e-6


# ------------------------------------------------------------------ the master's schedule
class _Bus:
    board_offset_ns: Any = None

    def __init__(self) -> None:
        self.syncs: list[int] = []
        self.times: list[int] = []

    def send_sync(self, ready_ns: int, latch: Any, *, stamp_delay_ns: int = 0, latch_delay_ns: int = 0) -> int:
        self.syncs.append(ready_ns)
        return len(self.syncs)

    def send_time(self, t_ns: int) -> None:
        self.times.append(t_ns)


def test_master_sends_sync_and_time_on_every_bus_and_no_json_for_can_boards():
    site = emulated(load_site_config("configs/sites/drifting-clocks-can.toml"))
    clocks = site_clocks(site.config, site.truth.sim.clocks)
    assert clocks is not None
    buses = {"can:lane1": _Bus(), "can:lane2": _Bus(), "zenoh": object()}
    transports = {s.id: s.transport for lane in site.config.lanes for s in lane.sensors}
    clocks.links(buses, transports, boards_off={"L1-loop"})
    assert clocks.reports(10.0) == []                  # every board is on CAN: no JSON report
    assert clocks.canopen(1.0) == 4                     # SYNCs at 0, 0.25, 0.5, 0.75 s
    for name in ("can:lane1", "can:lane2"):
        bus = buses[name]
        assert isinstance(bus, _Bus) and bus.board_offset_ns == clocks.channel_offset_ns
        assert bus.syncs == [T0 + k * 250_000_000 for k in range(4)] and bus.times == [T0]
    assert clocks.latch("L1-loop", T0) is None          # a board turned off sends no latch
    assert abs(clocks.latch("L1-A-left", T0) - (T0 + 500_000_000)) < 20_000   # +0.5 s, 2 us jitter


def test_a_sync_period_that_overloads_a_bus_is_refused_naming_it():
    site = emulated(load_site_config("configs/sites/drifting-clocks-can.toml"))
    assert site.config.can is not None
    # samples and housekeeping: 31.6 % per bus; a budget of 35 % leaves room for 0.25 s, not 0.01 s
    cfg = site.config.model_copy(update={"can": site.config.can.model_copy(update={"load_budget": 0.35})})
    fast = site.truth.sim.clocks.model_copy(update={"sync_period_s": 0.01})     # 100 SYNCs a second: +10 %
    with pytest.raises(ConfigError, match="can bus 'lane1'.*over the budget"):
        site_clocks(cfg, fast)
    assert site_clocks(cfg, site.truth.sim.clocks) is not None                  # +0.42 %: fits


# ------------------------------------------------------------------ a short run over CAN
class _Diag(NullSink):
    def __init__(self) -> None:
        self.docs: list[dict[str, Any]] = []

    def on_output(self, out: Any) -> None:
        self.docs += out.diagnostics


def test_offsets_over_can_match_the_truth_within_100_us():
    site = emulated(load_site_config("configs/sites/drifting-clocks-can.toml"))
    assert site.truth.sim.clocks.sync_protocol == "sync"
    vs = VirtualSite(site, duration_s=12.0)
    truth: list[dict[str, Any]] = []
    clock_truth: list[dict[str, Any]] = []
    stats: dict[str, Any] = {}
    diag = _Diag()
    driver = StationDriver(Station(site), [diag])
    try:
        driver.run(can_site_events(vs, truth, clock_truth, stats))
    finally:
        driver.close()
    for bus in ("lane1", "lane2"):
        s = stats[bus]["canopen_sync"]
        n = int(-(-vs.time_s // 0.25))                      # one SYNC per 0.25 s of the run
        assert s["syncs"] == s["stamps"] == n and s["pairs"] == 5 * n       # every SYNC answered by 5 boards
        assert s["unmatched_latches"] == s["late_latches"] == 0 and stats[bus]["rejects"] == 0
    t = [d["time_ns"] for d in clock_truth]
    checked = 0
    for doc in diag.docs:
        for board, d in doc.get("clock_sync", {}).get("boards", {}).items():
            if d["pairs"] < 8 or not d["at_ns"]:
                continue
            k = min(max(1, bisect.bisect_left(t, d["at_ns"])), len(t) - 1)
            a, b = clock_truth[k - 1]["boards"][board]["offset_s"], clock_truth[k]["boards"][board]["offset_s"]
            true = a + (b - a) * (d["at_ns"] - t[k - 1]) / (t[k] - t[k - 1])
            assert abs(d["offset_s"] - true) < 100e-6, (board, d["offset_s"], true)
            checked += 1
    assert checked >= 10
