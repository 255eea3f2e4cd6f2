"""Issue 14, strict ingest: each attack of the findings re-run through the Station.

Every attack must be rejected and counted, and the attacked run's records must be identical to
the undisturbed run's (byte for byte, canonical JSON).  The blocks go through the in-process
site (wim.inprocess) with a ``tamper`` hook that adds the attacker's blocks to each step.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np
import pytest

from protocols.payloads.events import BlockEvent, Event, RejectEvent
from protocols.payloads.records import dumps
from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import LoadedSite
from protocols.site_config import load_site_config as load_site
from station.ingest.gate import (
    CANDIDATE_BUFFER,
    FIRST_WINDOW_S,
    MAX_BEHIND,
    MAX_SEQ_JUMP,
    RESYNC_BLOCKS,
    T0_WINDOW_S,
    ChannelGate,
)
from station.ingest.stream_tracker import StreamTracker
from station.pipeline import Station
from wim.inprocess import InProcessRun, run_inprocess

ROOT = Path(__file__).resolve().parents[2]
DURATION_S = 25.0      # 14 vehicles, 10 of them after the attacks (from 5 s)
TARGET = "L1-A-left"


@pytest.fixture(scope="module")
def site() -> LoadedSite:
    return load_site(ROOT / "configs" / "sites" / "default.toml")


@pytest.fixture(scope="module")
def baseline(site: LoadedSite) -> InProcessRun:
    res = run_inprocess(site, DURATION_S)
    assert {r["lane"] for r in res.records} == {1, 2}, "the baseline needs records on both lanes"
    return res


def forge(site: LoadedSite, make: Callable[[BlockEvent], list[Event]], count: int = 9,
          after_s: float = 5.0) -> Callable[[list[Event]], Iterable[Event]]:
    """A tamper hook adding ``make(real block event)`` after ``count`` real blocks of TARGET
    that start ``after_s`` into the run."""
    state = {"n": 0}
    start = site.config.start_ns + int(after_s * 1e9)

    def tamper(events: list[Event]) -> Iterable[Event]:
        extra: list[Event] = []
        for ev in events:
            assert isinstance(ev, BlockEvent)
            if ev.block.channel == TARGET and ev.block.t0_ns >= start and state["n"] < count:
                state["n"] += 1
                extra += make(ev)
        return list(events) + extra
    return tamper


def assert_same_records(got: InProcessRun, want: InProcessRun) -> None:
    assert len(got.records) == len(want.records)
    for g, w in zip(got.records, want.records):
        assert dumps(g) == dumps(w), f"{w['vehicle_id']} differs"


def test_a_sequence_jump_of_2_31_is_rejected_not_taken_as_a_gap(site: LoadedSite, baseline: InProcessRun) -> None:
    def make(ev: BlockEvent) -> list[Event]:
        b = ev.block
        return [BlockEvent(ev.lane, dataclasses.replace(b, seq=(b.seq + 2 ** 31) % 2 ** 32))]
    res = run_inprocess(site, DURATION_S, tamper=forge(site, make))
    assert_same_records(res, baseline)
    ing = res.diagnostics["ingest"]
    assert ing["lost_blocks"] == 0 and ing["late"] == 0
    assert res.diagnostics["channels"][TARGET]["implausible_seq_jump"] == 9
    assert ing["rejections_by_reason"] == {"implausible block: seq_jump": 9}


def test_a_t0_of_2_62_is_rejected_and_the_real_block_still_counts(site: LoadedSite, baseline: InProcessRun) -> None:
    def make(ev: BlockEvent) -> list[Event]:
        b = ev.block     # takes the next real block's sequence number
        return [BlockEvent(ev.lane, dataclasses.replace(b, seq=(b.seq + 1) % 2 ** 32, t0_ns=2 ** 62))]
    res = run_inprocess(site, DURATION_S, tamper=forge(site, make))
    assert_same_records(res, baseline)
    assert res.diagnostics["channels"][TARGET]["implausible_t0_window"] == 9
    assert res.diagnostics["ingest"]["duplicates"] == 0


def test_a_t0_near_2_63_fed_straight_into_the_pipeline_is_rejected(site: LoadedSite, baseline: InProcessRun) -> None:
    def make(ev: BlockEvent) -> list[Event]:
        b = ev.block
        return [BlockEvent(ev.lane, dataclasses.replace(b, seq=(b.seq + 1) % 2 ** 32, t0_ns=2 ** 63 - 1))]
    res = run_inprocess(site, DURATION_S, tamper=forge(site, make, count=3), wire=False)
    assert_same_records(res, baseline)
    assert res.diagnostics["channels"][TARGET]["implausible_t0_window"] == 3
    assert res.diagnostics["time"] < 2 ** 40        # the station's clock never jumped


def test_a_changed_sample_period_is_rejected(site: LoadedSite, baseline: InProcessRun) -> None:
    def make(ev: BlockEvent) -> list[Event]:
        b = ev.block
        return [BlockEvent(ev.lane, dataclasses.replace(b, seq=(b.seq + 1) % 2 ** 32, t0_ns=b.end_ns,
                                                        period_ns=b.period_ns * 3))]
    res = run_inprocess(site, DURATION_S, tamper=forge(site, make, count=4))
    assert_same_records(res, baseline)
    assert res.diagnostics["channels"][TARGET]["implausible_period_change"] == 4


def delay_lane2_row_b(steps: int = 5) -> Callable[[list[Event]], Iterable[Event]]:
    """Hold lane 2's B-row blocks back ``steps`` steps: channels of one lane arriving skewed,
    as they do over a network, so the lane's safe time decides what it may pair."""
    held: list[list[BlockEvent]] = []

    def tamper(events: list[Event]) -> Iterable[Event]:
        late: list[BlockEvent] = [ev for ev in events if isinstance(ev, BlockEvent) and ev.block.channel.startswith("L2-B")]
        held.append(late)
        out = [ev for ev in events if not any(ev is x for x in late)]
        return out + list(held.pop(0) if len(held) > steps else [])
    return tamper


def test_a_plausible_forward_jump_on_one_lane_leaves_the_other_lane_alone(site: LoadedSite) -> None:
    """A forged jump inside the plausible window (550 blocks = 55 s ahead, time consistent)
    takes over its channel: only authentication can stop it.  The other lane's records must
    stay identical (per-lane safe time), even with that lane's channels arriving skewed."""
    def make(ev: BlockEvent) -> list[Event]:
        b = ev.block
        d = 550
        return [BlockEvent(ev.lane, dataclasses.replace(b, seq=(b.seq + d) % 2 ** 32,
                                                        t0_ns=b.t0_ns + d * b.n * b.period_ns))]
    skew = delay_lane2_row_b()
    quiet = run_inprocess(site, DURATION_S, tamper=skew)
    jump = forge(site, make, count=9, after_s=15.0)
    skew2 = delay_lane2_row_b()
    res = run_inprocess(site, DURATION_S, tamper=lambda evs: skew2(list(jump(evs))))
    lane2 = [dumps(r) for r in res.records if r["lane"] == 2]
    assert lane2 and lane2 == [dumps(r) for r in quiet.records if r["lane"] == 2]
    # the attacked channel's real blocks, now far behind, take it back (one re-synchronisation)
    ch = res.diagnostics["channels"][TARGET]
    assert ch["resyncs"] == 1 and ch["late"] == 0
    assert len([r for r in res.records if r["lane"] == 1]) == len([r for r in quiet.records if r["lane"] == 1])


def test_a_rebooted_board_whose_sequence_restarts_is_taken_back(site: LoadedSite, baseline: InProcessRun) -> None:
    """Not an attack: a board restarting its sequence at 0 mid-run.  The gate refuses the
    restarted stream until it has shown itself (16 blocks), then re-synchronises the channel."""
    cut = site.config.start_ns + int(10e9)     # four lane-1 vehicles after it

    def tamper(events: list[Event]) -> Iterable[Event]:
        out: list[Event] = []
        for ev in events:
            assert isinstance(ev, BlockEvent)
            b = ev.block
            if b.channel == TARGET and b.t0_ns >= cut:
                ev = BlockEvent(ev.lane, dataclasses.replace(b, seq=(b.t0_ns - cut) // (b.n * b.period_ns)))
            out.append(ev)
        return out
    res = run_inprocess(site, DURATION_S, tamper=tamper)
    ch = res.diagnostics["channels"][TARGET]
    assert ch["resyncs"] == 1 and ch["implausible_seq_behind"] == 16
    assert len(res.records) == len(baseline.records)


def test_blocks_on_unknown_channels_are_counted_not_processed(site: LoadedSite, baseline: InProcessRun) -> None:
    def make(ev: BlockEvent) -> list[Event]:
        return [BlockEvent(99, dataclasses.replace(ev.block, channel="X")),
                BlockEvent(2, ev.block)]                 # a lane-1 channel on lane 2
    station = Station(site)
    res = run_inprocess(site, DURATION_S, station=station, tamper=forge(site, make))
    assert_same_records(res, baseline)
    assert res.diagnostics["ingest"]["unknown_channel_blocks"] == 18
    assert not station.knows(99, "X") and not station.knows(2, TARGET) and station.knows(1, TARGET)


def test_rejection_log_lines_are_rate_limited_by_reason_not_by_key(site: LoadedSite) -> None:
    station = Station(site)
    lines = []
    for i in range(3000):
        out = station.handle(RejectEvent(f"wim/x/samples/1/junk{i}", f"sample block: bad magic b'{i:04d}'"))
        lines += out.logs
    assert len(lines) == 10 + 3        # the first 10, then the 1000th, 2000th and 3000th
    ing = station.diagnostics()["ingest"]
    assert ing["rejected_payloads"] == 3000
    assert ing["rejections_by_reason"] == {"sample block: bad magic b#": 3000}
    assert len(ing["rejected_sources"]) == 257       # bounded: 256 named + "(other sources)"
    assert sum(ing["rejected_sources"].values()) == 3000


# -- the gate on its own, against known values ----------------------------------------------

def blk(seq: int, t0_s: float, channel: str = "c", period_ns: int = 1_000_000, n: int = 100) -> SampleBlock:
    return SampleBlock(channel, seq % 2 ** 32, int(t0_s * 1e9), period_ns, np.zeros(n, np.int16))


def gate_with_stream(blocks: int = 5) -> ChannelGate:
    """A gate whose channel has delivered seq 0..blocks-1, 0.1 s each, from t = 1000 s."""
    g = ChannelGate(StreamTracker(reorder_blocks=8))
    for i in range(blocks):
        assert g.push(blk(i, 1000 + 0.1 * i), None, 0, False).rejected is None
    return g


@pytest.mark.parametrize("block, reason", [
    (blk(5 + 2 ** 31 - 1, 1000.5), "seq_jump"),
    (blk(5 + 2 ** 31, 1000.5), "seq_behind"),               # half-way round: behind, by seq_diff
    (blk(5 + MAX_SEQ_JUMP + 1, 1000.5), "seq_jump"),
    (blk(5 + 601, 1000.5 + 60.1), "seq_jump"),              # more than MAX_GAP_S of blocks
    (blk(5 - MAX_BEHIND - 1, 1000.0), "seq_behind"),
    (blk(5, 2 ** 62 / 1e9), "t0_window"),
    (blk(5, 1000.5 + T0_WINDOW_S + 0.01), "t0_window"),
    (blk(5, 1000.5 - T0_WINDOW_S - 0.01), "t0_window"),
    (blk(5, 1000.5, period_ns=1_020_000), "period_change"),
    (blk(3, 1000.37), "t0_window"),                         # a "duplicate" that is not one
])
def test_the_gate_names_the_implausibility(block: SampleBlock, reason: str) -> None:
    g = gate_with_stream()
    res = g.push(block, None, 0, False)
    assert res.rejected == reason and not res.ready and not res.gaps
    assert g.tracker.stats.received == 5 and g.tracker.expected == 5   # the tracker never saw it
    assert g.stats()[f"implausible_{reason}"] == 1


@pytest.mark.parametrize("block", [
    blk(5, 1000.5), blk(5, 1000.5 + T0_WINDOW_S - 0.01), blk(5, 1000.5, period_ns=1_005_000),
    blk(105, 1000.5 + 10.0), blk(4, 1000.4), blk(5 - MAX_BEHIND, 1000.5 - 0.1 * MAX_BEHIND),
])
def test_the_gate_lets_plausible_blocks_through(block: SampleBlock) -> None:
    assert gate_with_stream().push(block, None, 0, False).rejected is None


def test_a_plausible_gap_is_a_gap_of_the_right_size() -> None:
    g = gate_with_stream()
    res = g.push(blk(105, 1010.5), None, 0, False)
    assert res.rejected is None
    for k in range(1, 9):                                  # the reorder window fills: gap declared
        res = g.push(blk(105 + k, 1010.5 + 0.1 * k), None, 0, False)
    assert [(gap.first_seq, gap.count) for gap in res.gaps] == [(5, 100)]


def test_a_first_block_far_from_the_other_channels_is_rejected() -> None:
    g = ChannelGate(StreamTracker())
    ref = int(1000e9)
    assert g.push(blk(0, 1000 + FIRST_WINDOW_S + 1), ref, 0, True).rejected == "t0_far_from_station"
    assert g.push(blk(0, 1000 + FIRST_WINDOW_S - 1), ref, 0, True).rejected is None


def test_a_burst_of_forged_blocks_cannot_take_over_a_live_channel() -> None:
    """100 consecutive forged blocks at once: no other channel progressed meanwhile, so no
    re-synchronisation; the candidate buffer stays bounded and counts what it pushed out."""
    g = gate_with_stream()
    for k in range(100):
        res = g.push(blk(2 ** 30 + k, 1000.5 + 0.1 * k), None, 3, True)
        assert res.rejected == "seq_jump" and not res.resynced
    assert g.resyncs == 0 and g.candidate_dropped == 100 - CANDIDATE_BUFFER
    assert g.push(blk(5, 1000.5), None, 3, True).rejected is None        # the live board goes on


def test_a_restarted_stream_takes_over_once_the_station_has_moved_on() -> None:
    g = gate_with_stream()
    results = [g.push(blk(k, 1000.5 + 0.1 * k), None, 10 * k, True) for k in range(RESYNC_BLOCKS)]
    assert all(r.rejected == "t0_window" for r in results)      # 0.5 s off its implied start
    assert [r.resynced for r in results] == [False] * (RESYNC_BLOCKS - 1) + [True]
    last = results[-1]
    assert [b.seq for b in last.ready] == list(range(RESYNC_BLOCKS))      # held blocks, in order
    assert [(gap.first_seq, gap.count) for gap in last.gaps] == [(5, 0)]  # restarted behind: 0 lost
    assert g.tracker.expected == RESYNC_BLOCKS
