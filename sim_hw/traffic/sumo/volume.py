"""How much traffic a SUMO site carries over its sensors, per lane, and how much of it changes
lanes over the array: the figures of ``docs/sumo.md``.

Why a command: the volume of ``sumo-motorway`` over 600 s is an acceptance figure of issue 10,
too long for a test.  SUMO alone (no wheels, boards or station), so a 600 s run takes about a
minute.  The lane-change share uses the truth label's rule
(``sim_hw.traffic.lane_crossing.changes_lane_over_array``: a wheel crosses the first row in one lane and
the last row in another).

    python -m sim_hw.traffic.sumo.volume [SITE] [--duration 600]
"""
from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from typing import Any

from protocols.site_config import load_site_config
from sim_hw.traffic.fleet import load_fleet
from sim_hw.traffic.lane_crossing import changes_lane_over_array
from sim_hw.truth.overlay import load_truth

from .engine import SumoTraffic


def volume(site_path: str, duration_s: float) -> dict[str, Any]:
    site = load_site_config(site_path)
    truth = load_truth(site)
    if truth.sim.sumo is None:
        raise SystemExit(f"{site_path}: the site has no [sim.sumo] table")
    fleets = {ln.index: load_fleet(site.fleet_path(ln)) for ln in site.config.lanes}
    eng = SumoTraffic(site.config, truth.sim.sumo, fleets, truth.sim.road.run_in_m, duration_s)
    x_first, x_last = eng.road.first_sensor_m, eng.road.last_sensor_m
    per_lane: Counter[int] = Counter()
    heavy = changed = first_minute = 0
    n = 0
    for v in eng.vehicles():
        n += 1
        per_lane[v.lane] += 1
        heavy += v.fhwa_class >= 4
        first_minute += v.t_ref_s < 60.0
        if changes_lane_over_array(v, eng.geo, (x_first, x_last), v.track_m / 2):
            changed += 1
    return {"site": site_path, "duration_s": duration_s, "vehicles": n,
            "per_lane": {str(k): per_lane[k] for k in sorted(per_lane)},
            "flow_veh_per_h": round(n * 3600.0 / duration_s),
            "heavy_share": round(heavy / max(n, 1), 4), "first_minute": first_minute,
            "lane_change_in_zone": changed, "lane_change_share": round(changed / max(n, 1), 4),
            "engine": dict(eng.stats)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim_hw.traffic.sumo.volume", description=__doc__.splitlines()[0])
    p.add_argument("site", nargs="?", default="configs/scenarios/sumo-motorway.toml")
    p.add_argument("--duration", type=float, default=600.0)
    a = p.parse_args(argv)
    print(json.dumps(volume(a.site, a.duration), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
