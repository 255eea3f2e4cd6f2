"""A change that is not meant to alter records must leave fixed-seed runs' records identical.

The golden files were written by ``tests/golden/regenerate.py`` from the tree before this
round's refactors; a mismatch names the site and the first differing record.  Records are
compared lane by lane, each lane's in time order: when a record is published (how the lanes'
streams interleave, when a one-sided record waiting for its neighbours comes out) follows when
the station can decide it, not what it decides.  (``records-faults.json`` was written again when the tailgating check stopped
comparing a vehicle with one published before it but behind it in time.)
"""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("golden_regenerate", HERE / "regenerate.py")
assert _spec and _spec.loader
regen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(regen)


@pytest.mark.parametrize("name", sorted(regen.CASES))
def test_fixed_seed_records_are_unchanged(name: str) -> None:
    want = json.loads((HERE / f"records-{name}.json").read_text())
    got = json.loads(regen.canonical(regen.records_of(name, regen.CASES[name])))
    assert len(got) == len(want), f"{name}: {len(got)} records, golden has {len(want)}"
    for lane in sorted({r["lane"] for r in want} | {r["lane"] for r in got}):
        g_lane = sorted((r for r in got if r["lane"] == lane), key=lambda r: r["time"])
        w_lane = sorted((r for r in want if r["lane"] == lane), key=lambda r: r["time"])
        assert len(g_lane) == len(w_lane), f"{name}: lane {lane}: {len(g_lane)} records, golden has {len(w_lane)}"
        for i, (g, w) in enumerate(zip(g_lane, w_lane)):
            assert g == w, f"{name}: lane {lane} record {i} ({w.get('vehicle_id')}) differs"
