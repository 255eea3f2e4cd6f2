"""Tailgating: a vehicle whose time gap to the one ahead in its lane is below the threshold.

The time gap is from the rear of the vehicle ahead to the front of this one, both at the lane's
reference line: ``gap = t_front - (t_front_ahead + length_ahead / v_ahead)``, with the measured
length of the vehicle ahead (its loop occupancy times speed) or, without a loop, its wheelbase
plus :data:`OVERHANG_M`.  Threshold: the limits file's ``[headway] min_gap_s`` (default 0.9 s:
the German fine schedule's "less than 5/10 of half the speedometer reading", i.e. a distance
in metres below ``0.5 * 0.5 * v_kmh``, which is 0.9 s at any speed), applied only above
``min_speed_kmh`` (queues are not tailgating).

The vehicle ahead is the lane's latest record *in time* before this one, not the last one
published: a lane publishes a record that waits for its neighbours (one-sided, a straddler's
half) after the complete ones behind it, and a gap to a vehicle that came later would be
negative.  (A record published before the one ahead of it is compared with the vehicle before
that one: the flag errs towards none.)
"""
from __future__ import annotations

from bisect import bisect_left, insort
from typing import Any

from .limits import HeadwaySettings

#: front and rear overhang together, m, when a vehicle's length is not measured (no loop):
#: about a car's (0.9 m front, 0.8 m rear); a longer vehicle gets a shorter gap than it has,
#: i.e. the flag errs towards tailgating for trucks without a loop
OVERHANG_M = 1.7
#: records remembered per lane for finding the vehicle ahead (bounded: a record is published
#: at most a hold of the cross-lane step after the ones behind it)
HISTORY = 64


def rear_time_s(rec: dict[str, Any]) -> float:
    """When the rear of the vehicle of ``rec`` crossed the lane's reference line (site time)."""
    v = float(rec["speed_mps"])
    length = rec.get("length_m")
    if length is None or length <= 0:
        length = float(sum(rec["axle_spacings_m"])) + OVERHANG_M
    return float(rec["time"]) + (float(length) / v if v > 0 else 0.0)


class HeadwayCheck:
    """Flags ``tailgating`` on the records of one station, lane by lane."""

    def __init__(self, settings: HeadwaySettings):
        self.settings = settings
        #: lane -> (front time, rear time) of its recent records, in time order
        self._seen: dict[int, list[tuple[float, float]]] = {}

    def apply(self, rec: dict[str, Any]) -> float | None:
        """Add ``tailgating`` to ``rec["flags"]`` when it follows too closely; the time gap (s),
        or None when no earlier vehicle of its lane is known."""
        lane = int(rec["lane"])
        t = float(rec["time"])
        seen = self._seen.setdefault(lane, [])
        k = bisect_left(seen, (t, float("-inf")))
        prev = max((r for _, r in seen[:k]), default=None)
        insort(seen, (t, rear_time_s(rec)))
        if len(seen) > HISTORY:
            del seen[0]
        if prev is None:
            return None
        gap = t - prev
        fast = float(rec["speed_mps"]) * 3.6 >= self.settings.min_speed_kmh
        if fast and gap < self.settings.min_gap_s and "tailgating" not in rec["flags"]:
            rec["flags"] = sorted([*rec["flags"], "tailgating"])
        return gap
