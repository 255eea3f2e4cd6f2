"""SUMO traffic through the virtual site: the wheels follow SUMO's kinematics, the truth is
labelled, and the station sees the vehicles (in process; 40-60 s of site time)."""
from __future__ import annotations

import numpy as np
import pytest

from protocols.site_config import load_site_config
from sim_hw.site.site import VirtualSite
from sim_hw.traffic.fleet import load_fleet
from sim_hw.traffic.sumo.demux import LaneDemux
from sim_hw.traffic.sumo.engine import SumoTraffic
from sim_hw.truth.overlay import load_truth
from wim.inprocess import run_inprocess

URBAN = "configs/scenarios/sumo-urban.toml"


def test_wheel_pulses_come_when_sumo_puts_the_axle_over_the_sensor():
    """For every wheel of lane 1 on row A's sensors: SUMO's own position samples say when the
    axle is over the sensor; the board's samples show the wheel's pulse then (within one SUMO
    step), and the truth's crossing speed is SUMO's reported speed."""
    site = load_site_config(URBAN)
    truth = load_truth(site)
    duration = 40.0
    fleets = {ln.index: load_fleet(site.fleet_path(ln)) for ln in site.config.lanes}
    engine = SumoTraffic(site.config, truth.sim.sumo, fleets, truth.sim.road.run_in_m, duration, keep_raw=True)
    demux = LaneDemux(engine.vehicles(), [1, 2])
    vs = VirtualSite(site, duration_s=duration, vehicles={i: demux.stream(i) for i in (1, 2)})
    samples: dict[str, list[np.ndarray]] = {"L1-A-left": [], "L1-A-right": []}
    t0: dict[str, int] = {}
    period: dict[str, int] = {}
    docs = []
    while not vs.done:
        step = vs.step()
        docs += step.truth
        for _, b in step.blocks:
            if b.channel in samples:
                t0.setdefault(b.channel, b.t0_ns)
                period[b.channel] = b.period_ns
                samples[b.channel].append(b.samples.astype(float))
    start_s = site.config.start_ns * 1e-9
    step_s = truth.sim.sumo.step_s
    checked = 0
    for doc in docs:
        raw = engine.raw.get(doc["vehicle_id"])
        if raw is None or doc["lane"] != 1:
            continue
        t_raw, x_bumper, v_raw, fo = raw
        for ch in samples:
            for w in doc["sensor_wheels"].get(ch, []):
                if not w["on_sensor"] or w["axle"] != 0 or w["speed_mps"] < 1.0:
                    continue
                # SUMO's time for the front axle at the sensor: bumper at x_sensor + front overhang
                x_sensor = next(s.position_m for ln in site.config.lanes for s in ln.sensors if s.id == ch)
                t_cross = w["time"] - start_s
                bump_at = float(np.interp(t_cross, t_raw, x_bumper))
                overhang = bump_at - x_sensor
                assert abs(overhang - fo) < 0.02        # SUMO's bumper is one front overhang ahead
                assert abs(float(np.interp(t_cross, t_raw, v_raw)) - w["speed_mps"]) < 0.5
                x = np.concatenate(samples[ch])
                base = float(np.median(x))
                noise = float(np.median(np.abs(x - base))) + 1.0
                k = int(round((t_cross + start_s - t0[ch] * 1e-9) / (period[ch] * 1e-9)))
                half = int(round((step_s + 0.3 / w["speed_mps"]) / (period[ch] * 1e-9)))
                near = np.abs(x[max(k - half, 0):k + half] - base)
                assert near.size and near.max() > 20 * noise, f"no pulse of {doc['vehicle_id']} on {ch} at {t_cross:.2f} s"
                checked += 1
    assert checked >= 5


@pytest.fixture(scope="module")
def urban_run():
    site = load_site_config(URBAN)
    return run_inprocess(site, 60.0)


def test_sumo_vehicles_reach_the_station_with_their_truth(urban_run):
    truth = urban_run.truth
    assert len(truth) >= 10
    assert all(t["vehicle_id"].startswith("S-") for t in truth)
    assert {t["lane"] for t in truth} == {1, 2}
    # every truth vehicle carries its per-sensor truth and labels
    assert all("labels" in t and "sensor_truth_kg" in t for t in truth)
    # most vehicles have a record within 0.5 s in their lane (the firmware's own figures are in wim report)
    matched = sum(any(r["lane"] == t["lane"] and abs(r["time"] - t["time"]) < 0.5 for r in urban_run.records)
                  for t in truth)
    assert matched >= 0.8 * len(truth)
