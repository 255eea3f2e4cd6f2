"""Early lane decisions against their reference: an axle decided as soon as what its decision
looks at is complete gets the decision the whole support and lag windows give, so the records
are the same, only published sooner (issue 11's latency)."""
from __future__ import annotations

import statistics
from typing import Any

import pytest

from protocols.payloads.sample_block import SampleBlock
from sim_hw.site.scenarios import load_scenario
from station.outputs.base import NullSink
from station.outputs.latency import last_sensor_edge_m, leave_time_s
from station.pipeline import Output, Station
from wim.inprocess import run_inprocess


class _SiteLatency(NullSink):
    """Site-time latency of each record: the latest block end the station had seen when the
    record came out, less the moment its last axle left the last sensor."""

    def __init__(self, x_end: dict[int, float]) -> None:
        self.x_end = x_end
        self.latest = float("-inf")
        self.lat: list[float] = []

    def on_block(self, lane: int, block: SampleBlock) -> None:
        self.latest = max(self.latest, block.end_ns * 1e-9)

    def on_output(self, out: Output) -> None:
        if not out.finished:
            self.lat += [self.latest - leave_time_s(r, self.x_end[int(r["lane"])]) for r in out.records]


def _run(name: str, early: bool, seconds: float) -> tuple[list[dict[str, Any]], list[float]]:
    site, _ = load_scenario(name)
    st = Station(site)
    for lp in st.lanes.values():
        lp.early_decisions = early
    sink = _SiteLatency(last_sensor_edge_m(site.config))
    res = run_inprocess(site, seconds, station=st, sinks=[sink])
    return res.records, sink.lat


def _content(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records by lane and time, without the vehicle id (a lane numbers its records in the
    order it publishes them, and a held record is published later than before)."""
    return [{k: v for k, v in r.items() if k != "vehicle_id"} for r in sorted(records, key=lambda r: (r["lane"], r["time"]))]


@pytest.mark.parametrize("name, seconds", [("lane-change", 60.0), ("accelerating", 45.0)])
def test_early_decisions_give_the_reference_records_sooner(name: str, seconds: float) -> None:
    """(Over whole scenarios, both seeds, the two were compared for the closing note; on
    ``lane-change`` seed 1 that once differed at 122.7 s, where a cross-lane verdict followed
    which lane handed its part over first: the step now judges held records in time order and
    treats released and held neighbours alike.)"""
    fast, lat_fast = _run(name, True, seconds)
    ref, lat_ref = _run(name, False, seconds)
    assert len(fast) == len(ref) > 10
    assert _content(fast) == _content(ref)
    assert sorted(r["vehicle_id"] for r in fast) == sorted(r["vehicle_id"] for r in ref)
    # the point of it: a vehicle is out within about two seconds of site time, not five or more
    assert statistics.median(lat_fast) < 2.5 < statistics.median(lat_ref)
