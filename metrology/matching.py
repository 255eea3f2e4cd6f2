"""Pair station records with truth vehicles (contract: same lane, or the next lane for a lane
changer or straddler, |time difference| < 0.5 s).

Why nearest-first and one-to-one: two vehicles close together in a lane can both fall inside
each other's window.  Taking candidate pairs in order of increasing time difference and using
each record and each truth vehicle at most once gives the assignment a person would make, is
deterministic (ties broken by record then truth index), and never counts one truck twice.
Unpaired truth vehicles are *missed*, unpaired records are *phantom*.
"""
from __future__ import annotations

import bisect
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass

from metrology.vehicles import Vehicle

WINDOW_S = 0.5


@dataclass(frozen=True)
class Matching:
    """Index pairs ``(record, truth)`` sorted by truth time, and the unpaired indices."""

    pairs: list[tuple[int, int]]
    missed: list[int]
    phantom: list[int]


#: truth labels whose vehicle may be recorded in the lane next to its own (contract.md)
CROSS_LANE_LABELS = frozenset({"lane_change", "straddle"})


def match(records: Sequence[Vehicle], truth: Sequence[Vehicle],
          window_s: float = WINDOW_S) -> Matching:
    """One-to-one, nearest-first matching within ``window_s`` (strict) in the same lane, or in
    an adjacent lane for a truth vehicle labelled ``lane_change`` or ``straddle``."""
    by_lane: dict[int, list[tuple[float, int]]] = defaultdict(list)
    for j, t in enumerate(truth):
        by_lane[t.lane].append((t.time, j))
    for lane in by_lane.values():
        lane.sort()
    times = {lane: [t for t, _ in v] for lane, v in by_lane.items()}

    candidates: list[tuple[float, int, int]] = []
    for i, r in enumerate(records):
        for ln in (r.lane, r.lane - 1, r.lane + 1):
            lane_truth = by_lane.get(ln)
            if not lane_truth:
                continue
            ts = times[ln]
            k = bisect.bisect_left(ts, r.time - window_s)
            while k < len(ts) and ts[k] < r.time + window_s:
                dt = abs(ts[k] - r.time)
                j = lane_truth[k][1]
                # the contract: a lane changer or straddler may be recorded in the next lane
                if dt < window_s and (ln == r.lane or CROSS_LANE_LABELS & set(truth[j].labels)):
                    candidates.append((dt, i, j))
                k += 1
    candidates.sort()

    used_r: set[int] = set()
    used_t: set[int] = set()
    pairs: list[tuple[int, int]] = []
    for _, i, j in candidates:
        if i in used_r or j in used_t:
            continue
        used_r.add(i)
        used_t.add(j)
        pairs.append((i, j))
    pairs.sort(key=lambda p: (truth[p[1]].time, p[1]))
    missed = [j for j in range(len(truth)) if j not in used_t]
    phantom = [i for i in range(len(records)) if i not in used_r]
    return Matching(pairs, missed, phantom)
