"""The weighing floor (perfect sensors combined as the station combines its own) and the
contract's matching of lane changers in the next lane, against hand-computed values."""
from __future__ import annotations

import numpy as np
import pytest

from metrology.matching import match
from metrology.vehicles import Vehicle
from metrology.weight_floor import compare, floor_gvw_kg

ROWS = {"A-l": "1:A", "A-r": "1:A", "B-l": "1:B", "B-r": "1:B"}


def test_floor_takes_the_station_s_sensors_row_sums_and_the_mean_of_rows() -> None:
    record = {"axle_count": 2, "sensor_raw_kg": {"A-l": [1.0, 1.0], "A-r": [1.0, 1.0], "B-l": [1.0, None], "B-r": [1.0, 1.0]}}
    truth = {"sensor_truth_kg": {"A-l": [500.0, 400.0], "A-r": [510.0, 390.0], "B-l": [490.0, 420.0], "B-r": [520.0, 380.0]}}
    # axle 0: rows (1010, 1010) -> 1010; axle 1: row A 790, row B only B-r (the station lost
    # B-l for it) 380 -> mean 585
    assert floor_gvw_kg(record, truth, ROWS) == pytest.approx(1010.0 + 585.0)
    # a sensor the station read but the wheel missed (truth null) counts 0
    truth["sensor_truth_kg"]["A-l"] = [None, 400.0]
    assert floor_gvw_kg(record, truth, ROWS) == pytest.approx(0.5 * (510 + 1010) + 585.0)
    assert floor_gvw_kg({"axle_count": 2, "sensor_raw_kg": {}}, truth, ROWS) is None


def test_compare_gives_the_ratio_of_station_to_floor_on_the_same_trucks() -> None:
    records, truth = [], []
    for k, (station_kg, perfect_kg) in enumerate([(10400.0, 10200.0), (9500.0, 9900.0), (10100.0, 10000.0)]):
        t = 100.0 + 10 * k
        records.append({"vehicle_id": f"r{k}", "lane": 1, "time": t, "speed_mps": 20.0, "axle_count": 1,
                        "axle_loads_kg": [station_kg], "gvw_kg": station_kg, "flags": [],
                        "sensor_raw_kg": {"A-l": [1.0], "B-l": [1.0]}})
        truth.append({"vehicle_id": f"t{k}", "lane": 1, "time": t + 0.1, "speed_mps": 20.0,
                      "static_axle_loads_kg": [10000.0], "gvw_kg": 10000.0, "axle_spacings_m": [],
                      "sensor_truth_kg": {"A-l": [perfect_kg], "B-l": [perfect_kg]}})
    rep = compare(records, truth, ROWS)
    assert rep["vehicles"] == 3
    assert rep["station_std_percent"] == pytest.approx(float(np.std([4.0, -5.0, 1.0], ddof=1)))
    assert rep["floor_std_percent"] == pytest.approx(float(np.std([2.0, -1.0, 0.0], ddof=1)))
    assert rep["std_ratio"] == pytest.approx(rep["station_std_percent"] / rep["floor_std_percent"])


def _v(lane: int, t: float, labels: list[str] | None = None) -> Vehicle:
    return Vehicle("x", lane, t, 20.0, None, None, None, None, None, None, None, labels=labels or [])


def test_a_lane_changer_matches_a_record_in_the_next_lane_and_nobody_else_does() -> None:
    truth = [_v(1, 10.0, ["lane_change"]), _v(1, 20.0), _v(2, 30.0, ["straddle"])]
    records = [_v(2, 10.1), _v(2, 20.1), _v(1, 30.1)]
    m = match(records, truth)
    assert sorted(m.pairs) == [(0, 0), (2, 2)]
    assert m.missed == [1] and m.phantom == [1]
    # two lanes away is never the same vehicle
    assert match([_v(3, 10.1)], [_v(1, 10.0, ["lane_change"])]).pairs == []
