"""What a wheel's pulse on a line sensor can look like: speed bounds from its duration, and the
shape test that keeps spikes and crosstalk from becoming axles.

A tyre of contact length ``l`` at speed ``v`` loads a sensor ``w`` wide along travel for
``(l + w) / v`` (brief Eq 1.4's integration window); the trigger sees a little less, the part
above the onset threshold.  Contact lengths of road tyres run from about 0.08 m (a motorcycle
tyre) to about 0.30 m (a loaded truck's dual or super-single; Gillespie, *Fundamentals of
Vehicle Dynamics*, ch. 10, and the COST 323 tyre data), so one hit bounds the speed of its
wheel to within a factor of about three: enough to tell a vehicle crawling at 3 km/h from the
one behind it at 15 km/h, which the lag alone cannot.

Measured on the emulator's default line sensors (w = 0.03 m, onset 150 N) over the whole
fleet: ``v * (t_off - t_on)`` lies in 0.15-0.33 m; the bounds below (0.06-0.50 m of print above
the threshold) keep a wide margin for light wheels (a motorcycle's 0.08-0.10 m print, a shorter
part above threshold) and heavy duals.
"""
from __future__ import annotations

import math

from station.triggers.pulse_detector import Hit

from .layout import LaneLayout, WeighSensor

#: shortest and longest tyre contact above the trigger threshold, m
PRINT_MIN_M = 0.06
PRINT_MAX_M = 0.50
#: the shortest pulse any wheel can give: the shortest print over the narrowest strip at the
#: highest speed the station handles (a pulse shorter than this is a spike, not a wheel)
SPIKE_FACTOR = 0.5
#: acceleration bound used to widen a lag prior (m/s^2), as in :mod:`.matching`
A_PRIOR_MPS2 = 3.5


def footprint_bounds(s: WeighSensor) -> tuple[float, float]:
    """Range of ``v * duration`` (m) for a wheel on sensor ``s``."""
    return s.width_m + PRINT_MIN_M, s.width_m + PRINT_MAX_M


def min_duration_s(s: WeighSensor, v_max_mps: float) -> float:
    """Pulses shorter than this cannot be a wheel (an EM spike, a glitch)."""
    return SPIKE_FACTOR * footprint_bounds(s)[0] / v_max_mps


def speed_range(h: Hit, s: WeighSensor) -> tuple[float, float]:
    """Speeds (m/s) a wheel giving hit ``h`` on sensor ``s`` can have had."""
    dur = max(h.t_off_s - h.t_on_s, 1e-6)
    lo, hi = footprint_bounds(s)
    return lo / dur, hi / dur


def speed_bounds(hits: list[Hit], layout: LaneLayout) -> tuple[float, float]:
    """Speeds (m/s) the wheels of one axle's ``hits`` can have had: the intersection of their
    ranges, or the widest if they disagree."""
    ranges = [speed_range(h, layout.sensors[h.channel]) for h in hits]
    lo = max(r[0] for r in ranges)
    hi = min(r[1] for r in ranges)
    if lo > hi:
        lo, hi = min(r[0] for r in ranges), max(r[1] for r in ranges)
    return lo, hi


def pulse_speed(hits: list[Hit], layout: LaneLayout) -> float:
    """A wheel's speed from its line-sensor pulses alone: the geometric middle of what their
    durations allow (:func:`speed_bounds`, within a factor ~1.8 either way), for where nothing
    better is known; the station's floor without a line-sensor pulse."""
    line = [h for h in hits if not layout.sensors[h.channel].area]
    if not line:
        return layout.v_min_mps
    lo, hi = speed_bounds(line, layout)
    return max(float((lo * hi) ** 0.5), layout.v_min_mps)


def mean_duration(hits: list[Hit], layout: LaneLayout) -> float | None:
    """Mean duration (s) of the line-sensor pulses among ``hits`` (None: none)."""
    ds = [h.t_off_s - h.t_on_s for h in hits if not layout.sensors[h.channel].area]
    return sum(ds) / len(ds) if ds else None


def ratio_kinematics(ratio: float, d_m: float, lag_s: float) -> tuple[float, float]:
    """(speed at the first row, acceleration) of an axle whose pulses lasted ``ratio`` times
    longer on the first row than on the second, ``lag_s`` apart over ``d_m``: one tyre's pulse
    lasts ``(print + w) / v`` on every row, so ``ratio = v2 / v1`` whatever the print, and with
    a constant acceleration the mean speed ``d / lag`` is ``(v1 + v2) / 2``."""
    v1 = 2 * d_m / (lag_s * (1 + ratio))
    return v1, (ratio - 1) * v1 / lag_s


def lag_prior(hits: list[Hit], layout: LaneLayout) -> tuple[float, float]:
    """Range of the row-to-row lag (s) consistent with the first-row hits of an axle.

    The speed range of the wheels (the intersection over the axle's hits, or the widest if they
    disagree) is widened by what the largest acceleration can change over the base ``D``."""
    lo, hi = speed_bounds(hits, layout)
    lo, hi = max(lo, layout.v_min_mps), min(hi, layout.v_max_mps)
    if lo > hi:
        lo = hi = min(max(lo, layout.v_min_mps), layout.v_max_mps)
    d, a = layout.d_m, A_PRIOR_MPS2
    lag_lo = (-hi + math.sqrt(hi * hi + 2 * a * d)) / a      # speeding up from the fastest
    lag_hi = 1.5 * d / lo                                     # slowing down (not to a stop)
    return lag_lo, min(lag_hi, d / layout.v_min_mps)


def plausible_wheel(h: Hit, s: WeighSensor, v_max_mps: float) -> bool:
    """False for a pulse too short for any wheel at any speed the station handles."""
    return (h.t_off_s - h.t_on_s) >= min_duration_s(s, v_max_mps)


#: slack on the footprint bounds for the speed change between two rows (+-3.5 m/s^2 over the
#: base changes the speed by ~10 % at 40 km/h) and timing jitter
PAIR_SLACK = 1.2


def consistent_pair(first: list[Hit], second: list[Hit], lag_s: float, layout: LaneLayout) -> bool:
    """Could the wheels of ``first`` (first row) and ``second`` (second row) be the same ones,
    ``lag_s`` apart?  At the mean speed ``D / lag`` every pulse must show a footprint a tyre
    can have (a wrong lag implies prints too short or too long on one of the rows)."""
    v = layout.d_m / lag_s
    for h in (*first, *second):
        s = layout.sensors[h.channel]
        if s.area:
            continue
        lo, hi = footprint_bounds(s)
        length = v * (h.t_off_s - h.t_on_s)
        if not lo / PAIR_SLACK <= length <= hi * PAIR_SLACK:
            return False
    return True


#: spread of the ratio of one tyre's pulse durations on two rows at one speed (its print
#: changes with the dynamic load, ~+-10 % between rows, and a print's length goes roughly with
#: the load to the power 0.7: Gillespie ch. 10), as a fraction
DURATION_RATIO_SD = 0.07
#: spread of vehicles' accelerations through an array, m/s^2 (issue 10's traffic brakes and
#: accelerates within +-3 m/s^2, most of it within +-1)
ACCEL_PRIOR_SD = 1.0


#: the acceleration tolerance is this many standard deviations of the estimate
TREND_SIGMAS = 3.0


def pulse_acceleration(first: list[Hit], second: list[Hit], lag_s: float,
                       layout: LaneLayout) -> tuple[float, float] | None:
    """The acceleration (m/s^2) of an axle between the rows ``lag_s`` apart, from its pulses
    there, and how far off that may be (m/s^2); None without line-sensor pulses.

    A tyre's pulse lasts ``(print + w) / v`` on every row, so the ratio of its durations is the
    ratio of its speeds, ``r = v2 / v1``, whatever the print.  With a constant acceleration the
    mean speed is ``D / lag = (v1 + v2) / 2``, so ``a = (v2 - v1) / lag``.  The ratio's own
    spread (DURATION_RATIO_SD) makes ``a`` uncertain by ``v^2 sd / D``: negligible at a crawl,
    larger than any acceleration at speed.  So the estimate is shrunk towards zero by its
    uncertainty against the traffic's (ACCEL_PRIOR_SD), the posterior mean of a normal prior:
    it is used where the pulses measure it, and fades out where they cannot.  The tolerance is
    TREND_SIGMAS posterior standard deviations, never more than the hardest braking
    (A_PRIOR_MPS2)."""
    d1, d2 = mean_duration(first, layout), mean_duration(second, layout)
    if d1 is None or d2 is None or lag_s <= 0:
        return None
    d = layout.d_m
    _, a = ratio_kinematics(d1 / max(d2, 1e-9), d, lag_s)
    v = d / lag_s
    sd_a = v * v * DURATION_RATIO_SD / d
    a = a / (1 + (sd_a / ACCEL_PRIOR_SD) ** 2)
    a = max(-A_PRIOR_MPS2, min(A_PRIOR_MPS2, a))
    sd_post = 1.0 / math.sqrt(1.0 / ACCEL_PRIOR_SD ** 2 + 1.0 / max(sd_a, 1e-9) ** 2)
    return a, min(A_PRIOR_MPS2, TREND_SIGMAS * sd_post)
