"""Axle matching across rows, wheel pairing, classification and legal limits: known cases."""
from __future__ import annotations

import numpy as np
import pytest

from station.classify.limits import load_limits
from station.classify.scheme import load_scheme
from station.lane.matching import MAX_AXLE_SPACING_M, Horizon, choose_lag, contiguous_support, lag_tolerance
from station.lane.rows import pair_row_hits
from station.triggers.pulse_detector import Hit

D = 4.0


def axle_times(t0: float, speed: float, spacings: list[float], x: float) -> list[float]:
    offs = np.concatenate([[0.0], np.cumsum(spacings)])
    return [t0 + (x + o) / speed for o in offs]


def rows_for(vehicles):
    a, b = [], []
    for t0, v, sp in vehicles:
        a += axle_times(t0, v, sp, 0.0)
        b += axle_times(t0, v, sp, D)
    return sorted(a), sorted(b)


@pytest.mark.parametrize("spacings", [[2.6], [4.0], [3.6, 1.3, 8.0, 1.3], [6.5], [1.3, 1.3]])
def test_true_lag_wins_for_one_vehicle(spacings):
    v = 25.0
    a, b = rows_for([(10.0, v, spacings)])
    for t in a:
        j, lag, support = choose_lag(t, a, b, D, 10 / 3.6, 250 / 3.6, 25.0)
        assert lag == pytest.approx(D / v, abs=1e-9)
        assert support == len(spacings) + 1


def test_close_following_vehicles_at_different_speeds():
    # a truck then a car 1.3 s behind, faster: B hits interleave with the next vehicle's A hits
    vehicles = [(10.0, 31.4, [5.4]), (11.3, 28.6, [2.4]), (12.6, 22.0, [3.6, 1.3, 8.0, 1.3])]
    a, b = rows_for(vehicles)
    used_after = float("-inf")
    lags = []
    for t in a:
        j, lag, _ = choose_lag(t, a, b, D, 10 / 3.6, 250 / 3.6, 25.0, after_t=used_after)
        used_after = t + lag
        lags.append(lag)
    expect = [D / 31.4] * 2 + [D / 28.6] * 2 + [D / 22.0] * 5
    assert lags == pytest.approx(expect, abs=1e-9)


def test_no_candidate_gives_none():
    assert choose_lag(5.0, [5.0], [1.0, 20.0], D, 10 / 3.6, 250 / 3.6, 25.0) == (None, None, 0)


def test_contiguous_support_stops_at_a_mismatch():
    a = [0.0, 0.1, 0.2, 5.0]
    b = [0.16, 0.26, 0.5, 5.16]
    assert contiguous_support(0, 0.16, a, b, D) == 2     # 0.0 and 0.1 match, 0.2 does not


def hit(ch: str, t: float) -> Hit:
    return Hit(ch, t, 1.0, 1.0, t - 0.005, t + 0.005)


def test_support_walk_reports_how_far_it_looked():
    """The horizon of a walk: an axle spacing past the last first-row axle it reached (to know
    no further axle joins the chain), and the second-row times it had to look up."""
    a = [0.0, 0.1]
    b = [0.16, 0.26]
    h = Horizon()
    assert contiguous_support(0, 0.16, a, b, D, drift=False, horizon=h) == 2
    assert h.first == pytest.approx(0.1 + MAX_AXLE_SPACING_M * 0.16 / D)
    assert h.second == pytest.approx(0.1 + 0.16 + lag_tolerance(0.16))
    # the same lists cut before that horizon could hide a third axle: the walk's answer then
    # is not final, and the horizon says so
    h2 = Horizon()
    assert contiguous_support(0, 0.16, [0.0, 0.1, 0.2], [0.16, 0.26, 0.36], D, drift=False, horizon=h2) == 3
    assert h2.first > h.first


def test_wheels_pair_into_axles():
    hits = [hit("L", 1.000), hit("R", 1.0003), hit("L", 1.05), hit("R", 1.0502), hit("L", 2.0)]
    axles = pair_row_hits(hits, "A", 0.015)
    assert [sorted(a.hits) for a in axles] == [["L", "R"], ["L", "R"], ["L"]]
    assert axles[0].t_s == pytest.approx(1.00015)


@pytest.fixture(scope="module")
def scheme():
    return load_scheme("configs/classification/fhwa13.toml")


@pytest.mark.parametrize("spacings,gvw,cls", [
    ([2.6], 1400, 2), ([3.4], 2600, 3), ([4.8], 9000, 5), ([6.5], 15000, 4),
    ([4.2, 1.3], 20000, 6), ([3.6, 1.3, 8.0, 1.3], 35000, 9), ([1.2], 300, 1),
    # seven axles: a 4S3 (L T T L T T) is one trailer, 10; a B-double (L T L T L T) is 13
    ([3.0, 1.3, 1.3, 6.0, 1.3, 1.3], 44000, 10), ([3.5, 1.3, 6.0, 1.3, 5.0, 1.3], 50000, 13),
    ([0.6], 1000, 15),
])
def test_fhwa_classes(scheme, spacings, gvw, cls):
    assert scheme.classify(spacings, gvw) == cls


def test_eu_limits_flags():
    lim = load_limits("configs/limits/eu.toml").model_copy(update={"tolerance_percent": 0.0})   # the bare limits
    groups = [[0], [1, 2], [3, 4]]
    sp = [3.6, 1.3, 8.0, 1.3]
    assert lim.flags([7000, 8000, 8000, 7500, 7500], groups, sp, 38000) == []
    assert lim.flags([12000, 8000, 8000, 7500, 7500], groups, sp, 43000) == ["overweight_axle", "overweight_gross"]
    assert lim.flags([7000, 9500, 9500, 7500, 7500], groups, sp, 41000) == ["overweight_group", "overweight_gross"]
