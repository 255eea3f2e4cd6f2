"""Random traffic for one lane: arrivals with a minimum headway, types from the mix,
geometry, loads and suspensions drawn from the fleet's ranges (:mod:`.draw`), and how the
drivers move (``[sim.traffic]``, :mod:`.behaviour`).

Deterministic for a seed: each lane draws from its own generator seeded with
``(seed, lane index)``, so adding a lane does not change the traffic of the others.  The
behaviour (wander, lane changes, straddling) draws from a second generator ``(seed, lane, 11)``,
so the vehicles themselves stay those of the constant-speed traffic.
"""
from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from protocols.errors import ConfigError
from protocols.site_config import LaneConfig
from sim_hw.truth.overlay import TrafficSim

from .behaviour import FollowStats, entry_speed, follow
from .draw import draw_vehicle
from .fleet import Fleet
from .motion import ConstantSpeed, LateralPath, LateralShift, PiecewiseMotion, min_jerk_inverse
from .vehicle import SimVehicle

MIN_GAP_M = 6.0          # bumper-to-bumper gap a driver keeps at the very least (constant model)
ZONE_M = 40.0            # the gap must hold over the whole sensor zone
ENTRY_BEFORE_M = 30.0    # IDM vehicles enter this far before the run-in starts
EXIT_AFTER_M = 60.0      # and are followed until this far past the last sensor


class LaneGeometry(Protocol):
    """What the generator needs of the site's lateral frame (sim_hw.traffic.geometry.SiteGeometry)."""

    def centre_m(self, lane_index: int) -> float: ...

    def width_m(self, lane_index: int) -> float: ...

    def neighbours(self, lane_index: int) -> list[int]: ...


@dataclass(frozen=True)
class _OneLane:
    """The lateral frame of a lane on its own (no neighbours): what a generator without a site uses."""

    lane: LaneConfig

    def centre_m(self, lane_index: int) -> float:
        return self.lane.width_m / 2

    def width_m(self, lane_index: int) -> float:
        return self.lane.width_m

    def neighbours(self, lane_index: int) -> list[int]:
        return [lane_index]


class LaneTraffic:
    def __init__(self, lane: LaneConfig, fleet: Fleet, seed: int, *, behaviour: TrafficSim | None = None,
                 geometry: LaneGeometry | None = None, run_in_m: float = 120.0):
        self.lane = lane
        self.cfg = lane.traffic
        unknown = sorted(set(self.cfg.mix) - set(fleet.types))
        if unknown:
            raise ConfigError(f"lanes[{lane.index}].traffic.mix: unknown vehicle type(s) {', '.join(unknown)} "
                              f"(known: {', '.join(sorted(fleet.types))})")
        self.fleet = fleet
        self.rng = np.random.default_rng([seed, lane.index])
        self.brng = np.random.default_rng([seed, lane.index, 11])
        self.behaviour = behaviour if behaviour is not None else TrafficSim()
        self.geometry: LaneGeometry = geometry if geometry is not None else _OneLane(lane)
        names = sorted(n for n, s in self.cfg.mix.items() if s > 0)
        shares = np.array([self.cfg.mix[n] for n in names], dtype=float)
        self._names = names
        self._p = shares / shares.sum()
        self._count = 0
        xs = [s.position_m for s in lane.sensors if s.role == "weigh"] or [s.position_m for s in lane.sensors] or [0.0]
        self.x_array = (min(xs), max(xs))
        self.x_mid = 0.5 * (self.x_array[0] + self.x_array[1])
        self.run_in_m = run_in_m
        self.stats = FollowStats()

    def _speed(self) -> float:
        s = self.cfg.speed
        for _ in range(1000):
            v = self.rng.normal(s.mean_kmh, s.std_kmh)
            if s.min_kmh <= v <= s.max_kmh:
                return v / 3.6
        return float(np.clip(s.mean_kmh, s.min_kmh, s.max_kmh)) / 3.6

    def _draw(self, vt_name: str, t_ref: float, speed: float) -> SimVehicle:
        self._count += 1
        return draw_vehicle(self.rng, self.fleet, vt_name, self.lane.index,
                            f"T{self.lane.index}-{self._count:06d}", t_ref, speed, self.cfg.lateral_wander_m)

    # ------------------------------------------------------------------ lateral behaviour
    def _lateral(self, veh: SimVehicle) -> tuple[float, LateralShift | None]:
        """The vehicle's lane-frame offset (wander or straddle) and its lane change, if any.

        Drawn from the behaviour generator in a fixed order, whatever the shares."""
        b = self.behaviour
        r = self.brng
        u_wander, u_straddle, u_change = float(r.normal()), float(r.uniform()), float(r.uniform())
        u_side, u_dur, u_phase = float(r.uniform()), float(r.uniform()), float(r.uniform(-0.25, 0.25))
        lateral = veh.lateral_offset_m
        if b.wander_std_m is not None:
            lateral = float(np.clip(u_wander * b.wander_std_m, -b.wander_clip_m, b.wander_clip_m)) + veh.riding_line_m
        g = self.geometry
        nbrs = [i for i in g.neighbours(self.lane.index) if i != self.lane.index]
        half = g.width_m(self.lane.index) / 2
        toward = 0.0
        if nbrs:
            other = nbrs[0] if len(nbrs) == 1 or u_side < 0.5 else nbrs[1]
            toward = 1.0 if g.centre_m(other) > g.centre_m(self.lane.index) else -1.0
        if u_straddle < b.straddle_share:
            # centre on the lane line, a little either side of it
            lateral = (toward or 1.0) * half + 0.15 * (2 * u_side - 1)
        shift = None
        if nbrs and u_change < b.lane_change_share:
            lo, hi = b.lane_change_duration_s
            dur = lo + u_dur * (hi - lo)
            shift = LateralShift(0.0, dur, toward * (half + g.width_m(other) / 2))
            shift = LateralShift(u_phase * dur, dur, shift.dy_m)      # t_start relative to mid-array, set later
        return lateral, shift

    def _finish(self, veh: SimVehicle, lateral: float, shift: LateralShift | None, leader: SimVehicle | None,
                motion: PiecewiseMotion | None) -> SimVehicle:
        """Give ``veh`` its lateral offset and, if it moves other than at constant speed, its motion."""
        veh.lateral_offset_m = lateral
        y0 = self.geometry.centre_m(self.lane.index) + lateral
        if motion is None and shift is None:
            veh.set_motion(ConstantSpeed(veh.t_ref_s, veh.speed_mps, lateral))
        else:
            if motion is None:
                motion = PiecewiseMotion(veh.t_ref_s, 0.0, veh.speed_mps, [])
            t_mid = motion.time_at(self.x_mid + veh.wheelbase_m / 2)
            shifts: tuple[LateralShift, ...] = ()
            if shift is not None:
                shifts = (LateralShift(self._manoeuvre_start(veh, motion, t_mid, y0, shift),
                                       shift.duration_s, shift.dy_m),)
            motion.lateral = LateralPath(y0, shifts)
            veh.set_motion(motion)
        veh.gap_ahead_m = self._gap(veh, leader)
        return veh

    def _manoeuvre_start(self, veh: SimVehicle, motion: PiecewiseMotion, t_mid: float, y0: float,
                         shift: LateralShift) -> float:
        """When a lane changer starts its manoeuvre, so that one of its wheels crosses the lane
        line while the vehicle is over the array (one row in each lane, issue 10).

        The wheel on the target side (phase draw >= 0) or the other one (< 0) reaches the line
        when the minimum-jerk blend reaches ``(line - y0 -+ half_track) / dy`` (its offset from
        the centre included, and the vehicle's wander ``y0``); that instant is put at a uniform
        share (the draw's magnitude) of the time the vehicle takes over the array, from its
        front axle at the first row to its last axle at the last, around its mid-array time."""
        phase = shift.t_start_s / shift.duration_s           # the draw, in [-1/4, 1/4]
        toward = 1.0 if shift.dy_m > 0 else -1.0
        g = self.geometry
        line = g.centre_m(self.lane.index) + toward * g.width_m(self.lane.index) / 2
        wheel = toward * veh.track_m / 2 * (1.0 if phase >= 0 else -1.0)
        s_cross = min_jerk_inverse((line - y0 - wheel) / shift.dy_m)
        v = max(float(motion.v(np.array([t_mid]))[0]), 0.5)
        span_s = (self.x_array[1] - self.x_array[0] + veh.wheelbase_m) / v
        t_cross = t_mid + (4 * abs(phase) - 0.5) * span_s
        return t_cross - s_cross * shift.duration_s

    def _gap(self, veh: SimVehicle, leader: SimVehicle | None) -> float | None:
        """Bumper-to-bumper gap to the leader as this vehicle's front axle crosses mid-array."""
        if leader is None:
            return None
        t = veh.path.time_at(self.x_mid)
        if not np.isfinite(t):
            return None
        rear = float(np.asarray(leader.axle_x(len(leader.axles) - 1, np.array([t])))[0]) - leader.rear_overhang_m
        return rear - float(np.asarray(veh.front_x(np.array([t])))[0])

    # ------------------------------------------------------------------ streams
    def vehicles(self) -> Iterator[SimVehicle]:
        """An endless, time-ordered stream of vehicles (``t_ref_s`` from the run start)."""
        if self.behaviour.model == "idm":
            yield from self._idm_vehicles()
            return
        mean_headway = 3600.0 / self.cfg.flow_veh_per_h
        extra = max(mean_headway - self.cfg.min_headway_s, 0.05)
        t = float(self.rng.exponential(mean_headway))
        prev: SimVehicle | None = None
        while True:
            name = self._names[int(self.rng.choice(len(self._names), p=self._p))]
            speed = self._speed()
            if prev is not None:
                # keep MIN_GAP_M behind the leader's rear over the whole zone (speeds differ)
                need = 0.0
                for x in (0.0, ZONE_M):
                    rear_at_x = prev.t_ref_s + (x + prev.wheelbase_m + prev.rear_overhang_m + MIN_GAP_M) / prev.speed_mps
                    need = max(need, rear_at_x - x / speed)
                t = max(t, need + 2.0 / speed)   # + front overhang allowance
            veh = self._draw(name, t, speed)
            lateral, shift = self._lateral(veh)
            yield self._finish(veh, lateral, shift, prev, None)
            prev = veh
            t = t + self.cfg.min_headway_s + float(self.rng.exponential(extra))

    def _desired(self, v0: float):  # noqa: ANN202 - a closure
        zones = sorted((z for z in self.behaviour.speed_zones if not z.lane_indices or self.lane.index in z.lane_indices),
                       key=lambda z: z.x_m)

        def at(x: float) -> float:
            f = 1.0
            for z in zones:
                if x >= z.x_m:
                    f = z.factor
            return v0 * f
        return at

    def _idm_vehicles(self) -> Iterator[SimVehicle]:
        """Vehicles following their leaders with the IDM from an entry upstream of the run-in."""
        b = self.behaviour
        mean_headway = 3600.0 / self.cfg.flow_veh_per_h
        extra = max(mean_headway - self.cfg.min_headway_s, 0.05)
        x_entry = self.x_array[0] - self.run_in_m - ENTRY_BEFORE_M
        x_exit = self.x_array[1] + EXIT_AFTER_M
        t = float(self.rng.exponential(mean_headway))
        prev: SimVehicle | None = None
        while True:
            name = self._names[int(self.rng.choice(len(self._names), p=self._p))]
            v0 = self._speed()
            veh = self._draw(name, 0.0, v0)
            desired = self._desired(v0)
            v_in = entry_speed(t, x_entry, veh.front_overhang_m, desired(x_entry), prev, b.idm)
            while v_in is None:           # the queue reaches the entry: wait
                t += b.idm.step_s
                v_in = entry_speed(t, x_entry, veh.front_overhang_m, desired(x_entry), prev, b.idm)
            motion = follow(t, x_entry, v_in, desired, veh.front_overhang_m, prev, b.idm, b.signal,
                            x_exit + veh.wheelbase_m, self.stats)
            lateral, shift = self._lateral(veh)
            yield self._finish(veh, lateral, shift, prev, motion)
            prev = veh
            t = t + self.cfg.min_headway_s + float(self.rng.exponential(extra))
