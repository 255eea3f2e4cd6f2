"""Fault detection on one channel from its samples alone.

Samples are cut into frames of ``frame_s`` (at least ``min_frame_samples``) regardless of block
boundaries; per frame the detector computes

* the share of samples at the no-signal code and at either rail, and whether the frame is
  bit-exactly flat;
* runs of the no-signal code at least ``min_dropout_s`` long (dropouts);
* the robust high-frequency level ``h = 1.4826 MAD(d1) / sqrt(2)`` (``d1``: first differences;
  the median ignores wheel pulses occupying less than half the frame) and the tonality
  ``MAD(d2) / MAD(d1)``: sqrt(3) for white noise, ``2 sin(pi f / fs)`` for a sine at ``f``;
* the robust idle level (median).

and decides, in this order: **dead** (whole frame at the no-signal code), **saturated** (at
least half the frame on a rail, or the board's saturation bit with a flat rail), **stuck**
(flat elsewhere), **intermittent** (two or more dropouts within ``intermittent_window_s``),
**emi_burst** / **noisy** (``h`` above ``noise_factor`` times the level learnt over the first
``learn_s`` of healthy frames, and above ``noise_floor_fraction`` of the span; tonal → EMI),
**drifting** (the idle level moved monotonically by more than ``drift_fraction`` of the span —
and more than the channel's legitimate wander — over 1..``drift_window_s``; on a presence
channel only unoccupied frames count, and occupied for longer than ``max_occupied_s`` is a
drift too).  Statistical
verdicts need ``confirm_frames`` consecutive frames; a fault clears after ``clear_s`` without
its condition.  With 0.25 s frames every fault is reported well within 5 s of its onset.
"""
from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass
from itertools import islice
from typing import Any

import numpy as np

from protocols.payloads.sample_block import STATUS_SATURATED, STATUS_WARMUP, SampleBlock
from station.triggers.separation import SEPARATION_RATIO

from .count_stats import frame_stats_int
from .limits import ChannelLimits

KINDS = ("dead", "saturated", "stuck", "intermittent", "emi_burst", "noisy", "drifting")


def _median(x: np.ndarray) -> float:
    """``np.median`` of a finite 1-d array (the same value), without its overheads."""
    n = x.size
    k = n // 2
    if n % 2:
        return float(np.partition(x, k)[k])
    p = np.partition(x, (k - 1, k))
    return float(0.5 * (p[k - 1] + p[k]))


def _hf_reference(x: np.ndarray) -> tuple[float, float]:
    """High-frequency level and tonality of a frame (the float64 reference of :func:`_hf_int`)."""
    d1 = x[1:] - x[:-1]
    d2 = d1[1:] - d1[:-1]
    m1 = _median(np.abs(d1 - _median(d1)))
    m2 = _median(np.abs(d2 - _median(d2)))
    h = 1.4826 * m1 / np.sqrt(2.0)
    return h, (m2 / m1 if m1 > 0 else np.sqrt(3.0))


def _hf_int(x: np.ndarray) -> tuple[float, float]:
    """:func:`_hf_reference` of integer counts (|x| < 2^16), bit-identical and faster: the
    partitions run on int32 (a few times quicker than on float64); a median of integers is a
    multiple of 1/2, so the deviations are taken doubled, in integers, and halved at the end.
    Every intermediate is an exact dyadic number, so the floats match the reference."""
    xi = x.astype(np.int32)
    d1 = xi[1:] - xi[:-1]
    d2 = d1[1:] - d1[:-1]
    m1 = _median(np.abs(2 * d1 - int(2 * _median(d1)))) / 2
    m2 = _median(np.abs(2 * d2 - int(2 * _median(d2)))) / 2
    h = 1.4826 * m1 / np.sqrt(2.0)
    return h, (m2 / m1 if m1 > 0 else np.sqrt(3.0))


def _p90_int(x: np.ndarray) -> float:
    """``np.percentile(x, 90)`` (linear method) of integer counts, bit-identical: numpy's
    virtual index ``(n - 1) q``, its neighbours by an int32 partition and numpy's two-sided
    lerp, without the general function's overheads (a few times quicker on a 0.25 s frame)."""
    n = x.shape[0]
    if n == 1:
        return float(x[0])
    vi = (n - 1) * 0.9
    lo = int(np.floor(vi))
    hi = min(lo + 1, n - 1)
    p = np.partition(x.astype(np.int32), (lo, hi))
    a, b = float(p[lo]), float(p[hi])
    gamma = vi - lo
    d = b - a
    return float(b - d * (1 - gamma)) if gamma >= 0.5 else float(a + d * gamma)


@dataclass(frozen=True)
class HealthSettings:
    frame_s: float = 0.25
    min_frame_samples: int = 12
    confirm_frames: int = 2
    clear_s: float = 2.0
    min_dropout_s: float = 0.002
    intermittent_window_s: float = 5.0
    learn_s: float = 2.0
    noise_factor: float = 5.0
    noise_floor_fraction: float = 0.002
    tonal_ratio: float = 1.2
    drift_fraction: float = 0.05
    drift_window_s: float = 3.0
    monotonic_share: float = 0.8
    #: a presence channel occupied this long without a break has drifted (no queue stands on a
    #: weighing site for this long; see ChannelLimits.occupied_above)
    max_occupied_s: float = 30.0


@dataclass(frozen=True)
class Diagnostic:
    """A fault raised (``active``) or cleared on one channel of one board."""

    board: str
    channel: str
    fault: str
    active: bool
    time_ns: int          # site time at which the verdict was reached (end of the frame)
    since_ns: int         # site time the condition was first seen
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["kind"] = "sensor_fault"
        return d


@dataclass
class _Track:
    streak: int = 0
    first_ns: int = 0
    active: bool = False
    last_seen_ns: int = 0


class ChannelHealth:
    """Stateful detector of one channel (feed every block of the channel, in time order)."""

    #: the fast paths (False: the reference, for the agreement tests in tests/performance):
    #: blocks held as they came and joined once per frame instead of once per block, the
    #: frame's statistics by counting (station.health.count_stats), the no-signal and rail
    #: counts skipped when the frame's range excludes them, dropouts found without a loop
    fast = True

    def __init__(self, board: str, channel: str, limits: ChannelLimits,
                 settings: HealthSettings = HealthSettings()):
        self.board, self.channel, self.lim, self.cfg = board, channel, limits, settings
        self._buf = np.zeros(0)
        self._buf_t0: int | None = None
        self._period: int | None = None
        self._frame_n = 0
        self._status = 0
        self._run = 0                       # current no-signal run length (samples)
        self._dropouts: deque[int] = deque(maxlen=64)
        self._levels: deque[tuple[int, float]] = deque(maxlen=64)
        self._occupied_since: int | None = None   # presence channels: start of the current occupancy
        self._occupied_peak = 0.0                 # its highest frame level above idle
        self._floor_samples: list[float] = []
        self._floor: float | None = None
        self._tracks = {k: _Track() for k in KINDS}
        self._warm_frames = 0
        #: every block so far held integer counts of at most 16 bits (the fast exact medians)
        self._int16 = True
        #: fast path: the blocks (as they came) not yet cut into frames, and their samples
        self._chunks: list[np.ndarray] = []
        self._held = 0

    # -- public -------------------------------------------------------------------------------
    @property
    def active(self) -> set[str]:
        return {k for k, t in self._tracks.items() if t.active}

    def update(self, block: SampleBlock) -> list[Diagnostic]:
        """Feed one block; returns the faults raised or cleared by it."""
        if not self.fast:
            return self._update_reference(block)
        if self._period != block.period_ns:
            self._new_period(block.period_ns)
        if self._int16 and not (block.samples.dtype.kind in "iu" and block.samples.dtype.itemsize <= 2):
            self._int16 = False
            self._chunks = [np.asarray(c, dtype=np.float64) for c in self._chunks]
        # integer counts are kept as they are (the frames' statistics are exact on them); any
        # other block as float64, which a frame joining both then is (every count is exact)
        x = block.samples if self._int16 else np.asarray(block.samples, dtype=np.float64)
        if self._buf_t0 is None or self._held == 0:
            self._buf_t0 = block.t0_ns
        elif self._buf_t0 + self._held * block.period_ns != block.t0_ns:
            self._chunks, self._held, self._buf_t0 = [], 0, block.t0_ns     # gap: restart framing
            self._run = 0
        self._chunks.append(x)
        self._held += x.shape[0]
        self._status |= block.status
        out: list[Diagnostic] = []
        fn = self._frame_n
        if self._held < fn:
            return out
        buf = self._chunks[0] if len(self._chunks) == 1 else np.concatenate(self._chunks)
        pos = 0
        while self._held - pos >= fn:
            t0 = self._buf_t0
            self._buf_t0 = t0 + fn * block.period_ns
            out += self._frame(buf[pos: pos + fn], t0, self._buf_t0, self._status)
            pos += fn
            self._status = block.status
        self._held -= pos
        self._chunks = [buf[pos:]] if self._held else []
        return out

    def _new_period(self, period_ns: int) -> None:
        """The channel's sample period (first block, or changed): frame length, shortest
        dropout; the framing restarts."""
        self._period = period_ns
        fs = 1e9 / period_ns
        self._frame_n = max(self.cfg.min_frame_samples, int(round(self.cfg.frame_s * fs)))
        self._min_run = max(1, int(np.ceil(self.cfg.min_dropout_s * fs)), self.lim.min_dropout_samples)
        self._buf, self._buf_t0 = np.zeros(0), None
        self._chunks, self._held = [], 0

    def _update_reference(self, block: SampleBlock) -> list[Diagnostic]:
        """:meth:`update` as first written: every block converted to float64 and appended to
        one buffer, frames cut from its front."""
        if self._period != block.period_ns:
            self._period = block.period_ns
            fs = 1e9 / block.period_ns
            self._frame_n = max(self.cfg.min_frame_samples, int(round(self.cfg.frame_s * fs)))
            self._min_run = max(1, int(np.ceil(self.cfg.min_dropout_s * fs)), self.lim.min_dropout_samples)
            self._buf, self._buf_t0 = np.zeros(0), None
        if self._int16 and not (block.samples.dtype.kind in "iu" and block.samples.dtype.itemsize <= 2):
            self._int16 = False
        x = np.asarray(block.samples, dtype=np.float64)
        if self._buf_t0 is None or self._buf.size == 0:
            self._buf_t0 = block.t0_ns
        elif self._buf_t0 + self._buf.size * block.period_ns != block.t0_ns:
            self._buf, self._buf_t0 = np.zeros(0), block.t0_ns     # gap: restart framing
            self._run = 0
        self._buf = np.concatenate([self._buf, x])
        self._status |= block.status
        out: list[Diagnostic] = []
        while self._buf.size >= self._frame_n:
            frame, self._buf = self._buf[: self._frame_n], self._buf[self._frame_n:]
            t0 = self._buf_t0
            self._buf_t0 = t0 + self._frame_n * block.period_ns
            out += self._frame(frame, t0, self._buf_t0, self._status)
            self._status = block.status
        return out

    # -- per frame ----------------------------------------------------------------------------
    def _frame(self, x: np.ndarray, t0: int, t1: int, status: int) -> list[Diagnostic]:
        lim, cfg = self.lim, self.cfg
        n = x.shape[0]
        lo, hi = x.min().item(), x.max().item()     # Python numbers: cheaper to compare
        flat = bool(hi == lo)
        # a frame whose range excludes the no-signal code or the rails has none of them: the
        # masks are only built when they can count something (fast path)
        fast = self.fast
        counts = fast and self._int16       # integers: no NaN, so min and max bound every sample
        if counts and not lo <= lim.dead <= hi:
            is_dead, n_dead = None, 0
        else:
            is_dead = x == lim.dead
            n_dead = int(np.count_nonzero(is_dead))
        if counts and lim.lo < lo and hi < lim.hi:
            n_rail = 0
        else:
            n_rail = int(np.count_nonzero((x <= lim.lo) | (x >= lim.hi)))
        rail_share = n_rail / n            # == mean of the at-rail mask, in fewer calls
        seen: dict[str, str] = {}
        began: dict[str, int] = {}          # where a condition seen now really began (drift)
        if is_dead is not None and n_dead:
            dropouts = self._count_dropouts(is_dead, t0) if fast else self._count_dropouts_reference(is_dead, t0)
        else:
            dropouts = self._no_dropouts()
        if n_dead == n:
            seen["dead"] = "no-signal code for the whole frame"
        elif rail_share >= 0.5 or (flat and (status & STATUS_SATURATED) and n_rail == n):
            seen["saturated"] = f"{rail_share:.0%} of samples on a rail"
        elif flat:
            seen["stuck"] = f"output frozen at {float(x[0]):g}"
        else:
            since = t1 - int(cfg.intermittent_window_s * 1e9)
            recent = [t for t in self._dropouts if t >= since]
            if len(recent) >= 2:
                seen["intermittent"] = f"{len(recent)} dropouts in {cfg.intermittent_window_s:g} s"
            good = x[~is_dead] if is_dead is not None and n_dead else x
            if good.size >= 8:
                counted = None
                if counts:
                    counted = frame_stats_int(good, lo, hi) if not n_dead else \
                        frame_stats_int(good, good.min().item(), good.max().item())
                if counted is not None:
                    h, tonal = counted.h, None
                else:
                    h, tonal = _hf_int(good) if self._int16 else _hf_reference(good)
                thr = max(cfg.noise_factor * (self._floor or 0.0), cfg.noise_floor_fraction * lim.span)
                learning = self._floor is None
                if h > thr:
                    if tonal is None:         # read only here: the counting path leaves it out
                        tonal = _hf_int(good)[1]
                    key = "emi_burst" if tonal < cfg.tonal_ratio else "noisy"
                    seen[key] = f"high-frequency level {h:.3g} > {thr:.3g} (tonality {tonal:.2f})"
                elif learning and dropouts == 0:
                    self._learn(h, (t1 - t0) * 1e-9)
                if counted is not None:
                    level = counted.level
                else:
                    level = _median(good.astype(np.int32)) if self._int16 else _median(good)
                occupied = False
                idle = 0.0
                if lim.occupied_above is not None and self._levels:
                    if counted is not None:
                        p90 = counted.p90
                    else:
                        p90 = _p90_int(good) if self._int16 else float(np.percentile(good, 90))
                    idle = self._idle_reference(t1)
                    occupied = p90 - idle > lim.occupied_above
                if occupied:
                    # a valley between two vehicles (station.triggers.separation) is traffic
                    # moving over the loop, not a level stuck high: the occupancy starts again
                    above = p90 - idle
                    if self._occupied_since is None or level - idle < SEPARATION_RATIO * self._occupied_peak:
                        self._occupied_since = t0
                        self._occupied_peak = above
                    self._occupied_peak = max(self._occupied_peak, above)
                    if t1 - self._occupied_since > cfg.max_occupied_s * 1e9:
                        seen["drifting"] = (f"level more than {lim.occupied_above:.3g} above idle for "
                                            f"{(t1 - self._occupied_since) * 1e-9:.0f} s")
                        began["drifting"] = self._occupied_since
                else:
                    self._occupied_since = None
                    self._levels.append((t1, level))
                if not occupied and not (status & STATUS_WARMUP) and "noisy" not in seen and "emi_burst" not in seen:
                    d = self._drift()
                    if d is not None:
                        seen["drifting"], began["drifting"] = d
        return self._decide(seen, t0, t1, began)

    def _period_ns(self) -> int:
        """The sample period, known once the first block has been seen."""
        assert self._period is not None, "period asked before the first block"
        return self._period

    def _no_dropouts(self) -> int:
        """:meth:`_count_dropouts` of a frame without a no-signal sample."""
        self._run = 0
        return 0

    def _count_dropouts(self, is_dead: np.ndarray, t0: int) -> int:
        """Count no-signal runs reaching the minimum length (runs may span frames): a run
        counts once, at its start, when it reaches ``_min_run`` within this frame (the first
        run continues the previous frame's when it starts the frame)."""
        if not is_dead.any():
            self._run = 0
            return 0
        d = np.diff(np.concatenate([[0], is_dead.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        before = np.zeros(starts.shape[0], dtype=np.int64)
        if starts[0] == 0:
            before[0] = self._run
        total = before + (ends - starts)
        reached = np.flatnonzero((before < self._min_run) & (total >= self._min_run))
        period = self._period_ns()
        self._dropouts.extend(t0 + s * period for s in starts[reached].tolist())
        self._run = int(total[-1]) if ends[-1] == is_dead.shape[0] else 0
        return int(reached.size)

    def _count_dropouts_reference(self, is_dead: np.ndarray, t0: int) -> int:
        """:meth:`_count_dropouts` one run at a time (the reference)."""
        new = 0
        run = self._run
        if not is_dead.any():
            self._run = 0
            return 0
        # run lengths via the positions where the state changes
        d = np.diff(np.concatenate([[0], is_dead.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        for s, e in zip(starts, ends):
            length = int(e - s)
            before = run if s == 0 else 0
            if before < self._min_run <= before + length:
                self._dropouts.append(t0 + int(s) * self._period_ns())
                new += 1
            run = before + length if e == is_dead.size else 0
        self._run = run if is_dead[-1] else 0
        return new

    def _learn(self, h: float, frame_s: float) -> None:
        self._floor_samples.append(h)
        if len(self._floor_samples) * frame_s >= self.cfg.learn_s:
            self._floor = float(np.median(self._floor_samples))
            self._floor_samples = []

    def _idle_reference(self, t_ns: int) -> float:
        """The idle level a presence channel's occupancy is measured from: the lowest idle level
        of the last ``drift_window_s``.  Against the last one alone, a vehicle crawling onto the
        loop (2 km/h: its change builds up over 3.6 s, ~30 counts per frame) never looked
        occupied, and its ramp read as the idle level drifting.  (A drift as fast as such a ramp
        then reads as an occupancy, and is flagged when that lasts ``max_occupied_s``.)"""
        since = t_ns - int(self.cfg.drift_window_s * 1e9)
        recent = [v for t, v in self._levels if t >= since]
        return min(recent) if recent else self._levels[-1][1]

    def _drift(self) -> tuple[str, int] | None:
        """The drift seen over the recent idle levels, and the end of the frame it began in:
        :meth:`_drift_reference` walking the levels from the end without copying them all
        (only a candidate's levels are copied; the same comparisons in the same order)."""
        if not self.fast:
            return self._drift_reference()
        cfg, lim = self.cfg, self.lim
        levels = self._levels
        if len(levels) < 5:
            return None
        t_end, last = levels[-1]
        thr = max(cfg.drift_fraction * lim.span, lim.wander)
        window = cfg.drift_window_s * 1e9
        k = len(levels) - 1
        for t_k, v_k in islice(reversed(levels), 1, None):
            k -= 1
            if t_end - t_k > window:
                break
            delta = last - v_k
            if abs(delta) > thr and (t_end - t_k) >= 1e9:
                steps = np.diff([v for _, v in islice(levels, k, None)])
                if np.mean(np.sign(steps) == np.sign(delta)) >= cfg.monotonic_share:
                    rate = delta / ((t_end - t_k) * 1e-9)
                    return (f"idle level moved {delta:+.3g} in {(t_end - t_k) * 1e-9:.2f} s ({rate:+.3g}/s)",
                            t_k - self._frame_n * self._period_ns())
        return None

    def _drift_reference(self) -> tuple[str, int] | None:
        """:meth:`_drift` as first written."""
        cfg, lim = self.cfg, self.lim
        if len(self._levels) < 5:
            return None
        t_end, last = self._levels[-1]
        thr = max(cfg.drift_fraction * lim.span, lim.wander)
        levels = list(self._levels)
        for k in range(len(levels) - 2, -1, -1):
            t_k, v_k = levels[k]
            if t_end - t_k > cfg.drift_window_s * 1e9:
                break
            delta = last - v_k
            if abs(delta) > thr and (t_end - t_k) >= 1e9:
                steps = np.diff([v for _, v in levels[k:]])
                if np.mean(np.sign(steps) == np.sign(delta)) >= cfg.monotonic_share:
                    rate = delta / ((t_end - t_k) * 1e-9)
                    return (f"idle level moved {delta:+.3g} in {(t_end - t_k) * 1e-9:.2f} s ({rate:+.3g}/s)",
                            t_k - self._frame_n * self._period_ns())
        return None

    def _decide(self, seen: dict[str, str], t0: int, t1: int, began: dict[str, int] | None = None) -> list[Diagnostic]:
        out = []
        immediate = {"dead", "stuck", "intermittent"}
        for kind, tr in self._tracks.items():
            if kind in seen:
                if tr.streak == 0:
                    tr.first_ns = min(t0, (began or {}).get(kind, t0))
                tr.streak += 1
                tr.last_seen_ns = t1
                need = 1 if kind in immediate else self.cfg.confirm_frames
                if not tr.active and tr.streak >= need:
                    tr.active = True
                    out.append(Diagnostic(self.board, self.channel, kind, True, t1, tr.first_ns, seen[kind]))
            else:
                tr.streak = 0
                if tr.active and t1 - tr.last_seen_ns >= self.cfg.clear_s * 1e9:
                    tr.active = False
                    out.append(Diagnostic(self.board, self.channel, kind, False, t1, tr.first_ns, "cleared"))
        return out
