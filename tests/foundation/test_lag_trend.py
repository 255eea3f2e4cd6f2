"""An axle's acceleration from its pulse durations (station.lane.pulse_shape.pulse_acceleration),
the lag it predicts for the next axle (station.lane.matching.kinematic_lag) and the support walk
that starts from it (contiguous_support ``accel0``): known values, and the case it is for, a
truck moving off from a queue."""
from __future__ import annotations

import math

import pytest

from station.lane.matching import MAX_DRIFT_S, contiguous_support, kinematic_lag
from station.lane.pulse_shape import ACCEL_PRIOR_SD, DURATION_RATIO_SD, TREND_SIGMAS, pulse_acceleration
from station.triggers.pulse_detector import Hit
from tests.firmware.synth import default_lanes

PRINT_M = 0.2


def _hit(channel: str, t: float, v: float, width_m: float) -> Hit:
    dur = (PRINT_M + width_m) / v
    return Hit(channel, t, 1.0, 1.0, t - dur / 2, t + dur / 2)


def _pair(v1: float, v2: float):
    lanes, _ = default_lanes()
    L = lanes[1].layout
    a, b = "L1-A-left", "L1-B-left"
    lag = 2 * L.d_m / (v1 + v2)                 # constant acceleration: the mean of the two speeds
    return ([_hit(a, 0.0, v1, L.sensors[a].width_m)], [_hit(b, lag, v2, L.sensors[b].width_m)], lag, L)


def test_acceleration_of_a_vehicle_speeding_up_at_a_crawl() -> None:
    first, second, lag, L = _pair(3.0, 5.0)      # 3 -> 5 m/s over the 4 m base: 1.0 s, 2 m/s^2
    assert lag == pytest.approx(1.0)
    a, a_tol = pulse_acceleration(first, second, lag, L)
    sd_a = (L.d_m / lag) ** 2 * DURATION_RATIO_SD / L.d_m          # 0.28 m/s^2 at 4 m/s
    assert sd_a == pytest.approx(0.28)
    assert a == pytest.approx(2.0 / (1 + (sd_a / ACCEL_PRIOR_SD) ** 2), rel=1e-9)   # 1.85
    assert a == pytest.approx(1.855, abs=1e-3)
    assert a_tol == pytest.approx(TREND_SIGMAS * (1 / ACCEL_PRIOR_SD ** 2 + 1 / sd_a ** 2) ** -0.5)
    # braking: the opposite sign
    first, second, lag, L = _pair(5.0, 3.0)
    assert pulse_acceleration(first, second, lag, L)[0] == pytest.approx(-1.855, abs=1e-3)


def test_at_speed_the_pulses_do_not_measure_acceleration() -> None:
    # the same 2 m/s^2 at 30 m/s changes the speed by 0.5 % over the base, far inside the
    # ratio's spread: the estimate fades out and the tolerance is the traffic's
    first, second, lag, L = _pair(29.87, 30.13)
    a, a_tol = pulse_acceleration(first, second, lag, L)
    assert abs(a) < 0.01 * 2.0
    assert a_tol == pytest.approx(TREND_SIGMAS * ACCEL_PRIOR_SD, rel=0.01)


def test_kinematic_lag_known_values() -> None:
    d = 4.0
    assert kinematic_lag(0.4, 1.0, 0.0, d) == pytest.approx(0.4)          # constant speed
    # 1 m/s^2, first axle 2 m/s at the first row (lag 1.657 s), the next one 2 s later at 4 m/s
    lag0 = (math.sqrt(2.0 ** 2 + 2 * 1.0 * d) - 2.0) / 1.0
    assert kinematic_lag(lag0, 2.0, 1.0, d) == pytest.approx((math.sqrt(16 + 8) - 4.0), rel=1e-9)
    # braking so hard the next axle would stand before the second row
    assert kinematic_lag(1.0, 3.0, -2.0, d) == pytest.approx(1.0 + MAX_DRIFT_S)


# a semi-trailer moving off from a queue (congestion-stop-go seed 1, lane 1, 125 s): its axles'
# times on the two rows 4 m apart; from 3 km/h at the first row, the lag falls from 1.94 s to
# 0.65 s over its five axles
SEMI_A = [125.83, 127.73, 128.12, 129.74, 129.97]
SEMI_B = [127.77, 128.78, 129.07, 130.42, 130.62]


def test_the_walk_from_the_pulses_acceleration_follows_a_truck_moving_off() -> None:
    lag = SEMI_B[0] - SEMI_A[0]
    # holding the lag, the walk finds nothing where the second axle's partner is
    assert contiguous_support(0, lag, SEMI_A, SEMI_B, 4.0) < 5
    # from the pulses: 0.9 -> 3.2 m/s over the base, 1.2 m/s^2, known to +-0.3
    assert contiguous_support(0, lag, SEMI_A, SEMI_B, 4.0, accel0=(1.18, 0.3)) == 5
    # a constant speed claimed by the pulses finds no chain either
    assert contiguous_support(0, lag, SEMI_A, SEMI_B, 4.0, accel0=(0.0, 0.3)) < 5


# a bus in lane 2 at 94 km/h and, 0.07 s behind it, the right wheels of a car wandering in lane 1
# on lane 2's facing half (wander seed 2, 9.4 s): first-row and second-row axle times of lane 2
BUS_A, SPILL_A = [9.405, 9.644], [9.476, 9.695]
BUS_B, SPILL_B = [9.557, 9.796], [9.644, 9.863]


def test_the_walk_steps_over_another_vehicles_one_sided_axles() -> None:
    first = sorted(BUS_A + SPILL_A)
    second = sorted(BUS_B + SPILL_B)
    lag = BUS_B[0] - BUS_A[0]
    wrong = BUS_B[1] - BUS_A[0]          # the bus's first axle to its own second one's partner
    # the interleaved wheel ends the walk: the bus's lag has the support of one axle, and the
    # wrong lag, drifting through the car's wheel (0.391 s, then 0.387 s), that of two
    for drift in (False, True):
        assert contiguous_support(0, lag, first, second, 4.0, drift=drift) == 1
    assert contiguous_support(0, wrong, first, second, 4.0) == 2
    # stepping over one-sided axles that find no partner: the bus's two axles agree
    skip = frozenset(SPILL_A)
    for drift in (False, True):
        assert contiguous_support(0, lag, first, second, 4.0, drift=drift, skip=skip) == 2
    # a step over is no support: the wrong lag gets no more than before
    assert contiguous_support(0, wrong, first, second, 4.0, skip=skip) == 2
