"""The lane processor and the cross-lane step on synthetic hits from known kinematics: each
case of issue 11 that the firmware handles, against the truth of the kinematics."""
from __future__ import annotations

import numpy as np
import pytest

from station.lane.pulse_shape import plausible_wheel
from station.triggers.pulse_detector import Hit

from .synth import T0, Vehicle, car, default_lanes, run, semi5, true_spacings


def only(records: list[dict]) -> dict:
    assert len(records) == 1, [(r["lane"], r["axle_count"], r["flags"]) for r in records]
    return records[0]


def test_crawling_vehicle_and_a_faster_one_close_behind():
    # 3 km/h, then a 15 km/h car 4 s later: before, the slow one's rows were matched with the
    # fast one's axles (lag window of 10 km/h and no pulse-duration prior)
    slow, fast = car(v0_mps=0.8), car(v0_mps=4.2, t0_s=T0 + 4.0)
    records, lanes, _ = run([slow, fast])
    assert sorted(round(r["speed_mps"], 3) for r in records) == [0.8, 4.2]
    assert all(r["axle_count"] == 2 and r["axle_spacings_m"] == pytest.approx([2.6], abs=0.01) for r in records)
    assert lanes[1].stats.unmatched_first_row == 0 and lanes[1].stats.unmatched_second_row == 0


def test_accelerating_truck_speeds_acceleration_and_spacings():
    v = semi5(v0_mps=3.0, segments=[(30.0, 2.0)])         # 3 m/s at x = 0, +2 m/s^2
    rec = only(run([v])[0])
    assert rec["axle_count"] == 5
    assert rec["acceleration_mps2"] == pytest.approx(2.0, abs=0.1)
    assert np.all(np.diff(rec["axle_speeds_mps"]) > 0)       # each axle faster than the one before
    assert "accelerating" in rec["flags"]
    # spacings from the motion: within 0.10 m (a constant speed would be 0.5 m off on the 8 m gap)
    assert np.max(np.abs(np.array(rec["axle_spacings_m"]) - true_spacings(v))) < 0.10
    # the time at the reference line from the motion: 0.67 s off with a constant speed
    assert rec["time"] == pytest.approx(T0, abs=0.05)


def test_braking_car_time_at_the_reference_line():
    v = car(v0_mps=6.0, segments=[(30.0, -0.7)])          # 6 m/s at x = 0, braking (stops at 26 m)
    rec = only(run([v])[0])
    assert rec["acceleration_mps2"] == pytest.approx(-0.7, abs=0.1)
    assert rec["time"] == pytest.approx(T0, abs=0.1)
    assert rec["axle_spacings_m"] == pytest.approx([2.6], abs=0.05)


def test_constant_speed_is_not_accelerating():
    rec = only(run([semi5(v0_mps=22.0)])[0])
    assert abs(rec["acceleration_mps2"]) < 0.05
    assert "accelerating" not in rec["flags"] and "stopped" not in rec["flags"]


def test_wheel_standing_on_a_sensor_is_flagged_stopped():
    # brakes to stand with its front axle on row A (x = 10 m) for 10 s, then moves off
    v = car(v0_mps=3.0, segments=[(20 / 3, -0.45), (10.0, 0.0), (20.0, 1.0)])
    rec = only(run([v])[0])
    assert rec["axle_count"] == 2
    assert "stopped" in rec["flags"]


def test_straddler_gives_one_record_with_both_wheels():
    v = semi5(v0_mps=15.0, y=3.5)                          # on the line between lanes 1 and 2
    records, lanes, cross = run([v])
    rec = only(records)
    assert "straddle" in rec["flags"] and "lane_change" not in rec["flags"]
    assert rec["axle_count"] == 5
    assert all(w[0] is not None and w[1] is not None for w in rec["wheel_loads_kg"])
    assert rec["gvw_kg"] == pytest.approx(2 * sum(v.wheel_kg), rel=0.01)
    assert cross.stats.straddles_merged == 1


def test_lane_change_across_the_array_gives_one_record():
    # row A in lane 1, row B in lane 2 (the move happens between the rows)
    v = car(v0_mps=10.0, y=lambda t: 1.75 + (3.5 if t > T0 + 1.15 else 0.0))
    v.offsets_m = [0.0, 1.2]
    v.wheel_kg = [350.0, 300.0]
    records, _, cross = run([v], presences=False)
    rec = only(records)
    assert rec["lane"] == 1 and "lane_change" in rec["flags"]
    assert rec["speed_mps"] == pytest.approx(10.0, rel=1e-3)
    assert cross.stats.lane_changes_built == 1


def test_one_wheel_changing_lanes_between_the_rows_is_a_lane_change():
    # drifting right at 0.5 m/s: only the rear axle's right wheel is in lane 1 at row A and in
    # lane 2 at row B (the truth's definition of a lane change); the other wheels stay in lane 1
    v = car(v0_mps=10.0, y=lambda t: 3.5 - 0.9 + 0.5 * (t - (T0 + 1.5)))
    rec = only(run([v], presences=False)[0])
    assert rec["lane"] == 1 and rec["axle_count"] == 2
    assert "lane_change" in rec["flags"]
    # the same drift 0.1 m further left: every wheel stays in lane 1, no lane change
    kept = car(v0_mps=10.0, y=lambda t: 3.4 - 0.9 + 0.5 * (t - (T0 + 1.5)))
    rec = only(run([kept], presences=False)[0])
    assert not {"lane_change", "straddle", "off_sensor"} & set(rec["flags"])


def test_gradual_lane_change_of_a_truck_gives_one_record():
    # a 4 s lateral move from lane 1 to lane 2 centred on the array: some axles straddle
    def y(t: float) -> float:
        return 1.75 + 3.5 * min(max((t - T0 + 0.8) / 4.0, 0.0), 1.0)
    v = semi5(v0_mps=10.0, y=y)
    rec = only(run([v])[0])
    assert {"lane_change", "straddle"} <= set(rec["flags"])
    assert rec["axle_count"] == 5
    assert rec["gvw_kg"] == pytest.approx(2 * sum(v.wheel_kg), rel=0.01)


def test_vehicles_in_their_own_lanes_are_not_merged():
    a, b = car(v0_mps=20.0, y=1.75), car(v0_mps=20.0, y=5.25)      # side by side, same speed
    records, _, cross = run([a, b])
    assert sorted(r["lane"] for r in records) == [1, 2]
    assert not any({"straddle", "lane_change"} & set(r["flags"]) for r in records)
    assert cross.stats.straddles_merged == 0


def test_tailgating_flag_from_the_bumper_gap():
    # two cars at 3 m/s, 1.5 m bumper to bumper (car length 0.9 + 2.6 + 1.0)
    lead = car(v0_mps=3.0)
    follow = car(v0_mps=3.0, t0_s=T0 + (2.6 + 1.0 + 1.5 + 0.9) / 3.0)
    far = car(v0_mps=3.0, t0_s=T0 + 20.0)
    records = sorted(run([lead, follow, far])[0], key=lambda r: r["time"])
    assert ["tailgating" in r["flags"] for r in records] == [False, True, False]


def test_unequal_sides():
    assert "unequal_sides" in only(run([car(v0_mps=20.0, right_factor=0.5)])[0])["flags"]
    assert "unequal_sides" not in only(run([car(v0_mps=20.0)])[0])["flags"]


def test_spikes_do_not_become_axles():
    lanes, _ = default_lanes()
    lp = lanes[1]
    spikes = [Hit(ch, T0 + k * 0.37, 50.0, 5e4, T0 + k * 0.37 - 1e-4, T0 + k * 0.37 + 1e-4)
              for k in range(20) for ch in ("L1-A-left", "L1-B-right")]
    s = lp.layout.sensors["L1-A-left"]
    assert not plausible_wheel(spikes[0], s, lp.layout.v_max_mps)
    lp.add_hits(spikes)
    assert lp.advance(float("inf"), final=True) == []
    assert lp.stats.spikes_rejected == len(spikes)
    # a real wheel at the highest speed passes the same test
    v = 250 / 3.6
    dur = (0.12 + s.width_m) / v
    assert plausible_wheel(Hit("L1-A-left", T0, 1.0, 1.0, T0 - dur / 2, T0 + dur / 2), s, lp.layout.v_max_mps)


def _stepwise(vehicles, step_s: float) -> list[dict]:
    """The records when hits and presences arrive as time passes and the lanes advance every
    ``step_s`` (as blocks arriving in another rhythm would make them)."""
    from .synth import hits_of, presences_of
    lanes, cross = default_lanes()
    hits = {i: sorted((h for v in vehicles for h in hits_of(v, lanes)[i]), key=lambda h: h.t_off_s) for i in lanes}
    pres = {i: sorted((p for v in vehicles for p in presences_of(v, lanes)[i]), key=lambda p: p.t_off_s) for i in lanes}
    out: list[dict] = []
    t = T0
    while t < T0 + 30.0:
        t += step_s
        for i, lp in lanes.items():
            lp.add_hits([h for h in hits[i] if t - step_s <= h.t_off_s < t])
            lp.add_presences([p for p in pres[i] if t - step_s <= p.t_off_s < t])
            out += cross.take(i, lp.advance(t))
        out += cross.release()
    for i, lp in lanes.items():
        out += cross.take(i, lp.advance(float("inf"), final=True))
    out += cross.release(final=True)
    return sorted(out, key=lambda r: (r["lane"], r["time"]))


def test_records_do_not_depend_on_when_the_lanes_advance():
    def y(t: float) -> float:
        return 1.75 + 3.5 * min(max((t - T0 - 7.0) / 4.0, 0.0), 1.0)
    vehicles = [car(v0_mps=0.8), car(v0_mps=4.2, t0_s=T0 + 4.0), semi5(v0_mps=15.0, y=3.5, t0_s=T0 + 2.0),
                semi5(v0_mps=10.0, y=y, t0_s=T0 + 8.0), semi5(v0_mps=3.0, segments=[(30.0, 1.0)], t0_s=T0 + 20.0)]
    fine, coarse = _stepwise(vehicles, 0.25), _stepwise(vehicles, 1.3)
    strip = [{k: v for k, v in r.items() if k != "vehicle_id"} for r in fine]
    assert strip == [{k: v for k, v in r.items() if k != "vehicle_id"} for r in coarse]
    assert len(fine) == len(vehicles)


def _with_shadow(v, coupling: float, shift_s: float = 0.0):
    """``v``'s hits plus what lane 2's left cables feel of lane 1's right wheels (crosstalk)."""
    from dataclasses import replace as _replace

    from tests.firmware.synth import default_lanes, hits_of, presences_of
    lanes, cross = default_lanes()
    hits = hits_of(v, lanes)
    shadow = {"L1-A-right": "L2-A-left", "L1-B-right": "L2-B-left"}
    hits[2] += [_replace(h, channel=shadow[h.channel], area_ns=h.area_ns * coupling, peak_n=h.peak_n * coupling,
                         t_s=h.t_s + shift_s, t_on_s=h.t_on_s + shift_s, t_off_s=h.t_off_s + shift_s)
                for h in hits[1] if h.channel in shadow]
    for i, hs in hits.items():
        lanes[i].add_hits(sorted(hs, key=lambda h: h.t_s))
    for i, ps in presences_of(v, lanes).items():
        lanes[i].add_presences(ps)
    records = []
    for i, lp in lanes.items():
        records += cross.take(i, lp.advance(float("inf"), final=True))
    records += cross.release(final=True)
    return records, cross


def test_crosstalk_of_the_next_lane_is_not_a_vehicle():
    """Lane 2's left cables feel lane 1's right wheels at 5 %: one record, the shadow dropped."""
    records, cross = _with_shadow(semi5(v0_mps=22.0), 0.05)
    rec = only(records)
    assert rec["lane"] == 1 and rec["axle_count"] == 5
    assert cross.stats.crosstalk_rejected == 1


def test_a_real_one_sided_vehicle_beside_is_not_taken_for_crosstalk():
    """One-sided pulses beside the truck but not at its wheels' times are a vehicle of their own."""
    records, cross = _with_shadow(semi5(v0_mps=22.0), 0.5, shift_s=0.3)
    assert cross.stats.crosstalk_rejected == 0 and cross.stats.split_wheels_dropped == 0
    assert any(r["lane"] == 2 for r in records)


def test_the_rest_of_a_wheel_over_both_cables_is_no_vehicle():
    """A truck's right wheels half on lane 2's left cable: lane 2's one-sided pulses at those
    times are the wheels' other halves, not a vehicle."""
    records, cross = _with_shadow(semi5(v0_mps=22.0), 0.5)
    rec = only(records)
    assert rec["lane"] == 1 and cross.stats.split_wheels_dropped == 1


def test_a_motorcycle_is_weighed_by_its_one_wheel_per_axle():
    """One wheel per axle, on one half: its load is the axle's (not doubled as a car's lost side)."""
    from tests.firmware.synth import Vehicle, default_lanes, hits_of
    bike = Vehicle([0.0, 1.45], [110.0, 140.0], v0_mps=20.0, y=1.75 - 0.6, track_m=0.0)
    lanes, cross = default_lanes()
    for i, hs in hits_of(bike, lanes).items():
        one = {(h.channel, round(h.t_s, 6)): h for h in hs}       # the two "sides" are the one wheel
        lanes[i].add_hits(sorted(one.values(), key=lambda h: h.t_s))
    records = []
    for i, lp in lanes.items():
        records += cross.take(i, lp.advance(float("inf"), final=True))
    records += cross.release(final=True)
    rec = only(records)
    assert "single_track" in rec["flags"] and rec["axle_count"] == 2
    assert rec["gvw_kg"] == pytest.approx(250.0, rel=0.02)
    assert rec["class"] == 1


def _first_axle_speed(v, x_a: float = 10.0, x_b: float = 14.0) -> float:
    """The truth's speed of a variable-speed vehicle: its front axle's mean over the rows."""
    from .synth import _time_at
    t, x, _ = v.path()
    ta, tb = _time_at(t, x, x_a), _time_at(t, x, x_b)
    assert ta is not None and tb is not None
    return (x_b - x_a) / (tb - ta)


def test_a_van_braking_hard_keeps_its_own_second_row():
    """A long-wheelbase van braking at 3 m/s^2 through the array, 2.4 s behind a car: its rear
    axle reaches row A after its front axle left row B.  Before, the lag's drift tolerance (first
    order) lost the rear axle's support, and the support walk at a slower, wrong lag went back
    through the car ahead: the front axle took the rear axle's row-B hit and the van became two
    one-axle records."""
    lead = car(v0_mps=13.0, segments=[(30.0, -1.0)])
    van = Vehicle([0.0, 5.3], [900.0, 800.0], v0_mps=13.0, segments=[(30.0, -3.0)], t0_s=T0 + 2.4)
    records, lanes, _ = run([lead, van])
    assert sorted(r["axle_count"] for r in records) == [2, 2], [(r["axle_count"], r["time"]) for r in records]
    rec = max(records, key=lambda r: r["time"])
    assert rec["axle_spacings_m"] == pytest.approx([5.3], abs=0.10)
    # the record's speed is the front axle's over the rows (the truth's), not the axles' mean
    assert rec["speed_mps"] == pytest.approx(_first_axle_speed(van), rel=0.01)
    assert lanes[1].stats.unmatched_first_row == 0


def test_two_vehicles_over_the_loop_at_once_are_two_records():
    """Axles of two vehicles under one loop presence (a neighbour's wheels on this lane's
    cables beside the lane's own car) at speeds no one vehicle can have: cut apart."""
    from station.lane.matching import AxlePassage
    from station.lane.processor import split_by_speed
    from station.lane.rows import RowAxle

    def p(t: float, v: float) -> AxlePassage:
        return AxlePassage(RowAxle("A", t, {}), None, {}, 4.0 / v, v)
    slow = [p(T0, 19.9), p(T0 + 0.067, 19.9)]
    fast = [p(T0 + 0.195, 27.7), p(T0 + 0.288, 27.7)]
    assert [len(g) for g in split_by_speed(slow + fast)] == [2, 2]
    # one vehicle braking at 3 m/s^2 stays whole
    braking = [p(T0, 10.3), p(T0 + 0.53, 8.7)]
    assert [len(g) for g in split_by_speed(braking)] == [2]
    # one axle at an odd speed (a row mismatch inside one truck) is not cut off as a vehicle
    odd = [p(T0, 18.0), p(T0 + 0.2, 13.7), p(T0 + 0.27, 17.6), p(T0 + 0.7, 17.9)]
    assert [len(g) for g in split_by_speed(odd)] == [4]


def test_a_wheel_on_the_joint_and_its_partner_in_the_next_lane_are_one_vehicle():
    """A truck over the lane line: its left wheels on lane 1's joint (half on each half
    cable), its right wheels on lane 2's left cable.  Lane 1 sees both of its halves, lane 2 a
    one-sided single track at the same times (its trailer's tandem): not a motorcycle beside
    the truck, no record."""
    from dataclasses import replace as _replace

    from tests.firmware.synth import default_lanes, hits_of, presences_of
    truck = semi5(v0_mps=20.0, y=2.7, track_m=1.9)      # left wheel at y 1.75, right at 3.65
    lanes, cross = default_lanes()
    hits = hits_of(truck, lanes)
    joint = {"L1-A-right": "L1-A-left", "L1-B-right": "L1-B-left"}
    split = []
    for h in hits[1]:
        half = _replace(h, area_ns=h.area_ns / 2, peak_n=h.peak_n / 2)
        split.append(half)
        if h.channel in joint:
            split.append(_replace(half, channel=joint[h.channel]))
    hits[1] = split
    # only the trailer's tandem is that wide: lane 2 sees two axles, one side
    t_trailer = min(h.t_s for h in hits[2]) + 12.0 / 20.0
    hits[2] = [h for h in hits[2] if h.t_s > t_trailer]
    for i, hs in hits.items():
        lanes[i].add_hits(sorted(hs, key=lambda h: h.t_s))
    pres = presences_of(truck, lanes)
    # lane 2's loop feels the truck's side too (its wheels are over lane 2's half)
    pres[2] = [_replace(p, channel=lanes[2].layout.loop, peak=0.3) for p in pres[1]]
    for i, ps in pres.items():
        lanes[i].add_presences(ps)
    records = []
    for i, lp in lanes.items():
        records += cross.take(i, lp.advance(float("inf"), final=True))
    records += cross.release(final=True)
    rec = only(records)
    assert rec["lane"] == 1 and rec["axle_count"] == 5


@pytest.mark.parametrize("v0, accel", [(0.3, 1.2), (1.0, 1.5)])
def test_a_truck_and_a_car_moving_off_from_a_queue(v0: float, accel: float, monkeypatch: pytest.MonkeyPatch) -> None:
    """A semi-trailer starting 10 m before the array and the car behind it, both speeding up:
    the lag shrinks axle by axle, so a walk that holds it constant finds the next axle's
    partner first (the car was cut to one axle); the walk that starts from the trend the
    pulses give (station.lane.pulse_shape.pulse_acceleration) keeps both vehicles whole."""
    from station.lane.processor import LaneProcessor

    def vehicles():
        return [semi5(v0_mps=v0, segments=[(60.0, accel)]), car(v0_mps=v0, segments=[(60.0, accel)], t0_s=T0 + 5.0)]
    records, _, _ = run(vehicles())
    assert [r["axle_count"] for r in sorted(records, key=lambda r: r["time"])] == [5, 2]
    for r, v in zip(sorted(records, key=lambda r: r["time"]), vehicles()):
        assert np.max(np.abs(np.array(r["axle_spacings_m"]) - true_spacings(v))) < 0.10
    orig = LaneProcessor.__post_init__

    def without(self: LaneProcessor) -> None:
        orig(self)
        self.pulse_accelerations = False
    monkeypatch.setattr(LaneProcessor, "__post_init__", without)
    records, _, _ = run(vehicles())
    assert [r["axle_count"] for r in sorted(records, key=lambda r: r["time"])] != [5, 2]


def test_an_accelerating_truck_is_weighed_at_its_speed_on_each_row() -> None:
    """A semi-trailer that stopped just before the first row and moves off at 1.2 m/s^2 (its
    steer axle crosses the first row at 0.5 m/s and the second at 3.2 m/s): each row's pulse is
    weighed at the speed the axle had there, from its two pulse durations, not at its mean over
    the rows (that weighed the steer axle twice its load, 12.0 t for 6.0 t, and the vehicle 18 %
    heavy; +11 % and +19 % on two such semis in congestion-stop-go)."""
    a = 9.0 / (2 * 9.9)
    v = semi5(v0_mps=3.0, segments=[(3.0 / a + 0.01, -a), (1.0, 0.0), (60.0, 1.2)])
    rec = only(run([v])[0])
    assert "accelerating" in rec["flags"]
    assert rec["axle_loads_kg"] == pytest.approx([2 * w for w in v.wheel_kg], rel=0.02)
    assert rec["gvw_kg"] == pytest.approx(2 * sum(v.wheel_kg), rel=0.01)
