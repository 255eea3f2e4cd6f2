"""CAN transport: SampleSink / SampleSource over a python-can ``Bus``.

Specs (the part after ``can:``)::

    can:lane1                                   bus "lane1" of the site's [can.buses]; pass
                                                config=<SiteConfig> (or can=<CanConfig>, bus=<CanBusConfig>)
    can:lane1?interface=virtual&channel=x&fd=1  a bus given inline (tests, hardware bring-up):
                                                interface, channel, bitrate, data_bitrate, fd, timestamps
    can:log=run.blf[&realtime=1][&bus=lane1]    source only: play a python-can log (.asc, .blf, ...)
                                                through can.LogReader (and can.MessageSync for real time)

Which python-can interface is used is configuration alone (:func:`protocols.can.config.bus_kwargs`):
the loopback hub (``remote``) here, ``socketcan`` on a machine with a CAN interface
(:mod:`.can_bus`: opening a bus, and :class:`~.can_bus.CanLinkDown`, a bus gone away).

Sink (emulated boards, :mod:`.can_sink`): every sample block becomes one transfer of 64-byte CAN FD frames with
bit-rate switching on its stream's identifier; the frames pass through the arbitration model
(:class:`protocols.can.arbitration.BusScheduler`) and carry its modelled end-of-transmission
time (site clock) as their timestamp.  The model needs every frame ready before a time to
place frames after it, so frames are held until a later block arrives, ``flush()`` is called,
a control message is sent, or ``hold_s`` of wall time passes.  Json documents and controls go
on the emulator-only side channel (SimTransfer), flushing first so that ``eos`` follows the
last block.

Source (station, :mod:`.can_source`): one reader thread per bus calls ``deliver`` (it may block: back-pressure
reaches the hub's socket).  ``stats()`` gives the counts and the live bus load for
diagnostics; ``on_frame`` (optional) sees every raw frame, for recording CAN in the MCAP log;
``send_command`` commands boards (start, stop, zero, set gain).
"""
from __future__ import annotations

from typing import Any
from urllib.parse import parse_qsl

from protocols.can.config import CanBusConfig, CanConfig
from protocols.can.plan import BusPlan, build_plans
from protocols.errors import ConfigError

from .can_bus import COMMAND_FILTER, COMMANDS, FAST_REMOTE, CanLinkDown, open_bus
from .can_sink import CanSink
from .can_source import CanLogSource, CanSource, FrameTap
from .context import TransportContext

__all__ = ["COMMANDS", "COMMAND_FILTER", "FAST_REMOTE", "CanLinkDown", "CanLogSource", "CanSink", "CanSource",
           "FrameTap", "open_bus", "open_sink", "open_source"]


# ---------------------------------------------------------------------------- spec parsing
def _parse(spec: str, kw: dict[str, Any]) -> tuple[str, CanBusConfig, BusPlan | None]:
    """(bus name, bus config, node plan or None) from a spec and the open_* keyword arguments."""
    name, _, query = spec.partition("?")
    if not name:
        raise ConfigError(f"CAN transport 'can:{spec}': needs a bus name")
    site = kw.pop("config", None)
    can_cfg: CanConfig | None = kw.pop("can", None) or (getattr(site, "can", None) if site is not None else None)
    bus_cfg: CanBusConfig | None = kw.pop("bus", None)
    plan: BusPlan | None = kw.pop("plan", None)
    if query:
        fields: dict[str, Any] = dict(parse_qsl(query, keep_blank_values=True))
        for key in ("fd", "hub"):
            if key in fields:
                fields[key] = fields[key].lower() in {"1", "true", "yes", "on"}
        for key in ("bitrate", "data_bitrate"):
            if key in fields:
                fields[key] = int(fields[key])
        fields.setdefault("hub", False)
        try:
            bus_cfg = CanBusConfig(**fields)
        except ValueError as exc:
            raise ConfigError(f"CAN transport 'can:{spec}': {exc}") from None
    if bus_cfg is None:
        if can_cfg is None or name not in can_cfg.buses:
            known = ", ".join(sorted(can_cfg.buses)) if can_cfg else "none given"
            raise ConfigError(f"CAN transport 'can:{spec}': bus {name!r} is not configured (buses: {known})")
        bus_cfg = can_cfg.buses[name]
    if plan is None and site is not None and getattr(site, "can", None) is not None:
        try:
            plan = build_plans(site).get(name)
        except ValueError as exc:
            raise ConfigError(str(exc)) from None
    return name, bus_cfg, plan


# ---------------------------------------------------------------------------- registry entry points
def open_sink(spec: str, ctx: TransportContext) -> CanSink:
    name, bus_cfg, plan = _parse(spec, {"config": ctx.site, "can": ctx.can})
    return CanSink(name, bus_cfg, ctx.site_id, plan, on_command=ctx.on_command, environment=ctx.environment)


def open_source(spec: str, ctx: TransportContext) -> CanSource | CanLogSource:
    if spec.startswith("log="):
        opts = dict(parse_qsl(spec, keep_blank_values=True))
        path = opts.pop("log")
        realtime = ctx.realtime or opts.pop("realtime", "0").lower() in {"1", "true", "yes"}
        name = opts.pop("bus", "log")
        bus_cfg = None
        can_cfg = ctx.can or (ctx.site.can if ctx.site is not None else None)
        if can_cfg is not None and name in can_cfg.buses:
            bus_cfg = can_cfg.buses[name]
        plan = None
        if bus_cfg is not None:          # the site's node plan names the boards' sync reports
            _, _, plan = _parse(name, {"config": ctx.site, "can": can_cfg, "bus": bus_cfg})
        return CanLogSource(path, ctx.site_id, name=name, bus_cfg=bus_cfg, realtime=realtime,
                            on_frame=ctx.on_frame, boards=node_boards(plan))
    name, bus_cfg, plan = _parse(spec, {"config": ctx.site, "can": ctx.can})
    return CanSource(name, bus_cfg, ctx.site_id, on_frame=ctx.on_frame, boards=node_boards(plan))


def node_boards(plan: BusPlan | None) -> dict[int, str]:
    """node -> board (sensor) id of a bus: the names of its boards' sync reports."""
    return {b.node: sid for sid, b in plan.boards.items()} if plan is not None else {}
