"""A vehicle that stops between the rows (a queue backing over the array) and moves off later:
its axles that crossed the first row before the stop are paired with the second-row axles
after it, in the order vehicles keep in a lane (issue 11: stop-and-go, a vehicle standing on
or between the sensors).  Without the pairing, the stood axle's partner comes after the
longest lag the station waits for, and the vehicle is lost or split."""
from __future__ import annotations

from typing import Any

import pytest

from metrology.matching import match
from metrology.vehicles import from_message
from sim_hw.site.scenarios import load_scenario
from station.lane.processor import LaneProcessor
from station.pipeline import Station
from wim.inprocess import run_inprocess

from .synth import T0, Vehicle, car, default_lanes, hits_of, presences_of, run

#: the default site's first row is 10 m past x = 0; this car stops with its front axle 1 m past it
A_X, STOP_X = 10.0, 11.0


def _stood_car(stand_s: float = 20.0, **kw: Any) -> Vehicle:
    """3 m/s at x = 0, braking to stand with the front axle at STOP_X (the rear axle 2.6 m back,
    before the first row), standing ``stand_s``, moving off at 1 m/s^2."""
    a = 3.0 ** 2 / (2 * STOP_X)
    return car(v0_mps=3.0, segments=[(3.0 / a + 0.5, -a), (stand_s, 0.0), (30.0, 1.0)], **kw)


def _with_pairing(on: bool) -> Any:
    orig = LaneProcessor.__post_init__

    def init(self: LaneProcessor) -> None:
        orig(self)
        self.stood_pairing = on
    return init


def test_a_car_that_stood_between_the_rows_gives_one_record(monkeypatch: pytest.MonkeyPatch) -> None:
    records, lanes, _ = run([_stood_car()])
    assert len(records) == 1, [(r["axle_count"], r["flags"]) for r in records]
    rec = records[0]
    assert rec["axle_count"] == 2
    assert {"stopped", "low_confidence"} <= set(rec["flags"])
    assert lanes[1].stats.stood_between_rows == 1
    # spacing from the rows it crossed moving (the second): the car's 2.6 m
    assert rec["axle_spacings_m"] == pytest.approx([2.6], abs=0.05)
    # weighed where it moved: both axles near their 350 / 300 kg wheels
    assert rec["axle_loads_kg"] == pytest.approx([700.0, 600.0], rel=0.15)
    # its speed is its first axle's mean over the rows, the stop included (the truth's definition)
    assert rec["speed_mps"] < 4.0 / 20.0
    # dated by its first axle's first-row crossing on its way to the stop, not by the move-off
    # 20 s later (how long it took over the 10 m before the first row is not measured: the
    # scenario test below has its first row on the reference line)
    a = 3.0 ** 2 / (2 * STOP_X)
    t_a = T0 + (3.0 - (3.0 ** 2 - 2 * a * A_X) ** 0.5) / a
    assert T0 - 10.0 < rec["time"] < t_a


def test_without_the_pairing_the_stood_axle_is_not_measured(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(LaneProcessor, "__post_init__", _with_pairing(False))
    records, lanes, _ = run([_stood_car()])
    # the front axle has no partner: left out, or grouped with a spacing 60 m long
    assert not any(r["axle_count"] == 2 and abs(r["axle_spacings_m"][0] - 2.6) < 0.5 for r in records)
    assert lanes[1].stats.stood_between_rows == 0 and lanes[1].stats.unmatched_first_row == 1


def test_a_spike_is_not_paired_with_a_later_lost_axle() -> None:
    """A weak first-row pulse (a fifth of a wheel's peak: crosstalk) 20 s before a car whose
    front wheels the first row missed: the spike's peak is no wheel's, so no pairing."""
    lanes, cross = default_lanes()
    v = car(v0_mps=8.0, t0_s=T0 + 20.0)
    hits = hits_of(v, lanes)[1]
    front_a = [h for h in hits if h.channel.startswith("L1-A") and h.t_s < T0 + 20.0 + 10.5 / 8.0]
    assert len(front_a) == 2
    spike = [type(h)(h.channel, h.t_s - 20.0, h.area_ns / 5, h.peak_n / 5, h.t_on_s - 20.0, h.t_off_s - 20.0)
             for h in front_a]
    lp = lanes[1]
    lp.add_hits(sorted([*spike, *(h for h in hits if h not in front_a)], key=lambda h: h.t_s))
    lp.add_presences(presences_of(v, lanes)[1])
    records = cross.take(1, lp.advance(float("inf"), final=True)) + cross.release(final=True)
    assert lp.stats.stood_between_rows == 0
    assert all(abs(r["time"] - (T0 + 20.0)) < 1.0 for r in records)


def _stood_truth(truth: list[dict[str, Any]], lag_window_s: float) -> list[int]:
    """Indices of truth vehicles whose first axle took longer than the station's lag window
    from the first row to the second: they stood between the rows."""
    out = []
    for j, t in enumerate(truth):
        rows: dict[str, float] = {}
        for sid, wheels in t["sensor_wheels"].items():
            for w in wheels:
                if w["axle"] == 0 and w["on_sensor"]:
                    rows.setdefault(sid.split("-")[1], w["time"])
        if {"A", "B"} <= set(rows) and rows["B"] - rows["A"] > lag_window_s:
            out.append(j)
    return out


def _run(seed: int, pairing: bool) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    site, _ = load_scenario("congestion-stop-go")
    site = site.with_overrides(seed=seed)
    st = Station(site)
    for lp in st.lanes.values():
        lp.stood_pairing = pairing
    res = run_inprocess(site, 60.0, station=st)
    return res.records, res.truth


def test_congestion_vehicles_that_stood_between_the_rows_are_recorded() -> None:
    """``congestion-stop-go`` seed 1, first minute: the cars first in the queue stop with their
    front axle just past row A (the signal 3 m on) and stand through the red phase."""
    records, truth = _run(1, True)
    lag_window = max(lp.t_max for lp in Station(load_scenario("congestion-stop-go")[0]).lanes.values())
    stood = _stood_truth(truth, lag_window)
    assert len(stood) >= 2
    R = [from_message(r, False) for r in records]
    T = [from_message(t, True) for t in truth]
    m = match(R, T)
    got = {j: R[i] for i, j in m.pairs}
    for j in stood:
        assert j in got, f"stood vehicle at {T[j].time:.2f} missed"
        assert got[j].axle_count == T[j].axle_count
        assert "stopped" in got[j].flags
    # without the pairing the same vehicles are missed
    records0, truth0 = _run(1, False)
    m0 = match([from_message(r, False) for r in records0], [from_message(t, True) for t in truth0])
    assert not set(stood) & {j for _, j in m0.pairs}


def test_a_short_stop_between_the_rows_is_matched_and_measured_as_one(monkeypatch: pytest.MonkeyPatch) -> None:
    """A stop short enough that the axle's partner comes inside the lag window: it is matched
    directly, at a mean speed below what its second-row pulses allow (it went faster there than
    on average, so it stood before).  Reckoned as a stood axle: over the loop when it moved off
    (one vehicle with the axle behind it, not a lone axle before the presence), weighed where it
    moved, the spacing from how the axle behind moved off (sumo-urban seed 1, 33.4 s: a car
    recorded as a lone axle and a lone axle, then as one car with a 4.1 m wheelbase)."""
    v = _stood_car(stand_s=3.0)
    records, lanes, _ = run([v])
    rec = only_record(records)
    assert rec["axle_count"] == 2
    assert rec["axle_spacings_m"] == pytest.approx([2.6], abs=0.05)
    assert "stopped" in rec["flags"]
    assert lanes[1].stats.unmatched_first_row == 0 and lanes[1].stats.stood_between_rows == 1
    # taken as a moving axle, it is dated to the loop before the presence: one axle lost
    monkeypatch.setattr(LaneProcessor, "__post_init__", _with_pairing(False))
    records, _, _ = run([_stood_car(stand_s=3.0)])
    assert not any(r["axle_count"] == 2 and abs(r["axle_spacings_m"][0] - 2.6) < 0.05 for r in records)


def only_record(records: list[dict[str, Any]]) -> dict[str, Any]:
    assert len(records) == 1, [(r["axle_count"], r["axle_spacings_m"], r["flags"]) for r in records]
    return records[0]
