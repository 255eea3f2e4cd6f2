"""Every block to station time: the stage in front of the ingest gate (``[station.sync]``).

With ``mode = "on"`` each board's blocks wait here until a sync pair of that board at or after
their start (board time) has come, then go on with ``t0`` mapped through the board's fit
(:class:`~station.sync.estimator.BoardClock`, the pairs up to that one: an interpolation).
The mapping depends only on the order of each board's own blocks and reports.  A board has
lost sync when its newest pair is ``lost_after_s`` behind the newest pair of the other boards
(judged on the master's timeline, so a link that delays every report alike flags nobody), or,
when nobody reports, when its held blocks span ``max_hold_s``: its held blocks then go on
extrapolated, the board is flagged ``lost`` (a log line, the diagnostics) and its lane's
vehicles over the span get ``sync_lost`` and ``low_confidence``.
A fit whose rms residual exceeds ``max_residual_s`` flags the same way (``sync_degraded``).
With ``mode = "off"`` blocks pass as they are and reports are only counted.
"""
from __future__ import annotations

import dataclasses
import json
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from protocols.clock_sync import SyncSettings, parse_report
from protocols.errors import PayloadError
from protocols.payloads.events import BlockEvent
from protocols.site_config import SiteConfig

from .estimator import BoardClock

#: a flagged span reaches this far ahead of the block that raised it (s), so a lane deciding
#: before the next block still sees it; after sync returns, at most this much more is flagged
FLAG_AHEAD_S = 2.0


@dataclass
class SyncOutput:
    blocks: list[BlockEvent] = field(default_factory=list)
    troubles: list[tuple[int, float, float, str]] = field(default_factory=list)   # lane, t0 s, t1 s, flag
    logs: list[tuple[int, str, str]] = field(default_factory=list)


@dataclass
class BoardState:
    lane: int
    clock: BoardClock
    held: deque[BlockEvent] = field(default_factory=deque)
    state: str = "unsynced"       # unsynced | ok | lost | degraded
    flagged_to_s: float = float("-inf")
    lost_events: int = 0
    lost_since_ns: int | None = None


class ClockSync:
    def __init__(self, settings: SyncSettings, cfg: SiteConfig):
        self.settings = settings
        self.on = settings.mode == "on"
        self.board_of = {ch: s.id for lane in cfg.lanes for s in lane.sensors for ch in s.channels}
        self.boards = {s.id: BoardState(lane.index, BoardClock(settings.window))
                       for lane in cfg.lanes for s in lane.sensors}
        #: the boards of each board's link (a CAN bus read behind the others delays every
        #: report on it alike: its boards are judged against each other)
        by_link: dict[str, list[BoardState]] = {}
        for lane in cfg.lanes:
            for s in lane.sensors:
                by_link.setdefault(str(s.transport), []).append(self.boards[s.id])
        self.link_peers = {s.id: by_link[str(s.transport)] for lane in cfg.lanes for s in lane.sensors}
        self.lost_after_ns = int(settings.lost_after_s * 1e9)
        self.max_hold_ns = int(settings.max_hold_s * 1e9)
        self.reports = 0
        self.rejected: dict[str, int] = {}

    # -- input --------------------------------------------------------------------------------
    def block(self, ev: BlockEvent) -> SyncOutput:
        out = SyncOutput()
        board = self.board_of.get(ev.block.channel)
        if not self.on or board is None:
            out.blocks.append(ev)
            return out
        self.boards[board].held.append(ev)
        self._release(board, out)
        return out

    def report(self, payload: bytes) -> SyncOutput:
        """A sync report; a bad one is counted per reason (never raises)."""
        out = SyncOutput()
        try:
            pair = parse_report(json.loads(payload))
        except (PayloadError, ValueError, RecursionError) as exc:
            reason = str(exc).split(":")[0] if isinstance(exc, PayloadError) else "not json"
            self.rejected[reason] = self.rejected.get(reason, 0) + 1
            return out
        bs = self.boards.get(pair.board)
        if bs is None:
            self.rejected["unknown board"] = self.rejected.get("unknown board", 0) + 1
            return out
        self.reports += 1
        if not self.on:
            return out
        if bs.clock.add(pair):
            if bs.state == "lost":
                out.logs.append((pair.master_ns, "info", f"clock sync regained: board {pair.board} "
                                                         f"(offset {bs.clock.offset_s * 1e3:+.3f} ms)"))
                bs.lost_since_ns = None
            bs.state = "degraded" if bs.clock.residual_s > self.settings.max_residual_s else "ok"
        self._release(pair.board, out)
        return out

    def flush(self) -> SyncOutput:
        """End of stream: every held block goes on (mapped with what is known)."""
        out = SyncOutput()
        for board, bs in self.boards.items():
            while bs.held:
                self._emit(board, bs, bs.held.popleft(), out)
        return out

    # -- release ------------------------------------------------------------------------------
    def _release(self, board: str, out: SyncOutput) -> None:
        """Release what every board's reports now cover, in station-time order.

        The boards go on in lockstep up to the *horizon*, the earliest newest pair among the
        boards in sync (a board whose pairs lag the others' by more than ``lost_after_s`` does
        not hold them back): if each board went on as soon as its own report came, the boards
        polled last would lag the others by up to a sync period, and a lane would decide its
        vehicles before its loop's presence was in.  ``board`` just received something: its
        own loss of sync is judged first."""
        self._check_lost(board, out)
        refs = [bs.clock.tm_ref for bs in self.boards.values() if bs.state != "lost" and bs.clock.synced]
        unsynced = any(not bs.clock.synced and bs.state != "lost" and bs.held for bs in self.boards.values())
        if not refs or unsynced:
            return
        newest = max(refs)
        horizon = min(r for r in refs if r >= newest - self.lost_after_ns)
        ready: list[tuple[int, int, str]] = []          # (station t0, arrival rank, board)
        for b, bs in self.boards.items():
            if bs.state == "lost":
                continue
            clk = bs.clock
            n = 0
            for ev in bs.held:
                t0 = ev.block.t0_ns
                if not clk.synced or t0 > clk.tb_ref or clk.to_master(t0) > horizon:
                    break
                ready.append((clk.to_master(t0), n, b))
                n += 1
        for _, _, b in sorted(ready):
            bs = self.boards[b]
            self._emit(b, bs, bs.held.popleft(), out)

    def _check_lost(self, board: str, out: SyncOutput) -> None:
        """Has ``board`` lost sync?  Judged on the master's timeline: its newest pair is
        ``lost_after_s`` behind the newest pair of any board on its link (:meth:`_peers`: a
        link that delays every report alike delays them all, and flags none); or, when no board reports (the master gone, or
        the board never synced), its held blocks span ``max_hold_s``.  A board out of sync goes
        on extrapolated (or as stamped, if it never synced), flagged."""
        bs = self.boards[board]
        clk = bs.clock
        if bs.state != "lost":
            if not bs.held:
                return
            newest = max((b.clock.tm_ref for b in self._peers(board) if b.clock.synced), default=None)
            by_peers = clk.synced and newest is not None and newest - clk.tm_ref > self.lost_after_ns
            anchor = clk.tb_ref if clk.synced else bs.held[0].block.t0_ns
            by_data = bs.held[-1].block.t0_ns - anchor > self.max_hold_ns
            if not (by_peers or by_data):
                return
            bs.state = "lost"
            bs.lost_events += 1
            bs.lost_since_ns = clk.tm_ref if clk.synced else anchor
            now = bs.held[-1].block.t0_ns
            out.logs.append((clk.to_master(now) if clk.synced else now, "warning",
                             f"clock sync lost: board {board}: no sync report for "
                             f"{self.settings.lost_after_s:g} s; its data is low_confidence"))
        while bs.held:
            self._emit(board, bs, bs.held.popleft(), out)

    def _peers(self, board: str) -> Iterable[BoardState]:
        """The boards ``board``'s loss of sync is judged against: those on its own link when
        at least one other synced board shares it (a link whose reports all come late, a CAN
        bus the station reads behind the others, flags none of its boards), else every board."""
        same = self.link_peers[board]
        if sum(1 for bs in same if bs.clock.synced) >= 2:
            return same
        return self.boards.values()

    def _emit(self, board: str, bs: BoardState, ev: BlockEvent, out: SyncOutput) -> None:
        clk = bs.clock
        blk = ev.block
        if clk.synced:
            blk = dataclasses.replace(blk, t0_ns=clk.to_master(blk.t0_ns))
        out.blocks.append(BlockEvent(ev.lane, blk, ev.via))
        beyond = clk.synced and blk.t0_ns > clk.to_master(clk.tb_ref) + self.lost_after_ns // 2
        if bs.state in ("lost", "degraded", "unsynced") or beyond:
            t0, t1 = blk.t0_ns * 1e-9, blk.end_ns * 1e-9
            if t1 > bs.flagged_to_s:
                start = max(t0, bs.flagged_to_s) if bs.flagged_to_s > float("-inf") else t0
                if bs.lost_since_ns is not None:
                    start = min(start, max(bs.lost_since_ns * 1e-9, bs.flagged_to_s))
                end = t1 + FLAG_AHEAD_S
                flag = "sync_degraded" if bs.state == "degraded" else "sync_lost"
                out.troubles.append((bs.lane, start, end, flag))
                out.troubles.append((bs.lane, start, end, "low_confidence"))
                bs.flagged_to_s = end

    # -- diagnostics --------------------------------------------------------------------------
    def diagnostics(self) -> dict[str, Any]:
        boards = {}
        for b, bs in self.boards.items():
            c = bs.clock
            if not c.synced and not self.on:
                continue
            boards[b] = {"state": bs.state, "offset_s": c.offset_s, "drift_ppm": c.drift_ppm,
                         "residual_s": c.residual_s, "delay_s": c.delay_s, "at_ns": c.tm_ref,
                         "pairs": c.count, "refused_pairs": c.dropped, "held_blocks": len(bs.held),
                         "lost_events": bs.lost_events}
        return {"mode": self.settings.mode, "reports": self.reports,
                "rejected_reports": dict(self.rejected), "boards": boards}
