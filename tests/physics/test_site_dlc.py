"""Issue 3: a virtual site uses the same models as the studies.  The DLC of the true wheel
forces at the sensors of site runs (from the emulator's truth, not from the station) matches the
frequency-domain prediction for the configured road within 10 %.

One site run has one road, and every vehicle drives that same realisation: the ensemble over
roads is taken over seeds (each seed is a new road and new traffic).  Sensor unflushness is set
to zero, since the prediction is for the random profile alone."""
from __future__ import annotations

import tomllib
from dataclasses import replace

import numpy as np

from protocols.site_config import DEFAULT_SITE, LoadedSite, load_site_config
from sim_hw.physics.road import RoadProfile
from sim_hw.physics.spectral import dlc_frequency_domain
from sim_hw.physics.surface import TwoTrackSurface
from sim_hw.site.site import VirtualSite
from sim_hw.truth import emulated_from_data

C, K = 1e-7, 2.5


def site_with_road(seed: int) -> LoadedSite:
    cfg = tomllib.loads(DEFAULT_SITE.read_text())       # the site file, sim tables and all
    cfg["seed"] = seed
    cfg.setdefault("sim", {}).setdefault("road", {}).update(roughness_c=C, waviness_k=K)
    for lane in cfg["lanes"]:
        for s in lane["sensors"]:
            if s["type"] == "line":
                s.setdefault("sim", {})["unflushness_m"] = 0.0
    return emulated_from_data(cfg, "default site, rough road")


def _tracks(site, lane, truth, x_from_m, x_to_m) -> TwoTrackSurface:
    """The 1-D wheel tracks the frequency-domain prediction assumes, in place of the lane's
    2-D surface (same signature as sim_hw.site.road_surface.make_lane_surface)."""
    rng = np.random.default_rng([site.seed, lane.index, 7])
    left, right = (RoadProfile.generate(x_from_m - 5, x_to_m + 5, 0.02, C, K, rng) for _ in range(2))
    return TwoTrackSurface(left, right)


def test_site_wheel_force_dlc_matches_the_frequency_domain(monkeypatch):
    """On 1-D wheel tracks (the lanes' 2-D surface swapped out: a wide tyre's lateral
    enveloping and the interpolation between its lines are not in the 1-D prediction), the
    wheels' DLC agrees with the frequency-domain DLC of the same quarter-vehicles.  The lanes
    are built with the tracks (the 2-D surfaces they would otherwise generate and the test
    discard took most of its time); nothing has met the road before a lane is built."""
    import sim_hw.site.lane
    monkeypatch.setattr(sim_hw.site.lane, "make_lane_surface", _tracks)
    observed, predicted = [], []
    for seed in range(1, 21):
        vs = VirtualSite(site_with_road(seed), duration_s=15.0)
        assert all(isinstance(lane.surface, TwoTrackSurface) for lane in vs.lanes)
        seen: set[str] = set()
        while not vs.done:
            step = vs.step(render=False)    # the wheels' forces are simulated on admission; no samples needed
            for lane in vs.lanes:
                for av in lane.active:
                    v = av.vehicle
                    if v.vehicle_id in seen:
                        continue
                    seen.add(v.vehicle_id)
                    truth = v.truth(0.0)["dynamic_wheel_loads_kg"]["A"]
                    for w in av.wheels:
                        a = v.axles[w.axle]
                        share = a.left_fraction if w.side == "left" else 1 - a.left_fraction
                        params = replace(a.wheel, m2=a.static_load_kg * share - a.wheel.m1)
                        force = truth[w.axle][0 if w.side == "left" else 1] * 9.81
                        observed.append(force / params.static_force_n - 1.0)
                        u = v.speed_mps
                        predicted.append(dlc_frequency_domain(params, u, C, K, f_min_hz=0.01 * u, f_max_hz=25 * u,
                                                              print_length_m=a.print_length_m))
            del step
    obs = float(np.sqrt(np.mean(np.square(observed))))
    pred = float(np.sqrt(np.mean(np.square(predicted))))
    print(f"\n{len(observed)} wheels: DLC observed {obs:.5f}, predicted {pred:.5f} ({obs / pred - 1:+.2%})")
    assert len(observed) > 500
    assert abs(obs / pred - 1) < 0.10, (obs, pred)


def test_truth_carries_the_dynamic_wheel_loads_per_row():
    vs = VirtualSite(load_site_config(), duration_s=20.0)
    docs = []
    while not vs.done:
        docs += vs.step(render=False).truth      # truth only: the same vehicles, no samples
    for d in docs:
        dyn = d["dynamic_wheel_loads_kg"]
        assert set(dyn) == {"A", "B"}
        for row in dyn.values():
            assert len(row) == len(d["static_axle_loads_kg"])
            for (left, right), (sl, sr) in zip(row, d["static_wheel_loads_kg"]):
                assert 0.5 < left / sl < 1.5 and 0.5 < right / sr < 1.5
