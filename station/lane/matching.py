"""Matching axles across rows: which axle on the second row is the one seen on the first.

Vehicles run at (nearly) constant speed over a few metres, so all axles of one vehicle reach
the second row after the same lag ``T = D / v``.  For an axle on the first row, each axle on
the second row within the plausible lag range is a candidate; a candidate's *support* is the
number of first-row axles nearby (within one vehicle length at that speed) that also find a
second-row axle at the same lag.  The true lag is supported by every axle of the vehicle, a
wrong one only by coincidences, so the best-supported candidate wins (ties: the smaller lag).
This is coincidence triggering across sensors, with the lag as the unknown.

Two extensions for traffic that is not at constant speed (issue 11):

* the lag may *drift* from one axle to the next: a vehicle accelerating at ``a`` changes its
  lag ``T = D / v`` by ``dT/dt = -T^2 a / D`` per second of time between axles, so the support
  walk follows the lag axle by axle with a tolerance that grows by ``A_MAX * T^2 / D`` per
  second of gap (``A_MAX`` 3.5 m/s^2: the hardest braking or acceleration the traffic does,
  issue 10's +-3 m/s^2 plus margin);
* a *prior* on the lag from the pulses' durations (:mod:`.pulse_shape`): a wheel at speed ``v``
  loads a line sensor for ``(print + w) / v``; candidates whose lag is far outside the range
  the two rows' pulses allow lose against those inside it, and ties go to the lag nearest the
  prior's centre.  Below 10 km/h this is what keeps a slow vehicle's axle from being matched
  with the next, faster vehicle's.
"""
from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable
from dataclasses import dataclass

from .rows import RowAxle


@dataclass
class AxlePassage:
    first: RowAxle
    second: RowAxle | None
    others: dict[str, RowAxle]                 # further rows, matched by expected time
    lag_s: float | None
    speed_mps: float | None
    support: int = 0
    #: the axle stood between the rows: its first-row crossing came before the stop, every
    #: later row's after it (station.lane.processor: stood pairing); ``speed_mps`` is then its
    #: mean speed over the rows, and ``moved_mps`` the vehicle's speed as it moved off
    stood: bool = False
    moved_mps: float | None = None


def lag_tolerance(lag: float) -> float:
    """How far the axles of one vehicle may differ in lag: timing jitter plus a small speed change."""
    return 0.001 + 0.002 * lag


#: the longest gap between consecutive axles of one vehicle, m
MAX_AXLE_SPACING_M = 15.0
#: the largest acceleration or deceleration through the array, m/s^2 (issue 10: +-3 m/s^2)
A_MAX_MPS2 = 3.5
#: once the lag's trend is known from two axles, the fraction of the drift tolerance left for
#: a change of acceleration
DRIFT_TREND = 0.25


#: a drift tolerance never exceeds this, s (a vehicle that may have stopped between the rows)
MAX_DRIFT_S = 30.0
#: one-sided first-row axles a support walk may step over in a row (contiguous_support ``skip``)
MAX_SKIPPED = 2


def drift_tolerance(lag: float, gap_s: float, d_m: float, a_max: float = A_MAX_MPS2) -> float:
    """Extra lag tolerance between two axles ``gap_s`` apart: what ``A_MAX_MPS2`` can change.

    The lag is ``T = D / v``, so ``d(1/T)/dt = a / D``: under a constant deceleration ``a`` the
    lag after ``gap_s`` is ``1 / (1/T - a gap / D)``.  Braking lengthens the lag more than
    acceleration shortens it, so the tolerance is the braking side.  (To first order this is
    ``a T^2 gap / D``; that form, used before, was short by ~25 % for a car braking at 3 m/s^2
    between its axles, and lost the support of its second axle.)"""
    if lag <= 0:
        return 0.0
    inv = 1.0 / lag - a_max * abs(gap_s) / d_m
    if inv <= 1.0 / (lag + MAX_DRIFT_S):
        return MAX_DRIFT_S
    return 1.0 / inv - lag


@dataclass
class Horizon:
    """How far into each row's data a matching decision looked: the latest time up to which it
    had to know every first-row and every second-row axle (to find one, or to know there is
    none).  A decision whose horizon lies inside the data already complete is the one the
    complete data would give, so it can be taken before its whole window is in
    (station.lane.processor: a vehicle is decided as soon as its own axles settle it, not
    after the longest vehicle's support window)."""
    first: float = float("-inf")
    second: float = float("-inf")

    def needs_first(self, t: float) -> None:
        if t > self.first:
            self.first = t

    def needs_second(self, t: float) -> None:
        if t > self.second:
            self.second = t


def kinematic_lag(lag: float, gap_s: float, accel: float, d_m: float) -> float:
    """The row-to-row lag of an axle ``gap_s`` after one whose lag is ``lag`` (negative: before),
    of a vehicle accelerating at ``accel`` (m/s^2) all along: the first axle's speed at the
    first row is ``D / lag - accel lag / 2`` (its mean over the base is ``D / lag``), the other's
    there ``accel gap`` more, and its lag the time to cover ``D`` from that speed.  Exact for a
    constant acceleration, however much the lag changes (a truck moving off from a stop halves
    its lag between two axles, which no first-order step follows); MAX_DRIFT_S beyond ``lag``
    when the vehicle would stand before it covered the base."""
    v1 = d_m / lag - accel * lag / 2 + accel * gap_s
    if v1 <= 0:
        return lag + MAX_DRIFT_S
    if abs(accel) < 1e-9:
        return d_m / v1
    disc = v1 * v1 + 2 * accel * d_m
    if disc <= 0:
        return lag + MAX_DRIFT_S
    return (math.sqrt(disc) - v1) / accel


def _nearest(target: float, times: list[float], tol: float) -> float | None:
    m = bisect_left(times, target - tol)
    best = None
    while m < len(times) and times[m] <= target + tol:
        if best is None or abs(times[m] - target) < abs(best - target):
            best = times[m]
        m += 1
    return best


def _has_match(target: float, times: list[float], tol: float) -> bool:
    m = bisect_left(times, target - tol)
    return m < len(times) and times[m] <= target + tol


def contiguous_support(k: int, lag: float, first_times: list[float], second_times: list[float],
                       d_m: float, drift: bool = True, decided_until: float = float("-inf"),
                       horizon: Horizon | None = None, accel0: tuple[float, float] | None = None,
                       skip: frozenset[float] | None = None, skip_any: bool = False) -> int:
    """Number of consecutive first-row axles around index ``k`` (itself included) that all find
    a second-row axle at ``lag``, without a gap longer than an axle spacing at that speed.
    Coincidences with other vehicles are not contiguous; the axles of one vehicle are.

    With ``drift`` the lag is followed from axle to axle (each step may change it by what the
    largest acceleration allows over the time between the two axles), so an accelerating or
    braking vehicle keeps its support; without, every axle must show ``lag`` itself.  The
    drifting walk does not go back into axles already decided (at or before
    ``decided_until``): their lags are known, and what they say enters the choice as the
    lag they continue (:func:`choose_lag`'s ``prev``); walked again with the drift's wide
    tolerance they would lend support to any slower lag through the vehicle ahead.

    ``horizon``, when given, is told how far into each list the walk looked (:class:`Horizon`):
    a walk that runs off the end of ``first_times`` needed to know there was no axle within an
    axle spacing after the last one.

    ``accel0``: (acceleration, how far off it may be), m/s^2, from the axle's own pulses
    (:func:`.pulse_shape.pulse_acceleration`), for the drifting walk's first step, before two
    axles measure the lag's trend: the walk then looks for the next axle where a vehicle
    speeding up or slowing down at that rate puts it (:func:`kinematic_lag`), within what the
    pulses leave open, not anywhere the hardest braking could (a truck moving off from a queue:
    at a constant lag the nearest second-row axle is the next axle's).

    ``skip`` (None: never): a walk may step over up to MAX_SKIPPED axles in a row that find no
    partner, instead of ending there, if their times are in ``skip``: the first-row axles seen
    on one side only, a wheel of the next lane's vehicle on this lane's facing half (a
    wanderer), crosstalk, a spike.  Between two axles of a vehicle such an axle otherwise ends
    the walk, and the vehicle's true lag keeps the support of one axle while a coincidence
    drifting through the interleaved axles gets two.  With ``skip_any`` (for a one-sided axle's
    own decision: its vehicle is the neighbour's, whose axles interleave with this lane's) the
    constant-lag walk steps over any axle (its tolerance of a few ms lets no coincidence
    through).  A step over adds no support."""
    support = 1
    for step in (1, -1):
        i, cur, slope = k, lag, None
        j, skipped = k, 0          # j: the axle probed last (i: the last one that matched)
        while True:
            if not 0 <= j + step < len(first_times):
                if horizon is not None and step > 0 and first_times:
                    horizon.needs_first(first_times[i] + MAX_AXLE_SPACING_M * cur / d_m)
                break
            nxt = first_times[j + step]
            if drift and step < 0 and nxt <= decided_until:
                break
            gap = nxt - first_times[i]
            if abs(gap) > MAX_AXLE_SPACING_M * cur / d_m:
                break
            if not drift:
                if horizon is not None:
                    horizon.needs_second(nxt + cur + lag_tolerance(cur))
                m = nxt + cur if _has_match(nxt + cur, second_times, lag_tolerance(cur)) else None
            else:
                # after two axles the lag's trend is known: extrapolate it, with a tighter
                # tolerance (what a change of acceleration can do), else hold it
                if slope is not None:
                    pred = cur + slope * gap
                    tol = lag_tolerance(cur) + drift_tolerance(cur, gap, d_m) * DRIFT_TREND
                elif accel0 is not None:
                    a0, a_tol = accel0
                    ends = [kinematic_lag(cur, gap, a0 + da, d_m) for da in (-a_tol, a_tol)]
                    pred = kinematic_lag(cur, gap, a0, d_m)
                    tol = lag_tolerance(cur) + max(abs(e - pred) for e in ends)
                else:
                    pred = cur
                    tol = lag_tolerance(cur) + drift_tolerance(cur, gap, d_m)
                if horizon is not None:
                    horizon.needs_second(nxt + pred + tol)
                m = _nearest(nxt + pred, second_times, tol)
                # the distance between the two axles at the speeds their lags give (mean of
                # the two, a constant acceleration): beyond an axle spacing, another vehicle
                if m is not None and (m - nxt <= 0
                                      or 0.5 * (d_m / cur + d_m / (m - nxt)) * abs(gap) > MAX_AXLE_SPACING_M):
                    m = None
            if m is None:
                if (skip is not None and skipped < MAX_SKIPPED
                        and (nxt in skip or (skip_any and not drift))):
                    skipped += 1
                    j += step
                    continue
                break
            if drift:
                slope = ((m - nxt) - cur) / gap if gap else slope
                cur = m - nxt
            support += 1
            i = j = j + step
            skipped = 0
    return support


def _continued_lag(a_t: float, prev: list[tuple[float, float]], d_m: float) -> float | None:
    """The lag the last matched axles predict for an axle at ``a_t`` of the same vehicle."""
    chain = []
    t_next = a_t
    for t, lag in reversed(prev[-2:]):
        if not 0 < t_next - t <= MAX_AXLE_SPACING_M * lag / d_m:
            break
        chain.append((t, lag))
        t_next = t
    if not chain:
        return None
    if len(chain) == 1:
        return chain[0][1]
    (t1, l1), (t0, l0) = chain
    return l1 + (l1 - l0) / (t1 - t0) * (a_t - t1) if t1 > t0 else l1


def choose_lag(a_t: float, first_times: list[float], second_times: list[float], d_m: float,
               v_min: float, v_max: float, max_vehicle_m: float,
               candidates: list[float] | None = None, after_t: float = float("-inf"),
               prior: tuple[float, float] | None = None, prev: list[tuple[float, float]] | None = None,
               consistent: Callable[[int, float], bool] | None = None,
               decided_until: float = float("-inf"), horizon: Horizon | None = None,
               accel: Callable[[int, float], tuple[float, float] | None] | None = None,
               skip: frozenset[float] | None = None, skip_any: bool = False,
               ) -> tuple[int | None, float | None, int]:
    """Index in ``candidates`` of the match of the first-row axle at ``a_t`` (or None), its lag
    and its support.

    ``second_times`` (all second-row axles, sorted) give the support; ``candidates`` (sorted;
    default: all of them) are the axles still free to be matched.  Vehicles in one lane keep
    their order, so the match must come after ``after_t`` (the match of the previous axle).
    Ties go to the smaller lag: a later vehicle's axle is the usual impostor.

    Support at one lag for every axle (constant speed) beats support with the lag drifting
    (acceleration): the drifting walk accepts more coincidences, so it only decides between
    candidates no constant-speed chain tells apart.

    ``prior`` (lag_lo, lag_hi), from the pulses' durations: a candidate inside it beats one
    outside it whatever their support (a slow vehicle's axle is not the next one's), one
    outside wins only if none is inside and its support is at least 2 (several axles agree,
    e.g. a vehicle that stopped between the rows); ties go to the lag nearest the prior's
    geometric centre, or, when ``prev`` (the (time, lag) of the last one or two matched
    first-row axles) is close enough to be of the same vehicle, to the lag that continues
    them (the lag changes smoothly: extrapolated linearly from two, held from one).

    ``consistent(j, lag)``: whether candidate ``j``'s pulses and the first-row axle's agree at
    that lag (:func:`.pulse_shape.consistent_pair`); a consistent candidate inside the prior
    beats any other, whatever the support (support at a long lag is cheap: the tolerances grow
    with it).

    ``horizon`` is told how far into the lists every support walk looked (:class:`Horizon`).

    ``accel(j, lag)``: the acceleration (and its tolerance) candidate ``j``'s pulses and the
    first-row axle's give at that lag, for the drifting walk's first step
    (:func:`contiguous_support`).  ``skip``: the one-sided first-row axles the support walks
    may step over (:func:`contiguous_support`; None: none), and
    ``skip_any`` whether the constant-lag walks may step over any.
    """
    cands = second_times if candidates is None else candidates
    t_min, t_max = d_m / v_max, d_m / v_min
    lo = bisect_left(cands, max(a_t + t_min, after_t + 1e-9))
    hi = bisect_right(cands, a_t + t_max)
    k = bisect_left(first_times, a_t)
    if k >= len(first_times) or first_times[k] != a_t:
        first_times = sorted(first_times + [a_t])
        k = bisect_left(first_times, a_t)
    best: tuple[int, float, int] | None = None
    best_key: tuple[int, int, int, int, float] | None = None
    centre = math.sqrt(prior[0] * prior[1]) if prior is not None else None
    expected = _continued_lag(a_t, prev or [], d_m)
    for j in range(lo, hi):
        lag = cands[j] - a_t
        strict = contiguous_support(k, lag, first_times, second_times, d_m, drift=False, horizon=horizon,
                                    skip=skip, skip_any=skip_any)
        drifting = contiguous_support(k, lag, first_times, second_times, d_m, decided_until=decided_until,
                                      horizon=horizon, accel0=accel(j, lag) if accel is not None else None,
                                      skip=skip)
        if prior is None:
            key = (1, 1, strict, 0, 0.0)       # no prior: constant-speed support, ties to the smaller lag
        else:
            assert centre is not None
            inside = prior[0] <= lag <= prior[1]
            if not inside and max(strict, drifting) < 2:
                continue
            near = -abs(lag - expected) if expected is not None else -abs(math.log(lag / centre))
            agree = consistent(j, lag) if consistent is not None else True
            key = (int(inside), int(agree), strict, drifting, near)
        if best_key is None or key > best_key:
            best, best_key = (j, lag, max(strict, drifting)), key
    if best is None:
        return None, None, 0
    return best


def match_other_row(expected_t: float, candidates: list[RowAxle], tol: float) -> RowAxle | None:
    best = None
    for c in candidates:
        if abs(c.t_s - expected_t) <= tol and (best is None or abs(c.t_s - expected_t) < abs(best.t_s - expected_t)):
            best = c
    return best
