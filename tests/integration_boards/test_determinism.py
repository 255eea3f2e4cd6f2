"""The station stays a deterministic function of its samples with the boards wired in: two runs
give the same records and logs, and so does a delivery order that interleaves the channels the
other way round (the three-electrode strip's `.b` before its primary, the thermistor after the
cables it compensates)."""
from __future__ import annotations

import siteruns as sr


def test_two_runs_of_the_fault_site_are_equal():
    a = sr.run("faults", 180.0)
    b = sr.fresh_run(sr.site("faults"), 180.0)
    assert a.records == b.records
    assert a.logs == b.logs
    assert [d["faults"] for d in a.diagnostics] == [d["faults"] for d in b.diagnostics]


def reverse_each_step(events):
    return list(reversed(list(events)))


def by_lane(records):
    """Records in lane order (the lanes are independent: which lane's record leaves first
    depends on when each lane's last channel delivered, not on the samples)."""
    return sorted(records, key=lambda r: (r["lane"], r["vehicle_id"]))


def test_channel_delivery_order_does_not_change_the_records():
    for name in ("capacitive", "piezo"):
        site = sr.site(name)
        a = sr.fresh_run(site, 20.0)                 # 11 vehicles on each site
        b = sr.fresh_run(site, 20.0, tamper=reverse_each_step)
        assert len(a.records) >= 10
        assert by_lane(a.records) == by_lane(b.records), name
        assert b.diagnostics[-1]["ingest"]["unknown_channel_blocks"] == 0
