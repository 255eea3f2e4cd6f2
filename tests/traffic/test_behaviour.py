"""The own generator's drivers: IDM following keeps gaps >= 1 m and |a| <= 3 m/s^2, never
reverses; lateral behaviour follows its shares; the constant-speed traffic is untouched by
the behaviour generator."""
from __future__ import annotations

import numpy as np

from protocols.site_config import load_site_config
from sim_hw.traffic.behaviour import MIN_GAP_M, FollowStats, follow
from sim_hw.traffic.fleet import load_fleet
from sim_hw.traffic.generator import LaneTraffic
from sim_hw.traffic.geometry import SiteGeometry
from sim_hw.traffic.motion import PiecewiseMotion
from sim_hw.truth.overlay import IdmSim, SignalSim, TrafficSim

SITE = load_site_config()
LANE = SITE.config.lanes[0]
FLEET = load_fleet(SITE.fleet_path(LANE))
GEOM = SiteGeometry.of(SITE.config.lanes)


def _take(gen: LaneTraffic, n: int) -> list:
    it = gen.vehicles()
    return [next(it) for _ in range(n)]


def test_idm_queue_at_a_signal_is_collision_free_and_bounded() -> None:
    beh = TrafficSim(model="idm", idm=IdmSim(time_headway_s=0.3, min_gap_m=1.0, max_accel_mps2=2.5,
                                              comfort_decel_mps2=2.0),
                     signal=SignalSim(x_m=13.0, red_s=20.0, green_s=15.0))
    speed = LANE.traffic.speed.model_copy(update={"mean_kmh": 40.0, "min_kmh": 25.0, "max_kmh": 55.0})
    cfg = LANE.model_copy(update={"traffic": LANE.traffic.model_copy(update={"flow_veh_per_h": 2400,
                                                                             "min_headway_s": 0.5, "speed": speed})})
    gen = LaneTraffic(cfg, FLEET, 3, behaviour=beh, geometry=GEOM, run_in_m=30.0)
    vs = _take(gen, 18)
    assert gen.stats.emergencies == 0 and gen.stats.cut == 0
    t = np.arange(0.0, 150.0, 0.05)
    stopped = 0
    for lead, fol in zip(vs, vs[1:]):
        fm, lm = fol.path, lead.path
        assert isinstance(fm, PiecewiseMotion)
        span = (t >= fm.t_first_s) & (t <= fm.t_last_s)
        x = fm.x(t[span])
        assert np.all(np.diff(x) >= -1e-9)
        assert np.all(np.abs(fm.a(t[span])) <= 3.0 + 1e-9)
        gap = (lm.x(t[span]) - lead.wheelbase_m - lead.rear_overhang_m) - (x + fol.front_overhang_m)
        assert gap.min() >= MIN_GAP_M - 1e-6, (fol.vehicle_id, gap.min())
        v = fm.v(t[span])
        stopped += bool(np.any((v < 0.1) & (x > -20) & (x < 20)))
    assert stopped >= 3      # the queue stands over the sensors


def test_follow_free_road_reaches_desired_speed() -> None:
    st = FollowStats()
    m = follow(0.0, -200.0, 5.0, lambda x: 25.0, 1.0, None, IdmSim(max_accel_mps2=2.0), None, 400.0, st)
    assert m.v(np.array([m.t_last_s]))[0] > 24.0
    assert np.max(m.a(np.linspace(0, m.t_last_s, 1000))) <= 2.0 + 1e-9


def test_behaviour_leaves_constant_traffic_identical() -> None:
    plain = _take(LaneTraffic(LANE, FLEET, 1), 30)
    beh = _take(LaneTraffic(LANE, FLEET, 1, behaviour=TrafficSim(), geometry=GEOM), 30)
    for a, b in zip(plain, beh):
        assert (a.t_ref_s, a.speed_mps, a.lateral_offset_m, a.vehicle_type) == \
               (b.t_ref_s, b.speed_mps, b.lateral_offset_m, b.vehicle_type)


def test_wander_lane_change_and_straddle_shares() -> None:
    beh = TrafficSim(wander_std_m=0.3, lane_change_share=0.1, straddle_share=0.1)
    vs = _take(LaneTraffic(LANE, FLEET, 5, behaviour=beh, geometry=GEOM), 600)
    lat = np.array([v.lateral_offset_m for v in vs])
    straddle = np.abs(np.abs(lat) - 1.75) < 0.2
    assert 0.06 < straddle.mean() < 0.14
    assert 0.25 < np.std(lat[~straddle]) < 0.35
    changers = [v for v in vs if isinstance(v.path, PiecewiseMotion) and v.path.lateral.shifts]
    assert 0.06 < len(changers) / len(vs) < 0.14
    across = 0
    for v in changers:
        sh = v.path.lateral.shifts[0]
        assert 3.0 <= sh.duration_s <= 6.0 and abs(sh.dy_m) == 3.5
        # the manoeuvre is under way while the vehicle is over the array (front axle at x 10
        # to its last axle at x 14)
        t_a, t_b = v.path.time_at(10.0), v.path.time_at(14.0 + v.wheelbase_m)
        assert sh.t_start_s < t_b and sh.t_start_s + sh.duration_s > t_a
        # and a wheel crosses the first row in one lane and the last in the other (issue 10)
        for ax in v.axles:
            ya, yb = v.path.y(np.array([v.path.time_at(10.0 + ax.offset_m), v.path.time_at(14.0 + ax.offset_m)]))
            lanes = [GEOM.lanes_at(np.array([ya + d, yb + d])) for d in (-v.track_m / 2, v.track_m / 2)]
            if any(ln[0] != ln[1] for ln in lanes):
                across += 1
                break
    # a long truck's axle groups leave holes in its time over the rows; wander moves the crossing
    assert across >= 0.7 * len(changers), (across, len(changers))
