"""Which axles make one vehicle: cuts at spacings no vehicle has and at speeds no vehicle changes
between its axles (station.lane.processor split_by_spacing, split_by_speed, also without a
loop presence), and the ghost side of a row axle (LaneProcessor._drop_ghost_side)."""
from __future__ import annotations

from station.lane.matching import MAX_AXLE_SPACING_M, AxlePassage
from station.lane.processor import GHOST_SIDE_RATIO, split_by_spacing
from station.lane.rows import RowAxle
from station.triggers.pulse_detector import Hit
from tests.firmware.synth import T0, Vehicle, default_lanes, run


def _p(t: float, v: float | None) -> AxlePassage:
    return AxlePassage(RowAxle("A", t, {}), None, {}, 4.0 / v if v else None, v)


def test_split_by_spacing_cuts_beyond_any_vehicles_axle_spacing() -> None:
    # a truck's axles 3.75 m apart at 25 m/s, then a car 58 m behind, under one presence
    ps = [_p(0.0, 25.0), _p(0.15, 25.0), _p(2.5, 25.0), _p(2.6, 25.0)]
    assert [len(g) for g in split_by_spacing(ps)] == [2, 2]
    # 14 m is a spacing a vehicle can have (a semi's tractor to its trailer tandem): no cut
    assert [len(g) for g in split_by_spacing([_p(0.0, 20.0), _p(14.0 / 20.0, 20.0)])] == [2]
    assert 14.0 < MAX_AXLE_SPACING_M
    # an axle without a speed (a spike's, say) 28 m ahead of the truck is cut off too
    assert [len(g) for g in split_by_spacing([_p(0.0, None), _p(1.2, 23.6), _p(1.38, 23.6)])] == [1, 2]


def test_without_a_loop_two_vehicles_at_different_speeds_are_two_records() -> None:
    # a car at 23 m/s and, 0.45 s behind its front axle, a faster car: close enough to be one
    # group of axles by gaps (14 m), not one vehicle by speed
    slow = Vehicle([0.0, 2.6], [350.0, 300.0], v0_mps=23.0)
    fast = Vehicle([0.0, 2.6], [350.0, 300.0], v0_mps=29.0, t0_s=T0 + 0.45)
    records, _, _ = run([slow, fast], presences=False)
    assert sorted(round(r["speed_mps"]) for r in records) == [23, 29]
    assert all(r["axle_count"] == 2 for r in records)


def _hit(ch: str, area: float) -> Hit:
    return Hit(ch, 10.0, area, area * 20, 9.99, 10.01)


def test_a_ghost_side_is_dropped_and_a_partial_wheel_kept() -> None:
    lanes, _ = default_lanes()
    lp = lanes[1]
    # crosstalk of the right wheel on the left half: 2.0 against 29.5 (crosstalk, seed 2, 22.4 s)
    ghost = RowAxle("A", 10.0, {"L1-A-left": _hit("L1-A-left", 2.0), "L1-A-right": _hit("L1-A-right", 29.5)})
    lp._drop_ghost_side(ghost)
    assert set(ghost.hits) == {"L1-A-right"} and lp.stats.ghost_sides_dropped == 1
    # a wheel partly on the left half's end: 6.1 against 24.8 (crosstalk, seed 2, 58.5 s)
    partial = RowAxle("A", 10.0, {"L1-A-left": _hit("L1-A-left", 6.1), "L1-A-right": _hit("L1-A-right", 24.8)})
    lp._drop_ghost_side(partial)
    assert set(partial.hits) == {"L1-A-left", "L1-A-right"} and lp.stats.ghost_sides_dropped == 1
    assert 24.8 / 6.1 < GHOST_SIDE_RATIO < 29.5 / 2.0
