"""Plausibility gate in front of each channel's sequence tracker (issue 14, strict ingest).

Why: the sequence tracker takes every sequence number at face value, so one forged block with
``seq + 2**31`` made a channel "lose" two billion blocks and ignore its real board for the rest
of the run, and a block with ``t0 = 2**62`` moved the station's clock a hundred years ahead.
A block is *implausible* and is rejected (counted per reason, never taken as a gap) when

* ``seq_jump``: its sequence number is further ahead of the expected one than a bounded window
  (:data:`MAX_SEQ_JUMP` blocks and :data:`MAX_GAP_S` of the channel's own block time);
* ``t0_window``: its start time is outside the channel's clock window around the start its
  sequence number implies (``last end + d * block duration``, also for a duplicate or a late
  block, ``d < 0``), within :data:`T0_WINDOW_S` (at most half a block) plus
  :data:`T0_WINDOW_PPM` of the distance (a crystal is good to about 100 ppm);
* ``seq_behind``: its sequence number is more than :data:`MAX_BEHIND` blocks behind the
  expected one (a late block or a duplicate arrives within a reorder window or two, not
  thousands of blocks after; a rebooted board's restarted sequence is one of these);
* ``period_change``: its sample period differs from the channel's by more than
  :data:`PERIOD_TOLERANCE` (a board does not change its converter rate mid-run);
* ``t0_far_from_station``: it is the channel's first block and starts more than
  :data:`FIRST_WINDOW_S` away from the other channels' time (the lower median of their ends).

A real board can still jump: it reboots (its sequence restarts) or comes back after an outage
longer than the window.  Rejected blocks that continue each other (consecutive sequence numbers,
contiguous times, same period) form a *candidate* stream, held in a bounded buffer.  The channel
is re-synchronised to the candidate (a gap is declared, the held blocks are processed) only when
the candidate has :data:`RESYNC_BLOCKS` blocks, no block of the channel's current stream was
accepted meanwhile and, on a station with other channels, those channels delivered at least
:data:`RESYNC_BLOCKS` blocks meanwhile (the station's data, not a wall clock, says time passed:
a burst of forged blocks cannot take over a live channel, and a live board's blocks clear the
candidate every time they arrive).  Everything here depends on the order of the blocks only, so
a replay of the logged blocks makes the same decisions.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from protocols.payloads.sample_block import SampleBlock

from .stream_tracker import Gap, StreamTracker, seq_diff

#: a sequence number at most this many blocks ahead of the expected one may be a gap
MAX_SEQ_JUMP = 2 ** 16
#: a sequence number at most this many blocks behind may be a late block or a duplicate
MAX_BEHIND = 64
#: ... and the gap it implies is at most this long (s of the channel's block time)
MAX_GAP_S = 60.0
#: absolute tolerance of a block's start around the start its sequence number implies (s; at
#: most half a block: boards stamp blocks from their sample clock, so a real block is exact)
T0_WINDOW_S = 0.05
#: relative tolerance of the same (of the implied distance): clock drift across a gap
T0_WINDOW_PPM = 1000.0
#: relative tolerance of a block's sample period against the channel's established one
PERIOD_TOLERANCE = 0.01
#: a channel's first block starts at most this far from the other channels' time (s)
FIRST_WINDOW_S = 300.0
#: a candidate stream takes a channel over after this many consecutive blocks (and as many
#: blocks of other channels), with none of the channel's current stream in between
RESYNC_BLOCKS = 16
#: at most this many candidate blocks are held (the oldest are dropped, counted)
CANDIDATE_BUFFER = 64

REASONS = ("seq_jump", "seq_behind", "t0_window", "period_change", "t0_far_from_station")


@dataclass
class Candidate:
    """Rejected blocks that continue each other: maybe a board's new stream."""

    blocks: deque[SampleBlock] = field(default_factory=lambda: deque(maxlen=CANDIDATE_BUFFER))
    run: int = 0                    # consecutive blocks in the run (may exceed the buffer)
    others_at_start: int = 0        # station's accepted-block count on other channels at start

    def continues(self, block: SampleBlock) -> bool:
        if not self.blocks:
            return False
        last = self.blocks[-1]
        return (block.seq == (last.seq + 1) % 2 ** 32 and block.period_ns == last.period_ns
                and abs(block.t0_ns - last.end_ns) <= min(T0_WINDOW_S * 1e9, last.n * last.period_ns / 2))


@dataclass
class GateResult:
    """What one block did: the blocks now ready in order, gaps declared, and whether (and why)
    the block was rejected; ``resynced``: the channel moved to a new stream."""

    ready: list[SampleBlock] = field(default_factory=list)
    gaps: list[Gap] = field(default_factory=list)
    rejected: str | None = None
    resynced: bool = False
    dropped: int = 0                # candidate blocks pushed out of the bounded buffer


class ChannelGate:
    """The gate of one channel, wrapping that channel's :class:`StreamTracker`."""

    def __init__(self, tracker: StreamTracker) -> None:
        self.tracker = tracker
        self.period_ns: int | None = None
        self.duration_ns: int | None = None
        self.rejected: dict[str, int] = dict.fromkeys(REASONS, 0)
        self.resyncs = 0
        self.candidate_dropped = 0
        self._cand = Candidate()

    def stats(self) -> dict[str, int]:
        """Counters for the diagnostics (``implausible_<reason>``, resyncs, dropped)."""
        d = {f"implausible_{k}": v for k, v in self.rejected.items()}
        d["resyncs"] = self.resyncs
        d["candidate_dropped"] = self.candidate_dropped
        return d

    def why_implausible(self, block: SampleBlock, station_ref_ns: int | None) -> str | None:
        """The reason ``block`` cannot belong to this channel's current stream, or None."""
        tr = self.tracker
        if tr.expected is None or self.period_ns is None or self.duration_ns is None:
            if station_ref_ns is not None and abs(block.t0_ns - station_ref_ns) > FIRST_WINDOW_S * 1e9:
                return "t0_far_from_station"
            return None
        d = seq_diff(block.seq, tr.expected)
        if d < -MAX_BEHIND:
            return "seq_behind"
        if d > MAX_SEQ_JUMP or d * self.duration_ns > MAX_GAP_S * 1e9:
            return "seq_jump"
        if abs(block.period_ns - self.period_ns) > PERIOD_TOLERANCE * self.period_ns:
            return "period_change"
        last_end = tr.last_end_ns
        if last_end is not None:
            implied = last_end + d * self.duration_ns
            tol = min(T0_WINDOW_S * 1e9, self.duration_ns / 2) + T0_WINDOW_PPM * 1e-6 * abs(d) * self.duration_ns
            if abs(block.t0_ns - implied) > tol:
                return "t0_window"
        return None          # d < 0: the tracker counts it, a duplicate or a late block

    def push(self, block: SampleBlock, station_ref_ns: int | None, others_accepted: int,
             has_others: bool) -> GateResult:
        """One block of this channel.  ``station_ref_ns``: the other channels' time (None when
        none has data); ``others_accepted``: blocks accepted so far on the other channels."""
        res = GateResult()
        reason = self.why_implausible(block, station_ref_ns)
        if reason is None:
            if self._cand.blocks:       # an empty candidate is a fresh one: not rebuilt per block
                self._cand = Candidate()
            self._accept(block, res)
            return res
        self.rejected[reason] += 1
        res.rejected = reason
        cand = self._cand
        if not cand.continues(block):
            cand = self._cand = Candidate(others_at_start=others_accepted)
        if len(cand.blocks) == CANDIDATE_BUFFER:
            self.candidate_dropped += 1
            res.dropped = 1
        cand.blocks.append(block)
        cand.run += 1
        if cand.run >= RESYNC_BLOCKS and (not has_others
                                          or others_accepted - cand.others_at_start >= RESYNC_BLOCKS):
            self._resync(res)
        return res

    def _accept(self, block: SampleBlock, res: GateResult) -> None:
        ready, gaps = self.tracker.push(block)
        res.ready += ready
        res.gaps += gaps
        if self.period_ns is None or ready:
            self.period_ns = block.period_ns
            self.duration_ns = max(block.n * block.period_ns, 1)

    def _resync(self, res: GateResult) -> None:
        """Take the candidate stream: what the old stream still holds is released, the jump is
        a gap, and the candidate's held blocks are processed in order."""
        blocks = list(self._cand.blocks)
        self._cand = Candidate()
        self.resyncs += 1
        ready, gaps = self.tracker.restart(blocks[0])
        res.ready += ready
        res.gaps += gaps
        res.resynced = True
        self.period_ns = None
        for blk in blocks:
            self._accept(blk, res)
