"""From the matched axle passages of one vehicle to its VehicleRecord.

* speed of each axle: least-squares slope of position against time over the rows it was seen
  on (with two rows, ``D / lag``); vehicle speed: mean over axles; acceleration: the slope of
  the axles' speeds against their times (:mod:`.motion`), in ``acceleration_mps2``;
* axle spacing: the distance the vehicle covers between the two axles crossing a row, from its
  estimated motion (speed interpolated between the axles' samples), averaged over rows;
* flags from the evidence (issue 11; the words of the truth's labels where they name the same
  event): ``accelerating`` (|a| > 0.5 m/s^2 and the speed change over the vehicle beyond the
  speed's noise), ``stopped`` (a wheel stood on a sensor: a pulse longer than any moving wheel
  gives, or the row-to-row lag far longer than the pulses' speed allows: it stopped between
  the rows), ``off_sensor`` (a wheel missing on a row: off a sensor's end, in the gap between
  halves), ``unequal_sides`` (left and right sums differ by more than 20 %), ``tailgating``
  (bumper gap to the vehicle ahead below 3 m, :attr:`VehicleEvidence.gap_ahead_m`);
* wheel load on each line sensor: ``W = c * U * integral(F dt) / w / g`` (brief Eq 1.4, with
  ``w`` the sensor width along travel and ``c`` its calibration factor); on an area sensor
  (load-cell platform) ``W = c * plateau / g`` (station.weighing_area); per wheel averaged
  over the rows, axle load the sum of its wheels;
* sensors the health monitor found faulty during the vehicle (``VehicleEvidence.faulty``): the
  record is flagged ``sensor_fault`` by the lane; a wheel side of a row with a faulty sensor is
  left out when another row measured that side, and rows whose every hit is from a faulty
  sensor are left out of the speed when two other rows remain (otherwise ``low_confidence``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from protocols.errors import PayloadError
from protocols.payloads.records import parse_record
from protocols.site_config import StationSettings
from station.classify.limits import Limits
from station.classify.scheme import Scheme
from station.triggers.presence import Presence
from station.weighing import Weigher
from station.weighing_area import area_load_n

from .layout import LaneLayout
from .matching import AxlePassage
from .motion import ACCELERATING_MPS2, acceleration, distance, time_back
from .pulse_shape import mean_duration, pulse_acceleration, ratio_kinematics, speed_range
from .rows import RowAxle

G = 9.81


class Unweighable(ValueError):
    """Evidence that cannot make a record (counted by the lane, logged, never a crash)."""


@dataclass
class VehicleEvidence:
    passages: list[AxlePassage]
    presence: Presence | None
    flags: set[str]
    faulty: frozenset[str] = field(default_factory=frozenset)   # sensor ids faulty during the vehicle
    #: bumper-to-bumper gap to the vehicle ahead in the lane, m (None: unknown or none)
    gap_ahead_m: float | None = None
    #: (axle index, row, channel) -> the vehicle's side that hit was of, where it is not the
    #: sensor's own (a straddler's wheel on the next lane's facing half, station.lane.cross_lane)
    side_of: dict[tuple[int, str, str], str] = field(default_factory=dict)


#: a wheel pulse this long means the wheel stood on the sensor (a wheel crawling at 2 km/h
#: with the longest print loads a line sensor for about 0.6 s)
STANDING_PULSE_S = 0.9
#: the mean speed between rows below this fraction of the slowest speed the pulses at both
#: rows allow: the vehicle stopped (or nearly) between the rows
STOPPED_LAG_FRACTION = 0.35
#: bumper gap below this is tailgating (m; the truth's label uses the same threshold)
TAILGATE_GAP_M = 3.0
#: left/right imbalance beyond this fraction of the axle sum flags ``unequal_sides``
UNEQUAL_SIDES = 0.20
#: relative speed change over a vehicle below this is within the speed's noise (no flag)
SPEED_NOISE = 0.01


#: the longest wheelbase of a single-track vehicle: motorcycles 1.2-1.7 m, while the shortest
#: cars have 1.8 m (docs/firmware.md)
SINGLE_TRACK_WHEELBASE_M = 1.75


def _single_track(spacings: list[float], wheel_loads: list[list[float | None]]) -> bool:
    """Two axles closer than any car's, each wheel seen on one side only."""
    return (len(spacings) == 1 and spacings[0] < SINGLE_TRACK_WHEELBASE_M
            and all((w[0] is None) != (w[1] is None) for w in wheel_loads))


def _rows_of(p: AxlePassage) -> list[RowAxle]:
    rows = [p.first] + ([p.second] if p.second is not None else []) + list(p.others.values())
    return rows


def _moving_rows(p: AxlePassage) -> list[RowAxle]:
    """The rows the axle crossed at the vehicle's speed: all of them, except the first row of
    an axle that stood between the rows (crossed before the stop, at a speed nothing measured)."""
    rows = _rows_of(p)
    return rows[1:] if p.stood and len(rows) > 1 else rows


def stood_kinematics(stood: AxlePassage, nxt: AxlePassage, layout: LaneLayout) -> tuple[float, float] | None:
    """(spacing m, speed m/s of the stood axle at its second row) for an axle that stood
    between the rows and the axle behind it, from how the one behind moved off.

    The axle behind crossed the first row at ``t1`` and the second at ``t3``, the stood one the
    second at ``t2``.  One tyre's pulse lasts ``(print + w) / v`` on both rows, so the ratio of
    its two pulse durations is the ratio of its speeds there, ``r = v3 / v1``, whatever its
    print; with a constant acceleration the mean speed is ``D / (t3 - t1) = (v1 + v3) / 2``.
    That gives its speed and acceleration, so where it was at ``t2``, and the spacing is what
    is left of ``D``.  None unless ``t1 < t2 < t3`` (the stood axle crossed the second row while
    the one behind was between the rows)."""
    if stood.second is None or nxt.second is None or nxt.stood:
        return None
    t1, t2, t3 = nxt.first.t_s, stood.second.t_s, nxt.second.t_s
    if not t1 < t2 < t3:
        return None
    d1 = mean_duration(list(nxt.first.hits.values()), layout)
    d3 = mean_duration(list(nxt.second.hits.values()), layout)
    if not d1 or not d3:
        return None
    d = layout.row_x[nxt.second.row] - layout.row_x[nxt.first.row]
    v1, a = ratio_kinematics(d1 / d3, d, t3 - t1)
    x2 = v1 * (t2 - t1) + 0.5 * a * (t2 - t1) ** 2
    return float(layout.row_x[stood.second.row] - layout.row_x[nxt.first.row] - x2), float(v1 + a * (t2 - t1))


def _axle_acceleration(p: AxlePassage, layout: LaneLayout) -> float:
    """An axle's acceleration between its first two rows from its pulses there (0 without)."""
    if p.second is None or not p.lag_s:
        return 0.0
    est = pulse_acceleration(list(p.first.hits.values()), list(p.second.hits.values()), p.lag_s, layout)
    return est[0] if est is not None else 0.0


def axle_speed(p: AxlePassage, layout: LaneLayout, exclude: frozenset[str] = frozenset()) -> float | None:
    """Least-squares speed over the rows the axle was seen on, leaving out rows whose every hit
    is from a sensor in ``exclude``."""
    rows = [r for r in _rows_of(p) if not (exclude and r.hits and set(r.hits) <= exclude)]
    if len(rows) < 2:
        return None
    x = np.array([layout.row_x[r.row] for r in rows])
    t = np.array([r.t_s for r in rows])
    tm = t - t.mean()
    den = float(np.dot(tm, tm))
    return float(np.dot(tm, x - x.mean()) / den) if den > 0 else None


def axle_time(p: AxlePassage, exclude: frozenset[str] = frozenset()) -> float:
    """Mean time of the axle's row crossings (where its speed sample belongs)."""
    rows = [r for r in _rows_of(p) if not (exclude and r.hits and set(r.hits) <= exclude)] or _rows_of(p)
    return float(np.mean([r.t_s for r in rows]))


def stopped(ps: list[AxlePassage], layout: LaneLayout) -> bool:
    """A wheel stood on a sensor, or an axle took far longer between rows than its pulses allow."""
    for p in ps:
        rows = _rows_of(p)
        for r in rows:
            for h in r.hits.values():
                if not layout.sensors[h.channel].area and h.t_off_s - h.t_on_s > STANDING_PULSE_S:
                    return True
        if p.speed_mps is None or p.second is None:
            continue
        if stopped_between_rows(p.first, p.second, p.speed_mps, layout):
            return True
    return False


def stopped_between_rows(a: RowAxle, b: RowAxle, speed: float, layout: LaneLayout) -> bool:
    """The axle took far longer between rows ``a`` and ``b`` than its pulses on either allow:
    its mean speed ``D / lag`` is below STOPPED_LAG_FRACTION of the slowest speed the pulses of
    both rows allow: it stopped, or nearly, between them."""
    lows = [min(speed_range(h, layout.sensors[h.channel])[0] for h in r.hits.values())
            for r in (a, b) if any(not layout.sensors[c].area for c in r.hits)]
    return len(lows) == 2 and speed < STOPPED_LAG_FRACTION * min(lows)


class RecordBuilder:
    def __init__(self, layout: LaneLayout, settings: StationSettings, scheme: Scheme, limits: Limits,
                 calibration: Any = None):
        """``calibration``: a dict channel -> factor, or a calibration set applied per hit
        (:class:`station.calibration.StationCalibration`: speed, temperature, time, auto)."""
        self.layout = layout
        self.settings = settings
        self.scheme = scheme
        self.limits = limits
        self.calset: Any = calibration if hasattr(calibration, "observe") else None
        self.calibration: dict[str, float] = {} if self.calset is not None else dict(calibration or {})
        # rows fused by [station.weighing], sensitivity profiles of the calibration set (station.weighing)
        self.weigher = Weigher(settings.weighing, getattr(getattr(self.calset, "set", None), "profiles", None))
        self.count = 0

    def factor(self, channel: str, speed_mps: float | None = None, temperature_c: float | None = None,
               time_s: float | None = None) -> float:
        nominal = self.calibration.get(channel, self.layout.sensors[channel].calibration)
        if self.calset is None:
            return float(nominal)
        return float(self.calset.factor(channel, speed_mps, temperature_c, time_s, nominal=nominal))

    def build(self, ev: VehicleEvidence, temperature_c: float | None = None) -> dict[str, Any]:
        """The record of one vehicle, validated as a :class:`~protocols.payloads.records.VehicleRecord` and returned as its
        JSON object (what goes on the wire and into the log); Unweighable if it cannot be."""
        L = self.layout
        flags = set(ev.flags)
        ps = ev.passages
        # an axle that stood between the rows has no speed of its own over them: it takes the
        # vehicle's as it moved off (unless nothing else of the vehicle moved)
        stood = {i for i, p in enumerate(ps) if p.stood}
        if len(stood) == len(ps):
            stood = set()
        speeds = [None if i in stood else axle_speed(p, L, ev.faulty) for i, p in enumerate(ps)]
        for i, p in enumerate(ps):
            if speeds[i] is None and ev.faulty and i not in stood:
                # not two healthy rows left: the faulty row's timing, with less confidence
                speeds[i] = axle_speed(p, L)
                if speeds[i] is not None:
                    flags.add("low_confidence")
        known = [v for v in speeds if v is not None and v > 0]
        if not known:
            raise Unweighable("no axle of the group was matched across rows: no speed")
        v_mean = float(np.mean(known))
        # a stood axle's speed sample is taken where it moved: at its second-row crossing
        times = [_moving_rows(p)[0].t_s if i in stood else axle_time(p, ev.faulty) for i, p in enumerate(ps)]
        kt = [t for t, v in zip(times, speeds) if v is not None and v > 0]
        acc = acceleration(kt, known)
        # an axle without a speed of its own takes the vehicle's at its time
        axle_v: list[float] = [v if (v is not None and v > 0) else float(np.interp(t, kt, known))
                               for t, v in zip(times, speeds)]
        if any(p.second is None for p in ps):
            flags.add("low_confidence")
        if len(known) >= 2 and abs(known[-1] - known[0]) / v_mean > 0.03:
            flags.add("acceleration")
        if (acc is not None and abs(acc) > ACCELERATING_MPS2
                and abs(acc) * (max(kt) - min(kt)) > SPEED_NOISE * v_mean):
            flags.add("accelerating")
        if stood or stopped(ps, L):
            flags.update(("stopped", "low_confidence"))
        if ev.gap_ahead_m is not None and ev.gap_ahead_m < TAILGATE_GAP_M:
            flags.add("tailgating")
        # a stood axle and the one behind it: the spacing and its speed from how that one moved off
        stood_fit = {i: stood_kinematics(ps[i], ps[i + 1], L) for i in stood if i + 1 < len(ps)}
        for i, fit in stood_fit.items():
            if fit is not None and fit[1] > 0:
                axle_v[i] = fit[1]
        # spacings: per row, the distance covered between the two axles' crossings, averaged
        # over the rows seen by both axles
        spacings: list[float] = []
        for i in range(len(ps) - 1):
            fit = stood_fit.get(i)
            if fit is not None:
                spacings.append(fit[0])
                continue
            a, b = {r.row: r for r in _moving_rows(ps[i])}, {r.row: r for r in _moving_rows(ps[i + 1])}
            common = [row for row in L.rows if row in a and row in b]
            if not common:
                a, b = {r.row: r for r in _rows_of(ps[i])}, {r.row: r for r in _rows_of(ps[i + 1])}
                common = [row for row in L.rows if row in a and row in b]
            spacings.append(float(np.mean([distance(a[r].t_s, b[r].t_s, kt, known) for r in common])))
        # wheel loads
        wheel_loads: list[list[float | None]] = []
        axle_loads: list[float] = []
        sensors_used: set[str] = set()
        raw_kg: dict[str, list[float | None]] = {}      # per sensor and axle, factor 1 (calibration)
        avg_loads: list[float] = []                      # plain averaging, beside the fused loads
        lateral: list[list[float | None]] = []
        # (row, side) pairs with a faulty sensor: their sums are incomplete or wrong
        bad_rs = {(L.sensors[c].row, L.sensors[c].side) for c in ev.faulty if c in L.sensors}
        # each axle's own acceleration over the rows, from its two pulse durations (shrunk
        # towards none where they cannot measure it: pulse_shape.pulse_acceleration), for the
        # speed at each row: the vehicle's fitted motion is a straight line through all its
        # axles, and a truck whose front axle crawled over the first row before it moved off
        # was weighed 30 % light there on it
        a_axle = [_axle_acceleration(p, L) if i not in stood else 0.0 for i, p in enumerate(ps)]
        for i_axle, (p, v) in enumerate(zip(ps, axle_v)):
            per_side: dict[str, list[tuple[float, float]]] = {"left": [], "right": []}   # (row x, load)
            per_side_bad: dict[str, list[tuple[float, float]]] = {"left": [], "right": []}
            y_side: dict[str, list[float]] = {"left": [], "right": []}
            for r in (_moving_rows(p) if i_axle in stood else _rows_of(p)):
                # an accelerating vehicle crosses each row at its speed there, not at the
                # axle's mean over the rows: the load is v * integral(F dt) / w with the v of
                # that crossing (at the mean, a truck moving off from a stop at 3 -> 12 km/h over
                # the base weighed its axle 45 % heavy on the first row, 36 % light on the last)
                v_r = (max(v + a_axle[i_axle] * (r.t_s - times[i_axle]), 0.1 * v)
                       if "accelerating" in flags else v)
                side_sum: dict[str, float] = {}
                side_y: dict[str, float] = {}
                ys = {side: self.weigher.lateral(side, [(L.sensors[c].lateral_m, h.area_ns / L.sensors[c].width_m)
                                                        for c, h in r.hits.items() if L.sensors[c].side == side])
                      for side in {L.sensors[c].side for c in r.hits}}
                for ch, h in r.hits.items():
                    s = L.sensors[ch]
                    raw = (area_load_n(h, v_r, s.width_m, s.plateau_method, s.max_print_length_m) if s.area
                           else v_r * h.area_ns / s.width_m) / G
                    # the wheel this hit belongs to (a straddler's wheel may be on a neighbour
                    # lane's half, station.lane.cross_lane), corrected for where on the sensor it ran
                    side = ev.side_of.get((i_axle, r.row, ch), s.side)
                    side_sum[side] = side_sum.get(side, 0.0) + (self.factor(ch, v_r, temperature_c, r.t_s) * raw
                                                                * self.weigher.correction(ch, ys[s.side]))
                    side_y[side] = ys[s.side]
                    if (r.row, s.side) in bad_rs:
                        continue
                    raw_kg.setdefault(ch, [None] * len(ps))[i_axle] = float(raw)
                    sensors_used.add(ch)
                    if h.saturated:
                        flags.add("sensor_saturated")
                for side, w in side_sum.items():
                    (per_side_bad if (r.row, side) in bad_rs else per_side)[side].append((L.row_x[r.row], w))
                    y_side[side].append(side_y[side])
            for side in ("left", "right"):
                if not per_side[side] and per_side_bad[side]:
                    per_side[side] = per_side_bad[side]     # only faulty sensors saw this wheel
                    flags.add("low_confidence")
            wl = {side: self.weigher.wheel(per_side[side], v) for side in ("left", "right")}
            left = wl["left"].load if wl["left"] else None
            right = wl["right"].load if wl["right"] else None
            avg = [x.average for x in wl.values() if x is not None]
            avg_loads.append(float(sum(avg) * (2 if len(avg) == 1 else 1)) if avg else 0.0)
            lateral.append([float(np.mean(y_side[sd])) if y_side[sd] else None for sd in ("left", "right")])
            if left is None or right is None:
                flags.update(("partial_on_sensor", "off_sensor"))
            elif any(len(r.hits) < 2 for r in _rows_of(p)):
                flags.add("off_sensor")         # one row missed a wheel the other saw
            wheel_loads.append([left, right])
            present = [w for w in (left, right) if w is not None]
            axle_loads.append(float(sum(present) * (2 if len(present) == 1 else 1)) if present else 0.0)
        if _single_track(spacings, wheel_loads):
            # a motorcycle: one wheel per axle, seen whole by one half (no other side to stand for)
            flags.add("single_track")
            flags.discard("partial_on_sensor")
            flags.discard("off_sensor")
            axle_loads = [float(sum(w for w in pair if w is not None)) for pair in wheel_loads]
            avg_loads = [a / 2 for a in avg_loads]
        both = [w for w in wheel_loads if w[0] is not None and w[1] is not None]
        if both:
            sl = sum(float(w[0]) for w in both if w[0] is not None)
            sr = sum(float(w[1]) for w in both if w[1] is not None)
            if sl + sr > 0 and abs(sl - sr) / (sl + sr) > UNEQUAL_SIDES:
                flags.add("unequal_sides")
        groups: list[list[int]] = [[0]]
        for i, gap in enumerate(spacings, start=1):
            if gap < self.settings.group_spacing_m:
                groups[-1].append(i)
            else:
                groups.append([i])
        group_loads = [float(sum(axle_loads[i] for i in g)) for g in groups]
        gvw = float(sum(axle_loads))
        first = ps[0].first
        # back to the reference line with the estimated motion: the speed at the first row is
        # the first axle's mean speed over the rows, moved back by half its crossing time
        if 0 in stood:
            # it reached the first row before it stopped: the speed its pulses there allow
            lo, hi = speed_range(next(iter(first.hits.values())), L.sensors[next(iter(first.hits))])
            t_ref = time_back(first.t_s, float(np.sqrt(lo * hi)), None, L.row_x[first.row])
        else:
            v_first = axle_v[0] - (acc or 0.0) * (times[0] - first.t_s)
            t_ref = time_back(first.t_s, max(v_first, 0.1 * axle_v[0]), acc, L.row_x[first.row])
        length = None
        if ev.presence is not None:
            length = float(v_mean * (ev.presence.t_fall_half_s - ev.presence.t_rise_half_s))
        # the vehicle's speed is its first axle's over the rows (the truth's definition), from
        # the fitted motion at that axle's time: the mean of the axles for a vehicle at constant
        # speed, and not the mean of a braking vehicle's front and (slower) rear axles
        v_record = v_mean + acc * (times[0] - float(np.mean(kt))) if acc is not None else v_mean
        if v_record <= 0:
            v_record = v_mean
        if 0 in stood and ps[0].speed_mps:
            v_record = ps[0].speed_mps        # its mean speed over the rows, the stop included
        if v_mean * 3.6 > self.settings.speed_limit_kmh:
            flags.add("overspeed")
        flags.update(self.limits.flags(axle_loads, groups, spacings, gvw))
        doc: dict[str, Any] = {
            "vehicle_id": f"L{L.lane}-{self.count + 1:06d}",
            "lane": L.lane,
            "time": float(t_ref),
            "speed_mps": v_record,
            "axle_count": len(ps),
            "axle_spacings_m": spacings,
            "axle_loads_kg": axle_loads,
            "wheel_loads_kg": wheel_loads,
            "axle_groups": groups,
            "group_loads_kg": group_loads,
            "gvw_kg": gvw,
            "length_m": length,
            "class": self.scheme.classify(spacings, gvw),
            "class_scheme": self.scheme.scheme,
            "flags": sorted(flags),
            "axle_speeds_mps": [float(v) for v in axle_v],
            "acceleration_mps2": float(acc) if acc is not None else None,
            "temperature_c": temperature_c,
            "sensors": sorted(sensors_used),
            "sensor_raw_kg": {ch: raw_kg[ch] for ch in sorted(raw_kg)},
        }
        if self.calset is not None:
            doc["calibration_version"] = self.calset.version
        if self.weigher.reports:
            doc.update(weighing_method=self.weigher.settings.method, axle_loads_average_kg=avg_loads,
                       gvw_average_kg=float(sum(avg_loads)), wheel_lateral_m=lateral)
        try:
            record = parse_record(doc)
        except PayloadError as exc:     # e.g. a non-finite load: no record, counted by the lane
            raise Unweighable(f"record invalid: {exc}") from None
        self.count += 1
        rec = record.to_json_dict()
        if self.calset is not None:
            self.calset.observe(rec)
        return rec
