"""Drifting clocks, measured (issue 15): run a site in-process and compare with the truth.

    python tools/clock_study.py --duration 1800                    # sync on (the site's setting)
    python tools/clock_study.py --duration 300 --sync off --no-offsets   # drift only, sync off
    python tools/clock_study.py --duration 300 --sync off          # offsets and drifts, sync off
    python tools/clock_study.py --duration 240 --loss L1-B-left:100:60   # sync lost 60 s from t=100 s
    python tools/clock_study.py --site configs/sites/drifting-clocks-can.toml --can --duration 300
                                   # boards on CAN, CANopen SYNC frames (sim_hw.can_loop)

Prints one JSON document: detection, speed and spacing errors against the truth, the
per-board offset estimates (diagnostics) against the true clock states (truth topic), and for
sync off the speed error the clock errors predict for every vehicle (``-d / (T + d)``, ``d`` the
row-B minus row-A clock error, ``T`` the true travel time).  A measurement, never a test.
"""
from __future__ import annotations

import argparse
import bisect
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from metrology.matching import match  # noqa: E402
from metrology.vehicles import from_message  # noqa: E402
from protocols.toml_models import parse_toml_text  # noqa: E402
from sim_hw.truth.overlay import emulated_from_data  # noqa: E402
from station.outputs.base import NullSink  # noqa: E402
from station.pipeline import Station  # noqa: E402
from wim.inprocess import InProcessRun, run_inprocess  # noqa: E402


def pct(a: list[float], q: float) -> float | None:
    return float(np.percentile(a, q)) if a else None


class TruthClocks:
    """The true offsets, interpolated in time, per board."""

    def __init__(self, docs: list[dict[str, Any]], start_ns: int):
        self.t = [(d["time_ns"] - start_ns) * 1e-9 for d in docs]
        self.docs = docs

    def offset(self, board: str, t_s: float) -> float:
        k = min(max(1, bisect.bisect_left(self.t, t_s)), len(self.t) - 1)
        t0, t1 = self.t[k - 1], self.t[k]
        a, b = self.docs[k - 1]["boards"][board]["offset_s"], self.docs[k]["boards"][board]["offset_s"]
        return a + (b - a) * (t_s - t0) / (t1 - t0)


class Diagnostics(NullSink):
    """Every diagnostics document and log line of the run."""

    def __init__(self) -> None:
        self.docs: list[dict[str, Any]] = []
        self.logs: list[tuple[int, str]] = []

    def on_output(self, out: Any) -> None:
        self.docs += out.diagnostics
        self.logs += [(t, msg) for t, _, msg in out.logs]


def run_can(site: Any, duration_s: float, diag: Diagnostics, stats: dict[str, Any]) -> InProcessRun:
    """The site with its CAN buses in-process (``sim_hw.can_loop``) into a station."""
    from sim_hw.can_loop import can_site_events
    from sim_hw.site.site import VirtualSite
    from station.driver import StationDriver
    from station.outputs import CollectSink

    vs = VirtualSite(site, duration_s=duration_s)
    res = InProcessRun()
    collect = CollectSink()
    driver = StationDriver(Station(site), [diag, collect])
    try:
        driver.run(can_site_events(vs, res.truth, res.clock_truth, stats))
    finally:
        driver.close()
    res.records = collect.records
    res.diagnostics = collect.diagnostics
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--site", default="configs/sites/drifting-clocks.toml")
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--sync", choices=["on", "off"], default=None, help="override [station.sync] mode")
    ap.add_argument("--no-offsets", action="store_true", help="every board starts on the site clock (drift only)")
    ap.add_argument("--loss", action="append", default=[], help="BOARD:START_S:DURATION_S, sync lost")
    ap.add_argument("--can", action="store_true",
                    help="the site's CAN buses in-process (frames through arbitration, DBC and decoder)")
    ap.add_argument("--bins", type=float, default=60.0, help="time bins of the speed-error table, s")
    a = ap.parse_args()
    path = Path(a.site)
    data = parse_toml_text(path.read_text(), str(path))
    if "extends" in data:                  # a site over another (drifting-clocks-can over drifting-clocks)
        from protocols.site_config import CONFIGS
        from protocols.site_extends import resolve_extends
        data = resolve_extends(data, path, CONFIGS / "sites")
    clocks = data["sim"]["clocks"]
    if a.sync:
        data.setdefault("station", {}).setdefault("sync", {})["mode"] = a.sync
    if a.no_offsets:
        for b in clocks.get("boards", {}).values():
            b["offset_s"] = 0.0
    for spec in a.loss:
        board, start, dur = spec.split(":")
        clocks.setdefault("faults", []).append({"board": board, "start_s": float(start), "duration_s": float(dur)})
    site = emulated_from_data(data, str(path))
    cfg = site.config
    wall = time.monotonic()
    diag = Diagnostics()
    can_stats: dict[str, Any] = {}
    res = run_can(site, a.duration, diag, can_stats) if a.can else run_inprocess(site, a.duration, sinks=[diag])
    wall = time.monotonic() - wall
    records = [v for v in (from_message(r, False) for r in res.records) if v is not None]
    truth = [v for v in (from_message(t, True) for t in res.truth) if v is not None]
    m = match(records, truth)
    tc = TruthClocks(res.clock_truth, cfg.start_ns)
    start_s = cfg.start_ns * 1e-9
    rows: dict[int, dict[str, list[str]]] = {}
    gap_m: dict[int, float] = {}
    for lane in cfg.lanes:
        by_row: dict[str, list[str]] = {}
        pos: dict[str, float] = {}
        for s in lane.sensors:
            if s.row is not None:
                by_row.setdefault(s.row, []).append(s.id)
                pos[s.row] = s.position_m
        rows[lane.index] = by_row
        gap_m[lane.index] = pos.get("B", 0.0) - pos.get("A", 0.0)
    speed_err, spacing_err, predicted, table = [], [], [], {}
    flagged_loss = 0
    for i, j in m.pairs:
        r, t = records[i], truth[j]
        if r.speed_mps and t.speed_mps:
            e = 100.0 * (r.speed_mps / t.speed_mps - 1.0)
            speed_err.append(e)
            rb = rows[r.lane]
            d = (np.mean([tc.offset(b, t.time - start_s) for b in rb["B"]])
                 - np.mean([tc.offset(b, t.time - start_s) for b in rb["A"]]))
            travel = gap_m[r.lane] / t.speed_mps
            p = -100.0 * d / (travel + d)
            predicted.append(p)
            k = int((t.time - start_s) // a.bins)
            table.setdefault(k, []).append((abs(e), abs(p)))
        if r.axle_spacings_m and t.axle_spacings_m and len(r.axle_spacings_m) == len(t.axle_spacings_m):
            spacing_err += [abs(x - y) for x, y in zip(r.axle_spacings_m, t.axle_spacings_m, strict=True)]
    loss_flags: list[dict[str, Any]] = []
    for spec in a.loss:
        board, start, dur = spec.split(":")
        lane = next(ln.index for ln in cfg.lanes for s in ln.sensors if s.id == board)
        t0, t1 = start_s + float(start), start_s + float(start) + float(dur)
        inside = [records[i] for i, j in m.pairs if truth[j].lane == lane and t0 + 0.5 < truth[j].time < t1 - 0.5]
        flagged_loss = sum(1 for r in inside if "sync_lost" in (r.flags or []))
        lost = [t * 1e-9 - t0 for t, msg in diag.logs if msg.startswith(f"clock sync lost: board {board}")]
        loss_flags.append({"board": board, "vehicles_in_loss": len(inside), "flagged_sync_lost": flagged_loss,
                           "flag_logged_at_s_after_loss": lost[0] if lost else None})
    # offset estimates (diagnostics) against the truth at the same instant
    off_err: dict[str, list[float]] = {}
    states: dict[str, list[str]] = {}
    for doc in diag.docs:
        for b, d in doc.get("clock_sync", {}).get("boards", {}).items():
            if d["pairs"] >= 8 and d["at_ns"]:
                off_err.setdefault(b, []).append(abs(d["offset_s"] - tc.offset(b, (d["at_ns"] - cfg.start_ns) * 1e-9)) * 1e6)
            states.setdefault(b, []).append(d["state"])
    out = {
        "site": str(path), "duration_s": a.duration, "wall_s": round(wall, 1),
        "sync": cfg.station.sync.mode, "no_offsets": a.no_offsets, "loss": a.loss,
        "truth": len(truth), "records": len(records), "matched": len(m.pairs), "missed": len(m.missed), "phantom": len(m.phantom),
        "detection_percent": 100.0 * len(m.pairs) / len(truth) if truth else None,
        "speed_error_within_0.5pct_percent": 100.0 * np.mean([abs(e) <= 0.5 for e in speed_err]) if speed_err else None,
        "speed_error_abs_p95_percent": pct([abs(e) for e in speed_err], 95),
        "spacing_within_0.10m_percent": 100.0 * np.mean([e <= 0.10 for e in spacing_err]) if spacing_err else None,
        "spacing_error_p95_m": pct(spacing_err, 95),
        "offset_error_us": {b: {"max": max(v), "p95": pct(v, 95), "n": len(v)} for b, v in sorted(off_err.items())},
        "speed_error_by_time": [{"from_s": k * a.bins, "n": len(v), "measured_median_abs_percent": float(np.median([x for x, _ in v])),
                                 "predicted_median_abs_percent": float(np.median([y for _, y in v]))}
                                for k, v in sorted(table.items())],
        "loss_of_sync": loss_flags,
    }
    if a.can:
        out["can_sync"] = {bus: st["canopen_sync"] for bus, st in can_stats.items()}
        out["can_rejects"] = {bus: st["rejects"] for bus, st in can_stats.items()}
    if a.sync == "off" or cfg.station.sync.mode == "off":
        out["measured_vs_predicted_speed_error_corr"] = (float(np.corrcoef(speed_err, predicted)[0, 1])
                                                         if len(speed_err) > 2 else None)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
