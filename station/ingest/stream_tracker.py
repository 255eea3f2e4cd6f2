"""Per-channel sequence tracking: gaps, duplicates and reordering, with a bounded reorder buffer.

Blocks of one channel must be processed in sequence order.  A block that arrives early waits
(at most ``reorder_blocks`` of them per channel); when more are waiting, or at the end of the
stream, the missing sequence numbers are declared lost and counted as a gap.  A block that
arrives after its slot was declared lost is counted as ``late`` and dropped; a sequence number
seen twice is a ``duplicate``; a block that fills a hole in time is ``reordered``.  Nothing is
dropped without being counted.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import ClassVar

from protocols.payloads.sample_block import SampleBlock

SEQ_MOD = 2 ** 32


def seq_diff(a: int, b: int) -> int:
    """Signed distance from ``b`` to ``a`` modulo 2**32 (wrap-safe)."""
    d = (a - b) % SEQ_MOD
    return d - SEQ_MOD if d >= SEQ_MOD // 2 else d


@dataclass
class StreamStats:
    received: int = 0
    processed: int = 0
    gaps: int = 0              # gap events
    lost_blocks: int = 0       # blocks declared lost
    duplicates: int = 0
    reordered: int = 0
    late: int = 0
    rejected: int = 0          # payloads that did not decode (counted by the station)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Gap:
    first_seq: int
    count: int
    t_from_ns: int | None      # end of the last block before the gap
    t_to_ns: int | None        # start of the first block after it (None at the end of stream)


@dataclass
class StreamTracker:
    #: take the in-order shortcut of :meth:`push` (False: the reference, every block through
    #: the pending map and :meth:`_release`)
    fast: ClassVar[bool] = True
    reorder_blocks: int = 8
    expected: int | None = None
    pending: dict[int, SampleBlock] = field(default_factory=dict)
    stats: StreamStats = field(default_factory=StreamStats)
    last_end_ns: int | None = None
    _lost: deque[int] = field(default_factory=lambda: deque(maxlen=1024))

    def push(self, block: SampleBlock) -> tuple[list[SampleBlock], list[Gap]]:
        """Accept one block; return the blocks now ready, in order, and any gaps declared."""
        self.stats.received += 1
        if self.expected is None:
            self.expected = block.seq
        d = seq_diff(block.seq, self.expected)
        if d < 0:
            if block.seq in self._lost:
                self.stats.late += 1
            else:
                self.stats.duplicates += 1
            return [], []
        if block.seq in self.pending:
            self.stats.duplicates += 1
            return [], []
        if self.fast and block.seq == self.expected and not self.pending:
            # the usual case, the expected block with none waiting: what _release does with it
            self.stats.processed += 1
            self.last_end_ns = block.end_ns
            self.expected = (self.expected + 1) % SEQ_MOD
            return [block], []
        if d == 0 and self.pending:
            self.stats.reordered += 1
        self.pending[block.seq] = block
        return self._release(force=False)

    def _release(self, force: bool) -> tuple[list[SampleBlock], list[Gap]]:
        ready: list[SampleBlock] = []
        gaps: list[Gap] = []
        while self.pending:
            assert self.expected is not None
            blk = self.pending.pop(self.expected, None)
            if blk is not None:
                ready.append(blk)
                self.stats.processed += 1
                self.last_end_ns = blk.end_ns
                self.expected = (self.expected + 1) % SEQ_MOD
                continue
            if not force and len(self.pending) <= self.reorder_blocks:
                break
            exp = self.expected
            nxt = min(self.pending, key=lambda s: seq_diff(s, exp))
            missing = seq_diff(nxt, self.expected)
            gaps.append(Gap(self.expected, missing, self.last_end_ns, self.pending[nxt].t0_ns))
            self.stats.gaps += 1
            self.stats.lost_blocks += missing
            self._lost.extend((self.expected + i) % SEQ_MOD for i in range(min(missing, 1024)))
            self.expected = nxt
        return ready, gaps

    def restart(self, first: SampleBlock) -> tuple[list[SampleBlock], list[Gap]]:
        """The channel's stream starts again at ``first`` (a rebooted board, an outage longer
        than the plausible window: station.ingest.gate decides): what is pending is released,
        and the jump is one gap (``count``: the blocks skipped when the stream moved forward,
        0 when it restarted behind).  ``first`` itself is then pushed as usual."""
        ready, gaps = self._release(force=True)
        if self.expected is not None:
            skipped = (first.seq - self.expected) % SEQ_MOD
            count = skipped if skipped < SEQ_MOD // 2 else 0
            gaps.append(Gap(self.expected, count, self.last_end_ns, first.t0_ns))
            self.stats.gaps += 1
            self.stats.lost_blocks += count
        self.expected = first.seq
        self._lost.clear()
        return ready, gaps

    def finish(self, last_seq: int | None = None) -> tuple[list[SampleBlock], list[Gap]]:
        """End of stream: release everything, declaring what is still missing lost."""
        ready, gaps = self._release(force=True)
        if last_seq is not None and self.expected is not None:
            missing = seq_diff((last_seq + 1) % SEQ_MOD, self.expected)
            if missing > 0:
                gaps.append(Gap(self.expected, missing, self.last_end_ns, None))
                self.stats.gaps += 1
                self.stats.lost_blocks += missing
                self.expected = (last_seq + 1) % SEQ_MOD
        return ready, gaps
