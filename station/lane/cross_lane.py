"""Vehicles that do not keep to one lane: straddlers and lane changes across the array.

Each lane's processor sees only its own sensors, so a vehicle on the lane line gives two
one-sided vehicles (its left wheels on one lane's right half-sensors, its right wheels on the
next lane's left half-sensors, at the same times), and a vehicle changing lanes over the
array gives axles on one lane's first row that find no partner there and second-row axles in
the next lane that no first-row axle claims.  This module looks across adjacent lanes (lanes
lie side by side in index order, the lower index to the left, as in the site frame) and makes
one record per vehicle:

* **straddle**: two records of adjacent lanes with the same axle count, both one-sided on the
  sides that face each other, whose axles cross the first row at the same times (within the
  wheel pairing distance at their speed), are merged into one record, in the lane whose loop
  saw more of the vehicle (the larger presence peak; the lower index without loops), flagged
  ``straddle``;
* **lane change**: first-row axles of a lane that no second-row axle of the lane matched (so
  no record) are matched, like within a lane, against the second-row axles the adjacent lane
  left unmatched; the vehicle's record is in the first row's lane (where its front was first),
  flagged ``lane_change``;
* a record that is one-sided on the half facing an adjacent lane while that lane has unclaimed
  axles on the same row at the same times (the vehicle across the line on some rows only) is
  flagged ``lane_change`` too, when some axle's wheel was across at the first row and not at
  the last or the reverse (a wheel that changed lanes between the rows), or when this shows on
  at least two axle crossings and half the axles (else it is wander, flagged ``off_sensor``
  by the lane).  The neighbour's print must be a wheel's, at least 1/GHOST_RATIO of the
  vehicle's median print, not crosstalk.

* **stray wheels**: a one-sided record of a lane whose every axle crosses together with an
  axle of the adjacent lane's vehicle that lacks the facing wheel there is that vehicle's wheel
  that wandered past its cable's end onto the next lane's (wheel paths wander 0.3 m, a truck's
  track is 2 m wide): put back into its vehicle's record, flagged ``off_sensor``;
* **crosstalk**: a one-sided record every one of whose wheel hits coincides (same row, within
  the pairing distance) with a hit at least :data:`GHOST_RATIO` times larger on the facing half
  of an adjacent lane's vehicle is that vehicle's wheels felt through the pavement by the
  cable beside them (piezo crosstalk falls off over about a metre past a cable's end,
  docs/boards.md): it is dropped and counted (``crosstalk_rejected``), never an axle; when the
  coincident hit is not that much larger, the one-sided record is the rest of a neighbour's
  wheel that ran over both cables' ends (already in that vehicle's record): dropped and
  counted (``split_wheels_dropped``).

Records that are complete on both sides of every row go straight through; only one-sided
ones wait, until the adjacent lanes have decided everything up to ``HOLD_S`` after them (a
no-presence group is closed up to 8 s after its last axle), so the result does not depend on
when the pipeline happens to call.
"""
from __future__ import annotations

import statistics
from bisect import insort
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

from station.classify.limits import Limits
from station.classify.scheme import Scheme

from .layout import LaneLayout
from .matching import AxlePassage, choose_lag
from .processor import PAIR_DISTANCE_M, LaneProcessor
from .pulse_shape import lag_prior
from .record_builder import RecordBuilder, Unweighable, VehicleEvidence
from .rows import RowAxle

#: the flags of a record that may be one vehicle's part (held for the adjacent lanes)
ONE_SIDED_FLAGS = frozenset({"off_sensor", "single_track"})
#: how long after its last axle a one-sided record waits for the adjacent lanes, s
HOLD_S = 9.0
#: held records of adjacent lanes this close in time (s) are judged together: beyond the
#: wheel pairing reach at the 0.5 m/s floor of :func:`_pairs` (0.7 s)
CLUSTER_S = 1.0
#: a hit this many times smaller than a coincident one beside it is crosstalk (a cable's
#: coupling to a wheel beyond its end is at most ~0.1, sim_hw/boards/lateral.py, docs/boards.md)
GHOST_RATIO = 4.0
#: how far back the row axles of decided records are kept for the crosstalk test, s of data
RECENT_S = 3 * HOLD_S
RECENT_MAX = 4096


@dataclass
class _Held:
    lane: int
    record: dict[str, Any]
    evidence: VehicleEvidence
    t_last: float


@dataclass
class CrossLaneStats:
    straddles_merged: int = 0
    lane_changes_built: int = 0
    lane_changes_flagged: int = 0
    crosstalk_rejected: int = 0
    strays_merged: int = 0
    split_wheels_dropped: int = 0
    shadow_axles_dropped: int = 0       # a neighbour's wheels taken out of a record of this lane

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


def _judging_order(h: _Held) -> tuple[float, int]:
    """Held records are kept, and judged, in the order of their vehicles' times (then lanes),
    not in the order the lanes happened to hand them over: that follows how far each lane's
    frontier had got."""
    return (h.evidence.passages[0].first.t_s, h.lane)


def _rows(p: AxlePassage) -> list[RowAxle]:
    return [p.first] + ([p.second] if p.second is not None else []) + list(p.others.values())


def _shadow_of(kinds: list[str | None]) -> str | None:
    """What a held record is from what each of its axles is (CrossLane._passage_shadow): a
    neighbour's ``crosstalk`` or ``split_wheel`` (the latter if any axle is) only if every axle
    is one, else None (a vehicle)."""
    if any(k is None for k in kinds):
        return None
    return "split_wheel" if "split_wheel" in kinds else "crosstalk"


def _facing(lane: int, other: int) -> str:
    """The side of ``lane`` that faces ``other`` (lower index to the left)."""
    return "right" if other > lane else "left"


def _pairs(a: list[AxlePassage], b: list[AxlePassage], v: float) -> list[tuple[int, int]] | None:
    """Axles of ``a`` and ``b`` that cross the first row together (index pairs, in order), if
    every axle of the shorter list has its partner; else None."""
    tol = max(0.015, PAIR_DISTANCE_M / max(v, 0.5))
    out = []
    j = 0
    for i, x in enumerate(a):
        while j < len(b) and b[j].first.t_s < x.first.t_s - tol:
            j += 1
        if j < len(b) and abs(b[j].first.t_s - x.first.t_s) <= tol:
            out.append((i, j))
            j += 1
    return out if out and len(out) == min(len(a), len(b)) else None


@dataclass
class CrossLane:
    lanes: dict[int, LaneProcessor]
    scheme: Scheme
    limits: Limits
    calibration: Any = None
    stats: CrossLaneStats = field(default_factory=CrossLaneStats)

    def __post_init__(self) -> None:
        self._held: list[_Held] = []
        self._order = sorted(self.lanes)
        #: row axles of each lane's decided records, for the crosstalk test (bounded)
        self._recent: dict[int, deque[RowAxle]] = {n: deque(maxlen=RECENT_MAX) for n in self.lanes}

    def _remember(self, lane: int, ev: VehicleEvidence) -> None:
        q = self._recent[lane]
        for p in ev.passages:
            q.extend(_rows(p))
        newest = max((r.t_s for r in q), default=0.0)
        while q and q[0].t_s < newest - RECENT_S:
            q.popleft()

    def _neighbours(self, lane: int) -> list[int]:
        k = self._order.index(lane)
        return [self._order[j] for j in (k - 1, k + 1) if 0 <= j < len(self._order)]

    # -- records ------------------------------------------------------------------------------
    def take(self, lane: int, records: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Records of ``lane`` just built: the complete ones back at once, one-sided ones held."""
        lp = self.lanes[lane]
        out = []
        for rec in records:
            ev = lp.evidence.pop(rec["vehicle_id"], None)
            # one-sided records wait: a wheel off its sensor, or a single track (a motorcycle,
            # or a straddler's wheels on this lane's half: the neighbour's record tells)
            if len(self._order) < 2 or ev is None or not ONE_SIDED_FLAGS & set(rec["flags"]):
                if ev is not None and len(self._order) > 1:
                    self._remember(lane, ev)
                out.append(rec)
                continue
            t_last = max(r.t_s for p in ev.passages for r in _rows(p))
            insort(self._held, _Held(lane, rec, ev, t_last), key=_judging_order)
        lp.evidence.clear()
        return out

    def _ready(self, lane: int, t: float, final: bool) -> bool:
        return final or all(self.lanes[n].frontier > t + HOLD_S for n in self._neighbours(lane))

    def _cluster_ready(self, h: _Held, final: bool) -> bool:
        """``h`` is ready, and so is every held record of an adjacent lane within the pairing
        reach of it: records that may be one vehicle's parts, or a vehicle and its shadow, are
        judged in one pass, in time order, whichever lane decided first.  (Judged alone, a
        record could be released before the neighbour's part its tests look for was ready;
        which came first followed how far each lane's frontier had got.)"""
        if final:
            return True
        if not self._ready(h.lane, h.t_last, final):
            return False
        t0 = h.evidence.passages[0].first.t_s - CLUSTER_S
        t1 = h.t_last + CLUSTER_S
        return all(self._ready(o.lane, o.t_last, final) for o in self._held
                   if o is not h and o.lane in self._neighbours(h.lane)
                   and o.t_last >= t0 and o.evidence.passages[0].first.t_s <= t1)

    def release(self, final: bool = False) -> list[dict[str, Any]]:
        """Decide what can be decided: lane changes of unmatched first-row axles, straddles
        and flags of held records; return the records now final."""
        out = self._lane_changes(final)
        used: set[int] = set()
        for h in self._held:
            if id(h) in used:
                continue
            if not self._cluster_ready(h, final):
                continue
            used.add(id(h))
            kinds = [self._passage_shadow(h, p) for p in h.evidence.passages]
            own = self._strip_shadows(h, kinds)
            if own is not h:            # rebuilt from its own axles, every one two-sided
                if not ONE_SIDED_FLAGS & set(own.record["flags"]):
                    self._remember(own.lane, own.evidence)
                    out.append(own.record)
                    continue
                h, kinds = own, [None]
            shadow = _shadow_of(kinds)
            if shadow is not None:
                if shadow == "crosstalk":
                    self.stats.crosstalk_rejected += 1
                else:
                    self.stats.split_wheels_dropped += 1
                self.lanes[h.lane].notes.append((h.evidence.passages[0].first.t_s,
                                                 f"lane {h.lane}: {len(h.evidence.passages)}-axle {shadow.replace('_', ' ')} "
                                                 "of the next lane's vehicle dropped"))
                continue
            partner = next((o for o in self._held if id(o) not in used and o.lane in self._neighbours(h.lane)
                            and self._straddles(h, o)), None)
            host = None if partner is not None else next(
                (o for o in self._held if id(o) not in used and o.lane in self._neighbours(h.lane)
                 and (self._strays(h, o) or self._strays(o, h))), None)
            if host is not None:
                used.add(id(host))
                guest, home = (h, host) if self._strays(h, host) else (host, h)
                merged = self._merge(guest, home, stray=True)
                if merged is not None:
                    out.append(merged)
                    continue
                out.extend([self._flag_partial(h), self._flag_partial(host)])
                continue
            if partner is not None:
                used.add(id(partner))
                merged = self._merge(h, partner)
                if merged is not None:
                    out.append(merged)
                    continue
                out.extend([h.record, partner.record])
                continue
            out.append(self._flag_partial(h))
        self._held = [h for h in self._held if id(h) not in used]
        return out

    def _passage_shadow(self, h: _Held, p: AxlePassage) -> str | None:
        """What axle ``p`` of ``h`` is if every hit of it coincides with a hit on the facing half
        of a neighbour's decided vehicle (released, or held here itself): ``crosstalk`` (that
        hit :data:`GHOST_RATIO` times larger) or ``split_wheel`` (the neighbour's wheel over both
        cables' ends: the neighbour's record has the wheel, so this remainder is no wheel of
        ours); else None.  A record all of whose axles are is no vehicle (:func:`_shadow_of`)."""
        L = self.lanes[h.lane].layout
        tol = max(0.015, PAIR_DISTANCE_M / max(h.record["speed_mps"], 0.5))
        kind = "crosstalk"
        for r in _rows(p):
            sides = r.sides(L)
            if len(sides) != 1 or not r.hits:
                return None
            side = next(iter(sides))
            area = max(hit.area_ns for hit in r.hits.values())
            x = L.row_x[r.row]
            best = 0.0
            for n in self._neighbours(h.lane):
                if _facing(h.lane, n) != side:
                    continue
                Ln = self.lanes[n].layout
                face = _facing(n, h.lane)
                # a neighbour's axle counts only where it has both wheels already (then
                # this hit is the rest of one of them); a straddler's other half has only
                # the facing wheel, and is a partner, not a shadow.  Released and held
                # neighbours alike, so the verdict does not depend on which was judged first
                held_rows = [r2 for o in self._held if o.lane == n and o is not h
                             for p2 in o.evidence.passages for r2 in _rows(p2)]
                for q in [*self._recent[n], *held_rows]:
                    if len(q.sides(Ln)) != 2:
                        continue
                    if abs(Ln.row_x.get(q.row, float("nan")) - x) < 0.5 and abs(q.t_s - r.t_s) <= tol:
                        best = max([best] + [hit.area_ns for c, hit in q.hits.items()
                                             if c in Ln.sensors and Ln.sensors[c].side == face])
            if best <= 0:
                return None
            if best < GHOST_RATIO * area:
                kind = "split_wheel"
        return kind

    def _strip_shadows(self, h: _Held, kinds: list[str | None]) -> _Held:
        """``h`` without the axles that are a neighbour's shadow (``kinds``, per axle, from
        :meth:`_passage_shadow`) when
        some of its axles are and some are not: a vehicle of this lane whose presence also
        took in the wheels of a neighbour's vehicle wandering onto this lane's facing half,
        interleaved with its own axles.  Only when the axles left are seen on both sides on
        every row: a one-sided rest (a straddler's half beside the neighbour's car) is judged
        whole, by the straddle and shadow tests.  The record is rebuilt from its own axles (a
        new vehicle id), counted (``shadow_axles_dropped``); when nothing of it is a shadow, or
        everything (then it is dropped whole: :func:`_shadow_of`), ``h`` as it was."""
        ps = h.evidence.passages
        if all(k is None for k in kinds) or all(k is not None for k in kinds):
            return h
        keep = [p for p, k in zip(ps, kinds) if k is None]
        L = self.lanes[h.lane].layout
        if not all(len(r.sides(L)) == 2 for p in keep for r in _rows(p)):
            return h        # this lane's own vehicle is one-sided too (a straddler's half): judged whole
        ev = replace(h.evidence, passages=keep, side_of={})
        rec = self._build(h.lane, self.lanes[h.lane].layout, ev)
        if rec is None:
            return h
        n = len(ps) - len(keep)
        self.stats.shadow_axles_dropped += n
        self.lanes[h.lane].notes.append((ps[0].first.t_s, f"lane {h.lane}: {n} axle(s) of the next lane's vehicle "
                                                           f"taken out of {h.record['vehicle_id']} (now {rec['vehicle_id']})"))
        return _Held(h.lane, rec, ev, max(r.t_s for p in keep for r in _rows(p)))

    # -- straddlers ---------------------------------------------------------------------------
    def _straddles(self, a: _Held, b: _Held) -> bool:
        """Two held records of adjacent lanes that are one vehicle across the line: their
        axles cross together, each one-sided on the half facing the other there."""
        pairs = _pairs(a.evidence.passages, b.evidence.passages, a.record["speed_mps"])
        if pairs is None:
            return False
        L_a, L_b = self.lanes[a.lane].layout, self.lanes[b.lane].layout
        fa, fb = _facing(a.lane, b.lane), _facing(b.lane, a.lane)
        return all(a.evidence.passages[i].first.sides(L_a) == {fa} and b.evidence.passages[j].first.sides(L_b) == {fb}
                   for i, j in pairs)

    def _strays(self, a: _Held, b: _Held) -> bool:
        """``a`` is only wheels of ``b``'s vehicle that wandered onto the facing half of ``a``'s
        lane: each of ``a``'s axles crosses with one of ``b``'s that lacks exactly that side."""
        if len(a.evidence.passages) > len(b.evidence.passages):
            return False
        pairs = _pairs(a.evidence.passages, b.evidence.passages, b.record["speed_mps"])
        if pairs is None:
            return False
        L_a, L_b = self.lanes[a.lane].layout, self.lanes[b.lane].layout
        fa, fb = _facing(a.lane, b.lane), _facing(b.lane, a.lane)
        return all(a.evidence.passages[i].first.sides(L_a) == {fa} and fb not in b.evidence.passages[j].first.sides(L_b)
                   for i, j in pairs)

    def _merge(self, a: _Held, b: _Held, stray: bool = False) -> dict[str, Any] | None:
        """One record of a straddler from the two lanes' halves; with ``stray``, ``a`` is the
        wandered wheels of ``b``'s vehicle, put back into ``b``'s record (an ``off_sensor``
        vehicle, not a straddler)."""
        pa, pb = a.evidence.presence, b.evidence.presence
        if stray:
            host, guest = b, a
        else:
            host = a if (pa is not None and (pb is None or pa.peak >= pb.peak)) or (pa is None and pb is None
                                                                                   and a.lane < b.lane) else b
            guest = b if host is a else a
        L_h, L_g = self.lanes[host.lane].layout, self.lanes[guest.lane].layout
        layout = replace(L_h, sensors={**L_g.sensors, **L_h.sensors})
        left_lane = min(host.lane, guest.lane)
        hp, gp = host.evidence.passages, guest.evidence.passages
        pairs = _pairs(hp, gp, host.record["speed_mps"]) or []
        by_h = {i: j for i, j in pairs}
        paired_g = set(by_h.values())
        groups = [[x] + ([gp[by_h[i]]] if i in by_h else []) for i, x in enumerate(hp)]
        groups += [[y] for j, y in enumerate(gp) if j not in paired_g]
        groups.sort(key=lambda g: g[0].first.t_s)
        passages: list[AxlePassage] = []
        side_of: dict[tuple[int, str, str], str] = {}
        for g in groups:
            rows: dict[str, RowAxle] = {}
            for r in [r for x in g for r in _rows(x)]:
                cur = rows.setdefault(r.row, RowAxle(r.row, r.t_s, {}))
                cur.hits.update(r.hits)
            for r in rows.values():
                r.t_s = sum(h.t_s for h in r.hits.values()) / len(r.hits)
                if set(r.hits) & set(L_h.sensors) and set(r.hits) & set(L_g.sensors):
                    # one wheel in each lane: the lower-index (left) lane's is the left wheel
                    for ch in r.hits:
                        in_left = ch in (L_h.sensors if host.lane == left_lane else L_g.sensors)
                        side_of[(len(passages), r.row, ch)] = "left" if in_left else "right"
            first = rows.get(layout.rows[0])
            if first is None:
                return None
            second = rows.get(layout.rows[1])
            speed = next((x.speed_mps for x in g if x.speed_mps is not None), None)
            lag = layout.d_m / speed if speed else None
            others = {k: v for k, v in rows.items() if k not in layout.rows[:2]}
            passages.append(AxlePassage(first, second, others, lag, speed, max(x.support for x in g)))
        # the vehicle moved across: some axle or row was wholly in one lane
        # the vehicle moved across: some axle or row was seen in one lane only
        crossing = len(pairs) < max(len(hp), len(gp)) or any(
            not (set(r.hits) & set(L_h.sensors) and set(r.hits) & set(L_g.sensors))
            for p in passages for r in _rows(p))
        flags = (host.evidence.flags | guest.evidence.flags) - {"no_presence"}
        if stray:
            flags.add("off_sensor")
        else:
            flags.add("straddle")
            if crossing:
                flags.add("lane_change")
        ev = VehicleEvidence(passages, host.evidence.presence, flags,
                             host.evidence.faulty | guest.evidence.faulty, host.evidence.gap_ahead_m, side_of)
        rec = self._build(host.lane, layout, ev)
        if rec is not None:
            if stray:
                self.stats.strays_merged += 1
                rec["flags"] = sorted(set(rec["flags"]) | {"off_sensor"})
            else:
                self.stats.straddles_merged += 1
        return rec

    def _build(self, lane: int, layout: LaneLayout, ev: VehicleEvidence) -> dict[str, Any] | None:
        lp = self.lanes[lane]
        b = RecordBuilder(layout, lp.settings, self.scheme, self.limits, self.calibration)
        b.count = lp.builder.count
        try:
            rec = b.build(ev, lp.temperature_c)
        except Unweighable as exc:
            lp.notes.append((ev.passages[0].first.t_s, f"lane {lane}: cross-lane vehicle not weighed: {exc}"))
            return None
        lp.builder.count = b.count
        flags = set(rec["flags"])
        flags.discard("off_sensor")
        flags.discard("partial_on_sensor")
        rec["flags"] = sorted(flags | ({"off_sensor"} if any(None in w for w in rec["wheel_loads_kg"]) else set()))
        return rec

    # -- lane changes -------------------------------------------------------------------------
    def _flag_partial(self, h: _Held) -> dict[str, Any]:
        """A one-sided record whose missing side's axles went unclaimed in the adjacent lane at
        the same times: the vehicle was across the line on that row (a lane change)."""
        L = self.lanes[h.lane].layout
        v = h.record["speed_mps"]
        tol = max(0.015, PAIR_DISTANCE_M / max(v, 0.5))
        across = 0
        moved = False
        first, last = L.rows[0], L.rows[-1]
        # the size of this vehicle's wheel prints: a wheel of it over the line leaves one of
        # about that size in the neighbour's cable, crosstalk or a ghost much less
        prints = [hit.area_ns for p in h.evidence.passages for r in _rows(p) for hit in r.hits.values()]
        wheel = statistics.median(prints) if prints else 0.0
        for p in h.evidence.passages:
            over: dict[str, bool] = {}
            for r in _rows(p):
                # one-sided on the half facing a neighbour, whose facing half saw the other
                # wheel then (a wheel's print, no more than GHOST_RATIO times smaller than this
                # vehicle's): the vehicle was across the line on this row
                over[r.row] = any(r.sides(L) == {_facing(h.lane, n)}
                                  and self._wheel_near(n, _facing(n, h.lane), r, tol) * GHOST_RATIO >= wheel
                                  for n in self._neighbours(h.lane))
                across += over[r.row]
            # over the line at the first row and not the last, or the reverse: this axle's wheel
            # changed lanes between the rows (the truth's own definition of a lane change)
            moved = moved or (first in over and last in over and over[first] != over[last])
        # one wheel over the line on one row is wander (off_sensor) unless its axle moved
        # across; a lane change shows on several axles
        if moved or across >= max(2, len(h.evidence.passages) / 2):
            self.stats.lane_changes_flagged += 1
            h.record["flags"] = sorted(set(h.record["flags"]) | {"lane_change", "low_confidence"})
        self._remember(h.lane, h.evidence)      # decided: a later neighbour's shadow test sees it
        return h.record

    def _wheel_near(self, lane: int, side: str, r: RowAxle, tol: float) -> float:
        """The largest print on ``side`` of ``lane``'s unclaimed axles of ``r``'s row near its time (0: none)."""
        Ln = self.lanes[lane].layout
        return max((hit.area_ns for q in self.lanes[lane].unclaimed_near(r.row, r.t_s, tol)
                    for c, hit in q.hits.items() if c in Ln.sensors and Ln.sensors[c].side == side), default=0.0)

    def _lane_changes(self, final: bool) -> list[dict[str, Any]]:
        out = []
        for lane in self._order:
            lp = self.lanes[lane]
            keep = []
            for group in lp.unmatched_groups:
                t_last = group[-1].first.t_s + lp.t_max
                if not self._ready(lane, t_last - HOLD_S + 1.0, final):
                    keep.append(group)
                    continue
                rec = self._lane_change(lane, group)
                if rec is not None:
                    out.append(rec)
                else:
                    lp.archive(group)
            lp.unmatched_groups = keep
        return out

    def _lane_change(self, lane: int, group: list[AxlePassage]) -> dict[str, Any] | None:
        lp = self.lanes[lane]
        L = lp.layout
        for n in self._neighbours(lane):
            other = self.lanes[n]
            r1 = L.rows[1]
            cand = other.unclaimed(r1, group[0].first.t_s, group[-1].first.t_s + lp.t_max)
            if not cand:
                continue
            ft = [p.first.t_s for p in group]
            st = [c.t_s for c in cand]
            passages: list[AxlePassage] = []
            after = float("-inf")
            claimed: list[RowAxle] = []
            for p in group:
                hits = [h for h in p.first.hits.values() if not L.sensors[h.channel].area]
                prior = lag_prior(hits, L) if hits else None
                free = [c for c in cand if c not in claimed]
                j, lag, support = choose_lag(p.first.t_s, ft, st, L.d_m, L.v_min_mps, L.v_max_mps, L.max_vehicle_m,
                                             candidates=[c.t_s for c in free], after_t=after, prior=prior)
                if j is None or lag is None:
                    passages.append(p)
                    continue
                b = free[j]
                claimed.append(b)
                after = b.t_s
                passages.append(AxlePassage(p.first, b, {}, lag, L.d_m / lag, support))
            if not claimed:
                continue
            sensors = {ch: s for ch, s in L.sensors.items() if s.row == L.rows[0]}
            sensors.update({ch: s for ch, s in other.layout.sensors.items() if s.row != L.rows[0]})
            layout = replace(L, sensors=sensors)
            ev = VehicleEvidence(passages, None, {"lane_change"}, frozenset())
            rec = self._build(lane, layout, ev)
            if rec is not None:
                for b in claimed:
                    other.claim(b)
                self.stats.lane_changes_built += 1
                return rec
        return None
