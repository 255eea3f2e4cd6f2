"""The ``[sim.sumo]`` table of a site file: Eclipse SUMO as the site's traffic engine (read by
:mod:`sim_hw.traffic.sumo`; kept with the other truth tables so the traffic engines import the
truth, never the other way round).

Its presence selects SUMO instead of the own generator (``sim_hw.traffic.generator``).  It is
emulated truth (the traffic the site plays), so it lives in the ``sim`` overlay read by
``sim_hw.truth.overlay``, never in the station's configuration.  The network SUMO drives is
generated from the site's lanes (:mod:`.network`); the flows come from each lane's
``[lanes.traffic]`` (flow, mix, speed), so a site file switches engine without being rewritten.

Defaults follow SUMO's own (Krauss car-following with ``sigma`` 0.5, LC2013 lane changing) and
the field figures cited in ``docs/sumo.md``.
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from protocols.sensors.base import Strict


class SumoSignal(Strict):
    """A signalised stop line downstream of the sensors (fixed-time plan)."""

    distance_m: float = Field(ge=10, le=2000, description="stop line, metres downstream of the last sensor")
    cycle_s: float = Field(default=90.0, ge=20, le=300, description="signal cycle")
    green_s: float = Field(default=35.0, ge=5, le=280, description="green time per cycle (then 3 s amber, red the rest)")
    offset_s: float = Field(default=0.0, ge=0, le=300, description="time of the cycle start after the run start")

    @model_validator(mode="after")
    def _fits(self) -> SumoSignal:
        if self.green_s + 3.0 >= self.cycle_s:
            raise ValueError(f"green_s {self.green_s} + 3 s amber must be shorter than cycle_s {self.cycle_s}")
        return self


class SumoLaneDrop(Strict):
    """An extra lane on the right upstream (an on-ramp's acceleration lane) that ends before the
    sensors: its traffic must merge into the carriageway's rightmost lane."""

    distance_m: float = Field(ge=20, le=3000, description="where the extra lane ends, metres upstream of the first sensor")
    ramp_flow_veh_per_h: float = Field(default=600.0, ge=0, le=3000, description="flow that departs on the extra lane")
    mix_of_lane: int | None = Field(default=None, ge=1, le=16, description="the site lane whose traffic mix the extra lane carries (None: the rightmost lane's)")


class SumoExit(Strict):
    """An off-ramp diverging from the carriageway's rightmost lane downstream of the sensors.

    Vehicles bound for it must reach the rightmost lane before the diverge, so they change lanes
    over and just upstream of the array; with a lane drop upstream this is a weaving section
    (HCM 2016 ch. 13): merging traffic moves left while exiting traffic moves right."""

    distance_m: float = Field(ge=20, le=2000, description="the diverge, metres downstream of the last sensor")
    share: float = Field(default=0.15, ge=0, le=0.6, description="share of each lane's flow (and the ramp's) that takes the exit")


class SumoSim(Strict):
    """SUMO's network and model settings for the site."""

    upstream_m: float = Field(default=800.0, ge=150, le=5000, description="road before the first sensor where vehicles depart")
    downstream_m: float = Field(default=300.0, ge=50, le=5000, description="road after the last sensor")
    road_speed_kmh: float = Field(default=110.0, ge=10, le=250, description="the edges' speed limit (vehicles draw a speed factor around it)")
    speed_factor_std: float = Field(default=0.1, ge=0, le=0.5, description="std of the drivers' speed factor (SUMO speedFactor normc(1, std))")
    sigma: float = Field(default=0.5, ge=0, le=1, description="Krauss driver imperfection")
    headway_s: float = Field(default=1.0, ge=0.3, le=5, description="drivers' desired time gap (SUMO tau)")
    min_gap_m: float = Field(default=2.5, ge=0.5, le=10, description="standstill bumper-to-bumper gap (SUMO minGap)")
    lc_keep_right: float = Field(default=1.0, ge=0, le=10, description="LC2013 eagerness to keep right (SUMO lcKeepRight)")
    lc_speed_gain: float = Field(default=1.0, ge=0, le=10, description="LC2013 eagerness to overtake for speed (SUMO lcSpeedGain)")
    lc_strategic: float = Field(default=1.0, ge=0, le=10, description="LC2013 eagerness for strategic changes, e.g. leaving an ending lane (SUMO lcStrategic; lower: later)")
    depart_lane: Literal["own", "best", "free"] = Field(
        default="own", description="own: each site lane's flow departs on that lane; best/free: SUMO's departLane choice")
    step_s: float = Field(default=0.1, ge=0.01, le=1.0, description="SUMO step length; the wheels interpolate between steps")
    lane_change_duration_s: float = Field(default=3.0, ge=0, le=10, description="time a lane change takes laterally (0: instantaneous)")
    wander_std_m: float = Field(default=0.3, ge=0, le=1.0, description="per-vehicle wheel-path offset within the lane (SUMO keeps vehicles on the lane centre)")
    depart_speed: Literal["max", "desired", "avg", "speedLimit"] = Field(
        default="max", description="SUMO departSpeed: max: the highest safe speed; desired: only at the driver's own speed")
    eager_insert: bool = Field(
        default=False, description="try every waiting vehicle each step (SUMO --eager-insert), not only up to the first that fails")
    depart_pos: Literal["base", "last", "random_free"] = Field(
        default="base", description="base: at the start of the road; last: behind the last vehicle of the lane (denser insertion)")
    lane_drop: SumoLaneDrop | None = None
    exit: SumoExit | None = None
    signal: SumoSignal | None = None
