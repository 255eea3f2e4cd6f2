"""Campaigns end to end on small scales: emulated samples through the real station pipeline.

The full-size campaigns (configs/campaigns/*.toml) take minutes and are measured by
``wim calibrate campaign FILE --json`` (figures in docs/calibration.md); these are their
miniatures, with margins that the statistics of the smaller samples allow.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocols.mcaplog.reader import read_json_messages
from station.calibration.model import load_calibration
from wim.cli import main

ROOT = Path(__file__).resolve().parents[2]
SITE1 = ROOT / "configs" / "sites" / "calibration-1lane.toml"


def _campaign(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "campaign.toml"
    if "@UNIFORM@" in text:
        text = text.replace("@UNIFORM@", str(_uniform_strips(tmp_path)))
    p.write_text(text.replace("@SITE1@", str(SITE1)))
    return p


def _run(capsys, *argv) -> dict:
    code = main(list(argv))
    out = capsys.readouterr().out
    assert code == 0, out
    return json.loads(out)


def _uniform_strips(tmp_path: Path) -> Path:
    """SITE1 with line sensors of uniform sensitivity along their length: the fit then has
    only the true gains to find (with a real profile, each sensor's mean over the wheel paths
    moves its factor by about its 1.5 % profile, as much as the gains this test tells apart)."""
    # file-valued keys resolve against the extending file: the base's calibration set by path
    cal = (SITE1.parent / "../calibration/cal-1lane.toml").resolve()
    lines = [f'extends = "{SITE1}"', "[station]", f'calibration_file = "{cal}"', "[[lanes]]", "index = 1"]
    for sid in ("C1-A-left", "C1-A-right", "C1-B-left", "C1-B-right"):
        lines += ["[[lanes.sensors]]", f'id = "{sid}"', "[lanes.sensors.sim]",
                  "sensitivity_variation = 0.0", "edge_falloff_m = 0.0"]
    p = tmp_path / "uniform.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_dynamic_campaign_corrects_a_15_percent_mis_set(tmp_path, capsys):
    camp = _campaign(tmp_path, '''
name = "mini-misset"
kind = "dynamic"
site = "@UNIFORM@"
[setup]
calibration = { "*" = 1.15 }
gain_error = { "C1-A-left" = 0.03, "C1-B-right" = -0.02 }
[[test_vehicles]]
id = "TV1"
type = "semi5"
laden = 0.95
[[test_vehicles]]
id = "TV2"
type = "su3"
laden = 0.5
[runs]
per_vehicle = 4
speeds_kmh = [70, 90]
spacing_s = 8
[fit]
speed_edges_kmh = [0, 80, 250]
min_runs_per_bin = 3
[evaluation]
duration_s = 120
[acceptance]
gvw_bias_after_percent = 2.0
''')
    out = tmp_path / "out"
    doc = _run(capsys, "calibrate", "campaign", str(camp), "--out", str(out), "--json")
    assert doc["figures"]["gvw_bias_before_percent"] == pytest.approx(15.0, abs=3.0)
    assert abs(doc["figures"]["gvw_bias_after_percent"]) < 2.0
    assert doc["acceptance"]["gvw_bias_after_percent"]["pass"] is True
    assert doc["test_runs"]["matched"] == 8 and doc["test_runs"]["used"] >= 7
    assert doc["traffic_after"]["n"] >= 15
    for s in doc["sensors"].values():
        assert s["before"] == 1.15 and 0.85 < s["factor"] < 1.1 and s["u"] > 0 and s["n"] >= 7
    # the sensor with +3 % true gain gets a smaller factor than the one with -2 %
    assert doc["sensors"]["C1-A-left"]["factor"] < doc["sensors"]["C1-B-right"]["factor"]
    # the set is written, versioned, and reads back
    cal = load_calibration(doc["calibration_set_file"])
    assert cal.set.version == 2 and cal.set.method == "dynamic" and cal.set.history[0].method == "initial"
    assert cal.set.speed and cal.set.speed[0].edges_kmh == [0, 80, 250]
    # the campaign log holds the calibration events and both phases' records
    msgs, _ = read_json_messages(out / "campaign.mcap", ("/wim/calibration", "/wim/vehicles"))
    kinds = [m["kind"] for t, _, m in msgs if t == "/wim/calibration"]
    assert kinds.count("set") == 2 and kinds.count("calibrate") == 1
    phases = {m.get("phase") for t, _, m in msgs if t == "/wim/vehicles"}
    assert phases == {"test_runs", "traffic_after"}
    # the same fit from the log (records + truth), as a user would run it on a field log
    d2 = _run(capsys, "calibrate", "dynamic", str(out / "campaign.mcap"), "--speed-edges", "",
              "--write-set", str(tmp_path / "from-log.toml"), "--json")
    assert d2["runs_used"] > 8
    for sid, s in d2["sensors"].items():
        # traffic_after was weighed with the new set: the refit from raw loads lands near it
        assert s["factor"] == pytest.approx(doc["sensors"][sid]["factor"], rel=0.03)
    assert load_calibration(tmp_path / "from-log.toml").set.version == 2


def test_drift_campaign_auto_calibration_holds_the_bias(tmp_path, capsys):
    camp = _campaign(tmp_path, '''
name = "mini-drift"
kind = "drift"
site = "@SITE1@"
[setup]
gain_drift_per_day = { "*" = 0.06 }
[period]
days = 2
slices_per_day = 2
slice_s = 200
first_hour = 0
[auto]
learn_vehicles = 40
window = 30
update_every = 5
''')
    out = tmp_path / "out"
    doc = _run(capsys, "calibrate", "campaign", str(camp), "--out", str(out), "--json")
    daily = doc["daily"]
    assert sorted(daily) == ["0", "1"]
    no_auto = [daily[d]["no_auto"]["eps_percent"] for d in sorted(daily)]
    auto = [daily[d]["auto"]["eps_percent"] for d in sorted(daily)]
    # without correction the bias follows the drift (+6 %/day); with it, it stays near day 0's
    assert no_auto[1] - no_auto[0] == pytest.approx(6.0, abs=1.5)
    assert abs(auto[1] - auto[0]) < 2.0
    assert max(map(abs, auto)) < 0.5 * max(map(abs, no_auto))
    assert doc["calibration_changes"] > 0 and doc["references_learned"] == 4
    for f in doc["final_state"]["factors"].values():
        assert f < 0.97          # every drifting sensor has been turned down
    # the state the log ends in becomes the next set version: factors folded, references kept
    _run(capsys, "calibrate", "auto", str(out / "campaign.mcap"), "--write-set", str(tmp_path / "a.toml"), "--json")
    cal = load_calibration(tmp_path / "a.toml").set
    assert cal.method == "auto" and cal.version == 2 and cal.auto.enabled
    for sid, f in doc["final_state"]["factors"].items():
        assert cal.sensors[sid].factor == pytest.approx(f, rel=1e-9)
        assert cal.auto.reference_wheel_kg[sid] == pytest.approx(doc["final_state"]["auto"]["1"][sid]["reference_kg"])


def test_temperature_campaign_fits_the_sensitivity(tmp_path, capsys):
    camp = _campaign(tmp_path, '''
name = "mini-temp"
kind = "temperature"
site = "@SITE1@"
[setup]
gain_per_degc = { "*" = -0.003 }
[[test_vehicles]]
id = "TV1"
type = "semi5"
laden = 0.95
[runs]
per_vehicle = 3
speeds_kmh = [80]
spacing_s = 8
[conditions]
temperatures_c = [0, 40]
[evaluation]
duration_s = 90
''')
    out = tmp_path / "out"
    doc = _run(capsys, "calibrate", "campaign", str(camp), "--out", str(out), "--json")

    def slope(t):
        return (t["sensitivity"][-1] - t["sensitivity"][0]) / (t["nodes_c"][-1] - t["nodes_c"][0])
    assert slope(doc["temperature"]) == pytest.approx(-0.003, rel=0.1)
    assert doc["figures"]["max_abs_gvw_bias_before_percent"] > 4.0
    # the same vehicles through both stations: after = before / s(T), s the true sensitivity
    for T, b in doc["traffic_by_temperature"].items():
        s_true = 1 - 0.003 * (float(T) - 20)
        before, after = b["before"]["eps_percent"], b["after"]["eps_percent"]
        assert after == pytest.approx(100 * ((1 + before / 100) / s_true - 1), abs=0.6), T
    # refitted from the campaign log, from the test runs and from the traffic's class-9 steering
    # axles alike (the log mixes uncompensated and compensated records: the raw loads do not)
    log = str(out / "campaign.mcap")
    for source, tol in (("runs", 0.2), ("traffic", 0.35)):   # all matched vehicles, not only the test runs
        d = _run(capsys, "calibrate", "temperature", log, "--source", source, "--json")
        assert slope(d["temperature"]) == pytest.approx(-0.003, rel=tol), source


def test_static_calibration_recovers_the_true_gains(capsys):
    from campaign.static import static_calibration
    from protocols.site_config import load_site_config
    from sim_hw.campaigns.config import SensorSetup
    from sim_hw.campaigns.setup import apply_setup
    from sim_hw.truth.overlay import EmulatedSite, load_truth
    gains = {"L1-A-left": 0.04, "L1-B-right": -0.03, "L2-A-right": 0.1}
    site = apply_setup(load_site_config(), SensorSetup(gain_error=gains))
    # strips uniform along their length: the rig's load then sees the sensor's mean gain
    truth = load_truth(site)
    for sid, t in truth.sensors.items():
        if hasattr(t, "edge_falloff_m"):
            truth = truth.with_sensor(sid, sensitivity_variation=0.0, edge_falloff_m=0.0)
    site = EmulatedSite(site, truth)
    res = static_calibration(site, [200, 500, 1000, 1500], hold_s=1.0)
    for lane in site.config.lanes:
        for s in lane.sensors:
            if s.role == "weigh":
                f = res["factors"][s.id]
                assert f.factor == pytest.approx(1 / (1 + gains.get(s.id, 0.0)), rel=2e-3)
                assert f.u < 2e-3 and f.n == 4
