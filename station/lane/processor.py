"""One lane's firmware state machine: hits and presences in, vehicle records out.

Everything is driven by the lane's *safe time* — the time before which every channel of the
lane has delivered all its hits and presences.  Decisions (pairing wheels, matching rows,
closing vehicles) are taken only for events far enough before the safe time that no later
event can change them.  The result is a deterministic function of the samples, whatever order
the transport delivered the channels' blocks in.
"""
from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from protocols.site_config import StationSettings
from station.triggers.presence import Presence
from station.triggers.pulse_detector import Hit

from .layout import LaneLayout
from .matching import (
    A_MAX_MPS2,
    MAX_AXLE_SPACING_M,
    AxlePassage,
    Horizon,
    choose_lag,
    drift_tolerance,
    lag_tolerance,
    match_other_row,
)
from .pulse_shape import (
    consistent_pair,
    lag_prior,
    plausible_wheel,
    pulse_acceleration,
    pulse_speed,
    speed_range,
)
from .record_builder import RecordBuilder, Unweighable, VehicleEvidence, stopped_between_rows
from .rows import RowAxle, pair_row_hits

PULSE_MARGIN_S = 0.25      # a wheel pulse ends within this after its centroid (>= min speed)
FAULT_MARGIN_S = 0.05      # a hit this close to a sensor fault is the fault's
SUPPORT_WINDOW_S = 4.0     # the longest vehicle at highway speed, for lag support
#: left and right wheels of one axle cross a row at most this far apart along travel, m (a
#: vehicle crabbing across the lane, a sensor laid a little skewed)
PAIR_DISTANCE_M = 0.35
#: how much longer than the pulses' lag prior a row-to-row lag may be (a vehicle that slowed
#: or stopped between the rows) and still be waited for
LAG_WAIT_FACTOR = 3.0
#: a standing wheel's pulse is cut by its detector after about this (PulseDetector.max_pulse_s
#: plus its guards); the wheel's hit, when it moves off, starts within this after the cut
STANDING_CUT_S = 1.5
#: rows of area sensors only (platforms) are matched down to this speed, m/s: without a
#: duration prior a longer lag window lets coincidences win
AREA_MIN_SPEED_MPS = 10 / 3.6
#: stood pairing (:meth:`LaneProcessor._stood_before`): the longest a vehicle may stand between
#: the rows (a red phase and the queue's start-up, s), the most axles it may have there, and
#: how far apart one wheel's peak forces on the two rows may be (the peak of a line sensor
#: narrower than the tyre print is the print's pressure over its width: independent of speed)
STOOD_MAX_S = 90.0
STOOD_MAX_AXLES = 4
STOOD_PEAK_RATIO = 2.0
#: front overhang of a vehicle plus rear overhang of the one ahead, m (a car's, about 0.9 m
#: each): bumper gap from axle times when the loop cannot tell the two vehicles apart
OVERHANGS_M = 1.8
#: one side of an axle this many times weaker than the other is crosstalk, not a wheel: a
#: cable feels a wheel beyond its end at most at its end's coupling, 0.1 of a direct hit in the
#: field (Roadtrax BL's 10:1 rejection, docs/boards.md) and 0.15 on the ``crosstalk``
#: scenario's cracked surface; a wheel partly on a cable's end gives more (0.25 and up seen)
GHOST_SIDE_RATIO = 1 / 0.15
#: slack on a second-row pulse's speed bounds against the speed a stood vehicle moved off with
PAIR_SPEED_SLACK = 1.5


#: two consecutive axles of one vehicle differ in speed by at most what A_MAX_MPS2 does over
#: the time between them, plus this share of the speed (the lag's timing noise at low speed,
#: the sample period over a short lag)
SPEED_SPLIT_SHARE = 0.08
SPEED_SPLIT_MIN_MPS = 0.5


def split_by_speed(passages: list[AxlePassage]) -> list[list[AxlePassage]]:
    """The axles one loop presence covered, cut where two consecutive axles' speeds differ by
    more than one vehicle can change its speed between them: two vehicles over the loop at
    once (a lane changer or straddler beside or just ahead of the lane's own vehicle, seen
    by this lane's sensors), never one record of both.  Axles without a speed stay with the
    group before them.  The cut is made only when every part has at least two axles that agree
    among themselves: a single axle at an odd speed is a matching error inside one vehicle,
    and cutting it off would make a phantom of it."""
    out: list[list[AxlePassage]] = [[]]
    last: AxlePassage | None = None
    for p in passages:
        if last is not None and p.speed_mps and last.speed_mps:
            dv = abs(p.speed_mps - last.speed_mps)
            tol = (A_MAX_MPS2 * abs(p.first.t_s - last.first.t_s)
                   + max(SPEED_SPLIT_MIN_MPS, SPEED_SPLIT_SHARE * max(p.speed_mps, last.speed_mps)))
            if dv > tol:
                out.append([])
        out[-1].append(p)
        if p.speed_mps:
            last = p
    parts = [g for g in out if g]
    if len(parts) > 1 and any(sum(1 for p in g if p.speed_mps) < 2 for g in parts):
        return [passages]
    return parts


def split_by_spacing(passages: list[AxlePassage]) -> list[list[AxlePassage]]:
    """The axles one loop presence covered, cut where two consecutive axles lie further apart
    than any vehicle's axles (MAX_AXLE_SPACING_M at the slower of their speeds, so a cut is
    never made on a guess): a loop held on by a vehicle in the next lane (splash-over) or by
    two vehicles in quick succession covers axles of more than one vehicle, and one record of
    a truck and the car 50 m behind it is two vehicles lost.  Axles without a speed stay with
    the group before them; between an axle without a speed and the next, the one speed known
    is used."""
    out: list[list[AxlePassage]] = [[]]
    last: AxlePassage | None = None
    for p in passages:
        if last is not None:
            v = [x.speed_mps for x in (p, last) if x.speed_mps]
            if v and (p.first.t_s - last.first.t_s) * min(v) > MAX_AXLE_SPACING_M:
                out.append([])
        out[-1].append(p)
        last = p
    return [g for g in out if g]


@dataclass
class LaneStats:
    hits: int = 0
    row_axles: int = 0
    passages: int = 0
    unmatched_first_row: int = 0
    unmatched_second_row: int = 0
    presences: int = 0
    empty_presences: int = 0
    vehicles: int = 0
    vehicles_without_presence: int = 0
    unweighable: int = 0
    faulty_hits_dropped: int = 0        # hits of a faulty sensor whose row kept a healthy one
    faulty_presences_dropped: int = 0   # presences of a faulty loop (its axles grouped by gaps)
    spikes_rejected: int = 0            # pulses too short for any wheel (EM spikes, glitches)
    stood_between_rows: int = 0         # axles paired across a stop between the rows
    ghost_sides_dropped: int = 0        # hits of one side of an axle far weaker than the other's

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


@dataclass
class Interval:
    t0: float
    t1: float
    reason: str


@dataclass
class LaneProcessor:
    layout: LaneLayout
    settings: StationSettings
    builder: RecordBuilder
    stats: LaneStats = field(default_factory=LaneStats)
    #: station.health.HealthMonitor (``faulty_during``), or None; and the sensors it checks for
    #: this lane's records (default: the layout's weighing sensors and loop)
    health: Any = None
    health_sensors: tuple[str, ...] = ()
    #: site time (s) -> pavement temperature the station measured then (or None); without it
    #: the records take ``temperature_c``, the latest reading
    temperature_at: Any = None
    #: decide an axle as soon as what its decision looks at is complete (:meth:`_settled`);
    #: False is the reference: only once its whole support and lag windows are in (the same
    #: decisions, seconds later; tests/firmware/test_early_decisions.py compares the two)
    early_decisions: bool = True
    #: pair the axles of a vehicle that stood between the rows across the stop
    #: (:meth:`_stood_before`); False: the reference without it (tests/firmware/test_stood_between_rows.py)
    stood_pairing: bool = True
    #: start the drifting support walk from the acceleration the axle's pulses give
    #: (:func:`.pulse_shape.pulse_acceleration`); False: from a constant lag, as before
    pulse_accelerations: bool = True
    #: let support walks step over first-row axles that find no partner (at a constant lag any,
    #: drifting the one-sided ones: :func:`.matching.contiguous_support` ``skip``); False: a
    #: walk ends at the first, as before
    skip_one_sided: bool = True
    #: drop one side of a row axle whose print is GHOST_SIDE_RATIO times the other's
    #: (:meth:`_drop_ghost_side`); False: kept, as before
    drop_ghost_sides: bool = True

    def __post_init__(self) -> None:
        L = self.layout
        self._hits: dict[str, list[Hit]] = {r: [] for r in L.rows}
        self._axles: dict[str, list[RowAxle]] = {r: [] for r in L.rows}
        self._used_second: set[int] = set()
        self._passages: deque[AxlePassage] = deque()
        self._presences: deque[Presence] = deque()
        self._troubles: deque[Interval] = deque(maxlen=256)
        self._standing: deque[tuple[str, float]] = deque(maxlen=256)
        self._decided_until = float("-inf")
        self._last_second_t = float("-inf")    # second-row time of the last match (order is kept)
        self._last_lags: list[tuple[float, float]] = []    # (first-row time, lag) of the last two matches
        #: the first-row axles decided without a partner since the last match (in order): a
        #: vehicle that stood between the rows, if the next match skips as many second-row axles
        self._unmatched_run: list[AxlePassage] = []
        #: the last axle matched across a stop between the rows, until the next match tells the
        #: speed it moved off with
        self._moving_off: AxlePassage | None = None
        self.t_max = L.d_m / L.v_min_mps
        self.temperature_c: float | None = None
        self.notes: list[tuple[float, str]] = []    # (time, message) for the station log; drained by it
        #: the last vehicle emitted: its presence, last axle's first-row time and speed
        self._prev: tuple[Presence | None, float, float] | None = None
        # -- for the cross-lane step (station.lane.cross_lane) --
        #: time before which every first-row axle is decided (and no second-row axle left
        #: unused before it will be claimed by this lane)
        self.frontier = float("-inf")
        #: evidence of the records just built, by vehicle id (drained by the cross-lane step)
        self.evidence: dict[str, VehicleEvidence] = {}
        #: groups of first-row axles that no second-row axle of this lane matched (no speed,
        #: no record): perhaps a vehicle changing lanes; taken by the cross-lane step
        self.unmatched_groups: list[list[AxlePassage]] = []
        #: axles no vehicle of this lane used (second-row axles pruned unused, first-row axles
        #: of groups nothing matched), bounded, for the cross-lane step to claim
        self._unclaimed: deque[RowAxle] = deque(maxlen=512)

    # -- inputs -----------------------------------------------------------------------------
    def add_hits(self, hits: list[Hit]) -> None:
        """Hits of this lane's weighing channels; a pulse no wheel could give (shorter than the
        shortest tyre print over the strip at the highest speed) is counted and dropped."""
        L = self.layout
        for h in hits:
            s = L.sensors[h.channel]
            if not s.area and not plausible_wheel(h, s, L.v_max_mps):
                self.stats.spikes_rejected += 1
                continue
            self._hits[s.row].append(h)
        self.stats.hits += len(hits)

    def add_presences(self, ps: list[Presence]) -> None:
        self._presences.extend(ps)
        self.stats.presences += len(ps)

    def add_standing(self, channel: str, t_s: float) -> None:
        """The detector of ``channel`` cut a pulse at ``t_s`` for being longer than any moving
        wheel gives: a wheel stands on the sensor (its hit, when it moves off, is the tail)."""
        self._standing.append((channel, t_s))

    def add_trouble(self, t0: float, t1: float, reason: str) -> None:
        """A span of time where a channel of this lane was faulty or lost data."""
        self._troubles.append(Interval(t0, t1, reason))

    # -- processing -------------------------------------------------------------------------
    def advance(self, safe_s: float, final: bool = False) -> list[dict[str, Any]]:
        self._pair_rows(safe_s, final)
        known = float("inf") if final else safe_s - PULSE_MARGIN_S
        frontier = self._match(known)
        self.frontier = max(self.frontier, frontier)
        return self._group(frontier, final)

    # -- the cross-lane step's view ---------------------------------------------------------
    def unclaimed(self, row: str, t0: float, t1: float) -> list[RowAxle]:
        """Axles of ``row`` in [t0, t1] that no vehicle of this lane used and none will."""
        out = [a for a in self._unclaimed if a.row == row and t0 <= a.t_s <= t1]
        if row == self.layout.rows[1]:
            out += [b for b in self._axles[row] if id(b) not in self._used_second
                    and b.t_s < self.frontier and t0 <= b.t_s <= t1]
        return sorted(out, key=lambda a: a.t_s)

    def unclaimed_near(self, row: str, t: float, tol: float) -> list[RowAxle]:
        """Axles of ``row`` within ``tol`` of ``t`` that no vehicle of this lane has (unmatched
        first-row groups included)."""
        near = [p.first for g in self.unmatched_groups for p in g if p.first.row == row and abs(p.first.t_s - t) <= tol]
        return near + self.unclaimed(row, t - tol, t + tol)

    def claim(self, axle: RowAxle) -> None:
        """The cross-lane step used ``axle`` (for a vehicle recorded in another lane)."""
        if axle in self._unclaimed:
            self._unclaimed.remove(axle)
            if axle.row == self.layout.rows[1]:
                self.stats.unmatched_second_row -= 1
        else:
            self._used_second.add(id(axle))

    def archive(self, group: list[AxlePassage]) -> None:
        """First-row axles of a group nothing claimed: kept (bounded) as unclaimed evidence."""
        self._unclaimed.extend(p.first for p in group)

    def _pair_tolerance(self, h: Hit) -> float:
        """Pairing tolerance for an axle whose first hit is ``h``: PAIR_DISTANCE_M at the
        wheel's speed (the fastest its pulse allows, so a fast axle keeps a tight window)."""
        s = self.layout.sensors[h.channel]
        if s.area:
            return 0.0
        return PAIR_DISTANCE_M / max(speed_range(h, s)[1], self.layout.v_min_mps)

    def _windows(self, a: RowAxle) -> tuple[float, float, tuple[float, float] | None]:
        """(support window, lag window, lag prior) of first-row axle ``a``: how far after it
        the axles that may support its lag lie, and how long its second-row partner may take.
        Both follow the speed its pulses allow, so a fast vehicle is decided quickly and a
        crawling one is waited for."""
        L = self.layout
        hits = [h for h in a.hits.values() if not L.sensors[h.channel].area]
        if not hits:      # area sensors only: their pulses' durations are not modelled here,
            # so no prior, and the lag window of the 10 km/h floor they were matched with
            return SUPPORT_WINDOW_S, min(self.t_max, L.d_m / AREA_MIN_SPEED_MPS), None
        prior = lag_prior(hits, L)
        lag_win = min(self.t_max, LAG_WAIT_FACTOR * prior[1])
        support = min(max(SUPPORT_WINDOW_S, 1.0), L.max_vehicle_m * prior[1] / L.d_m)
        return support, lag_win, prior

    def _pair_rows(self, safe_s: float, final: bool) -> None:
        tol = self.settings.wheel_pair_tolerance_s
        cut = float("inf") if final else safe_s - PULSE_MARGIN_S
        for row, hits in self._hits.items():
            if not hits:
                continue
            ready = self._healthy_hits([h for h in hits if h.t_s < cut], row)
            if not ready:
                self._hits[row] = [h for h in hits if h.t_s >= cut]
                continue
            groups = pair_row_hits(ready, row, tol, self._pair_tolerance)
            if self.drop_ghost_sides:
                for g in groups:
                    self._drop_ghost_side(g)
            keep: list[Hit] = []
            if not final:
                # the last group could still get a partner just after the cut
                while groups and max(h.t_s for h in groups[-1].hits.values()) > cut - 2 * max(
                        tol, self._pair_tolerance(min(groups[-1].hits.values(), key=lambda h: h.t_s))):
                    keep.extend(groups.pop().hits.values())
            self._axles[row].extend(groups)
            self._axles[row].sort(key=lambda a: a.t_s)
            self.stats.row_axles += len(groups)
            self._hits[row] = [h for h in hits if h.t_s >= cut] + keep

    def _drop_ghost_side(self, axle: RowAxle) -> None:
        """Drop the hits of one side of a row axle whose print is GHOST_SIDE_RATIO times smaller
        than the other side's: no vehicle's wheel loads differ that much across an axle
        (``unequal_sides`` flags 20 %), while a wheel near the end of the other half's cable is
        felt through the pavement by it at up to 10-15 % (crosstalk, docs/boards.md).  The axle is
        then one-sided (the wheel beside it a straddler's, or off its sensor), which the
        cross-lane step can pair with the next lane's half; with the ghost it looked complete
        and went out alone, and the straddler was counted twice."""
        L = self.layout
        sides: dict[str, float] = {}
        for c, h in axle.hits.items():
            s = L.sensors[c]
            if s.area:
                return
            sides[s.side] = max(sides.get(s.side, 0.0), h.area_ns)
        if len(sides) != 2:
            return
        weak = min(sides, key=lambda k: sides[k])
        if sides[weak] * GHOST_SIDE_RATIO >= max(sides.values()):
            return
        for c in [c for c in axle.hits if L.sensors[c].side == weak]:
            del axle.hits[c]
            self.stats.ghost_sides_dropped += 1
        axle.t_s = sum(h.t_s for h in axle.hits.values()) / len(axle.hits)

    def _faulty(self, sensor_id: str, t0_s: float, t1_s: float) -> bool:
        return self.health is not None and self.health.faulty_during(sensor_id, int(t0_s * 1e9), int(t1_s * 1e9))

    def _healthy_hits(self, hits: list[Hit], row: str) -> list[Hit]:
        """Hits without those of a sensor faulty at the time, as long as the row keeps a healthy
        sensor then (a row whose every sensor is faulty keeps its hits: its records are flagged)."""
        if self.health is None or not hits:
            return hits
        members = [s.id for s in self.layout.sensors.values() if s.row == row]
        out = []
        for h in hits:
            t0, t1 = h.t_on_s - FAULT_MARGIN_S, h.t_off_s + FAULT_MARGIN_S
            if self._faulty(h.channel, t0, t1) and any(not self._faulty(m, t0, t1) for m in members if m != h.channel):
                self.stats.faulty_hits_dropped += 1
                continue
            out.append(h)
        return out

    def _complete_until(self, known: float) -> dict[str, float]:
        """Per row, the time before which every axle of the row is in ``_axles``: hits before
        ``known`` have all arrived (:meth:`advance`), and an axle's time, the mean of its
        wheels', is never before its first hit still waiting to be paired."""
        out = {}
        for row, hits in self._hits.items():
            out[row] = min([known, *(h.t_s for h in hits)])
        return out

    def _other_rows(self, a: RowAxle, lag: float, complete: dict[str, float],
                    whole: bool) -> dict[str, RowAxle] | None:
        """The further rows' axles of first-row axle ``a`` matched at ``lag`` (by the time its
        lag predicts at each row); None while a row is not complete that far."""
        L = self.layout
        r0 = L.rows[0]
        out: dict[str, RowAxle] = {}
        for row in L.rows[2:]:
            exp = a.t_s + lag * (L.row_x[row] - L.row_x[r0]) / L.d_m
            tol = lag_tolerance(lag) * 2 + 0.5 * drift_tolerance(lag, lag, L.d_m)
            if not whole and complete[row] <= exp + tol:
                return None
            m = match_other_row(exp, self._axles[row], tol)
            if m is not None:
                out[row] = m
        return out

    @staticmethod
    def _settled(a: RowAxle, lag: float | None, lag_win: float, prior: tuple[float, float] | None,
                 horizon: Horizon, c0: float, c1: float) -> bool:
        """Whether the decision taken on the rows complete up to ``c0`` (first) and ``c1``
        (second) is the one the whole windows give: every support walk stayed inside the
        complete data, and no second-row axle still to come could be the better partner,
        either because the lag window is complete or because the choice is a partner inside
        the pulses' lag prior while every axle to come lies beyond it (:func:`choose_lag`
        ranks a candidate inside the prior above any outside it)."""
        if horizon.first >= c0 or horizon.second >= c1:
            return False
        if c1 > a.t_s + lag_win:
            return True
        return (prior is not None and lag is not None and prior[0] <= lag <= prior[1]
                and c1 > a.t_s + prior[1])

    def _match(self, known: float) -> float:
        """Match first-row axles whose every possible partner and supporter is known (before
        ``known``); return the decision frontier: every first-row axle before it is decided.

        Each decision sees only the axles inside its own windows (:meth:`_windows`), never
        whatever else happens to have arrived, so it is the same however the channels'
        blocks were interleaved.  An axle is decided as soon as what it depends on is in,
        which is usually long before its whole window is (:meth:`_settled`): the support
        walks end at the vehicle's last axle, and a consistent partner inside the pulses'
        lag prior beats any later one."""
        L = self.layout
        r0, r1 = L.rows[0], L.rows[1]
        first, second = self._axles[r0], self._axles[r1]
        ft = [a.t_s for a in first]
        st = [a.t_s for a in second]
        complete = self._complete_until(known)
        done = 0
        frontier = known
        for i, a in enumerate(first):
            if a.t_s <= self._decided_until:
                done = i + 1
                continue
            sup_win, lag_win, prior = self._windows(a)
            f_lim = a.t_s + sup_win
            s_lim = f_lim + lag_win
            whole = a.t_s + sup_win + lag_win < known
            if not whole and not self.early_decisions:
                frontier = min(frontier, a.t_s)
                break
            # the data the decision may look at: its windows, cut where the rows are complete
            c0 = float("inf") if whole or complete[r0] > f_lim else complete[r0]
            c1 = float("inf") if whole or complete[r1] > s_lim else complete[r1]
            ft_w = ft[:bisect_right(ft, f_lim)]
            st_w = st[:bisect_right(st, s_lim)]
            if c0 != float("inf"):
                ft_w = ft_w[:bisect_left(ft_w, c0)]
            if c1 != float("inf"):
                st_w = st_w[:bisect_left(st_w, c1)]
            # candidates: unused second-row axles only, within the lag window
            avail_idx = [j for j in range(len(st_w)) if id(second[j]) not in self._used_second
                         and st_w[j] <= a.t_s + lag_win]
            avail_t = [st[j] for j in avail_idx]
            a_hits = list(a.hits.values())
            one_sided = (frozenset(b.t_s for b in first[:len(ft_w)] if b is not a and len(b.sides(L)) == 1)
                         if self.skip_one_sided else None)

            def agree(k: int, lag_s: float, a_hits: list[Hit] = a_hits, idx: list[int] = avail_idx) -> bool:
                return consistent_pair(a_hits, list(second[idx[k]].hits.values()), lag_s, L)

            def accel(k: int, lag_s: float, a_hits: list[Hit] = a_hits,
                      idx: list[int] = avail_idx) -> tuple[float, float] | None:
                return pulse_acceleration(a_hits, list(second[idx[k]].hits.values()), lag_s, L)
            looked = Horizon()
            j, lag, support = choose_lag(a.t_s, ft_w, st_w, L.d_m, L.v_min_mps, L.v_max_mps, L.max_vehicle_m,
                                         candidates=avail_t, after_t=self._last_second_t, prior=prior,
                                         prev=self._last_lags,
                                         consistent=agree if prior is not None else None,
                                         decided_until=self._decided_until, horizon=looked,
                                         accel=accel if self.pulse_accelerations and prior is not None else None,
                                         skip=one_sided, skip_any=len(a.sides(L)) == 1)
            others: dict[str, RowAxle] | None = {}
            if j is not None:
                assert lag is not None, "a second-row match always comes with its lag"
                others = self._other_rows(a, lag, complete, whole)
            if not whole and (others is None or not self._settled(a, lag, lag_win, prior, looked, c0, c1)):
                frontier = min(frontier, a.t_s)
                break
            assert others is not None, "a whole window has every row complete"
            b = second[avail_idx[j]] if j is not None else None
            stood: list[AxlePassage] = []
            if b is not None:
                assert lag is not None, "a second-row match always comes with its lag"
                stood = self._stood_before(b, L.d_m / lag, second)
                self._used_second.add(id(b))
                self._last_second_t = b.t_s
                self._last_lags = [*self._last_lags[-1:], (a.t_s, lag)]
            else:
                self.stats.unmatched_first_row += 1
            speed = L.d_m / lag if lag else None
            passage = AxlePassage(a, b, others, lag, speed, support)
            for sp in stood:
                self._insert_passage(sp)
            if b is None:
                self._unmatched_run = [*self._unmatched_run[-(STOOD_MAX_AXLES - 1):], passage]
            else:
                self._unmatched_run = []
                # the axle before, if it stood between the rows, moved off at about this one's speed
                if self._moving_off is not None and self._moving_off.moved_mps is None and speed:
                    self._moving_off.moved_mps = speed
                self._moving_off = None
                # a mean speed below what the second row's pulses allow: it went faster there
                # than on average, so it stood or crawled before (or record_builder's test)
                if self.stood_pairing and speed and self._could_stop(a) and (
                        speed < self._slowest_at(b) or stopped_between_rows(a, b, speed, L)):
                    passage.stood = True
                    self._moving_off = passage
                    self.stats.stood_between_rows += 1
            self._passages.append(passage)
            self.stats.passages += 1
            self._decided_until = a.t_s
            done = i + 1
        # prune what can no longer take part in a decision
        horizon = self._decided_until - SUPPORT_WINDOW_S - 1.0
        if done:
            self._axles[r0] = [a for a in first if a.t_s > horizon]
        kept = []
        for b in second:
            if b.t_s > horizon:
                kept.append(b)
            elif id(b) not in self._used_second:
                self.stats.unmatched_second_row += 1
                self._unclaimed.append(b)
        live = {id(b) for b in kept}
        self._used_second &= live
        self._axles[r1] = kept
        for row in L.rows[2:]:
            self._axles[row] = [a for a in self._axles[row] if a.t_s > horizon]
        pending = [h.t_s for h in self._hits[r0]]
        return min(frontier, *pending) if pending else frontier

    # -- a vehicle that stood between the rows ---------------------------------------------
    def _stood_before(self, b: RowAxle, v_after: float, second: list[RowAxle]) -> list[AxlePassage]:
        """The axles of a vehicle that stood between the rows, paired across the stop.

        Vehicles keep their order in a lane.  When first-row axles were decided without a
        partner (their lag window ran out: the vehicle stood, or crawled slower than the
        station's floor) and the next match, to second-row axle ``b``, skips exactly as many
        second-row axles after them, the skipped ones are those axles moving off: the only
        order-keeping pairing.  Each pair must also be one wheel set: the same sides seen on
        both rows, peak forces alike (a line sensor's peak does not depend on speed), and the
        second-row pulses those of a wheel at about the speed the vehicle moved off with
        (``v_after``, the match's).  Spikes and crosstalk fail the peak test; a vehicle whose
        axles are matched already is not touched.  The pairs replace the unmatched passages
        wherever those went (waiting to be grouped, waiting for the cross-lane step, or kept as
        unclaimed evidence); one already used elsewhere cancels the pairing."""
        if not self._unmatched_run or not self.stood_pairing:
            return []
        L = self.layout
        skipped = [x for x in second if id(x) not in self._used_second
                   and max(self._last_second_t, self._unmatched_run[0].first.t_s) < x.t_s < b.t_s]
        if not 0 < len(skipped) <= len(self._unmatched_run):
            return []
        # the stood vehicle's axles are the last ones decided without a partner (earlier ones
        # are another vehicle's)
        run = self._unmatched_run[-len(skipped):]
        for p, x in zip(run, skipped):
            c = p.first
            if not c.t_s + self._windows(c)[1] < x.t_s <= c.t_s + STOOD_MAX_S:
                return []
            if not self._same_wheels(c, x, v_after):
                return []
        if not all(self._withdraw(p, dry=True) for p in run):
            return []
        out = []
        for p, x in zip(run, skipped):
            self._withdraw(p, dry=False)
            self._used_second.add(id(x))
            lag = x.t_s - p.first.t_s
            out.append(AxlePassage(p.first, x, {}, lag, L.d_m / lag, 1, stood=True, moved_mps=v_after))
            self.stats.stood_between_rows += 1
            self.stats.unmatched_first_row -= 1
            self.notes.append((p.first.t_s, f"lane {L.lane}: axle at {p.first.t_s:.3f} stood between the rows "
                                             f"for {lag:.1f} s (second row at {x.t_s:.3f})"))
        self._unmatched_run = []
        return out

    def _same_wheels(self, c: RowAxle, x: RowAxle, v_after: float) -> bool:
        """Whether first-row axle ``c`` and second-row axle ``x`` can be one wheel set, ``x``
        crossed at about ``v_after``."""
        L = self.layout
        sides_c = {L.sensors[ch].side: h for ch, h in c.hits.items()}
        sides_x = {L.sensors[ch].side: h for ch, h in x.hits.items()}
        if set(sides_c) != set(sides_x):
            return False
        for side, hc in sides_c.items():
            hx = sides_x[side]
            if L.sensors[hc.channel].area or L.sensors[hx.channel].area:
                return False
            if not 1 / STOOD_PEAK_RATIO <= hx.peak_n / max(hc.peak_n, 1e-9) <= STOOD_PEAK_RATIO:
                return False
            lo, hi = speed_range(hx, L.sensors[hx.channel])
            if not lo / PAIR_SPEED_SLACK <= v_after <= hi * PAIR_SPEED_SLACK:
                return False
        return True

    def _withdraw(self, p: AxlePassage, dry: bool) -> bool:
        """Take unmatched passage ``p`` back from wherever it went (``dry``: only tell whether
        it can be)."""
        for k, q in enumerate(self._passages):
            if q is p:
                if not dry:
                    del self._passages[k]
                return True
        for g in self.unmatched_groups:
            if any(q is p for q in g):
                if not dry:
                    g[:] = [q for q in g if q is not p]
                    self.unmatched_groups = [x for x in self.unmatched_groups if x]
                return True
        for k, a in enumerate(self._unclaimed):
            if a is p.first:
                if not dry:
                    del self._unclaimed[k]
                return True
        return False

    def _could_stop(self, a: RowAxle) -> bool:
        """Whether first-row axle ``a`` could have stopped before the next row: at the slowest
        speed its pulses allow, the hardest braking (A_MAX_MPS2) stands it within the base.  A
        lag far too long for a fast wheel is a wrong match, not a stop."""
        v = self._slowest_at(a)
        return v * v <= 2 * A_MAX_MPS2 * self.layout.d_m

    def _slowest_at(self, r: RowAxle) -> float:
        """The slowest speed the line-sensor pulses of row axle ``r`` allow (0: none)."""
        L = self.layout
        return max((speed_range(h, L.sensors[c])[0] for c, h in r.hits.items() if not L.sensors[c].area), default=0.0)

    def _insert_passage(self, p: AxlePassage) -> None:
        """Put ``p`` among the passages waiting to be grouped, in first-row order."""
        k = len(self._passages)
        while k > 0 and self._passages[k - 1].first.t_s > p.first.t_s:
            k -= 1
        self._passages.insert(k, p)

    def _loop_time(self, p: AxlePassage) -> float:
        L = self.layout
        assert L.loop_x is not None, "loop times are asked only of a lane with a loop"
        if p.stood and p.second is not None:
            # over the loop after it moved off, not on its way to the stop
            v_off = p.moved_mps or pulse_speed(list(p.second.hits.values()), L)
            return p.second.t_s - (L.row_x[p.second.row] - L.loop_x) / v_off
        v = p.speed_mps or (L.d_m / self.t_max)
        return p.first.t_s + (L.loop_x - L.row_x[p.first.row]) / v

    def _group(self, frontier: float, final: bool) -> list[dict[str, Any]]:
        """Vehicles from closed presences; axles no presence claims become flagged orphans.

        A presence is closed into a vehicle only once every axle that could lie under it is
        decided (its end is before the decision frontier), so the grouping does not depend on
        when this method happens to run.
        """
        out: list[dict[str, Any]] = []
        if self.layout.loop is None:
            return self._group_by_gap(frontier, final)
        while self._presences:
            pr = self._presences[0]
            if pr.t_off_s + 0.1 >= frontier and not final:
                break
            self._presences.popleft()
            if self._faulty(pr.channel, pr.t_on_s - FAULT_MARGIN_S, pr.t_off_s + FAULT_MARGIN_S):
                self.stats.faulty_presences_dropped += 1     # its axles are grouped by gaps
                continue
            orphans: list[AxlePassage] = []
            while self._passages and self._loop_time(self._passages[0]) < pr.t_on_s - 0.05:
                orphans.append(self._passages.popleft())
            out.extend(self._emit_orphans(orphans, final=True))
            members: list[AxlePassage] = []
            while self._passages and self._loop_time(self._passages[0]) <= pr.t_off_s + 0.05:
                members.append(self._passages.popleft())
            if not members:
                self.stats.empty_presences += 1
                continue
            for whole in split_by_spacing(members):
                for part in split_by_speed(whole):
                    out.extend(self._emit(part, pr, set()))
        # axles before any presence still to come, and old enough that none will claim them
        limit = frontier - 2.0
        if self._presences:
            limit = min(limit, self._presences[0].t_on_s - 0.05)
        stale: list[AxlePassage] = []
        while self._passages and (final or self._loop_time(self._passages[0]) < limit):
            stale.append(self._passages.popleft())
        out.extend(self._emit_orphans(stale, final, limit))
        return out

    def _emit_orphans(self, passages: list[AxlePassage], final: bool, limit: float = float("inf")) -> list[dict[str, Any]]:
        """Axles seen while the loop saw nothing: group them by axle gaps, flag them.

        Unless ``final``, the last group goes back to wait until nothing can join it (the
        next axle would have to come more than 6 s later: a gap at any speed we weigh)."""
        out = []
        groups = self._split_by_gap(passages)
        if groups and not final and self._loop_time(groups[-1][-1]) >= limit - 6.0:
            for p in reversed(groups.pop()):
                self._passages.appendleft(p)
        for group in groups:
            # axles close enough for one gap group may still be two vehicles at different
            # speeds (a straddler just ahead of the lane's own vehicle): cut as under a presence
            for part in split_by_speed(group):
                self.stats.vehicles_without_presence += 1
                out.extend(self._emit(part, None, {"low_confidence", "no_presence"}))
        return out

    def _split_by_gap(self, passages: list[AxlePassage]) -> list[list[AxlePassage]]:
        groups: list[list[AxlePassage]] = []
        for p in passages:
            if groups:
                prev = groups[-1][-1]
                v = prev.speed_mps or p.speed_mps or 10.0
                if (p.first.t_s - prev.first.t_s) * v <= self.settings.vehicle_gap_m:
                    groups[-1].append(p)
                    continue
            groups.append([p])
        return groups

    def _group_by_gap(self, frontier: float, final: bool) -> list[dict[str, Any]]:
        out = []
        while self._passages:
            ps = list(self._passages)
            groups = self._split_by_gap(ps)
            g = groups[0]
            if len(groups) == 1 and not final:
                last = g[-1]
                v = last.speed_mps or 10.0
                if frontier - last.first.t_s < self.settings.vehicle_gap_m / v:
                    break
            for _ in g:
                self._passages.popleft()
            out.extend(self._emit(g, None, set()))
        return out

    def _faulty_sensors(self, passages: list[AxlePassage], presence: Presence | None) -> frozenset[str]:
        """Sensors of the lane faulty while the vehicle was over the sensors."""
        if self.health is None:
            return frozenset()
        ts = [h for p in passages for r in [p.first, p.second, *p.others.values()] if r is not None
              for h in r.hits.values()]
        t0 = min(h.t_on_s for h in ts) - 0.25
        t1 = max(h.t_off_s for h in ts) + 0.25
        if presence is not None:
            t0, t1 = min(t0, presence.t_on_s), max(t1, presence.t_off_s)
        ids = self.health_sensors or (*self.layout.sensors, *([self.layout.loop] if self.layout.loop else []))
        return frozenset(s for s in ids if self._faulty(s, t0, t1))

    def _stood(self, passages: list[AxlePassage]) -> bool:
        """A hit of the vehicle that follows a cut long pulse on its channel (within the cut's
        length, STANDING_CUT_S): the wheel stood on the sensor before it moved off."""
        if not self._standing:
            return False
        for p in passages:
            for r in [p.first, p.second, *p.others.values()]:
                if r is None:
                    continue
                for h in r.hits.values():
                    if any(ch == h.channel and h.t_on_s - STANDING_CUT_S <= t <= h.t_off_s
                           for ch, t in self._standing):
                        return True
        return False

    def _gap_ahead(self, passages: list[AxlePassage], presence: Presence | None) -> float | None:
        """Bumper-to-bumper gap (m) to the vehicle emitted before this one in the lane.

        With both on the loop: the distance the vehicle ahead covered from its rear passing the
        loop's centre (its presence's falling half-height) to this one's front reaching it (the
        rising half-height).  Otherwise from the axles: the distance between its last and this
        one's first axle on the first row, less the overhangs."""
        if self._prev is None:
            return None
        prev_pr, prev_t, prev_v = self._prev
        v = prev_v or passages[0].speed_mps
        if not v:
            return None
        if presence is not None and prev_pr is not None and presence is not prev_pr:
            return float(v * (presence.t_rise_half_s - prev_pr.t_fall_half_s))
        return float(v * (passages[0].first.t_s - prev_t) - OVERHANGS_M)

    def _emit(self, passages: list[AxlePassage], presence: Presence | None, flags: set[str]) -> list[dict[str, Any]]:
        # the vehicle's own span over the rows (not the slowest possible one: at the 2 km/h
        # floor that would reach seconds past it and flag the vehicles after a trouble)
        t0 = passages[0].first.t_s - 0.5
        t1 = max(r.t_s for p in passages for r in (p.first, p.second, *p.others.values()) if r is not None) + 0.5
        for iv in self._troubles:
            if iv.t0 <= t1 and iv.t1 >= t0:
                flags.add(iv.reason)
        faulty = self._faulty_sensors(passages, presence)
        if faulty:
            flags.add("sensor_fault")
        if self._stood(passages):
            flags.update(("stopped", "low_confidence"))
        gap = self._gap_ahead(passages, presence)
        last = passages[-1]
        self._prev = (presence, last.first.t_s, last.speed_mps or passages[0].speed_mps or 0.0)
        try:
            temp = self.temperature_at(passages[0].first.t_s) if self.temperature_at else self.temperature_c
            rec = self.builder.build(VehicleEvidence(passages, presence, flags, faulty, gap), temp)
        except Unweighable as exc:
            if all(p.second is None for p in passages):
                self.unmatched_groups.append(passages)
                if len(self.unmatched_groups) > 64:          # bounded without a cross-lane step
                    self.archive(self.unmatched_groups.pop(0))
            self.stats.unweighable += 1
            self.notes.append((passages[0].first.t_s, f"lane {self.layout.lane}: {len(passages)} axle(s) "
                                                      f"at {passages[0].first.t_s:.3f} not weighed: {exc}"))
            return []
        self.stats.vehicles += 1
        self.evidence[rec["vehicle_id"]] = VehicleEvidence(passages, presence, flags, faulty, gap)
        if len(self.evidence) > 256:                          # bounded without a cross-lane step
            self.evidence.pop(next(iter(self.evidence)))
        return [rec]
