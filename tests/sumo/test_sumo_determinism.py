"""The whole SUMO site is a function of its file and seed: two in-process runs of the motorway
scenario (SUMO, the wheels, boards, the truth and the station) give identical truth and records.

Both runs are in this process, one after the other: libsumo is a process-wide singleton
(``sim_hw/traffic/sumo/session.py``), so this also checks that a finished run releases it and
the next starts SUMO afresh with nothing left over.  12 s of site time each (28 vehicles).
"""
from __future__ import annotations

import json

from protocols.site_config import load_site_config
from sim_hw.traffic.fleet import load_fleet
from sim_hw.traffic.sumo.engine import SumoTraffic
from sim_hw.truth.overlay import load_truth
from wim.inprocess import run_inprocess

MOTORWAY = "configs/scenarios/sumo-motorway.toml"
DURATION_S = 12.0


def _canon(docs: list[dict]) -> list[str]:
    return [json.dumps(d, sort_keys=True) for d in docs]


def test_same_seed_gives_identical_truth_and_records_twice():
    site = load_site_config(MOTORWAY)
    a = run_inprocess(site, DURATION_S)
    b = run_inprocess(load_site_config(MOTORWAY), DURATION_S)
    assert len(a.truth) >= 20                      # a real run: SUMO traffic on all three lanes
    assert {t["lane"] for t in a.truth} == {1, 2, 3}
    assert _canon(a.truth) == _canon(b.truth)
    assert len(a.records) >= 0.8 * len(a.truth)
    assert _canon(a.records) == _canon(b.records)


def test_another_seed_gives_other_traffic():
    """The comparison above can fail: the site seed reaches SUMO and the vehicle draws."""
    site = load_site_config(MOTORWAY)
    truth = load_truth(site)
    fleets = {ln.index: load_fleet(site.fleet_path(ln)) for ln in site.config.lanes}

    def first(seed: int) -> list[tuple[float, str, int]]:
        eng = SumoTraffic(site.with_overrides(seed=seed).config, truth.sim.sumo, fleets, truth.sim.road.run_in_m, 10.0)
        return [(v.t_ref_s, v.vehicle_type, v.lane) for v in eng.vehicles()]

    a, b = first(2), first(3)
    assert a and b and a != b
