"""CANopen time objects on the site's CAN buses (CiA 301), and the station's pairing of them.

Why: boards reached over CAN take the time master's SYNC the way CANopen devices do, so the
sync reports of those boards travel as real CAN frames (``wim.dbc``), not as emulator-only JSON.
Per SYNC cycle (docs/clocks.md):

* ``Sync`` (COB-ID 80h): the time master's SYNC, with its counter 1..240 (CiA 301 §7.2.5:
  the counter starts at 1 and returns to 1 after the overflow value of object 1019h);
* ``SyncStamp`` (0C0h): the master's time stamp of that SYNC (object 1013h semantics: the
  producer's clock when the SYNC was sent; here u64 ns since the Unix epoch, not 1013h's u32 µs,
  which wraps every 71.6 min) with the SYNC's counter;
* ``SyncLatch_Nnn`` (0C0h + node): board nn's clock latched when that SYNC arrived;
* ``Time`` (100h, about once a second): CANopen TIME, a TIME_OF_DAY (ms after midnight in 28
  bits, 4 reserved bits, days since 1984-01-01 in 16 bits).

:class:`SyncPairer` (station side) pairs each board's latch with the master's stamp of the same
counter and makes the sync report ``{"board", "kind": "sync", "seq", "master_ns", "board_ns"}``
of :mod:`protocols.clock_sync`, so the station's ``station.sync`` sees CAN boards as any other.
Its buffers are bounded; latches that never meet their stamp, and stamps or latches that come
after their partner was given up, are counted, never silently lost.
"""
from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any

from protocols.clock_sync import STREAM

#: the SYNC counter's overflow value (object 1019h): counters run 1..SYNC_COUNTER_MAX
SYNC_COUNTER_MAX = 240
#: the CANopen epoch of TIME_OF_DAY, as ns since the Unix epoch (1984-01-01T00:00:00Z)
EPOCH_1984_NS = 441_763_200 * 1_000_000_000
DAY_NS = 86_400 * 1_000_000_000
MS_NS = 1_000_000


def next_sync_counter(counter: int) -> int:
    """The counter of the SYNC after one with ``counter`` (0: none sent yet): 1..240, then 1."""
    return 1 if counter >= SYNC_COUNTER_MAX or counter < 1 else counter + 1


def time_of_day(t_ns: int) -> dict[str, int]:
    """The ``Time`` frame's signals for a Unix time in ns (TIME_OF_DAY, ms resolution, truncated)."""
    since = t_ns - EPOCH_1984_NS
    if not 0 <= since < (1 << 16) * DAY_NS:
        raise ValueError(f"time {t_ns} ns is outside TIME_OF_DAY's range (1984-01-01 + 65536 days)")
    days, rest = divmod(since, DAY_NS)
    return {"Ms": rest // MS_NS, "Days": days}


def time_of_day_ns(ms: int, days: int) -> int:
    """Unix time in ns of a TIME_OF_DAY."""
    return EPOCH_1984_NS + days * DAY_NS + ms * MS_NS


@dataclass
class _Latch:
    counter: int
    board_ns: int


@dataclass
class SyncPairer:
    """Latches of the boards of one bus paired with the master's stamps, by SYNC counter.

    ``boards``: node -> board (sensor) id, from the site's node plan; a latch from a node not in
    it is named ``<bus>/N<nn>`` (counted by the station as an unknown board).  ``keep`` bounds
    both buffers: the stamps of the last ``keep`` SYNCs, and per node its last ``keep`` latches
    without a stamp.  At 4 SYNCs a second, 16 of them cover 4 s; the counter repeats only after
    240 SYNCs (60 s), so a stale latch never meets the stamp of a later SYNC with its counter.
    """

    bus: str
    boards: dict[int, str] = field(default_factory=dict)
    keep: int = 16
    stamps: OrderedDict[int, int] = field(default_factory=OrderedDict)       # counter -> master ns
    waiting: dict[int, OrderedDict[int, int]] = field(default_factory=dict)  # node -> counter -> board ns
    seq: dict[int, int] = field(default_factory=dict)
    stats: dict[str, int] = field(default_factory=lambda: {
        "syncs": 0, "stamps": 0, "latches": 0, "times": 0, "pairs": 0, "unmatched_latches": 0,
        "late_latches": 0, "late_stamps": 0, "duplicates": 0, "sync_counter_gaps": 0})
    last_sync_counter: int = 0
    last_time_ns: int | None = None
    _given_up: OrderedDict[tuple[int, int], None] = field(default_factory=OrderedDict)   # (node, counter)
    _evicted: OrderedDict[int, None] = field(default_factory=OrderedDict)                 # stamps given up

    def on_sync(self, counter: int) -> None:
        """A SYNC seen on the bus (its counter is checked for gaps: lost SYNCs)."""
        self.stats["syncs"] += 1
        if self.last_sync_counter and counter != next_sync_counter(self.last_sync_counter):
            self.stats["sync_counter_gaps"] += 1
        self.last_sync_counter = counter

    def on_time(self, ms: int, days: int) -> None:
        self.stats["times"] += 1
        self.last_time_ns = time_of_day_ns(ms, days)

    def on_stamp(self, counter: int, master_ns: int) -> list[dict[str, Any]]:
        """The master's stamp of SYNC ``counter``: the reports of the latches that waited for it."""
        self.stats["stamps"] += 1
        if counter in self.stamps:
            # the same counter again: a new SYNC cycle (counters repeat every 240): the new one wins
            del self.stamps[counter]
        self.stamps[counter] = master_ns
        self._evicted.pop(counter, None)
        while len(self.stamps) > self.keep:
            c, _ = self.stamps.popitem(last=False)
            self._evicted[c] = None
            while len(self._evicted) > 4 * self.keep:
                self._evicted.popitem(last=False)
        out = []
        for node, held in self.waiting.items():
            board_ns = held.pop(counter, None)
            if board_ns is not None:
                out.append(self._report(node, master_ns, board_ns))
        for key in [k for k in self._given_up if k[1] == counter]:
            self.stats["late_stamps"] += 1       # a latch of this SYNC was given up before its stamp came
            del self._given_up[key]
        return out

    def on_latch(self, node: int, counter: int, board_ns: int) -> list[dict[str, Any]]:
        """Board ``node``'s latch of SYNC ``counter``: its report if the stamp is in, else held."""
        self.stats["latches"] += 1
        master_ns = self.stamps.get(counter)
        if master_ns is not None:
            return [self._report(node, master_ns, board_ns)]
        if counter in self._evicted:          # its stamp came and was given up: too late to pair
            self.stats["late_latches"] += 1
            return []
        held = self.waiting.setdefault(node, OrderedDict())
        if counter in held:
            self.stats["duplicates"] += 1
        held[counter] = board_ns
        while len(held) > self.keep:
            c, _ = held.popitem(last=False)
            self.stats["unmatched_latches"] += 1
            self._given_up[(node, c)] = None
            while len(self._given_up) > 4 * self.keep:
                self._given_up.popitem(last=False)
        return []

    def _report(self, node: int, master_ns: int, board_ns: int) -> dict[str, Any]:
        seq = self.seq.get(node, -1) + 1
        self.seq[node] = seq
        self.stats["pairs"] += 1
        board = self.boards.get(node, f"{self.bus}/N{node:02d}")
        return {"board": board, "kind": "sync", "seq": seq, "master_ns": master_ns, "board_ns": board_ns}

    def snapshot(self) -> dict[str, Any]:
        """Counts for diagnostics; ``held`` is what waits for a stamp now (bounded)."""
        return {**self.stats, "held": sum(len(h) for h in self.waiting.values())}


__all__ = ["STREAM", "SYNC_COUNTER_MAX", "SyncPairer", "next_sync_counter", "time_of_day", "time_of_day_ns"]
