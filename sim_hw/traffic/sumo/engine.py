"""SUMO as the site's traffic engine: libsumo stepped in process, vehicles out with their paths.

Each vehicle SUMO inserts is drawn from the fleet at once (geometry, loads, suspension:
:func:`sim_hw.traffic.draw.draw_vehicle`) and its SUMO length set to the drawn one, so the gaps
SUMO keeps are the real bumper-to-bumper gaps.  Its front-bumper position is recorded every
SUMO step while it is near the sensor zone; once its rear has left the zone (or it has left the
network) its path is complete and it becomes a :class:`~sim_hw.traffic.vehicle.SimVehicle`
with a :class:`~sim_hw.traffic.motion.SampledMotion` of its FRONT AXLE (bumper minus front
overhang) in the site frame, plus a constant per-vehicle wheel-path offset (SUMO keeps a
vehicle on its lane's centre line; real wheel paths wander, docs/sumo.md).

Vehicles leave :meth:`SumoTraffic.vehicles` in the order their front axle reaches the start of
the run-in (``x_from_m``), which is the order the site admits them in.  A vehicle can be held
in a queue over the sensors for minutes, so SUMO runs ahead of the site until every vehicle
that entered the run-in before the one to hand out is complete; the buffer is bounded by what
the network holds.

The SUMO clock starts ``warmup_s`` before the site's: vehicles depart at the upstream end
during the warm-up so the road is in its steady state when the site starts; vehicles that
crossed the reference line (x = 0) before site time 0 are dropped, and so are those crossing
it after the run's duration (the own generator's rule).
"""
from __future__ import annotations

import heapq
import math
import re
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from protocols.errors import ConfigError
from protocols.site_config import SiteConfig
from sim_hw.traffic.draw import draw_vehicle
from sim_hw.traffic.fleet import Fleet
from sim_hw.traffic.geometry import SiteGeometry
from sim_hw.traffic.motion import SampledMotion
from sim_hw.traffic.vehicle import SimVehicle
from sim_hw.truth.sumo import SumoSim

from .network import SiteRoad, build_network, edges, exit_route, signal_program
from .routes import LaneFlow, routes_xml
from .session import SumoSession

#: margins of the recording window around the run-in and the last sensor, m
WINDOW_MARGIN_M = 10.0
#: seed salt of the per-vehicle draws (apart from the own generator's streams)
DRAW_SALT = 0x53554D4F


@dataclass
class _Track:
    vehicle: SimVehicle
    order: int
    t: list[float] = field(default_factory=list)
    x: list[float] = field(default_factory=list)      # front bumper, site x
    v: list[float] = field(default_factory=list)      # SUMO's speed (only with keep_raw)
    y: list[float] = field(default_factory=list)      # vehicle centre, site y
    t_entry: float = math.inf                         # front axle at x_from_m (site time)


def site_road(site: SiteConfig) -> tuple[SiteRoad, SiteGeometry]:
    geo = SiteGeometry.of(site.lanes)
    by_index = {ln.index: ln for ln in site.lanes}
    xs = [s.position_m for ln in site.lanes for s in ln.sensors]
    ends = [s.position_m + getattr(s, "length_m", getattr(s, "width_m", 0.05)) / 2 for ln in site.lanes for s in ln.sensors]
    road = SiteRoad(list(geo.indices), [by_index[i].width_m for i in geo.indices], min(xs), max(ends))
    return road, geo


class SumoTraffic:
    """The vehicles of a site whose traffic SUMO plays (see the module docstring)."""

    def __init__(self, site: SiteConfig, sim: SumoSim, fleets: dict[int, Fleet], run_in_m: float,
                 duration_s: float, workdir: Path | None = None, keep_raw: bool = False):
        """``keep_raw``: also keep what SUMO reported for each vehicle handed out (site time,
        front-bumper x, speed, and the drawn front overhang; :attr:`raw`, by vehicle id), to check the emulator against it."""
        if not math.isfinite(duration_s):
            raise ConfigError("sim.sumo: a SUMO site needs a finite --duration (its flows are generated for it)")
        self.site = site
        self.sim = sim
        self.fleets = fleets
        self.duration_s = duration_s
        self.road, self.geo = site_road(site)
        self.x_from_m = self.road.first_sensor_m - run_in_m
        self.x_to_m = self.road.last_sensor_m + 2.0
        if sim.upstream_m < run_in_m + 50:
            raise ConfigError(f"sim.sumo.upstream_m: {sim.upstream_m} must exceed the run-in ({run_in_m} m) by 50 m "
                              "so vehicles reach it in their steady state")
        self.warmup_s = sim.upstream_m / (sim.road_speed_kmh / 3.6) + 30.0
        self._tmp = tempfile.TemporaryDirectory(prefix="wim-sumo-") if workdir is None else None
        self.workdir = Path(self._tmp.name) if self._tmp is not None else workdir
        assert self.workdir is not None
        self.edge_ids = [e[0] for e in edges(self.road, sim)]
        self.seed = site.seed
        self._args = self._prepare()
        self._session: SumoSession | None = None
        self._tracks: dict[str, _Track] = {}
        self._done: list[tuple[float, int, SimVehicle]] = []
        self._count = 0
        self.keep_raw = keep_raw
        self.raw: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, float]] = {}
        self.stats = {"departed": 0, "dropped_before_start": 0, "handed_out": 0, "max_buffered": 0}

    # -------------------------------------------------------------- files and options
    def _flows(self) -> list[LaneFlow]:
        by_index = {ln.index: ln for ln in self.site.lanes}
        n = len(self.geo.indices)
        out = []
        for k, idx in enumerate(self.geo.indices):
            tr = by_index[idx].traffic
            sumo_lane = n - 1 - k + (1 if self.sim.lane_drop is not None else 0)
            out.append(LaneFlow(sumo_lane, tr.flow_veh_per_h, dict(tr.mix), f"L{idx}"))
        if self.sim.lane_drop is not None and self.sim.lane_drop.ramp_flow_veh_per_h > 0:
            src = self.sim.lane_drop.mix_of_lane or self.geo.indices[-1]
            if src not in by_index:
                raise ConfigError(f"sim.sumo.lane_drop.mix_of_lane: no lane {src}")
            out.append(LaneFlow(0, self.sim.lane_drop.ramp_flow_veh_per_h, dict(by_index[src].traffic.mix), "drop"))
        return out

    def _fleet_of(self, tag: str) -> tuple[int, Fleet]:
        if tag == "drop":
            idx = self.sim.lane_drop.mix_of_lane if self.sim.lane_drop and self.sim.lane_drop.mix_of_lane else self.geo.indices[-1]
        else:
            idx = int(tag[1:])
        return idx, self.fleets[idx]

    def _prepare(self) -> list[str]:
        assert self.workdir is not None
        net = build_network(self.road, self.sim, self.workdir)
        merged = Fleet(types={k: v for f in self.fleets.values() for k, v in f.types.items()})
        rou = self.workdir / "site.rou.xml"
        exits = exit_route(self.road, self.sim) if self.sim.exit is not None else None
        rou.write_text(routes_xml(merged, self._flows(), self.edge_ids, self.sim, self.warmup_s + self.duration_s, exits))
        args = ["-n", str(net), "-r", str(rou), "--seed", str(self.seed % 2_147_483_647),
                "--step-length", f"{self.sim.step_s}", "--begin", "0",
                "--no-step-log", "true", "--no-warnings", "true", "--xml-validation", "never",
                "--time-to-teleport", "-1", "--collision.action", "warn", "--threads", "1",
                "--lanechange.duration", f"{self.sim.lane_change_duration_s}"]
        if self.sim.eager_insert:
            args += ["--eager-insert", "true"]
        if self.sim.signal is not None:
            text = net.read_text()
            m = re.search(r'<tlLogic id="signal"[^>]*>\s*<phase duration="[^"]*"\s+state="([^"]+)"', text)
            if m is None:
                raise ConfigError("sim.sumo.signal: netconvert made no signal program")
            add = self.workdir / "signal.add.xml"
            add.write_text(signal_program(self.sim, len(m.group(1))))
            args += ["-a", str(add)]
        return args

    # -------------------------------------------------------------- stepping
    def _start(self) -> SumoSession:
        s = SumoSession(self._args)
        if self.sim.signal is not None:
            s.ls.trafficlight.setProgram("signal", "wim")
        return s

    def close(self) -> None:
        if self._session is not None:
            self._session.close()
            self._session = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def _depart(self, ls, vid: str) -> None:
        tag = vid.split("_", 1)[0]
        lane, fleet = self._fleet_of(tag)
        self._count += 1
        rng = np.random.default_rng([self.seed, DRAW_SALT, self._count])
        vt_name = ls.vehicle.getTypeID(vid)
        veh = draw_vehicle(rng, fleet, vt_name, lane, f"S-{self._count:06d}", 0.0, 1.0, self.sim.wander_std_m)
        ls.vehicle.setLength(vid, veh.length_m)
        ls.vehicle.subscribe(vid, (ls.VAR_POSITION, ls.VAR_SPEED) if self.keep_raw else (ls.VAR_POSITION,))
        self._tracks[vid] = _Track(veh, self._count)
        self.stats["departed"] += 1

    def _finish(self, vid: str) -> None:
        tr = self._tracks.pop(vid)
        if len(tr.t) < 2 or not math.isfinite(tr.t_entry):
            return
        v = tr.vehicle
        fo = v.front_overhang_m
        motion = SampledMotion(np.array(tr.t), np.array(tr.x) - fo, np.array(tr.y) + v.lateral_offset_m)
        if motion.time_at(0.0) < 0:
            self.stats["dropped_before_start"] += 1
            return
        lane = self.geo.lane_at(float(motion.y(np.array([motion.time_at(0.0)]))[0]))
        if self.keep_raw:
            self.raw[v.vehicle_id] = (np.array(tr.t), np.array(tr.x), np.array(tr.v), fo)
        heapq.heappush(self._done, (tr.t_entry, tr.order, replace(v, motion=motion, lane=lane)))

    def _step(self) -> bool:
        """One SUMO step; False when the simulation has ended."""
        assert self._session is not None
        ls = self._session.ls
        if ls.simulation.getTime() >= self.warmup_s + self.duration_s:
            if ls.simulation.getMinExpectedNumber() <= 0:
                return False
            # every vehicle still to come crosses the reference line after the run and would be
            # dropped: stop (a road above capacity can hold a long insertion queue)
            if not any(tr.x and tr.x[-1] - tr.vehicle.front_overhang_m >= 0.0 for tr in self._tracks.values()):
                self.stats["left_after_run"] = len(self._tracks) + ls.simulation.getMinExpectedNumber()
                return False
        ls.simulationStep()
        t = ls.simulation.getTime() - self.warmup_s
        for vid in ls.simulation.getDepartedIDList():
            self._depart(ls, vid)
        lo = self.x_from_m - WINDOW_MARGIN_M
        for vid, res in ls.vehicle.getAllSubscriptionResults().items():
            tr = self._tracks.get(vid)
            if tr is None:
                continue
            x, y = res[ls.VAR_POSITION]
            v = tr.vehicle
            axle_x = x - v.front_overhang_m
            if axle_x < lo:
                continue
            if x - v.length_m > self.x_to_m + WINDOW_MARGIN_M:
                self._finish(vid)
                ls.vehicle.unsubscribe(vid)
                continue
            if tr.t and axle_x >= self.x_from_m > tr.x[-1] - v.front_overhang_m:
                # interpolate the entry between the last two steps
                a0 = tr.x[-1] - v.front_overhang_m
                tr.t_entry = tr.t[-1] + (self.x_from_m - a0) / max(axle_x - a0, 1e-9) * (t - tr.t[-1])
            elif not tr.t and axle_x >= self.x_from_m:
                # first seen inside the run-in: its path does not cover the run-in (cannot
                # happen with departures at the upstream end; counted, never handed out)
                self.stats["first_seen_in_run_in"] = self.stats.get("first_seen_in_run_in", 0) + 1
                self._tracks.pop(vid)
                ls.vehicle.unsubscribe(vid)
                continue
            tr.t.append(t)
            tr.x.append(x)
            tr.y.append(-y)
            if self.keep_raw:
                tr.v.append(res[ls.VAR_SPEED])
        for vid in ls.simulation.getArrivedIDList():
            if vid in self._tracks:
                self._finish(vid)
        self.stats["max_buffered"] = max(self.stats["max_buffered"], len(self._done) + len(self._tracks))
        return True

    def _ready(self, now: float) -> bool:
        if not self._done:
            return False
        head = self._done[0][0]
        pending = min((tr.t_entry for tr in self._tracks.values()), default=math.inf)
        return head <= pending and head <= now

    def vehicles(self) -> Iterator[SimVehicle]:
        """Every vehicle of the run, in the order it reaches the run-in; then the stream ends."""
        self._session = self._start()
        try:
            ls = self._session.ls
            running = True
            while True:
                while running and not self._ready(ls.simulation.getTime() - self.warmup_s):
                    running = self._step()
                if not self._done:
                    if not running:
                        return
                    continue
                _, _, veh = heapq.heappop(self._done)
                if veh.t_ref_s >= self.duration_s:
                    continue
                self.stats["handed_out"] += 1
                yield veh
        finally:
            self.close()
