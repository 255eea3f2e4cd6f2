"""Streaming axle-pulse detection on one weighing channel.

Each conditioned block (force on the sensor, N) goes through:

1. **baseline tracking**: the zero line of the sensor follows slow drift with time constant
   ``baseline_tau_s``, updated only from blocks with no wheel on the sensor (frozen during
   pulses, so a long vehicle does not pull it up);
2. **hysteresis trigger** on the baseline-corrected signal (:mod:`.hysteresis`);
3. **pulse integration** over the trigger window widened by ``guard`` samples on each side, so
   the ramps below the threshold are counted too (a threshold-only window biases the integral
   low by a few per cent); the integral ``∫F dt`` and its centroid time go into a :class:`Hit`.

State (baseline, samples of an unfinished pulse, the guard history) is carried across blocks,
like ObsPy's ``RtTrace``, so a pulse split over two blocks gives the same hit as in one block.
The work buffer is bounded: a "pulse" longer than ``max_pulse_s`` is cut, counted, and dropped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hysteresis import hysteresis_triggers, mean_f64


@dataclass(frozen=True)
class Hit:
    """One wheel (or wheel set) crossing one line sensor."""

    channel: str
    t_s: float            # centroid time (site clock, Unix s): tyre centre over the sensor centre
    area_ns: float        # integral of the force on the sensor over the passage, N s
    peak_n: float
    t_on_s: float
    t_off_s: float
    saturated: bool = False


class PulseDetector:
    #: take the exact idle-block shortcut (False: the reference path, for the agreement tests)
    fast = True

    def __init__(self, channel: str, *, on_n: float, off_n: float, baseline_tau_s: float,
                 guard: int = 16, max_pulse_s: float = 1.0):
        self.channel = channel
        self.on, self.off = on_n, off_n
        self.tau = baseline_tau_s
        self.guard = guard
        self.max_pulse_s = max_pulse_s
        self.baseline: float | None = None
        self._buf = np.zeros(0)          # baseline-corrected samples not yet fully consumed
        self._buf_start = 0              # global index of _buf[0]
        self._scan_from = 0              # global index from which onsets are searched
        self._sat = np.zeros(0, dtype=bool)
        self._origin_ns: int | None = None
        self._period_ns = 0
        self.next_index = 0              # global index of the next expected sample
        self.too_long = 0
        #: the last scan found no trigger at all, so no kept sample is above ``on`` (the kept
        #: samples always lie in the region the next scan covers): a block wholly below ``off``
        #: then needs no scan (see :meth:`_idle_block`)
        self._quiet = True
        #: the saturation flags of a kept guard (read-only, shared: never written in place)
        self._sat_guard = {flag: np.full(guard, flag) for flag in (False, True)}
        for a in self._sat_guard.values():
            a.flags.writeable = False

    # -- time bookkeeping ---------------------------------------------------------------------
    def _t(self, idx: float) -> float:
        assert self._origin_ns is not None, "time asked before the first block"
        return (self._origin_ns + idx * self._period_ns) * 1e-9

    @property
    def safe_time_s(self) -> float:
        """Every hit that ends before this time has been emitted."""
        origin = self._origin_ns
        if origin is None:
            return float("-inf")
        # _t(self._buf_start) written out: the lanes ask for it several times per block
        return (origin + self._buf_start * self._period_ns) * 1e-9

    def reset(self) -> None:
        """Forget an unfinished pulse (after a gap in the data)."""
        self._buf = np.zeros(0)
        self._sat = np.zeros(0, dtype=bool)
        self._origin_ns = None

    # -- processing -----------------------------------------------------------------------------
    def process(self, t0_ns: int, period_ns: int, x: np.ndarray, saturated: bool = False) -> list[Hit]:
        if self._origin_ns is None:
            self._origin_ns, self._period_ns = t0_ns, period_ns
            self._buf_start = self._scan_from = 0
            self.next_index = 0
        start = int(round((t0_ns - self._origin_ns) / self._period_ns))
        if start != self.next_index:          # discontinuity: restart cleanly at this block
            self._origin_ns = t0_ns
            self._buf = np.zeros(0)
            self._sat = np.zeros(0, dtype=bool)
            self._buf_start = self._scan_from = 0
            start = 0
        if self.baseline is None:
            self.baseline = float(np.median(x))
        self.next_index = start + x.shape[0]
        # max(x - b) == max(x) - b (rounding is monotonic; a NaN fails both tests), so the idle
        # test needs no corrected copy of the block, and the idle path only its last samples
        if self.fast and self._quiet and x.shape[0] and x.max() - self.baseline <= self.off:
            self._idle_block(x, x[max(x.shape[0] - self.guard, 0):] - self.baseline, period_ns, saturated)
            return []
        f = x - self.baseline
        buf = np.concatenate([self._buf, f])
        sat = np.concatenate([self._sat, np.full(x.shape[0], saturated)])
        hits, keep_from = self._scan(buf, sat)
        idle = not hits and keep_from >= self._buf_start + buf.shape[0] - self.guard and not np.any(f > self.off)
        if idle:
            alpha = min(1.0, x.shape[0] * period_ns * 1e-9 / self.tau)
            self.baseline += alpha * (float(np.mean(x)) - self.baseline)
        cut = keep_from - self._buf_start
        max_len = int(self.max_pulse_s * 1e9 / self._period_ns) + 2 * self.guard
        if buf.shape[0] - cut > max_len:          # bounded buffer: a stuck-high channel
            self.too_long += 1
            cut = buf.shape[0] - self.guard
            self._scan_from = self._buf_start + buf.shape[0]
        self._buf = buf[cut:]
        self._sat = sat[cut:]
        self._buf_start += cut
        return hits

    def _idle_block(self, x: np.ndarray, f: np.ndarray, period_ns: int, saturated: bool) -> None:
        """The fast path of :meth:`process` for a block below ``off`` after a scan that found
        nothing: exactly what the full path does then (no trigger, idle: the baseline moves,
        the last ``guard`` samples are kept), without concatenating and scanning the block.
        ``f``: the baseline-corrected last ``guard`` samples of ``x`` (all of them if fewer).
        ``tests/performance`` checks the two paths agree."""
        g = self.guard
        n = x.shape[0]
        total = self._buf.shape[0] + n
        if n >= g:
            self._buf = f
            self._sat = self._sat_guard[saturated]
        else:
            self._buf = np.concatenate([self._buf, f])[max(total - g, 0):]
            self._sat = np.concatenate([self._sat, np.full(f.shape[0], saturated)])[max(total - g, 0):]
        self._buf_start += max(total - g, 0)
        alpha = min(1.0, x.shape[0] * period_ns * 1e-9 / self.tau)
        assert self.baseline is not None
        self.baseline += alpha * (mean_f64(x) - self.baseline)

    def _scan(self, buf: np.ndarray, sat: np.ndarray) -> tuple[list[Hit], int]:
        """Emit complete pulses in ``buf``; return them and the global index to keep from."""
        g = self.guard
        base = self._buf_start
        lo = max(self._scan_from - base, 0)
        hits: list[Hit] = []
        keep_from = base + max(buf.shape[0] - g, 0)
        prev_end = lo
        triggers = hysteresis_triggers(buf[lo:], self.on, self.off)
        self._quiet = not triggers
        for on_i, off_i in triggers:
            on_i += lo
            if off_i < 0:
                keep_from = base + max(on_i - g, prev_end, 0)
                break
            off_i += lo
            w0 = max(on_i - g, prev_end, 0)
            w1 = off_i + g
            if w1 > buf.shape[0]:            # post-guard not complete yet
                keep_from = base + max(on_i - g, prev_end, 0)
                break
            seg = buf[w0:w1]
            area = float(np.sum(seg)) * self._period_ns * 1e-9
            idx = np.arange(w0, w1, dtype=np.float64) + base
            pos = np.clip(seg, 0.0, None)
            centroid = float(np.dot(idx, pos) / np.sum(pos)) if np.sum(pos) > 0 else float(on_i + base)
            hits.append(Hit(self.channel, self._t(centroid), area, float(np.max(seg)),
                            self._t(on_i + base), self._t(off_i + base), bool(np.any(sat[w0:w1]))))
            prev_end = w1
            self._scan_from = base + w1
            keep_from = base + max(buf.shape[0] - g, w1)
        return hits, keep_from
