"""Tailgating at a crawl against the truth: vehicles 1 m apart keep the 2 m loop occupied for
minutes; the station cuts the occupancy at the valleys between them (station.triggers.separation)
and gives each vehicle its own record.  Without the cut the queue was one record of 25 axles,
flagged overweight, and the loop was judged faulty after 30 s of occupancy."""
from __future__ import annotations

from metrology.matching import match
from metrology.vehicles import from_message
from sim_hw.site.scenarios import load_scenario
from wim.inprocess import run_inprocess


def test_each_crawling_tailgater_gets_its_own_record() -> None:
    site, _ = load_scenario("tailgating")
    res = run_inprocess(site.with_overrides(seed=1), 70.0)
    truth = [t for t in res.truth if "time" in t]
    queue = [t for t in truth if "tailgating" in (t.get("labels") or []) and t["lane"] == 1]
    assert len(queue) >= 3                      # the queue is in the run (semis among cars)
    recs = [from_message(r, truth=False) for r in res.records]
    tv = [from_message(t, truth=True) for t in truth]
    m = match(recs, tv)
    missed = {truth[j]["vehicle_id"] for j in m.missed}
    assert not missed & {t["vehicle_id"] for t in queue}
    assert m.phantom == []
    assert max(r["axle_count"] for r in res.records) <= max(len(t["axle_spacings_m"]) + 1 for t in truth)
    assert not any("sensor_fault" in r["flags"] for r in res.records)
