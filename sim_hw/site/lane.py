"""One lane of the virtual site: its traffic, wheel tracks, wheel forces and boards.

Each call of :meth:`LaneSim.render_block` advances the lane by one block: vehicles that will
reach the sensors soon are drawn and their wheel forces simulated; every board receives the
wheels and bodies that are over its sensor during the block and returns its samples.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from protocols.site_config import LaneConfig, SiteConfig
from sim_hw.boards.base import BlockGrid, BodyContact, ChannelOutput, Environment, WheelContact
from sim_hw.physics.surface import RoadSurface
from sim_hw.traffic.fleet import Fleet
from sim_hw.traffic.generator import LaneTraffic
from sim_hw.traffic.geometry import SiteGeometry
from sim_hw.traffic.motion import ConstantSpeed
from sim_hw.traffic.vehicle import SimVehicle
from sim_hw.truth.overlay import SiteTruth

from .board_factory import make_board
from .road_surface import make_lane_surface
from .wheel_forces import WheelHistory, simulate_wheels

MARGIN_M = 0.02
#: the gap between the two tyres of a dual set: ETRTO's minimum dual spacing for 22.5" truck
#: tyres leaves about 5 cm between the sidewalls (ETRTO Standards Manual, dual fitment)
DUAL_GAP_M = 0.05
#: widest body on the road (EU Directive 96/53/EC: 2.55 m)
MAX_BODY_WIDTH_M = 2.55
#: how far beyond a loop's wires a body is handed to it (several fringe lengths, boards.loop)
SPLASH_M = 1.5        # contact window beyond the geometric overlap
LATERAL_REACH_M = 1.5  # wheels this far beyond a lane's edges still reach its sensors (crosstalk)
LOOKAHEAD_S = 0.5      # draw vehicles this long before they reach the run-in


def _extent(sensor) -> float:
    """Half length along travel of a sensor's sensitive area."""
    return getattr(sensor, "length_m", getattr(sensor, "width_m", 0.05)) / 2


@dataclass
class ActiveVehicle:
    vehicle: SimVehicle
    wheels: list[WheelHistory]
    leaves_s: float
    centre_m: float = 0.0          # site-frame y of the centre of the vehicle's own lane
    #: (sensor id, wheel index or -1 for the body) -> site-time span within reach of that sensor
    spans: dict[tuple[str, int], tuple[float, float]] = field(default_factory=dict)
    #: whether the vehicle moves at constant speed (fixed for its life: looked up once)
    constant: bool = field(init=False)
    #: half the longest tyre print of its axles (the widest reach of any of its wheels)
    half_print_max_m: float = field(init=False)
    #: the smallest and largest axle offset behind the front axle (m)
    offsets_m: tuple[float, float] = field(init=False)

    def __post_init__(self) -> None:
        self.constant = isinstance(self.vehicle.motion, ConstantSpeed)
        axles = self.vehicle.axles
        self.half_print_max_m = max((a.print_length_m for a in axles), default=0.0) / 2
        offs = [a.offset_m for a in axles] or [0.0]
        self.offsets_m = (min(offs), max(offs))

    def span(self, sensor_id: str, k: int, x_lo: float, x_hi: float) -> tuple[float, float]:
        """When the reference point (front axle) is within ``[x_lo, x_hi]`` (cached per sensor and wheel)."""
        key = (sensor_id, k)
        got = self.spans.get(key)
        if got is None:
            m = self.vehicle.path
            got = self.spans[key] = (m.time_at(x_lo), m.time_at(x_hi))
        return got


class LaneSim:
    #: skip, vehicle by vehicle, constant-speed vehicles none of whose axles can reach a sensor
    #: during a block (False: the reference, every wheel's window computed; same contacts)
    fast: bool = True

    def __init__(self, site: SiteConfig, lane: LaneConfig, fleet: Fleet, start_ns: int,
                 admit_until_s: float = float("inf"), vehicles: Iterator[SimVehicle] | None = None, *,
                 truth: SiteTruth):
        """``vehicles``: an endless, time-ordered vehicle stream replacing the lane's random
        traffic (scripted test vehicles of a calibration campaign, sim_hw.campaigns).
        ``truth``: the emulated truth of the site (sim_hw.truth)."""
        self.site = site
        self.truth = truth
        self.admit_until_s = admit_until_s
        self.lane = lane
        self.start_ns = start_ns
        self.geometry = SiteGeometry.of(site.lanes)
        self.centre_m = self.geometry.centre_m(lane.index)
        self.traffic = LaneTraffic(lane, fleet, site.seed, behaviour=truth.sim.traffic, geometry=self.geometry,
                                   run_in_m=truth.sim.road.run_in_m)
        self._stream = vehicles if vehicles is not None else self.traffic.vehicles()
        self._next: SimVehicle = next(self._stream)
        road = truth.sim.road
        xs = [s.position_m for s in lane.sensors]
        self.x_from = min(xs) - road.run_in_m
        self.x_to = max(s.position_m + _extent(s) for s in lane.sensors) + 2.0
        #: the road the wheels meet: a laterally coherent 2-D surface over the lane and half of
        #: each neighbour, with the unflush sensors on it (sim_hw.site.road_surface)
        self.surface: RoadSurface = make_lane_surface(site, lane, truth, self.x_from, self.x_to)
        self.x_first = min(xs)
        self.x_last = max(xs)
        rows = [m[0].position_m for m in lane.rows().values()]
        #: first and last weighing row (the truth speed of a variable-speed vehicle is measured between them)
        self.x_rows = (min(rows), max(rows)) if rows else (self.x_first, self.x_last)
        self.boards = []
        for k, s in enumerate(lane.sensors):
            brng = np.random.default_rng([site.seed, lane.index, 100 + k])
            self.boards.append((s, make_board(s, brng, start_ns, truth.sensor(s.id))))
        #: per board: samples per block and their times from the block start (s), fixed for the run
        self._grids: list[tuple[int, np.ndarray]] = []
        for s, b in self.boards:
            n = int(round(site.block_s * s.sample_rate_hz))
            self._grids.append((n, np.arange(n) * b.period_ns * 1e-9))
        #: half length along travel of each sensor (looked up once: pydantic attribute misses are slow)
        self._half = {s.id: _extent(s) for s in lane.sensors}
        self.active: deque[ActiveVehicle] = deque()
        self._admitted_k = -1
        self.max_active = 0

    def _dynamic_truth(self, v: SimVehicle, wheels: list[WheelHistory]) -> dict[str, list[list[float]]]:
        """The true (dynamic) wheel force of every axle as it crosses each row's centre line, kg:
        what an ideal sensor in that row would weigh — the truth for dynamic-load studies."""
        out: dict[str, list[list[float]]] = {}
        for row, members in self.lane.rows().items():
            x = members[0].position_m
            axles = [[0.0, 0.0] for _ in v.axles]
            for w in wheels:
                t = _time_at(v, x + v.axles[w.axle].offset_m)
                k = v.axles[w.axle].sides.index(w.side)
                if len(axles[w.axle]) != len(v.axles[w.axle].sides):
                    axles[w.axle] = [0.0] * len(v.axles[w.axle].sides)
                axles[w.axle][k] = float(w.force_at(np.array([t]))[0]) / 9.81
            out[row] = axles
        return out

    def _admit(self, until_s: float) -> list[SimVehicle]:
        """Draw and simulate vehicles whose first axle reaches the run-in before ``until_s``."""
        admitted = []
        while (self._next.t_ref_s < self.admit_until_s
               and _time_at(self._next, self.x_from) < until_s):
            v = self._next
            v.place(self.centre_m)
            wheels = simulate_wheels(v, self.surface, self.x_from, self.x_to, self.truth.sim.dynamics_rate_hz,
                                     self.centre_m, x_first_m=self.x_first)
            v.dynamic_loads_kg = self._dynamic_truth(v, wheels)
            leaves = _time_at(v, self.x_to + v.wheelbase_m + v.rear_overhang_m + 1.0)
            self.active.append(ActiveVehicle(v, wheels, leaves, self.centre_m))
            admitted.append(v)
            self._next = next(self._stream)
        self.max_active = max(self.max_active, len(self.active))
        return admitted

    @property
    def drained(self) -> bool:
        """No vehicle on the site and no more to come."""
        return not self.active and self._next.t_ref_s >= self.admit_until_s

    def admit_block(self, k: int) -> list[SimVehicle]:
        """Admit the vehicles that reach the run-in by the end of block ``k`` (plus the lookahead)."""
        block_s = self.site.block_s
        t_lo = k * block_s
        admitted = self._admit(t_lo + block_s + LOOKAHEAD_S)
        while self.active and self.active[0].leaves_s < t_lo:
            self.active.popleft()
        self._admitted_k = k
        return admitted

    def render_block(self, k: int, env: Environment, neighbours: Sequence[LaneSim] = ()
                     ) -> tuple[list[SimVehicle], list[ChannelOutput]]:
        """Samples of every board for block ``k``; also the vehicles that entered the site.

        ``neighbours``: the lanes beside this one, whose vehicles' wheels and bodies also reach
        this lane's sensors (admitted already by :meth:`admit_block`; this lane is admitted
        here unless it was)."""
        block_s = self.site.block_s
        t_lo = k * block_s
        admitted = self.admit_block(k) if self._admitted_k != k else []
        self._admitted_k = -1
        pool: list[ActiveVehicle] = list(self.active)
        for other in neighbours:
            pool.extend(av for av in other.active if not av.vehicle.lane == self.lane.index)
        outputs: list[ChannelOutput] = []
        t0_ns = self.start_ns + int(round(t_lo * 1e9))
        for (sensor, board), (n, offsets) in zip(self.boards, self._grids):
            grid = BlockGrid(t0_ns, n, board.period_ns)
            t = t_lo + offsets
            wheels, bodies = self._contacts(sensor, t, pool)
            outputs.extend(board.render(grid, wheels, bodies, env))
        return admitted, outputs

    def _contacts(self, sensor, t: np.ndarray, pool: Sequence[ActiveVehicle]
                  ) -> tuple[list[WheelContact], list[BodyContact]]:
        wheels: list[WheelContact] = []
        bodies: list[BodyContact] = []
        if sensor.role == "environment":      # temperature boards: no traffic contact
            return wheels, bodies
        half = self._half[sensor.id]
        xc = sensor.position_m
        dt = t[1] - t[0] if t.size > 1 else 1.0
        reach_y = self.geometry.width_m(self.lane.index) / 2 + LATERAL_REACH_M
        for av in pool:
            v = av.vehicle
            constant = av.constant
            own = av.centre_m == self.centre_m
            if sensor.role == "presence":
                lo = -half - 1.0
                hi = half + v.length_m + 1.0
                # front_x - xc in [lo, hi]
                if constant:
                    rel0 = v.front_x(t[0]) - xc
                    i0, i1 = _index_window(rel0, v.speed_mps * dt, lo, hi, t.size)
                    y_body = v.lateral_offset_m + av.centre_m - self.centre_m if not own else v.lateral_offset_m
                else:
                    t_in, t_out = av.span(sensor.id, -1, xc + lo - v.front_overhang_m, xc + hi - v.front_overhang_m)
                    if t_out < t[0] or t_in > t[-1]:
                        continue
                    j0, j1 = _sub(t, t_in, t_out)
                    i0, i1 = _mask_window(np.asarray(v.front_x(t[j0:j1])) - xc, lo, hi)
                    i0, i1 = i0 + j0, i1 + j0
                    y_body = float(v.path.y(np.array([t[(i0 + i1) // 2] if i1 > i0 else t[0]]))[0]) - self.centre_m
                body_w = min(v.track_m + 0.4, MAX_BODY_WIDTH_M)
                if not own and not _body_near(y_body, body_w, sensor.lateral_m):
                    continue      # a vehicle of the next lane too far to splash over this loop
                if i1 > i0:
                    front = v.front_x(t[i0:i1]) - xc
                    bodies.append(BodyContact(i0, front, v.length_m, y_body, v.metal_factor, v.vehicle_id,
                                              width_m=body_w))
                continue
            if constant and self.fast and _axles_out_of_reach(av, t, xc, half + av.half_print_max_m + MARGIN_M):
                continue
            for kw, w in enumerate(av.wheels):
                axle = v.axles[w.axle]
                reach = half + axle.print_length_m / 2 + MARGIN_M
                if constant:
                    rel0 = v.axle_x(w.axle, t[0]) - xc
                    i0, i1 = _index_window(rel0, v.speed_mps * dt, -reach, reach, t.size)
                else:
                    t_in, t_out = av.span(sensor.id, kw, xc - reach + axle.offset_m, xc + reach + axle.offset_m)
                    if t_out < t[0] or t_in > t[-1]:
                        continue
                    j0, j1 = _sub(t, t_in, t_out)
                    i0, i1 = _mask_window(np.asarray(v.axle_x(w.axle, t[j0:j1])) - xc, -reach, reach)
                    i0, i1 = i0 + j0, i1 + j0
                if i1 <= i0:
                    continue
                ts = t[i0:i1]
                if w.y_site_m is None:
                    y = w.y_m if own else w.y_m + av.centre_m - self.centre_m
                else:
                    y = float(w.y_site_at(ts[(ts.size - 1) // 2], av.centre_m)) - self.centre_m
                if abs(y) > reach_y:
                    continue
                wheels.append(WheelContact(i0, np.asarray(v.axle_x(w.axle, ts)) - xc, w.force_at(ts), y,
                                           axle.print_length_m, axle.tyre_width_m, v.vehicle_id, w.axle, w.side,
                                           tyres=axle.tyres, tyre_gap_m=DUAL_GAP_M if axle.tyres == 2 else 0.0))
        return wheels, bodies


#: slack of the vehicle-level reach test (m): far more than the rounding of the per-wheel
#: windows, so a vehicle it skips has no wheel whose window is non-empty
_REACH_SLACK_M = 0.05


def _axles_out_of_reach(av: ActiveVehicle, t: np.ndarray, xc: float, reach: float) -> bool:
    """Whether no axle of constant-speed ``av`` comes within ``reach`` of ``xc`` during the
    samples ``t``: its front axle is still short of it at the block's end, or its last axle is
    already past it at the block's start (the per-wheel windows would all be empty)."""
    m = av.vehicle.path
    assert isinstance(m, ConstantSpeed)
    speed = m.speed_mps
    if not speed > 0:
        return False
    lim = reach + _REACH_SLACK_M
    front_end = speed * (float(t[-1]) - m.t_ref_s) - av.offsets_m[0] - xc
    if front_end < -lim:
        return True
    rear_start = speed * (float(t[0]) - m.t_ref_s) - av.offsets_m[1] - xc
    return rear_start > lim


def _body_near(y_m: float, width_m: float, lateral: tuple[float, float]) -> bool:
    """Whether a body ``width_m`` wide centred at ``y_m`` comes within :data:`SPLASH_M` of a
    loop's lateral extent (farther, its field is nil: sim_hw.boards.loop)."""
    half = width_m / 2 + SPLASH_M
    return y_m + half > lateral[0] and y_m - half < lateral[1]


def _time_at(v: SimVehicle, x: float) -> float:
    """When ``v``'s front axle reaches ``x`` (the exact old arithmetic at constant speed)."""
    m = v.path
    if isinstance(m, ConstantSpeed):
        return v.t_ref_s + x / v.speed_mps
    return m.time_at(x)


def _sub(t: np.ndarray, t_in: float, t_out: float) -> tuple[int, int]:
    """Samples of ``t`` within ``[t_in, t_out]``, one more each side."""
    j0 = max(int(np.searchsorted(t, t_in, side="left")) - 1, 0)
    j1 = min(int(np.searchsorted(t, t_out, side="right")) + 1, t.size)
    return j0, j1


def _mask_window(rel: np.ndarray, lo: float, hi: float) -> tuple[int, int]:
    """First and one-past-last sample with lo <= rel <= hi (rel non-decreasing)."""
    i0 = int(np.searchsorted(rel, lo, side="left"))
    i1 = int(np.searchsorted(rel, hi, side="right"))
    return i0, max(i1, i0)


def _index_window(rel0: float, step: float, lo: float, hi: float, n: int) -> tuple[int, int]:
    """Sample indices i with lo <= rel0 + i*step <= hi, clipped to [0, n)."""
    i0 = int(np.ceil((lo - rel0) / step))
    i1 = int(np.floor((hi - rel0) / step)) + 1
    return max(i0, 0), min(i1, n)
