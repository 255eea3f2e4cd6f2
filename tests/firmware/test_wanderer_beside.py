"""A vehicle wandering over the lane line puts its wheels on the next lane's facing half,
interleaved with that lane's own vehicle's axles: the support walk steps over those one-sided
axles (station.lane.matching.contiguous_support ``skip``) instead of ending at them, so the
lane's vehicle keeps its lag (``wander`` seed 2: a bus at 94 km/h was lost to a 37 km/h
phantom built from its axles and the wanderer's)."""
from __future__ import annotations

from typing import Any

import pytest

from metrology.matching import match
from metrology.vehicles import from_message
from sim_hw.site.scenarios import load_scenario
from station.pipeline import Station
from wim.inprocess import run_inprocess


def _run(skip: bool) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    site, _ = load_scenario("wander")
    site = site.with_overrides(seed=2)
    st = Station(site)
    for lp in st.lanes.values():
        lp.skip_one_sided = skip
    res = run_inprocess(site, 14.0, station=st)
    return res.records, res.truth


def _bus(truth: list[dict[str, Any]]) -> int:
    (j,) = [j for j, t in enumerate(truth) if t["vehicle_type"] == "bus" and t["lane"] == 2]
    return j


def test_a_lanes_vehicle_is_not_lost_to_the_wanderer_beside_it() -> None:
    records, truth = _run(True)
    R = [from_message(r, False) for r in records]
    T = [from_message(t, True) for t in truth]
    m = match(R, T)
    assert not m.missed and not m.phantom
    j = _bus(truth)
    (i,) = [i for i, jj in m.pairs if jj == j]
    assert R[i].axle_count == 2
    assert R[i].speed_mps == pytest.approx(T[j].speed_mps, rel=0.01)
    assert R[i].axle_spacings_m == pytest.approx(T[j].axle_spacings_m, abs=0.10)
    # a walk that ends at the wanderer's wheels loses the bus
    records0, truth0 = _run(False)
    m0 = match([from_message(r, False) for r in records0], [from_message(t, True) for t in truth0])
    assert _bus(truth0) in m0.missed
