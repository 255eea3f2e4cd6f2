"""The peak-hour motorway scenario carries capacity traffic from the first second and some of
it changes lanes over the array (SUMO only, 180 s of site time; the 600 s figure is
``python -m sim_hw.traffic.sumo.volume``, docs/sumo.md)."""
from __future__ import annotations

from sim_hw.traffic.sumo.volume import volume


def test_motorway_carries_capacity_flow_with_lane_changes_over_the_array():
    res = volume("configs/scenarios/sumo-motorway.toml", 180.0)
    # the road is full at once (the warm-up fills it before t = 0): > 7800 veh/h over 3 lanes
    assert res["vehicles"] >= 390
    assert set(res["per_lane"]) == {"1", "2", "3"} and min(res["per_lane"].values()) >= 105
    # the weaving section puts some lane changes over the sensors (a wheel on one row in each
    # lane: the truth label's rule; 9 in 600 s, 2 in these 180 s)
    assert res["lane_change_in_zone"] >= 1
    # a peak-hour mix: heavy vehicles a few per cent, not none
    assert 0.02 <= res["heavy_share"] <= 0.15
    # the run stopped once every vehicle still to come would cross after the end
    assert res["engine"]["left_after_run"] > 0
