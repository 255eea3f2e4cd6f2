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


def test_scenario_table_figures_against_hand_counts() -> None:
    from metrology.scenario_table import figures, table_text
    truth, records = [], []
    for k in range(4):
        t = 100.0 + 10 * k
        labels = ["lane_change"] if k == 0 else []
        truth.append({"vehicle_id": f"t{k}", "lane": 1, "time": t, "speed_mps": 20.0, "axle_spacings_m": [3.0],
                      "static_axle_loads_kg": [5000.0, 5000.0], "gvw_kg": 10000.0, "class": 5, "labels": labels,
                      "vehicle_type": "car" if k == 2 else "truck2",     # TLS truth 2 / 6
                      "sensor_truth_kg": {"A-l": [5000.0, 5000.0], "B-l": [5000.0, 5000.0]}})
        if k == 3:
            continue          # missed
        records.append({"vehicle_id": f"r{k}", "lane": 2 if k == 0 else 1, "time": t + 0.05,
                        "speed_mps": 20.0 * (1.02 if k == 1 else 1.0), "axle_count": 2, "axle_spacings_m": [3.05],
                        "axle_loads_kg": [5000.0, 5000.0], "gvw_kg": 10000.0 + 100 * k, "class": 5,
                        "flags": ["lane_change"] if k == 0 else [],
                        "sensor_raw_kg": {"A-l": [1.0, 1.0], "B-l": [1.0, 1.0]}})
    records.append({"vehicle_id": "ghost", "lane": 1, "time": 500.0, "speed_mps": 20.0, "axle_count": 1,
                    "axle_spacings_m": [], "axle_loads_kg": [300.0], "gvw_kg": 300.0, "class": 1, "flags": []})
    f = figures(records, truth, ROWS)
    assert f["truth"] == 4 and f["records"] == 4
    assert f["detection_percent"] == pytest.approx(75.0) and f["phantom_percent"] == pytest.approx(25.0)
    assert f["cross_truth"] == 1 and f["cross_flagged_percent"] == pytest.approx(100.0)
    assert f["false_cross_percent"] == pytest.approx(0.0)
    assert f["speed_p95_percent"] == pytest.approx(float(np.percentile([0.0, 2.0, 0.0], 95)))
    assert f["spacing_p95_m"] == pytest.approx(0.05)
    assert f["axle_count_percent"] == pytest.approx(100.0) and f["class_percent"] == pytest.approx(100.0)
    # TLS: every record is a 3 m, 10 t two-axle (Lkw, 6); the k = 2 truth is a car (2)
    assert f["tls_percent"] == pytest.approx(200 / 3)
    assert f["gvw_trucks"] == 3 and f["floor_std_percent"] == pytest.approx(0.0)
    assert f["floor_ratio"] is None          # a floor with no spread gives no ratio, not a division by 0
    row = table_text([{"scenario": "x", "seed": 1, **f}]).splitlines()[1].split()
    assert row[:5] == ["x", "1", "4", "75.0", "25.0"]
