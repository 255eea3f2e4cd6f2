"""SUMO as the traffic engine: network, determinism, the libsumo singleton, bad input.

Runs are short (60-90 s of site time on the default layout): SUMO itself steps ~10x faster
than that here.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from protocols.errors import ConfigError
from protocols.site_config import load_site_config
from sim_hw.traffic.fleet import load_fleet
from sim_hw.traffic.sumo.engine import SumoTraffic, site_road
from sim_hw.traffic.sumo.network import build_network, edges, zone_edge
from sim_hw.traffic.sumo.session import SumoSession
from sim_hw.truth.sumo import SumoSim


@pytest.fixture(scope="module")
def site():
    return load_site_config("configs/sites/default.toml")


def _fleets(site):
    return {ln.index: load_fleet(site.fleet_path(ln)) for ln in site.config.lanes}


def _run(site, sim: SumoSim, duration: float):
    eng = SumoTraffic(site.config, sim, _fleets(site), 120.0, duration)
    return list(eng.vehicles()), eng.stats


def test_network_has_the_site_lanes_a_lane_drop_and_a_signal(site, tmp_path):
    road, geo = site_road(site.config)
    sim = SumoSim(lane_drop={"distance_m": 300}, signal={"distance_m": 80})
    net = build_network(road, sim, tmp_path).read_text()
    # upstream of the drop one lane more than the site has, then the site's lanes
    layout = edges(road, sim)
    assert [e[3] for e in layout] == [3, 2, 2]
    assert zone_edge(road, sim) == "e_drop"
    assert '<tlLogic id="signal"' in net
    # the zone edge's SUMO lane 0 is the site's rightmost lane, as wide as it is
    widths = {ln.index: ln.width_m for ln in site.config.lanes}
    assert 'id="e_drop_0" index="0" speed' in net
    assert f'width="{widths[geo.indices[-1]]:.2f}"' in net


def test_same_seed_same_vehicles_and_paths(site):
    sim = SumoSim(road_speed_kmh=90)
    a, _ = _run(site, sim, 60.0)
    b, _ = _run(site, sim, 60.0)
    assert len(a) > 10
    assert [(v.vehicle_id, v.vehicle_type, v.lane) for v in a] == [(v.vehicle_id, v.vehicle_type, v.lane) for v in b]
    for va, vb in zip(a, b):
        assert va.t_ref_s == vb.t_ref_s
        assert np.array_equal(va.path.x_m, vb.path.x_m) and np.array_equal(va.path.y_m, vb.path.y_m)
        assert [ax.static_load_kg for ax in va.axles] == [ax.static_load_kg for ax in vb.axles]


def test_vehicles_come_in_run_in_order_with_paths_over_the_zone(site):
    vs, stats = _run(site, SumoSim(road_speed_kmh=90), 60.0)
    x_from = 10.0 - 120.0
    entries = [v.path.time_at(x_from) for v in vs]
    assert entries == sorted(entries)
    # the own generator's rule: vehicles crossing the reference line during the run
    assert all(0 <= v.t_ref_s < 60.0 for v in vs)
    for v in vs:
        m = v.path
        # the path covers the run-in start to the last axle past the last sensor
        assert m.x_m[0] <= x_from and m.x_m[-1] - v.wheelbase_m >= 14.0
        assert np.all(np.diff(m.x_m) >= 0)
        assert v.lane in (1, 2)
    assert stats["handed_out"] == len(vs)


def test_signal_queue_backs_over_the_sensors(site):
    """A red light 80 m downstream: some vehicles stand on or between the sensor rows."""
    sim = SumoSim(road_speed_kmh=50, signal={"distance_m": 80, "cycle_s": 60, "green_s": 20})
    vs, _ = _run(site, sim, 120.0)
    slow = 0
    for v in vs:
        m = v.path
        t = np.linspace(m.time_at(10.0), m.time_at(14.0), 200)
        slow += bool(np.min(m.v(t)) < 0.5)
    assert slow >= 3


def test_one_sumo_per_process(site, tmp_path):
    """libsumo is a process-wide singleton: a second simulation is refused, not corrupted."""
    road, _ = site_road(site.config)
    net = build_network(road, SumoSim(), tmp_path)
    args = ["-n", str(net), "--no-step-log", "true"]
    first = SumoSession(args)
    try:
        with pytest.raises(ConfigError, match="already running"):
            SumoSession(args)
        first.ls.simulationStep()
        assert first.ls.simulation.getTime() > 0
    finally:
        first.close()
    again = SumoSession(args)      # released on close
    again.close()


def test_bad_sumo_parameters_name_the_value(site):
    with pytest.raises(ValueError, match="green_s"):
        SumoSim(signal={"distance_m": 80, "cycle_s": 30, "green_s": 28})
    with pytest.raises(ConfigError, match="upstream_m"):
        SumoTraffic(site.config, SumoSim(upstream_m=150), _fleets(site), 120.0, 60.0)
    with pytest.raises(ConfigError, match="duration"):
        SumoTraffic(site.config, SumoSim(), _fleets(site), 120.0, math.inf)


def test_exit_network_and_routes(site, tmp_path):
    """An off-ramp 150 m after the sensors: the rightmost lane leads on and off, the others only
    on; a share of every flow is routed off (so it must reach the rightmost lane first)."""
    from sim_hw.traffic.fleet import Fleet
    from sim_hw.traffic.sumo.network import EXIT_EDGE, exit_route
    from sim_hw.traffic.sumo.routes import LaneFlow, routes_xml

    road, _ = site_road(site.config)
    sim = SumoSim(lane_drop={"distance_m": 300}, exit={"distance_m": 150, "share": 0.2})
    net = build_network(road, sim, tmp_path).read_text()
    layout = edges(road, sim)
    assert [e[3] for e in layout] == [3, 2, 2]
    assert zone_edge(road, sim) == "e_drop"
    assert f'<edge id="{EXIT_EDGE}"' in net
    assert f'<connection from="e_drop" to="{EXIT_EDGE}" fromLane="0" toLane="0"' in net
    assert f'<connection from="e_drop" to="{EXIT_EDGE}" fromLane="1"' not in net
    route = exit_route(road, sim)
    assert route == [e[0] for e in layout[:2]] + [EXIT_EDGE]
    fleet = Fleet(types={k: v for ln in site.config.lanes for k, v in load_fleet(site.fleet_path(ln)).types.items()})
    xml = routes_xml(fleet, [LaneFlow(1, 3600.0, {"car": 1.0}, "L1")], [e[0] for e in layout], sim, 60.0, route)
    assert 'id="L1_car" type="car" route="main"' in xml and 'probability="0.800000"' in xml
    assert 'id="L1_car_x" type="car" route="off"' in xml and 'probability="0.200000"' in xml
    with pytest.raises(ConfigError, match="exit.distance_m"):
        build_network(road, SumoSim(exit={"distance_m": 290}), tmp_path)
