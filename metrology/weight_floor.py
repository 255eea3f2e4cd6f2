"""The weighing floor: what perfect sensors at the station's own positions would give.

Issue 11 judges the station's gross-weight error against a floor, not against zero: even a
perfect, perfectly calibrated sensor reads the *dynamic* wheel force over its short crossing,
not the static load, so a road's dynamic loading sets a limit no estimator over the same rows
can pass by averaging.  The emulator's truth carries, per vehicle, ``sensor_truth_kg``: for
each sensor id and axle what such a perfect sensor would report (the force integral over the
crossing x speed / sensor width / g; ``sim_hw/site/oracle.py``), or null where the wheel
missed it.

The floor estimate of a vehicle combines those perfect readings *the way the station averages
its own*: for each axle, only the sensors the station itself read for that axle (non-null in
the record's ``sensor_raw_kg``), summed per row (left and right halves of a row carry the two
wheels), then the mean of the rows; the gross weight is the sum of the axles.  A sensor the
station read but the truth says the wheel missed (crosstalk, a wheel on the neighbouring half)
counts 0.  So the floor has the station's rows, its lost rows and its wheel positions, with
every sensor error removed.

Reported over matched trucks (static GVW >= ``min_gvw_kg``, axle count right): the standard
deviation of the relative GVW error of the station and of the floor, on the same vehicles,
and their ratio (issue 11's acceptance: <= 1.2 on ``wander`` and the default site).
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from metrology.matching import match
from metrology.vehicles import from_message


def floor_gvw_kg(record: Mapping[str, Any], truth: Mapping[str, Any],
                 row_of: Mapping[str, str]) -> float | None:
    """The floor GVW of one matched vehicle, or None when it cannot be formed (no per-sensor
    readings in the record or no per-sensor truth, or an axle read by no known sensor)."""
    raw = record.get("sensor_raw_kg") or {}
    perfect = truth.get("sensor_truth_kg") or {}
    n_axles = int(record.get("axle_count") or 0)
    if not raw or not perfect or n_axles <= 0:
        return None
    gvw = 0.0
    for k in range(n_axles):
        rows: dict[str, float] = {}
        for sid, loads in raw.items():
            if sid not in row_of or k >= len(loads) or loads[k] is None:
                continue
            truth_loads = perfect.get(sid) or []
            value = truth_loads[k] if k < len(truth_loads) else None
            rows[row_of[sid]] = rows.get(row_of[sid], 0.0) + (float(value) if value is not None else 0.0)
        if not rows:
            return None
        gvw += float(np.mean(list(rows.values())))
    return gvw


def _std(x: np.ndarray) -> float | None:
    return float(np.std(x, ddof=1)) if x.size >= 2 else None


def compare(records: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]],
            row_of: Mapping[str, str], min_gvw_kg: float = 3500.0) -> dict[str, Any]:
    """Station against floor, relative GVW errors (% of static) on the same matched trucks."""
    rv = [from_message(r, truth=False) for r in records]
    tv = [from_message(t, truth=True) for t in truth]
    keep_r = [i for i, v in enumerate(rv) if v is not None]
    keep_t = [j for j, v in enumerate(tv) if v is not None]
    m = match([rv[i] for i in keep_r], [tv[j] for j in keep_t])   # type: ignore[misc]
    return compare_pairs([(records[keep_r[i]], truth[keep_t[j]]) for i, j in m.pairs], row_of, min_gvw_kg)


def compare_pairs(pairs: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]], row_of: Mapping[str, str],
                  min_gvw_kg: float = 3500.0) -> dict[str, Any]:
    """:func:`compare` over (record, truth) pairs already matched."""
    station, floor = [], []
    skipped = 0
    for r, t in pairs:
        gvw = t.get("gvw_kg")
        static = t.get("static_axle_loads_kg") or []
        if gvw is None or float(gvw) < min_gvw_kg or len(static) != r.get("axle_count") or r.get("gvw_kg") is None:
            continue
        f = floor_gvw_kg(r, t, row_of)
        if f is None:
            skipped += 1
            continue
        station.append(100 * (float(r["gvw_kg"]) / float(gvw) - 1))
        floor.append(100 * (f / float(gvw) - 1))
    s, fl = np.array(station), np.array(floor)
    ss, fs = _std(s), _std(fl)
    return {"vehicles": int(s.size), "without_sensor_truth": skipped, "min_gvw_kg": min_gvw_kg,
            "station_mean_percent": float(s.mean()) if s.size else None,
            "station_std_percent": ss,
            "floor_mean_percent": float(fl.mean()) if fl.size else None,
            "floor_std_percent": fs,
            "std_ratio": (ss / fs) if ss is not None and fs else None}


def rows_of_site(cfg: Any) -> dict[str, str]:
    """Sensor id -> its row, for every weighing sensor of a site configuration.  A row is a
    position along the road, whichever lane's sensor it is: a straddler's or lane changer's
    record sums the two lanes' half-sensors of one row, as the station does."""
    return {s.id: f"{float(s.position_m):.3f}" for lane in cfg.lanes for s in lane.sensors
            if getattr(s, "role", None) == "weigh" and getattr(s, "row", None) is not None}


def floor_section(log_path: str, records: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]],
                  min_gvw_kg: float = 3500.0) -> dict[str, Any] | None:
    """The ``weight_floor`` section of ``wim report`` from a log's record and truth documents;
    None when its truth has no per-sensor truth (older logs, a truth CSV) or the site it was
    recorded with cannot be read."""
    from protocols.errors import UserInputError
    from station.replay import site_of_log
    if not any(t.get("sensor_truth_kg") for t in truth):
        return None
    try:
        site, _ = site_of_log(log_path)
    except UserInputError:
        return None
    return compare(records, truth, rows_of_site(site.config), min_gvw_kg)


def summary_text(rep: Mapping[str, Any]) -> str:
    if rep["std_ratio"] is None:
        return f"weighing floor: not enough trucks ({rep['vehicles']})"
    return (f"weighing floor (perfect sensors at the station's positions), {rep['vehicles']} trucks >= "
            f"{rep['min_gvw_kg']:g} kg: GVW error std station {rep['station_std_percent']:.2f} % vs floor "
            f"{rep['floor_std_percent']:.2f} %, ratio {rep['std_ratio']:.2f}; mean "
            f"{rep['station_mean_percent']:+.2f} % vs {rep['floor_mean_percent']:+.2f} %")
