"""The station against synthetic traffic whose truth is known (emulator and station in one
process, blocks through the wire encoding).  The two-process version is test_site_processes."""
from __future__ import annotations

import json
import random

import numpy as np
import pytest

from metrology.matching import match
from metrology.vehicles import from_message
from protocols.site_config import load_site_config
from wim.inprocess import run_inprocess

DURATION = 180.0


@pytest.fixture(scope="module")
def run():
    return run_inprocess(load_site_config(), DURATION)


@pytest.fixture(scope="module")
def run40():
    """The default site's first 40 s: the reference of the determinism and delivery tests."""
    return run_inprocess(load_site_config(), 40.0)


def matched(run):
    recs = [from_message(r, False) for r in run.records]
    truth = [from_message(t, True) for t in run.truth]
    return match(recs, truth)


def test_detection_and_axle_counts(run):
    m = matched(run)
    assert len(run.truth) > 80
    assert len(m.pairs) >= 0.99 * len(run.truth)
    assert len(m.phantom) <= 0.005 * len(run.records)
    ok = sum(run.records[i]["axle_count"] == len(run.truth[j]["static_axle_loads_kg"]) for i, j in m.pairs)
    assert ok >= 0.99 * len(m.pairs)


def test_speed_spacing_and_weight_errors(run):
    m = matched(run)
    rel = np.array([run.records[i]["speed_mps"] / run.truth[j]["speed_mps"] - 1 for i, j in m.pairs])
    assert abs(rel.mean()) < 0.005 and rel.std() < 0.01
    sp = [abs(a - b) for i, j in m.pairs for a, b in zip(run.records[i]["axle_spacings_m"], run.truth[j]["axle_spacings_m"])]
    assert np.percentile(sp, 95) <= 0.10
    gvw = np.array([run.records[i]["gvw_kg"] / run.truth[j]["gvw_kg"] - 1 for i, j in m.pairs])
    assert abs(gvw.mean()) < 0.02
    assert 0 < gvw.std() < 0.08      # dynamic loads: non-zero, but a healthy site stays well inside


def test_classification_of_the_fleet(run):
    m = matched(run)
    ok = sum(run.records[i]["class"] == run.truth[j]["class"] for i, j in m.pairs)
    assert ok >= 0.97 * len(m.pairs)


def test_records_have_the_contract_fields(run):
    need = ["vehicle_id", "lane", "time", "speed_mps", "axle_count", "axle_spacings_m", "axle_loads_kg",
            "wheel_loads_kg", "axle_groups", "group_loads_kg", "gvw_kg", "length_m", "class", "class_scheme", "flags"]
    for r in run.records:
        assert all(k in r for k in need)
        assert len(r["axle_loads_kg"]) == r["axle_count"] == len(r["wheel_loads_kg"])
        assert sum(len(g) for g in r["axle_groups"]) == r["axle_count"]
        assert r["gvw_kg"] == pytest.approx(sum(r["axle_loads_kg"]))
        json.dumps(r, allow_nan=False)


def test_no_loss_is_shown_in_diagnostics(run):
    ing = run.diagnostics["ingest"]
    assert ing["gaps"] == 0 and ing["lost_blocks"] == 0 and ing["rejected"] == 0
    assert ing["processed"] == ing["received"] == run.blocks


def test_same_seed_same_records_other_seed_other_traffic(run40):
    site = load_site_config()
    a = run40.records
    b = run_inprocess(site, 40.0).records
    c = run_inprocess(site.with_overrides(seed=5), 40.0).records
    assert a == b
    assert a != c


def test_delivery_order_across_channels_does_not_change_the_records(run40):
    """Transports interleave channels as they like; the records must not depend on it."""
    site = load_site_config()
    ref = run40.records
    rng = random.Random(3)

    def shuffle(events):
        events = list(events)
        rng.shuffle(events)               # channels out of step with each other, each in order
        events.sort(key=lambda e: (e.block.channel, e.block.seq) if rng.random() < 0.5 else ("", 0))
        by_ch: dict[str, list] = {}
        for e in events:
            by_ch.setdefault(e.block.channel, []).append(e)
        out = []
        while by_ch:
            ch = rng.choice(sorted(by_ch))
            out.append(by_ch[ch].pop(0))
            if not by_ch[ch]:
                del by_ch[ch]
        return out

    got = run_inprocess(site, 40.0, tamper=shuffle).records
    key = lambda r: (r["lane"], r["time"])  # noqa: E731
    assert sorted(got, key=key) == sorted(ref, key=key)


def test_lost_blocks_are_counted_and_vehicles_over_them_flagged():
    site = load_site_config()
    dropped = []

    def drop(events):
        out = []
        for e in events:
            if e.block.channel == "L1-A-left" and e.block.seq % 97 == 50:
                dropped.append(e.block)
                continue
            out.append(e)
        return out

    res = run_inprocess(site, 60.0, tamper=drop)
    ch = res.diagnostics["channels"]["L1-A-left"]
    assert ch["lost_blocks"] == len(dropped) > 0
    for blk in dropped:
        t0, t1 = blk.t0_ns * 1e-9, blk.end_ns * 1e-9
        for r in res.records:
            if r["lane"] == 1 and t0 - 0.2 < r["time"] + 10.0 / r["speed_mps"] < t1 + 0.2:
                assert "data_gap" in r["flags"]


def test_duplicated_and_reordered_blocks_change_nothing(run40):
    site = load_site_config()
    ref = run40.records

    def mess(events):
        events = list(events)
        if len(events) > 3:
            events[0], events[1] = events[1], events[0]
            events.append(events[2])          # a duplicate
        return events

    res = run_inprocess(site, 40.0, tamper=mess)
    assert res.records == ref or sorted(map(json.dumps, res.records)) == sorted(map(json.dumps, ref))
    assert res.diagnostics["ingest"]["duplicates"] > 0


def test_dense_lorries_raise_no_false_sensor_faults():
    """A loop under nose-to-tail five-axle lorries is occupied most of the time: that is
    traffic, not a drifting sensor."""
    base = load_site_config()
    cfg = base.config.model_dump(mode="json")
    cfg["lanes"][0]["traffic"].update(flow_veh_per_h=1800, min_headway_s=1.5, mix={"semi5": 1.0},
                                      speed={"mean_kmh": 60, "std_kmh": 5, "min_kmh": 40, "max_kmh": 80})
    from protocols.site_config import LoadedSite, _validate
    site = LoadedSite(_validate(cfg), base.path, base.text)
    res = run_inprocess(site, 120.0)
    assert res.diagnostics["faults"] == [] or all(not f.get("active") for f in res.diagnostics["faults"])
    assert not any("sensor_fault" in r["flags"] for r in res.records)
    m = matched(res)
    assert len(m.pairs) == len(res.truth) > 50
