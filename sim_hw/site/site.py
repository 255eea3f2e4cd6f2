"""The whole virtual site: all lanes, stepping block by block, producing sample blocks and truth."""
from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import LaneConfig, LoadedSite, SiteConfig
from sim_hw.boards.base import ChannelOutput, Environment
from sim_hw.boards.temperature import PavementThermalLag
from sim_hw.traffic.fleet import Fleet, load_fleet
from sim_hw.traffic.geometry import SiteGeometry
from sim_hw.traffic.motion import ConstantSpeed
from sim_hw.traffic.vehicle import SimVehicle
from sim_hw.truth.overlay import SiteTruth, load_truth

from .board_factory import make_board
from .lane import LaneSim
from .oracle import LabelRules, labels_of, sensor_truth


def _sumo_streams(site: LoadedSite, sumo, run_in_m: float, duration_s: float) -> dict[int, Iterator[SimVehicle]]:
    """Per-lane vehicle streams of one SUMO run (imported only when a site selects SUMO)."""
    from sim_hw.traffic.sumo.demux import LaneDemux
    from sim_hw.traffic.sumo.engine import SumoTraffic

    fleets = {ln.index: load_fleet(site.fleet_path(ln)) for ln in site.config.lanes}
    engine = SumoTraffic(site.config, sumo, fleets, run_in_m, duration_s)
    demux = LaneDemux(engine.vehicles(), [ln.index for ln in site.config.lanes])
    return {ln.index: demux.stream(ln.index) for ln in site.config.lanes}


@dataclass
class SiteStep:
    blocks: list[tuple[int, SampleBlock]]   # (lane, block)
    truth: list[dict]


class LaneBoards:
    """A lane of a site that is not stepped here: its config and its boards (built as
    :class:`LaneSim` builds them), for what a publisher reads of them (channels, periods)."""

    def __init__(self, site: SiteConfig, lane: LaneConfig, start_ns: int, truth: SiteTruth):
        self.lane = lane
        self.boards = [(s, make_board(s, np.random.default_rng([site.seed, lane.index, 100 + k]), start_ns,
                                      truth.sensor(s.id)))
                       for k, s in enumerate(lane.sensors)]
        self.active: list[Any] = []
        self.drained = True


@dataclass
class LanesStep:
    """One block of some lanes (:meth:`VirtualSite.step_lanes`), keyed by lane index."""
    truth: dict[int, list[dict]]
    outputs: dict[int, list[ChannelOutput]]
    drained: dict[int, bool]


class VirtualSite:
    def __init__(self, site: LoadedSite, duration_s: float = float("inf"),
                 vehicles: dict[int, Iterator[SimVehicle]] | None = None,
                 build_lanes: frozenset[int] | None = None):
        """``duration_s``: vehicles arrive during this time; the site then drains.
        ``vehicles``: per lane index, a vehicle stream replacing that lane's random traffic.
        ``build_lanes``: only these lanes get their traffic and road (a worker's lanes and their
        neighbours, sim_hw.site.workers); the others only their boards (:class:`LaneBoards`:
        channels and transports), never stepped.  None: every lane."""
        self.site = site
        cfg = site.config
        #: the emulated truth: the ``sim`` tables of the site file (or a campaign's, sim_hw.truth)
        self.truth = load_truth(site)
        self.start_ns = cfg.start_ns
        if vehicles is None and self.truth.sim.sumo is not None:
            vehicles = _sumo_streams(site, self.truth.sim.sumo, self.truth.sim.road.run_in_m, duration_s)
        self.lanes: list[LaneSim] = []
        fleets: dict[str, Fleet] = {}         # lanes sharing a fleet file parse it once
        for lane in cfg.lanes:
            if build_lanes is not None and lane.index not in build_lanes:
                self.lanes.append(cast(LaneSim, LaneBoards(cfg, lane, self.start_ns, self.truth)))
                continue
            path = str(site.fleet_path(lane))
            if path not in fleets:
                fleets[path] = load_fleet(path)
            self.lanes.append(LaneSim(cfg, lane, fleets[path], self.start_ns, admit_until_s=duration_s,
                                      vehicles=(vehicles or {}).get(lane.index), truth=self.truth))
        self.duration_s = duration_s
        self.geometry = SiteGeometry.of(cfg.lanes)
        by_index = {ln.lane.index: ln for ln in self.lanes}
        #: each lane's neighbours (their vehicles reach its sensors)
        self._neighbours = {ln.lane.index: [by_index[i] for i in self.geometry.neighbours(ln.lane.index)
                                            if i != ln.lane.index and i in by_index] for ln in self.lanes}
        lab = self.truth.sim.traffic.labels
        self._rules = LabelRules(lab.accel_mps2, lab.stopped_mps, lab.crawl_kmh / 3.6, lab.tailgate_gap_m)
        self._seq: dict[str, int] = {}
        #: sample period of every channel, looked up once instead of searched per block
        self._period_ns = {ch: b.period_ns for lane in self.lanes for _, b in lane.boards for ch in b.channels}
        self.k = 0
        self.weather = self.truth.sim.environment
        self.pavement = PavementThermalLag()
        if self.weather.pavement_start_c is not None:
            self.pavement.y, self.pavement.t = float(self.weather.pavement_start_c), 0.0
        self._env = Environment(humidity=self.weather.humidity)
        self._env_fixed = False

    @property
    def env(self) -> Environment:
        """The environment of the last block (air from sim.environment, pavement lagging it)."""
        return self._env

    @env.setter
    def env(self, value: Environment) -> None:
        """Hold the environment fixed (a test or a campaign at a set temperature)."""
        self._env = value
        self._env_fixed = True

    def air_temperature_c(self, t_s: float) -> float:
        """Air temperature at site time ``t_s`` (daily cosine on the site clock)."""
        w = self.weather
        if w.daily_amplitude_c == 0:
            return w.air_temperature_c
        hour = ((self.start_ns * 1e-9 + t_s) / 3600.0) % 24.0
        return w.air_temperature_c + w.daily_amplitude_c * math.cos(2 * math.pi * (hour - w.peak_hour) / 24.0)

    def _environment(self, t_s: float) -> Environment:
        if not self._env_fixed:
            air = self.air_temperature_c(t_s)
            self._env = Environment(air, self.pavement.update(t_s, air), self.weather.humidity)
        return self._env

    @property
    def block_s(self) -> float:
        return self.site.config.block_s

    @property
    def time_s(self) -> float:
        """Site time (s since the run start) at the end of the blocks produced so far."""
        return self.k * self.block_s

    def step(self, render: bool = True) -> SiteStep:
        """One block: the vehicles admitted (their truth) and every board's samples.
        ``render=False``: truth only, no samples (label and oracle statistics, fast)."""
        blocks: list[tuple[int, SampleBlock]] = []
        truth: list[dict] = []
        start_s = self.start_ns * 1e-9
        env = self._environment(self.k * self.block_s)
        admitted = {lane.lane.index: lane.admit_block(self.k) for lane in self.lanes}
        for lane in self.lanes:
            for v in admitted[lane.lane.index]:
                self._oracle(lane, v, start_s)
            truth.extend(v.truth(start_s) for v in admitted[lane.lane.index])
        for lane in self.lanes if render else ():
            _, outputs = lane.render_block(self.k, env, self._neighbours[lane.lane.index])
            t0_ns = self.start_ns + int(round(self.k * self.block_s * 1e9))
            for out in outputs:
                seq = self._seq.get(out.channel, 0)
                self._seq[out.channel] = (seq + 1) & 0xFFFFFFFF
                blocks.append((lane.lane.index, SampleBlock(out.channel, seq, t0_ns, self._period_ns[out.channel],
                                                            out.samples, out.status)))
        self.k += 1
        return SiteStep(blocks, truth)

    def step_lanes(self, own: frozenset[int], admit: frozenset[int]) -> LanesStep:
        """One block of the lanes ``own`` only (a worker's share, sim_hw.site.workers): the lanes
        ``admit`` (``own`` and their neighbours) admit their vehicles, as :meth:`step` admits
        every lane, so the neighbours' vehicles reach ``own``'s sensors as they do in one
        process; truth and samples of ``own`` only, per lane, the samples without sequence
        numbers (the publishing process numbers them).  Each lane's traffic and boards are
        seeded by the lane alone, so its blocks do not depend on who renders them."""
        start_s = self.start_ns * 1e-9
        env = self._environment(self.k * self.block_s)
        truth: dict[int, list[dict]] = {}
        outputs: dict[int, list[ChannelOutput]] = {}
        for lane in self.lanes:
            idx = lane.lane.index
            if idx not in admit:
                continue
            admitted = lane.admit_block(self.k)
            if idx in own:
                for v in admitted:
                    self._oracle(lane, v, start_s)
                truth[idx] = [v.truth(start_s) for v in admitted]
        for lane in self.lanes:
            if lane.lane.index in own:
                outputs[lane.lane.index] = lane.render_block(self.k, env, self._neighbours[lane.lane.index])[1]
        self.k += 1
        drained = {ln.lane.index: ln.drained for ln in self.lanes if ln.lane.index in own}
        return LanesStep(truth, outputs, drained)

    def _oracle(self, lane: LaneSim, v: SimVehicle, start_s: float) -> None:
        """Per-sensor truth and labels of a vehicle just admitted (sim_hw.site.oracle)."""
        av = lane.active[-1] if lane.active and lane.active[-1].vehicle is v else None
        if av is None:
            av = next(a for a in lane.active if a.vehicle is v)
        near = [lane] + self._neighbours[lane.lane.index]
        sensors = {ln.lane.index: list(ln.lane.sensors) for ln in near}
        rows = {ln.lane.index: ln.lane.rows() for ln in near}
        truth_kg, wheels = sensor_truth(v, av.wheels, self.geometry, sensors, av.centre_m, start_s)
        v.sensor_truth_kg = truth_kg
        v.sensor_wheels = wheels
        if not isinstance(v.path, ConstantSpeed) and lane.x_rows[1] > lane.x_rows[0]:
            dt = v.path.time_at(lane.x_rows[1]) - v.path.time_at(lane.x_rows[0])
            if 0 < dt < float("inf"):
                v.truth_speed_mps = (lane.x_rows[1] - lane.x_rows[0]) / dt
        # the fleet's labels (drawn with the vehicle: trailer, lifted_axle, ...) come first
        v.labels = list(dict.fromkeys(v.labels + labels_of(v, av.wheels, self.geometry, (lane.x_first, lane.x_last),
                                                           wheels, rows, self._rules, v.gap_ahead_m)))

    @property
    def done(self) -> bool:
        """The run's traffic has arrived and every vehicle has left the sensors."""
        return self.time_s >= self.duration_s and all(lane.drained for lane in self.lanes)

    def last_seqs(self) -> dict[str, int]:
        """Sequence number of the last block sent on each channel (for the end-of-stream notice)."""
        return {ch: (s - 1) & 0xFFFFFFFF for ch, s in self._seq.items()}
