"""Violation flags with the measurement tolerance, tailgating, and the pre-selection decision."""
from __future__ import annotations

from pathlib import Path

import pytest

from protocols.errors import ConfigError
from station.classify.headway import HeadwayCheck
from station.classify.limits import HeadwaySettings, limits_from_text, load_limits
from station.preselection import Preselector, over_probability

ROOT = Path(__file__).resolve().parents[2]
GROUPS = [[0], [1, 2], [3, 4]]
SP = [3.6, 1.3, 8.0, 1.3]


@pytest.fixture(scope="module")
def eu():
    return load_limits(ROOT / "configs/limits/eu.toml")


def test_flags_apply_the_cost323_tolerance_of_the_accuracy_class(eu):
    assert eu.accuracy_class == "B(10)"
    assert (eu.tolerance("gross"), eu.tolerance("group"), eu.tolerance("single_axle")) == (10, 13, 15)
    # 12 t on the 11.5 t steer axle and 43 t gross: over the bare limits, within the tolerance
    assert eu.flags([12000, 8000, 8000, 7500, 7500], GROUPS, SP, 43000) == []
    # 13.5 t (> 11.5 t x 1.15) and 44.5 t (> 40 t x 1.10): over whatever the error in class B(10)
    assert eu.flags([13500, 8000, 8000, 7500, 7500], GROUPS, SP, 44500) == ["overweight_axle", "overweight_gross"]
    # the tandem: 18 t limit at 1.3 m, x 1.13 = 20.34 t
    assert eu.flags([7000, 10300, 10300, 6000, 6000], GROUPS, SP, 39600) == ["overweight_group"]
    assert eu.flags([7000, 10000, 10000, 6000, 6000], GROUPS, SP, 39000) == []


def test_tolerance_percent_overrides_the_class(eu):
    lim = eu.model_copy(update={"tolerance_percent": 0.0})
    assert lim.flags([12000, 8000, 8000, 7500, 7500], GROUPS, SP, 43000) == ["overweight_axle", "overweight_gross"]


@pytest.mark.parametrize("line,message", [
    ('accuracy_class = "B(10)"', "accuracy_class"),
    ("[gross_by_axles]\n2 = 18000", "key 'two'"),
])
def test_bad_limits_are_refused(line, message):
    text = (ROOT / "configs/limits/eu.toml").read_text()
    if "accuracy" in line:
        text = text.replace(line, 'accuracy_class = "Z(99)"')
    else:
        text = text.replace(line, "[gross_by_axles]\ntwo = 18000")
    with pytest.raises(ConfigError) as exc:
        limits_from_text(text, "eu.toml")
    assert message in str(exc.value) and "eu.toml" in str(exc.value)


def rec(vid, t, v=25.0, length=4.5, flags=(), lane=1, loads=(700, 600), spacings=(2.6,), groups=((0,), (1,))):
    return {"vehicle_id": vid, "lane": lane, "time": t, "speed_mps": v, "length_m": length,
            "axle_spacings_m": list(spacings), "axle_loads_kg": list(loads), "axle_groups": [list(g) for g in groups],
            "gvw_kg": float(sum(loads)), "flags": list(flags), "class": 2}


def test_tailgating_is_the_rear_to_front_gap_below_the_threshold():
    h = HeadwayCheck(HeadwaySettings(min_gap_s=0.9, min_speed_kmh=50))
    a = rec("a", 100.0)                  # rear at 100.18 s
    b = rec("b", 100.9)                  # gap 0.72 s: tailgating
    c = rec("c", 102.5)                  # gap 1.42 s behind b
    slow = rec("d", 103.0, v=5.0)        # close, but a queue (18 km/h)
    assert h.apply(a) is None and "tailgating" not in a["flags"]
    assert h.apply(b) == pytest.approx(0.72) and "tailgating" in b["flags"]
    assert h.apply(c) == pytest.approx(1.42) and "tailgating" not in c["flags"]
    assert h.apply(slow) < 0.9 and "tailgating" not in slow["flags"]
    other_lane = rec("e", 100.95, lane=2)
    assert h.apply(other_lane) is None   # lanes are separate


def test_tailgating_compares_with_the_vehicle_ahead_in_time_not_the_last_published():
    """A lane publishes a record that waited for its neighbours (one-sided) after the complete
    ones behind it: the late one is compared with the vehicle ahead of it in time, and the gap
    to a vehicle behind it (negative) never flags it."""
    h = HeadwayCheck(HeadwaySettings(min_gap_s=0.9, min_speed_kmh=50))
    a = rec("a", 100.0)
    later = rec("c", 110.0)              # published before the held record b
    held = rec("b", 102.5)               # 2.32 s behind a's rear, 7.5 s ahead of c
    assert h.apply(a) is None
    assert h.apply(later) == pytest.approx(9.82)
    assert h.apply(held) == pytest.approx(2.32) and "tailgating" not in held["flags"]
    close = rec("d", 101.0)              # published last, 0.82 s behind a's rear
    assert h.apply(close) == pytest.approx(0.82) and "tailgating" in close["flags"]


SEMI = dict(spacings=SP, groups=GROUPS)


def test_preselection_probability_follows_the_tolerance(eu):
    p = Preselector(eu)
    legal = p.decide(rec("l", 0.0, loads=(6500, 7000, 7000, 6000, 6000), **SEMI))        # 32.5 t of 40 t
    near = p.decide(rec("n", 1.0, loads=(7000, 7800, 7800, 7700, 7700), **SEMI))         # 38 t: 95 %
    over = p.decide(rec("o", 2.0, loads=(7500, 9000, 9000, 9000, 9000), **SEMI))         # 43.5 t
    assert not legal["send"] and legal["probability"] < 0.01
    # 38 t of 40 t with sigma = 10 %/1.96: P = Phi(-0.05 / 0.051) = 0.16 < 0.25: cleared
    assert not near["send"] and near["probability"] == pytest.approx(0.164, abs=0.01)
    assert over["send"] and over["criterion"] == "gross"
    assert {(r["criterion"], r["limit_kg"]) for r in over["reasons"]} == {("gross", 40000), ("group", 18000)}
    assert p.stats() == {"sent": 1, "cleared": 2}


def test_low_confidence_widens_the_uncertainty_and_sends_the_near_vehicle(eu):
    p = Preselector(eu)
    near = p.decide(rec("n", 1.0, loads=(7000, 7800, 7800, 7700, 7700), flags=("partial_on_sensor",), **SEMI))
    assert near["confidence"] == "low" and near["send"] and near["probability"] == pytest.approx(0.31, abs=0.01)


def test_zero_tolerance_is_the_plain_comparison(eu):
    lim = eu.model_copy(update={"tolerance_percent": 0.0})
    c = lim.checks([7000, 8000, 8000, 8600, 8600], GROUPS, SP, 40200)[-1]
    assert c.criterion == "gross" and over_probability(c) == 1.0
    assert Preselector(lim).decide(rec("x", 0.0, loads=(7000, 8000, 8000, 8500, 8500), **SEMI))["send"] is False


def test_the_station_tolerance_table_is_the_metrology_one():
    """station/classify/tolerance.py copies the COST 323 widths (the station must not import
    metrology); they must agree with metrology.cost323's closed forms."""
    from metrology import cost323
    from station.classify.tolerance import COST323_DELTA
    names = {"gross": "gross", "group": "group", "single_axle": "single", "axle_of_group": "axle_of_group"}
    for crit, by_class in COST323_DELTA.items():
        for cls, delta in by_class.items():
            d = float(cls[cls.index("(") + 1:-1])
            assert cost323.tolerance_percent(names[crit], d) == pytest.approx(delta, abs=0.51), (crit, cls)
