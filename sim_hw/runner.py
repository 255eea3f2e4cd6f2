"""The emulator process (`wim hw run`): step the virtual site and publish what its boards say.

Every board publishes its own channels on the transport its sensor is configured with; the
ground truth of each vehicle is published when it enters the site (before it reaches the
sensors) on ``wim/<site>/truth/vehicles``.  In real-time mode blocks leave at the pace of the
site clock; in fast mode as fast as the transport accepts them (zenoh BLOCK congestion control
turns a slow station into back-pressure, not loss).  At the end an end-of-stream notice gives
every channel's last sequence number, and the emulator waits for the station's acknowledgement
before it closes (closing would discard publications still queued behind a slow station).

Liveness (:mod:`sim_hw.liveness`): the emulator declares ``wim/<site>/alive/emulator``, says at
once where it waits for the station, and stops with :class:`StationUnavailable` (one line,
exit 1) when no station comes or the station goes — within one zenoh lease, not minutes later.
"""
from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from typing import Any, cast

from protocols import keys
from protocols.security.credentials import Identity
from protocols.site_config import LoadedSite, SiteConfig
from protocols.transport import TransportContext, open_sink
from protocols.transport.base import SampleSink
from protocols.zenoh_session import close_session, open_session, undeclare
from sim_hw.liveness import StationUnavailable, StationWatch

#: a serial link's end-of-stream notice is sent this often (line noise may damage one)
EOS_REPEATS = 5

__all__ = ["HwSummary", "StationUnavailable", "run_hw", "sink_spec"]


@dataclass
class HwSummary:
    blocks: int
    vehicles: int
    virtual_s: float
    wall_s: float


def sink_spec(transport: str, endpoint: str) -> str:
    """The transport spec of a sensor's ``transport`` setting: ``"zenoh"`` is the site's endpoint."""
    return "zenoh:connect=" + endpoint if transport == "zenoh" else transport


def run_hw(site: LoadedSite, *, duration_s: float, realtime: bool, endpoint: str | None = None,
           quiet: bool = False, identity: Identity | None = None, wait_s: float = 30.0,
           ack_timeout_s: float = 120.0, boards_off: frozenset[str] = frozenset(),
           workers: int = 1) -> HwSummary:
    """Emulate the site for ``duration_s`` of site time; :class:`StationUnavailable` if the
    station is not there within ``wait_s``, goes away, or never acknowledges the end.
    ``boards_off``: sensor ids whose boards are not emulated (a real or foreign board sends
    their channels instead, docs/hil.md): nothing of theirs is sent, nor named at the end.
    ``workers``: processes rendering the lanes (1: this process; sim_hw.site.workers)."""
    cfg: SiteConfig = site.config
    endpoint = endpoint or cfg.zenoh.endpoint
    session = open_session(connect=[endpoint], identity=identity, lease_ms=cfg.zenoh.lease_ms)
    sinks: dict[str, SampleSink] = {}
    watch: StationWatch | None = None
    token = None
    vs: Any = None
    try:
        token = session.liveliness().declare_token(keys.alive(cfg.site_id, "emulator"))
        watch = StationWatch(session, cfg.site_id, endpoint)
        print(f"[hw] waiting for the station at {endpoint} (site {cfg.site_id!r}, up to {wait_s:.0f} s)",
              file=sys.stderr, flush=True)
        # the site model (scipy: seconds to import) only after the waiting line is out
        from sim_hw.site.site import VirtualSite
        if workers > 1:       # lanes rendered by spawn workers, started while the station starts
            from sim_hw.site.workers import open_site
            vs = open_site(site, duration_s=duration_s, workers=workers)
        watch.wait_up(wait_s)
        if not quiet:
            print(f"[hw] station found at {endpoint}: sending", file=sys.stderr, flush=True)
        if vs is None:
            vs = VirtualSite(site, duration_s=duration_s)
        from sim_hw.clocks.master import TRUTH_STREAM, site_clocks
        clocks = site_clocks(cfg, vs.truth.sim.clocks)       # None: the ideal site clock
        transport_of: dict[str, str] = {ch: cast(Any, s).transport for lane in vs.lanes   # sensor configs
                                        for s, b in lane.boards for ch in b.channels
                                        if cast(Any, s).id not in boards_off}
        board_transport = {cast(Any, s).id: cast(Any, s).transport for lane in vs.lanes for s, _ in lane.boards}
        ctx = TransportContext(cfg.site_id, site=cfg, session=session,     # CAN boards report the environment
                               environment=lambda _t: (vs.env.pavement_temperature_c, vs.env.air_temperature_c,
                                                       100.0 * vs.env.humidity))
        for t in sorted(set(transport_of.values()) | {"zenoh"}):
            sinks[t] = open_sink(sink_spec(t, endpoint), ctx)
            noise = vs.truth.sim.links.serial_byte_error_rate
            if t.startswith("serial:") and noise > 0:      # line noise (the truth), seeded per link
                from sim_hw.serial_noise import NoisyPort
                port = cast(Any, sinks[t])
                port.port = NoisyPort(port.port, noise, cfg.seed + len(sinks))
        control = sinks["zenoh"]
        if clocks is not None:            # CAN: blocks placed at site time; CANopen SYNC on each bus
            clocks.links(sinks, board_transport, boards_off)
        wall0 = time.monotonic()
        blocks = vehicles = 0
        while not vs.done:
            watch.check()
            t_s = vs.time_s
            step = vs.step()
            for doc in step.truth:
                control.send_json("truth", doc)
                vehicles += 1
            sent = step.blocks
            if clocks is not None:        # each board in its own time; true states to the truth topic
                for doc in clocks.truth(t_s):
                    control.send_json(TRUTH_STREAM, doc)
                sent = clocks.stamp(t_s, sent, vs.env.air_temperature_c)
                clocks.canopen(vs.time_s)     # SYNC/TIME frames of the step, before its blocks
            for lane, block in sent:
                link = transport_of.get(block.channel)
                if link is not None:
                    sinks[link].send_block(lane, block)
                    blocks += 1
            if clocks is not None:        # the sync reports, each on its board's own link
                for board, doc in clocks.reports(vs.time_s):
                    if board not in boards_off:
                        sinks[board_transport[board]].send_json("sync", doc)
            if realtime:
                ahead = vs.time_s - (time.monotonic() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
        acked = threading.Event()
        ack_sub = session.declare_subscriber(keys.control(cfg.site_id, "eos_ack"), lambda _s: acked.set())
        end_ns = vs.start_ns + int(round(vs.time_s * 1e9))
        last_seqs = {ch: q for ch, q in vs.last_seqs().items() if ch in transport_of}
        for t, sink in sinks.items():
            if t != "zenoh":   # each link ends with its own eos, after its last frame (the station waits for all)
                eos = {"last_seq": {ch: q for ch, q in last_seqs.items() if transport_of.get(ch) == t},
                       "end_ns": end_ns, "transport": t}
                # a serial line may damage a sentence: the same notice a few times (repeats are taken once)
                for _ in range(EOS_REPEATS if t.startswith("serial:") else 1):
                    sink.send_control("eos", eos)
        control.send_control("eos", {"last_seq": last_seqs, "end_ns": end_ns})
        wall = time.monotonic() - wall0
        if not watch.wait(acked, ack_timeout_s):
            raise StationUnavailable(f"the station at {endpoint} did not confirm the end of stream within "
                                     f"{ack_timeout_s:.0f} s")
        undeclare(ack_sub)
        if not quiet:
            print(f"[hw] {blocks} blocks, {vehicles} vehicles, {vs.time_s:.1f} s of site time in {wall:.1f} s",
                  file=sys.stderr)
        return HwSummary(blocks, vehicles, vs.time_s, wall)
    finally:
        if vs is not None and hasattr(vs, "close"):      # the site's worker processes
            vs.close()
        if watch is not None and watch.lost:
            # a stopped station's link may still hold queued data: a graceful close would wait
            # zenoh's close timeout (10 s) for it; the process ends, and the OS closes the socket
            pass
        else:
            for s in sinks.values():
                s.close()
            if watch is not None:
                watch.close()
            undeclare(token)
            close_session(session)
