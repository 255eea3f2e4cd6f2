"""A CAN site's buses in one process: the emulated boards' CAN sinks straight into the station's
frame decoders, without a hub or sockets.

Why: the CANopen SYNC/TIME path (``sim_hw.clocks.master.SiteClocks.canopen``) can then be run
and measured deterministically in tests and studies (``tools/clock_study.py --can``) while every
frame still goes through what the two-process run uses: the arbitration model, the DBC codec,
reassembly and the pairing of latches with stamps (:class:`protocols.can.decoder.FrameDecoder`).
Channels not on CAN take the in-process path of :mod:`wim.inprocess` (wire encoding only).
"""
from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any, cast

from protocols.can.decoder import FrameDecoder
from protocols.can.plan import build_plans
from protocols.payloads.events import BlockEvent, ControlEvent, Event, JsonEvent
from protocols.payloads.sample_block import decode_wire, encode_wire
from protocols.transport.can_link import node_boards
from protocols.transport.can_sink import CanSink
from sim_hw.clocks.master import site_clocks
from sim_hw.site.site import VirtualSite


class _Wire:
    """A bus stand-in: the frames a sink sends, kept in bus order until the decoder takes them
    (``send_frames`` is the fast path :class:`CanSink` uses for the loopback hub)."""

    def __init__(self) -> None:
        self.frames: list[tuple[float, int, bytes, bool]] = []

    def send_frames(self, frames: list[tuple[float, int, bytes, bool]]) -> None:
        self.frames.extend(frames)

    def take(self) -> list[tuple[float, int, bytes, bool]]:
        out, self.frames = self.frames, []
        return out


def can_site_events(vs: VirtualSite, truth: list[dict[str, Any]], clock_truth: list[dict[str, Any]],
                    stats: dict[str, Any] | None = None) -> Iterator[Event]:
    """The station's events of a virtual site whose boards are on CAN, step by step, ending with
    the end of stream.  Vehicle truth and true clock states are appended to ``truth`` and
    ``clock_truth`` (never given to the station); ``stats`` gets each bus's decoder counts."""
    cfg = vs.site.config
    clocks = site_clocks(cfg, vs.truth.sim.clocks)
    plans = build_plans(cfg) if cfg.can is not None else {}
    wires = {name: _Wire() for name in plans}
    sinks: dict[str, Any] = {
        f"can:{name}": CanSink(name, cfg.can.buses[name], cfg.site_id, plan, bus=cast(Any, wires[name]), hold_s=0.0,
                               environment=lambda _t: (vs.env.pavement_temperature_c, vs.env.air_temperature_c,
                                                       100.0 * vs.env.humidity))
        for name, plan in plans.items() if cfg.can is not None}
    decoders = {name: FrameDecoder(name, site_timestamps=cfg.can.buses[name].timestamps == "site",
                                   boards=node_boards(plan)) for name, plan in plans.items() if cfg.can is not None}
    transport_of = {ch: cast(Any, s).transport for lane in vs.lanes for s, b in lane.boards for ch in b.channels}
    board_transport = {cast(Any, s).id: cast(Any, s).transport for lane in vs.lanes for s, _ in lane.boards}
    if clocks is not None:
        clocks.links(sinks, board_transport)

    def received() -> list[Event]:
        out: list[Event] = []
        for name, wire in wires.items():
            for ts, fid, data, fd in wire.take():
                out += decoders[name].feed(fid, data, is_fd=fd, timestamp=ts)
        return out

    while not vs.done:
        t_s = vs.time_s
        step = vs.step()
        truth.extend(step.truth)
        blocks = step.blocks
        events: list[Event] = []
        if clocks is not None:
            clock_truth.extend(clocks.truth(t_s))
            blocks = clocks.stamp(t_s, blocks, vs.env.air_temperature_c)
            clocks.canopen(vs.time_s)
        for lane, b in blocks:
            link = transport_of.get(b.channel, "zenoh")
            if link in sinks:
                sinks[link].send_block(lane, b)
            else:
                events.append(BlockEvent(lane, decode_wire(encode_wire(b))))
        if clocks is not None:
            events += [JsonEvent("sync", json.dumps(doc).encode()) for _, doc in clocks.reports(vs.time_s)]
        yield from events + received()
    for sink in sinks.values():
        sink.flush()
    yield from received()
    if stats is not None:
        stats.update({name: d.snapshot() for name, d in decoders.items()})
    yield ControlEvent("eos", {"last_seq": vs.last_seqs()})
