"""Vehicle presence over an inductive loop, and the vehicle's magnetic length.

Hysteresis on the baseline-corrected inductance change gives the occupancy interval; within
it, the times where the profile crosses half its peak on the way up and on the way down are
the front and the rear of the vehicle passing the loop centre (for a body of uniform signature
longer than the loop), so ``length = speed * (t_fall - t_rise)``.

An occupancy that holds vehicles closer than the loop is long (a crawling queue keeps the loop
occupied for minutes): it is cut into one presence per vehicle at the valleys between them
(:mod:`.separation`), the parts before the last valley as soon as it is confirmed, so the lane
can close each vehicle while the queue still covers the loop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hysteresis import hysteresis_triggers, mean_f64
from .separation import SEPARATION_RATIO, valley_cuts


@dataclass(frozen=True)
class Presence:
    channel: str
    t_on_s: float
    t_off_s: float
    t_rise_half_s: float
    t_fall_half_s: float
    peak: float


def _crossing(y: np.ndarray, level: float, rising: bool) -> float:
    """Fractional index of the first (rising) or last (falling) crossing of ``level``."""
    above = y >= level
    if rising:
        i = int(np.argmax(above))
        if i == 0:
            return 0.0
        y0, y1 = y[i - 1], y[i]
        return i - 1 + (level - y0) / (y1 - y0) if y1 != y0 else float(i)
    i = int(len(y) - 1 - np.argmax(above[::-1]))
    if i >= len(y) - 1:
        return float(len(y) - 1)
    y0, y1 = y[i], y[i + 1]
    return i + (y0 - level) / (y0 - y1) if y0 != y1 else float(i)


class PresenceDetector:
    #: take the exact idle-block shortcut (False: the reference path, for the agreement tests)
    fast = True

    def __init__(self, channel: str, *, on: float, off: float, baseline_tau_s: float,
                 max_presence_s: float = 30.0, separation_ratio: float | None = SEPARATION_RATIO):
        self.channel = channel
        #: valley depth that separates two vehicles in one occupancy (None: never separate)
        self.separation_ratio = separation_ratio
        self.on, self.off = on, off
        self.tau = baseline_tau_s
        self.max_presence_s = max_presence_s
        self.baseline: float | None = None
        self._open: list[np.ndarray] = []     # samples of the open presence
        self._open_t0_ns: int | None = None
        self._period_ns = 0
        self.next_t_ns: int | None = None
        self.too_long = 0

    @property
    def open_since_s(self) -> float | None:
        return None if self._open_t0_ns is None else self._open_t0_ns * 1e-9

    @property
    def safe_time_s(self) -> float:
        if self.next_t_ns is None:
            return float("-inf")
        return (self._open_t0_ns if self._open_t0_ns is not None else self.next_t_ns) * 1e-9

    def reset(self) -> None:
        self._open = []
        self._open_t0_ns = None

    def _cuts(self, seg: np.ndarray) -> list[int]:
        if self.separation_ratio is None:
            return []
        return valley_cuts(seg, self.separation_ratio, depth=self.on)

    def _presence(self, buf: np.ndarray, buf_t0: int, period_ns: int, i0: int, i1: int) -> Presence:
        """The presence of samples ``buf[i0:i1]`` (``buf[0]`` at ``buf_t0``)."""
        seg = buf[i0:i1]
        peak = float(np.max(seg))
        r = _crossing(seg, peak / 2, True) + i0
        fl = _crossing(seg, peak / 2, False) + i0

        def ts(i: float) -> float:
            return (buf_t0 + i * period_ns) * 1e-9
        return Presence(self.channel, ts(i0), ts(i1), ts(r), ts(fl), peak)

    def process(self, t0_ns: int, period_ns: int, x: np.ndarray) -> list[Presence]:
        self._period_ns = period_ns
        # a block within half a sample of where the last one ended continues it (a board's
        # stamps mapped to station time move by microseconds, station.sync); beyond, a gap
        if self.next_t_ns is not None and 2 * abs(t0_ns - self.next_t_ns) >= period_ns:
            self.reset()
        self.next_t_ns = t0_ns + x.shape[0] * period_ns
        if self.baseline is None:
            self.baseline = float(np.median(x))
        if self.fast and self._open_t0_ns is None and x.shape[0] and x.max() - self.baseline <= self.off:
            # nothing open and the whole block below ``off``: no trigger can start (off < on),
            # so this is the idle path of the full scan below, without the scan (and without
            # the corrected copy: max(x - b) == max(x) - b, rounding being monotonic)
            alpha = min(1.0, x.shape[0] * period_ns * 1e-9 / self.tau)
            self.baseline += alpha * (mean_f64(x) - self.baseline)
            return []
        f = x - self.baseline
        out: list[Presence] = []
        if self._open_t0_ns is not None:
            buf = np.concatenate(self._open + [f])
            buf_t0 = self._open_t0_ns
            active = True
        else:
            buf, buf_t0, active = f, t0_ns, False
        trig = hysteresis_triggers(buf, self.on, self.off, active=active)
        self._open, self._open_t0_ns = [], None
        for on_i, off_i in trig:
            end = buf.shape[0] if off_i < 0 else off_i
            cuts = [on_i + c for c in self._cuts(buf[on_i:end])]
            bounds = [on_i, *cuts] if off_i < 0 else [on_i, *cuts, off_i]
            for i0, i1 in zip(bounds, bounds[1:]):
                out.append(self._presence(buf, buf_t0, period_ns, i0, i1))
            if off_i < 0:
                rest = bounds[-1]          # the vehicle still over the loop
                seg = buf[rest:]
                if seg.shape[0] * period_ns * 1e-9 > self.max_presence_s:
                    self.too_long += 1       # bounded: a stuck loop does not grow memory
                    break
                self._open = [seg]
                self._open_t0_ns = buf_t0 + rest * period_ns
                break
        if not trig and not np.any(f > self.off):
            alpha = min(1.0, x.shape[0] * period_ns * 1e-9 / self.tau)
            self.baseline += alpha * (float(np.mean(x)) - self.baseline)
        return out
