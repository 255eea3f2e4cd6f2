"""The oracle: what really happened to a vehicle over the sensors, for its truth document.

* per sensor (every weighing sensor of the site, in the lane it belongs to) and axle, what a
  perfect, perfectly calibrated sensor would report: ``integral F_on_sensor dt x v / w / g``,
  with ``F_on_sensor`` the wheel force times the share of the tyre print on the sensor (along
  travel and across), ``w`` the sensor's width along travel and ``v`` the speed as the wheel
  crosses its centre line; ``None`` where no wheel of that axle touched it;
* per sensor, every wheel crossing it: the instantaneous force at the centre line, the force
  integral, the speed and the lateral position on the sensor;
* labels computed from the actual motion over the array (docs/traffic.md has the rules).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim_hw.traffic.geometry import SiteGeometry
from sim_hw.traffic.lane_crossing import changes_lane_over_array
from sim_hw.traffic.vehicle import G, SimVehicle

from .wheel_forces import WheelHistory


@dataclass(frozen=True)
class LabelRules:
    """Thresholds of the labels (the ``[sim.traffic]`` table sets them)."""

    accel_mps2: float = 0.5          # |a| above this over the array: accelerating
    stopped_mps: float = 0.1         # speed below this over the array: stopped
    crawl_mps: float = 10 / 3.6      # speed below this over the array: crawling
    tailgate_gap_m: float = 3.0      # bumper-to-bumper gap at the array below this: tailgating


def _extent(sensor: Any) -> float:
    return float(getattr(sensor, "length_m", getattr(sensor, "width_m", 0.05))) / 2


def _overlap(a0: np.ndarray | float, a1: np.ndarray | float, b0: float, b1: float) -> np.ndarray:
    return np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0.0, None)


def _time_at(v: SimVehicle, x: float) -> float:
    return float(v.path.time_at(x))


def sensor_truth(v: SimVehicle, wheels: Sequence[WheelHistory], geometry: SiteGeometry,
                 sensors_by_lane: dict[int, list[Any]], own_centre_m: float,
                 start_s: float) -> tuple[dict[str, list[float | None]], dict[str, list[dict[str, Any]]]]:
    """``sensor_truth_kg`` and ``sensor_wheels`` of ``v`` (see the module docstring)."""
    truth_kg: dict[str, list[float | None]] = {}
    per_wheel: dict[str, list[dict[str, Any]]] = {}
    for lane_index, sensors in sensors_by_lane.items():
        centre = geometry.centre_m(lane_index)
        half_lane = geometry.width_m(lane_index) / 2
        for s in sensors:
            if s.role != "weigh":
                continue
            w_along = 2 * _extent(s)
            lat0, lat1 = float(s.lateral_m[0]), float(s.lateral_m[1])
            axles: list[float | None] = [None] * len(v.axles)
            crossings: list[dict[str, Any]] = []
            for wh in wheels:
                axle = v.axles[wh.axle]
                tc = _time_at(v, s.position_m + axle.offset_m)
                if not np.isfinite(tc):
                    continue
                y_here = float(wh.y_site_at(tc, own_centre_m)) - centre
                if abs(y_here) > half_lane + 1.0:
                    continue
                pw = axle.tyre_width_m
                lat_share = float(_overlap(y_here - pw / 2, y_here + pw / 2, lat0, lat1)) / pw
                lt = max(axle.print_length_m, 1e-3)
                reach = (w_along + lt) / 2
                t0 = _time_at(v, s.position_m - reach + axle.offset_m)
                t1 = _time_at(v, s.position_m + reach + axle.offset_m)
                n = max(4 * int(np.ceil((t1 - t0) / wh.dt_s)) + 1, 201)   # fine enough for the kinks of the overlap
                t = np.linspace(t0, t1, n)
                x_rel = np.asarray(v.axle_x(wh.axle, t)) - s.position_m
                along = _overlap(x_rel - lt / 2, x_rel + lt / 2, -w_along / 2, w_along / 2) / lt
                f = wh.force_at(t)
                impulse = float(np.trapezoid(f * along, t)) * lat_share
                speed = float(v.path.v(np.array([tc]))[0])
                f_c = float(wh.force_at(np.array([tc]))[0])
                on = lat_share > 0
                crossings.append({"axle": wh.axle, "side": wh.side, "time": start_s + tc,
                                  "force_kg": f_c / G, "impulse_n_s": impulse, "speed_mps": speed,
                                  "y_on_sensor_m": y_here - lat0, "on_sensor": bool(on)})
                if on and speed > 0:
                    kg = impulse * speed / w_along / G
                    prev = axles[wh.axle]
                    axles[wh.axle] = kg if prev is None else prev + kg
                elif on:        # stopped on the sensor: the static reading
                    prev = axles[wh.axle]
                    axles[wh.axle] = f_c * lat_share / G if prev is None else prev + f_c * lat_share / G
            if crossings:
                truth_kg[s.id] = axles
                per_wheel[s.id] = crossings
    return truth_kg, per_wheel


def labels_of(v: SimVehicle, wheels: Sequence[WheelHistory], geometry: SiteGeometry,
              array_x: tuple[float, float], per_wheel: dict[str, list[dict[str, Any]]],
              rows_by_lane: dict[int, dict[str, list[Any]]], rules: LabelRules,
              gap_ahead_m: float | None) -> list[str]:
    """What happened to ``v`` over the array ``[x_first, x_last]`` (front axle at the first
    sensor to the last axle at the last sensor)."""
    out: list[str] = []
    m = v.path
    t_a = _time_at(v, array_x[0])
    t_b = _time_at(v, array_x[1] + v.wheelbase_m)
    if not np.isfinite(t_b) or not np.isfinite(t_a):
        t_b = t_a + 1.0 if np.isfinite(t_a) else 0.0
    t = np.linspace(t_a, t_b, 200)
    speed = m.v(t)
    acc = m.a(t)
    y = m.y(t)
    if float(np.min(speed)) < rules.stopped_mps:
        out.append("stopped")
    if float(np.min(speed)) < rules.crawl_mps:
        out.append("crawling")
    if float(np.max(np.abs(acc))) > rules.accel_mps2:
        out.append("accelerating")          # |a| over the threshold, either sign
        if float(np.min(acc)) < -rules.accel_mps2:
            out.append("braking")
    half_track = v.track_m / 2
    if changes_lane_over_array(v, geometry, array_x, half_track):
        out.append("lane_change")
    ys = [y - half_track, y + half_track] if len(v.axles[0].sides) > 1 else [y]
    edges = np.asarray(geometry.edges_m[1:-1])
    if edges.size and len(ys) == 2:
        lo, hi = ys
        if np.any((lo[:, None] < edges[None, :]) & (hi[:, None] > edges[None, :])
                  & (np.abs(y[:, None] - edges[None, :]) < 0.5)):
            out.append("straddle")
    if gap_ahead_m is not None and gap_ahead_m < rules.tailgate_gap_m:
        out.append("tailgating")
    if _off_sensor(v, per_wheel, rows_by_lane):
        out.append("off_sensor_wheel")
    return out


def _off_sensor(v: SimVehicle, per_wheel: dict[str, list[dict[str, Any]]],
                rows_by_lane: dict[int, dict[str, list[Any]]]) -> bool:
    """A wheel that crossed a row without its whole print on one sensor (off an end, into the
    gap between halves, or across two halves)."""
    for rows in rows_by_lane.values():
        for members in rows.values():
            ids = [s.id for s in members]
            if not any(i in per_wheel for i in ids):
                continue
            row_lo = min(float(s.lateral_m[0]) for s in members)
            row_hi = max(float(s.lateral_m[1]) for s in members)
            for wh_axle in range(len(v.axles)):
                for side in v.axles[wh_axle].sides:
                    pw = v.axles[wh_axle].tyre_width_m
                    hits = []
                    for s in members:
                        for c in per_wheel.get(s.id, []):
                            if c["axle"] == wh_axle and c["side"] == side:
                                y = c["y_on_sensor_m"]
                                if not row_lo <= y + float(s.lateral_m[0]) <= row_hi:
                                    continue      # the wheel crossed another lane's row
                                span = float(s.lateral_m[1] - s.lateral_m[0])
                                hits.append((y - pw / 2 >= 0) and (y + pw / 2 <= span))
                    if hits and not any(hits):
                        return True
    return False
