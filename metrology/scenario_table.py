"""The firmware's figures per scenario and seed: issue 11's acceptance table.

    python -m metrology.scenario_table [NAME ...] [--seeds 1,2,3] [--duration S] [--json]

Each named scenario (default: every one in ``configs/scenarios/``) runs in one process
(:mod:`wim.inprocess`: the same emulator and station as ``wim site run``, no zenoh, so a busy
machine measures the firmware rather than its neighbours) for its own duration or
``--duration``, once per seed.  Per run the table gives, against the truth:

* detection (matched / truth) and phantoms (unmatched records / records), matching as the
  contract says (:mod:`metrology.matching`);
* the share of ``lane_change`` / ``straddle`` truth vehicles whose record carries that flag,
  and the share of the other vehicles that carry one (issue 11: >= 95 % and <= 1 %);
* speed error p95 above 10 km/h (%), and below it; axle-spacing error p95 (m, axle count right);
* axle count right, class right (the site's scheme) over matched vehicles, and the TLS 8+1
  class right (the shipped TLS scheme on the record's measured spacings and GVW, against the
  TLS class of the truth's vehicle type, :mod:`metrology.tls_truth`);
* GVW error standard deviation of trucks >= 3.5 t against the weighing floor
  (:mod:`metrology.weight_floor`) and their ratio;
* the COST 323 overall class and the class per criterion (:mod:`metrology.report`).

A research script, not a test: the figures depend on seeds and durations; the commands that
produced the closing note's table are given there.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from metrology.matching import CROSS_LANE_LABELS, match
from metrology.tls_truth import tls_truth
from metrology.vehicles import from_message
from metrology.weight_floor import compare_pairs as floor_compare
from metrology.weight_floor import rows_of_site

SLOW_MPS = 10 / 3.6


def _p95(x: Sequence[float]) -> float | None:
    return float(np.percentile(np.asarray(x), 95)) if len(x) else None


def _tls_pairs(pairs: Sequence[tuple[Mapping[str, Any], Mapping[str, Any]]]) -> list[tuple[int, int]]:
    """(station, truth) TLS 8+1 classes of matched vehicles whose type has a TLS truth: the
    station's class is the shipped TLS scheme applied to the record's own measured spacings
    and GVW, as a station configured with ``classification = "tls8p1"`` classifies."""
    from protocols.site_config import REPO_ROOT
    from station.classify.scheme import load_scheme
    tls = load_scheme(REPO_ROOT / "configs" / "classification" / "tls8p1.toml")
    out = []
    for r, t in pairs:
        want = tls_truth(t)
        if want is not None and r.get("gvw_kg") is not None:
            out.append((tls.classify(list(r["axle_spacings_m"]), float(r["gvw_kg"])), want))
    return out


def figures(records: Sequence[Mapping[str, Any]], truth: Sequence[Mapping[str, Any]],
            row_of: Mapping[str, str]) -> dict[str, Any]:
    """The table's columns for one run's records and truth (dicts as logged)."""
    from metrology.report import analyse
    rv = [from_message(r, truth=False) for r in records]
    tv = [from_message(t, truth=True) for t in truth]
    keep_r = [i for i, v in enumerate(rv) if v is not None]
    keep_t = [j for j, v in enumerate(tv) if v is not None]
    R = [rv[i] for i in keep_r]
    T = [tv[j] for j in keep_t]
    m = match(R, T)   # type: ignore[arg-type]
    pairs = [(records[keep_r[i]], truth[keep_t[j]]) for i, j in m.pairs]
    cross = [(r, t) for r, t in pairs if CROSS_LANE_LABELS & set(t.get("labels") or [])]
    n_cross = sum(1 for t in truth if CROSS_LANE_LABELS & set(t.get("labels") or []))
    others = [(r, t) for r, t in pairs if not CROSS_LANE_LABELS & set(t.get("labels") or [])]
    speed_hi = [100 * abs(r["speed_mps"] / t["speed_mps"] - 1) for r, t in pairs if t["speed_mps"] > SLOW_MPS]
    speed_lo = [100 * abs(r["speed_mps"] / t["speed_mps"] - 1) for r, t in pairs if 0 < t["speed_mps"] <= SLOW_MPS]
    right_axles = [(r, t) for r, t in pairs if r["axle_count"] == len(t["axle_spacings_m"]) + 1]
    spacing = [abs(a - b) for r, t in right_axles for a, b in zip(r["axle_spacings_m"], t["axle_spacings_m"])]
    classed = [(r, t) for r, t in pairs if r.get("class") is not None and t.get("class") is not None]
    tls = _tls_pairs(pairs)
    rep = analyse(R, T).report   # type: ignore[arg-type]
    fl = floor_compare(pairs, row_of)
    return {
        "truth": len(truth), "records": len(records),
        "detection_percent": 100 * len(pairs) / max(len(truth), 1),
        "phantom_percent": 100 * len(m.phantom) / max(len(R), 1),
        "cross_truth": n_cross,
        "cross_flagged_percent": (100 * sum(1 for r, _ in cross if CROSS_LANE_LABELS & set(r["flags"])) / len(cross)
                                  if cross else None),
        "false_cross_percent": (100 * sum(1 for r, _ in others if CROSS_LANE_LABELS & set(r["flags"])) / len(others)
                                if others else None),
        "speed_p95_percent": _p95(speed_hi), "speed_below_10kmh_p95_percent": _p95(speed_lo),
        "spacing_p95_m": _p95(spacing),
        "axle_count_percent": 100 * len(right_axles) / max(len(pairs), 1),
        "class_percent": (100 * sum(1 for r, t in classed if str(r["class"]) == str(t["class"])) / len(classed)
                          if classed else None),
        "tls_percent": 100 * sum(a == b for a, b in tls) / len(tls) if tls else None,
        "gvw_trucks": fl["vehicles"], "gvw_std_percent": fl["station_std_percent"],
        "floor_std_percent": fl["floor_std_percent"], "floor_ratio": fl["std_ratio"],
        "cost323_class": rep["cost323_overall_class"],
        "cost323": {name: row.get("class") for name, row in rep["cost323"].items()},
    }


def run(name: str, seed: int, duration_s: float | None) -> dict[str, Any]:
    """One scenario, one seed, in one process."""
    from sim_hw.site.scenarios import load_scenario
    from wim.inprocess import run_inprocess
    site, sim = load_scenario(name)
    site = site.with_overrides(seed=seed)
    dur = duration_s if duration_s is not None else sim.duration_s
    t0 = time.process_time()
    res = run_inprocess(site, dur)
    out = {"scenario": name, "seed": seed, "duration_s": dur,
           **figures(res.records, res.truth, rows_of_site(site.config)),
           "cpu_s": time.process_time() - t0}
    return out


def _fmt(x: Any, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def table_text(rows: Sequence[Mapping[str, Any]]) -> str:
    head = (f"{'scenario':<20}{'seed':>5}{'truth':>6}{'det%':>7}{'phan%':>7}{'xflag%':>7}{'xfalse%':>8}"
            f"{'v p95%':>8}{'sp p95m':>8}{'axle%':>7}{'class%':>7}{'tls%':>6}{'gvw%':>6}{'floor%':>7}{'ratio':>6}  cost323")
    lines = [head]
    for r in rows:
        lines.append(f"{r['scenario']:<20}{r['seed']:>5}{r['truth']:>6}{_fmt(r['detection_percent'], '.1f'):>7}"
                     f"{_fmt(r['phantom_percent'], '.1f'):>7}{_fmt(r['cross_flagged_percent'], '.0f'):>7}"
                     f"{_fmt(r['false_cross_percent'], '.1f'):>8}{_fmt(r['speed_p95_percent'], '.2f'):>8}"
                     f"{_fmt(r['spacing_p95_m'], '.3f'):>8}{_fmt(r['axle_count_percent'], '.1f'):>7}"
                     f"{_fmt(r['class_percent'], '.1f'):>7}{_fmt(r['tls_percent'], '.1f'):>6}"
                     f"{_fmt(r['gvw_std_percent'], '.1f'):>6}"
                     f"{_fmt(r['floor_std_percent'], '.1f'):>7}{_fmt(r['floor_ratio'], '.2f'):>6}  {r['cost323_class']}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from sim_hw.site.scenarios import scenario_names
    ap = argparse.ArgumentParser(prog="python -m metrology.scenario_table", description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help="scenarios (default: all)")
    ap.add_argument("--seeds", default="1", help="comma-separated seeds (default 1)")
    ap.add_argument("--duration", type=float, help="seconds of site time (default: each scenario's own)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--progress", action="store_true", help="each run's row as a JSON line on stderr as it ends")
    a = ap.parse_args(argv)
    names = a.names or scenario_names()
    unknown = [n for n in names if n not in scenario_names()]
    if unknown:
        print(f"python -m metrology.scenario_table: unknown scenario {unknown[0]!r}", file=sys.stderr)
        return 2
    try:
        seeds = [int(s) for s in a.seeds.split(",")]
    except ValueError:
        print(f"python -m metrology.scenario_table: --seeds {a.seeds!r} is not a list of integers", file=sys.stderr)
        return 2
    rows = []
    for n in names:
        for s in seeds:
            rows.append(run(n, s, a.duration))
            if sys.stderr.isatty():
                print(f"  {n} seed {s}: done", file=sys.stderr)
            if a.progress:       # one JSON line per run as it ends: a long table survives a crash
                print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    print(json.dumps(rows, indent=1) if a.json else table_text(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
