"""A SUMO network for a site: a straight carriageway through the sensor zone.

The site's lanes become one edge's lanes, in their places: the site frame
(:mod:`sim_hw.traffic.geometry`) has y = 0 at the carriageway's left edge growing to the right,
and netconvert puts an edge's left border on its centre line (``spreadType`` right) with y
growing to the LEFT, so a SUMO position ``(x, y)`` is the site's ``(x, -y)`` and SUMO lane k
(numbered from the right) is the site's (n-1-k)-th lane from the left.  The network's x axis
is the sensors' ``position_m`` axis (``--offset.disable-normalization``).  Options add a lane drop upstream (an extra lane
whose traffic must merge before the sensors) and a fixed-time signal downstream whose queue
backs up over the sensors.  The network is built by SUMO's own ``netconvert`` from plain XML in
a working directory.
"""
from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

from protocols.errors import ConfigError
from sim_hw.truth.sumo import SumoSim

AMBER_S = 3.0
#: the off-ramp edge (it leaves the carriageway to the right, so it is not one of :func:`edges`)
EXIT_EDGE = "e_offramp"
EXIT_LENGTH_M = 200.0


@dataclass(frozen=True)
class SiteRoad:
    """What the network needs to know of the site."""

    lane_indices: list[int]          # site lane indices, left to right (sim_hw.traffic.geometry)
    lane_widths_m: list[float]       # their widths, same order
    first_sensor_m: float
    last_sensor_m: float


def sumo_home() -> str:
    """SUMO_HOME of the installed ``eclipse-sumo`` package (environment variable first)."""
    env = os.environ.get("SUMO_HOME")
    if env and Path(env, "bin").is_dir():
        return env
    try:
        import sumo
    except ImportError:
        raise ConfigError("sim.sumo: the site selects SUMO but the eclipse-sumo package is not installed "
                          "(pip install eclipse-sumo libsumo sumolib)") from None
    return str(sumo.SUMO_HOME)


def binary(name: str) -> str:
    path = Path(sumo_home(), "bin", name)
    if not path.exists():
        raise ConfigError(f"sim.sumo: SUMO tool {name!r} not found under {path.parent}")
    return str(path)


def node_positions(road: SiteRoad, sim: SumoSim) -> dict[str, float]:
    """x of each node of the carriageway, in the sensors' frame."""
    nodes = {"start": road.first_sensor_m - sim.upstream_m, "end": road.last_sensor_m + sim.downstream_m}
    if sim.lane_drop is not None:
        nodes["drop"] = road.first_sensor_m - sim.lane_drop.distance_m
        if nodes["drop"] <= nodes["start"] + 50:
            raise ConfigError(f"sim.sumo.lane_drop.distance_m: {sim.lane_drop.distance_m} leaves no road for the extra "
                              f"lane (upstream_m is {sim.upstream_m})")
    if sim.exit is not None:
        nodes["exit"] = road.last_sensor_m + sim.exit.distance_m
        if nodes["exit"] >= nodes["end"] - 20:
            raise ConfigError(f"sim.sumo.exit.distance_m: {sim.exit.distance_m} must be at least 20 m short of "
                              f"downstream_m ({sim.downstream_m})")
    if sim.signal is not None:
        nodes["signal"] = road.last_sensor_m + sim.signal.distance_m
        if nodes["signal"] >= nodes["end"] - 20:
            raise ConfigError(f"sim.sumo.signal.distance_m: {sim.signal.distance_m} must be at least 20 m short of "
                              f"downstream_m ({sim.downstream_m})")
    return nodes


def edges(road: SiteRoad, sim: SumoSim) -> list[tuple[str, str, str, int]]:
    """(edge id, from node, to node, lanes), upstream to downstream."""
    nodes = node_positions(road, sim)
    n = len(road.lane_indices)
    order = sorted(nodes, key=nodes.__getitem__)
    out = []
    for a, b in zip(order, order[1:]):
        lanes = n + 1 if (sim.lane_drop is not None and b == "drop") else n
        out.append((f"e_{a}", a, b, lanes))
    return out


def zone_edge(road: SiteRoad, sim: SumoSim) -> str:
    """The edge that carries the sensors."""
    nodes = node_positions(road, sim)
    for eid, a, b, _ in edges(road, sim):
        if nodes[a] <= road.first_sensor_m and nodes[b] >= road.last_sensor_m:
            return eid
    raise ConfigError("sim.sumo: a node of the network falls inside the sensor zone")


def write_plain(road: SiteRoad, sim: SumoSim, workdir: Path) -> tuple[Path, Path]:
    nodes = node_positions(road, sim)
    speed = sim.road_speed_kmh / 3.6
    nod = ["<nodes>"]
    for name, x in nodes.items():
        kind = ' type="traffic_light"' if name == "signal" else ""
        nod.append(f'  <node id={quoteattr(name)} x="{x:.3f}" y="0"{kind}/>')
    if sim.exit is not None:          # the off-ramp bends away to the right (SUMO y < 0)
        width = sum(road.lane_widths_m)
        nod.append(f'  <node id="exit_end" x="{nodes["exit"] + EXIT_LENGTH_M:.3f}" y="{-(width + 40.0):.3f}"/>')
    nod.append("</nodes>")
    edg = ["<edges>"]
    for eid, a, b, lanes in edges(road, sim):
        # SUMO numbers lanes from the right: lane k of n is the site's (n-1-k)-th from the left
        widths = list(reversed(road.lane_widths_m))
        if lanes > len(widths):
            widths = [widths[0]] + widths          # the extra lane on the right, as wide as its neighbour
        edg.append(f'  <edge id="{eid}" from="{a}" to="{b}" numLanes="{lanes}" speed="{speed:.3f}">')
        edg.extend(f'    <lane index="{k}" width="{w:.3f}"/>' for k, w in enumerate(widths))
        edg.append("  </edge>")
    if sim.exit is not None:
        w = road.lane_widths_m[-1]
        edg.append(f'  <edge id="{EXIT_EDGE}" from="exit" to="exit_end" numLanes="1" speed="{min(speed, 80 / 3.6):.3f}">')
        edg.append(f'    <lane index="0" width="{w:.3f}"/>')
        edg.append("  </edge>")
    edg.append("</edges>")
    nod_path, edg_path = workdir / "site.nod.xml", workdir / "site.edg.xml"
    nod_path.write_text("\n".join(nod) + "\n")
    edg_path.write_text("\n".join(edg) + "\n")
    return nod_path, edg_path


def exit_route(road: SiteRoad, sim: SumoSim) -> list[str]:
    """The edges of a vehicle that leaves by the off-ramp."""
    out = []
    for eid, _, b, _ in edges(road, sim):
        out.append(eid)
        if b == "exit":
            return out + [EXIT_EDGE]
    raise ConfigError("sim.sumo.exit: the network has no diverge")


def write_connections(road: SiteRoad, sim: SumoSim, workdir: Path) -> Path | None:
    """At a lane drop, the dropped lane has no continuation (its vehicles must merge); at an
    exit, the rightmost lane leads both on and off the carriageway, the others only on."""
    if sim.lane_drop is None and sim.exit is None:
        return None
    n = len(road.lane_indices)
    lines = ["<connections>"]
    if sim.lane_drop is not None:
        up = next(e for e in edges(road, sim) if e[2] == "drop")[0]
        down = next(e for e in edges(road, sim) if e[1] == "drop")[0]
        shift = 1      # the extra lane is SUMO lane 0 (rightmost): lane k+1 continues as lane k
        for k in range(n):
            lines.append(f'  <connection from="{up}" to="{down}" fromLane="{k + shift}" toLane="{k}"/>')
    if sim.exit is not None:
        up = next(e for e in edges(road, sim) if e[2] == "exit")[0]
        down = next(e for e in edges(road, sim) if e[1] == "exit")[0]
        for k in range(n):
            lines.append(f'  <connection from="{up}" to="{down}" fromLane="{k}" toLane="{k}"/>')
        lines.append(f'  <connection from="{up}" to="{EXIT_EDGE}" fromLane="0" toLane="0"/>')
    lines.append("</connections>")
    path = workdir / "site.con.xml"
    path.write_text("\n".join(lines) + "\n")
    return path


def build_network(road: SiteRoad, sim: SumoSim, workdir: Path) -> Path:
    """Run netconvert; the ``.net.xml`` path.  Deterministic: same inputs, same network."""
    nod, edg = write_plain(road, sim, workdir)
    con = write_connections(road, sim, workdir)
    net = workdir / "site.net.xml"
    cmd = [binary("netconvert"), "-n", str(nod), "-e", str(edg), "-o", str(net),
           "--offset.disable-normalization", "true", "--no-turnarounds", "true",
           "--no-warnings", "true", "--xml-validation", "never"]
    if con is not None:
        cmd += ["-x", str(con)]
    env = dict(os.environ, SUMO_HOME=sumo_home())
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=workdir, check=False)
    if proc.returncode != 0 or not net.exists():
        last = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise ConfigError(f"sim.sumo: netconvert failed: {last[0]}")
    return net


def signal_program(sim: SumoSim, links: int) -> str:
    """The fixed-time plan of the downstream signal as a SUMO additional file."""
    sig = sim.signal
    assert sig is not None
    red = sig.cycle_s - sig.green_s - AMBER_S
    return ("<additional>\n"
            f'  <tlLogic id="signal" type="static" programID="wim" offset="{sig.offset_s:.1f}">\n'
            f'    <phase duration="{sig.green_s:.1f}" state="{"G" * links}"/>\n'
            f'    <phase duration="{AMBER_S:.1f}" state="{"y" * links}"/>\n'
            f'    <phase duration="{red:.1f}" state="{"r" * links}"/>\n'
            "  </tlLogic>\n</additional>\n")
