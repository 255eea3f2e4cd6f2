"""The calibration set in the station: the site points to it, the records use it, the log
keeps it, a replay re-applies the logged one, and bad sets stop the station with exit 2."""
from __future__ import annotations

import json

import pytest

from protocols.errors import ConfigError
from protocols.mcaplog.reader import read_json_messages, read_metadata
from protocols.payloads.events import BlockEvent, ControlEvent
from protocols.site_config import load_site_config
from sim_hw.site.site import VirtualSite
from station.calibration.model import CalibrationSet, SensorFactor, SpeedCorrection, write_calibration
from station.pipeline import Station
from station.recorder import Recorder
from station.replay import replay
from wim.cli import main

DURATION = 18.0          # 9 records of the default site (seed 1), both lanes


def _site_with(tmp_path, calset: CalibrationSet):
    path = tmp_path / "cal.toml"
    write_calibration(calset, path)
    return load_site_config().with_overrides(**{"station.calibration_file": str(path)}), path


def _run(site, log_path=None):
    vs = VirtualSite(site, duration_s=DURATION)
    st = Station(site)
    rec = Recorder(log_path, site) if log_path else None
    records, events = [], []
    def take(out):
        records.extend(out.records)
        events.extend(out.calibration)
        if rec:
            for r in out.records:
                rec.record(r)
            for c in out.calibration:
                rec.calibration(c)
    while not vs.done:
        step = vs.step()
        for lane, b in step.blocks:
            if rec:
                rec.block(lane, b)
            take(st.handle(BlockEvent(lane, b)))
    eos = {"last_seq": vs.last_seqs()}
    if rec:
        rec.control("eos", eos, 0)
    take(st.handle(ControlEvent("eos", eos)))
    if rec:
        rec.close()
    return records, events


@pytest.fixture(scope="module")
def plain_records():
    return _run(load_site_config())[0]


def test_records_use_the_set_the_site_points_to(tmp_path, plain_records):
    cs = CalibrationSet(site_id="demo-a1", version=5, method="dynamic",
                        sensors={"L1-A-left": SensorFactor(factor=0.8), "L2-B-right": SensorFactor(factor=1.1)},
                        speed=[SpeedCorrection(lanes=[2], edges_kmh=[0, 250], factors=[0.9])])
    site, _ = _site_with(tmp_path, cs)
    records, events = _run(site)
    assert len(records) == len(plain_records) > 5
    for a, b in zip(records, plain_records):
        assert a["sensor_raw_kg"] == b["sensor_raw_kg"]          # raw loads do not depend on the set
        assert a["calibration_version"] == 5 and "calibration_version" not in b
        f = {"L1-A-left": 0.8, "L2-B-right": 1.1 * 0.9}
        for sid, raw in a["sensor_raw_kg"].items():
            k = f.get(sid, 0.9 if sid.startswith("L2") else 1.0)
            for i, r in enumerate(raw):
                if r is None:
                    continue
                # the wheel load is the mean over rows of factor x raw
                side = 0 if sid.endswith("left") else 1
                others = [s for s in a["sensor_raw_kg"] if s.endswith(sid.split("-")[-1]) and s != sid]
                vals = [k * r] + [f.get(o, 0.9 if o.startswith("L2") else 1.0) * a["sensor_raw_kg"][o][i]
                                  for o in others if a["sensor_raw_kg"][o][i] is not None]
                assert a["wheel_loads_kg"][i][side] == pytest.approx(sum(vals) / len(vals), rel=1e-9)
    assert [e["kind"] for e in events] == ["set"]
    assert events[0]["version"] == 5 and events[0]["factors"]["L1-A-left"] == 0.8
    assert events[0]["factors"]["L1-A-right"] == 1.0    # not in the set: the site's factor


def test_log_embeds_the_set_and_replay_uses_that_copy(tmp_path):
    cs = CalibrationSet(site_id="demo-a1", version=2, method="static",
                        sensors={"L1-B-left": SensorFactor(factor=0.93)})
    site, path = _site_with(tmp_path, cs)
    log = tmp_path / "run.mcap"
    records, _ = _run(site, log)
    md = read_metadata(log)
    assert "factor = 0.93" in md["calibration_set"]["toml"]
    msgs, _ = read_json_messages(log, ("/wim/calibration",))
    assert [m["kind"] for _, _, m in msgs] == ["set"]
    # the file changes afterwards; the replay still reproduces the recorded records
    write_calibration(cs.model_copy(update={"sensors": {"L1-B-left": SensorFactor(factor=1.5)}}), path)
    res = replay(log)
    assert res.differences() == []
    assert len(res.records) == len(records)


def test_bad_calibration_file_is_a_one_line_config_error(tmp_path):
    cs = CalibrationSet(site_id="demo-a1", sensors={"L7-nowhere": SensorFactor(factor=1.0)})
    site, path = _site_with(tmp_path, cs)
    with pytest.raises(ConfigError, match=r"sensors\.L7-nowhere: not a weighing sensor"):
        Station(site)
    missing = load_site_config().with_overrides(**{"station.calibration_file": str(tmp_path / "nope.toml")})
    with pytest.raises(ConfigError, match="cannot read calibration set"):
        Station(missing)


@pytest.mark.parametrize("argv, needle", [
    (["calibrate", "show", "@BAD@"], "version: must be >= 1"),
    (["calibrate", "static", "--loads-kg", "500"], "needs at least two loads"),
    (["calibrate", "static", "--loads-kg", "5,x"], "not a comma-separated list"),
    (["calibrate", "static", "--loads-kg", "500,5000"], "exceeds the range of sensor"),
    (["calibrate", "dynamic", "@NOFILE@"], "no such file"),
    (["calibrate", "campaign", "@BADCAMP@"], "bogus: unknown key"),
    (["calibrate", "campaign", "@NOVEH@"], "needs [[test_vehicles]]"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, needle):
    bad = tmp_path / "bad.toml"
    bad.write_text('site_id = "demo-a1"\nversion = 0\n')
    camp = tmp_path / "camp.toml"
    camp.write_text('name = "x"\nkind = "drift"\nbogus = 1\n')
    noveh = tmp_path / "noveh.toml"
    noveh.write_text('name = "x"\nkind = "dynamic"\n')
    subst = {"@BAD@": str(bad), "@NOFILE@": str(tmp_path / "none.mcap"), "@BADCAMP@": str(camp),
             "@NOVEH@": str(noveh)}
    code = main([subst.get(a, a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert code == 2 and needle in err and len(err.splitlines()) == 1, err


def test_show_prints_a_set(tmp_path, capsys):
    path = tmp_path / "c.toml"
    write_calibration(CalibrationSet(site_id="demo-a1", version=4, sensors={"L1-A-left": SensorFactor(factor=0.9)}), path)
    assert main(["calibrate", "show", str(path), "--json", "--config", "configs/sites/default.toml"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["version"] == 4 and doc["sensors"]["L1-A-left"]["factor"] == 0.9 and len(doc["sha256"]) == 64


def test_station_takes_one_kind_of_calibration():
    """A Station applies a StationCalibration (a set bound to its site) or, by default, the
    site's calibration file; a set, its text, a loaded set or a dict of factors are refused."""
    from station.calibration.model import LoadedCalibration, to_toml
    from station.calibration.runtime import StationCalibration
    site = load_site_config()
    cs = CalibrationSet(site_id="demo-a1", version=3, sensors={"L1-A-left": SensorFactor(factor=0.9)})
    st = Station(site, calibration=StationCalibration.from_set(cs, site.config))
    assert st.calibration is not None and st.calibration.version == 3
    assert st.calibration.factor("L1-A-left") == 0.9
    assert Station(site).calibration is None          # default site: no calibration file
    for bad in ({}, {"L1-A-left": 0.9}, cs, to_toml(cs), LoadedCalibration(cs, to_toml(cs))):
        with pytest.raises(TypeError, match="StationCalibration or None"):
            Station(site, calibration=bad)
