"""SUMO vehicle types and flows from the site's fleet and lanes.

Every fleet type becomes a SUMO ``vType`` of the same name.  Its vehicle class (and so its
acceleration, deceleration and lane-change defaults) follows its FHWA class; its length is set
per vehicle when the vehicle departs, from the vehicle the emulator draws for it, so the
bumper-to-bumper gaps SUMO keeps are the real ones.  Heavy goods vehicles are limited to
90 km/h (EU speed-limiter directive 92/6/EEC, amended 2002/85/EC), buses to 100 km/h.

Flows are Bernoulli per second (SUMO ``probability``), so arrivals are Poisson with the lane's
``flow_veh_per_h``, split by the lane's ``mix``.
"""
from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

from protocols.errors import ConfigError
from sim_hw.traffic.fleet import Fleet
from sim_hw.truth.sumo import SumoSim


@dataclass(frozen=True)
class LaneFlow:
    sumo_lane: int                    # SUMO lane index on the first edge (0: rightmost)
    flow_veh_per_h: float
    mix: dict[str, float]
    tag: str                          # a name for the flow ids (the site lane, or "drop")


def vclass(fhwa_class: int) -> str:
    """SUMO's vehicle class for an FHWA class (its defaults give the dynamics)."""
    if fhwa_class == 1:
        return "motorcycle"
    if fhwa_class == 2:
        return "passenger"
    if fhwa_class == 3:
        return "delivery"
    if fhwa_class == 4:
        return "bus"
    if fhwa_class <= 7:
        return "truck"
    return "trailer"


MAX_SPEED_MPS = {"truck": 25.0, "trailer": 25.0, "bus": 27.8}


def mean_length(vt) -> float:
    lo = vt.front_overhang_m[0] + sum(s[0] for s in vt.spacings_m) + vt.rear_overhang_m[0]
    hi = vt.front_overhang_m[1] + sum(s[1] for s in vt.spacings_m) + vt.rear_overhang_m[1]
    return (lo + hi) / 2


def routes_xml(fleet: Fleet, flows: list[LaneFlow], edge_ids: list[str], sim: SumoSim, duration_s: float,
               exit_edges: list[str] | None = None) -> str:
    """The routes file; with ``exit_edges`` a share ``sim.exit.share`` of every flow takes them."""
    used = sorted({name for f in flows for name, s in f.mix.items() if s > 0})
    unknown = [n for n in used if n not in fleet.types]
    if unknown:
        raise ConfigError(f"sim.sumo: traffic mix names vehicle type(s) {', '.join(unknown)} not in the fleet")
    lines = ["<routes>"]
    for name in used:
        vt = fleet.types[name]
        cls = vclass(vt.class_)
        extra = f' maxSpeed="{MAX_SPEED_MPS[cls]}"' if cls in MAX_SPEED_MPS else ""
        # written only when not SUMO's defaults, so sites that keep them keep their exact runs
        if sim.min_gap_m != 2.5:
            extra += f' minGap="{sim.min_gap_m}"'
        if sim.lc_keep_right != 1.0:
            extra += f' lcKeepRight="{sim.lc_keep_right}"'
        if sim.lc_strategic != 1.0:
            extra += f' lcStrategic="{sim.lc_strategic}"'
        if sim.lc_speed_gain != 1.0:
            extra += f' lcSpeedGain="{sim.lc_speed_gain}"'
        lines.append(f'  <vType id={quoteattr(name)} vClass="{cls}" length="{mean_length(vt):.2f}" '
                     f'sigma="{sim.sigma}" tau="{sim.headway_s}" speedFactor="normc(1,{sim.speed_factor_std},0.5,1.6)"'
                     f'{extra}/>')
    lines.append(f'  <route id="main" edges="{" ".join(edge_ids)}"/>')
    share = sim.exit.share if (sim.exit is not None and exit_edges) else 0.0
    if share > 0 and exit_edges:
        lines.append(f'  <route id="off" edges="{" ".join(exit_edges)}"/>')
    for f in flows:
        total = sum(s for s in f.mix.values() if s > 0)
        for name in sorted(n for n, s in f.mix.items() if s > 0):
            p = f.flow_veh_per_h * f.mix[name] / total / 3600.0
            if p <= 0:
                continue
            lane = f.sumo_lane if (sim.depart_lane == "own" or f.tag == "drop") else sim.depart_lane
            for route, suffix, q in (("main", "", p * (1 - share)), ("off", "_x", p * share)):
                if q <= 0:
                    continue
                lines.append(f'  <flow id="{f.tag}_{name}{suffix}" type={quoteattr(name)} route="{route}" begin="0" '
                             f'end="{duration_s:.1f}" probability="{min(q, 1.0):.6f}" departLane="{lane}" '
                             f'departSpeed="{sim.depart_speed}" departPos="{sim.depart_pos}"/>')
    lines.append("</routes>")
    return "\n".join(lines) + "\n"
