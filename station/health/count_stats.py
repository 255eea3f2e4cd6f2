"""A health frame's robust statistics by counting, for integer counts of a small range.

Why: the detector's medians (of the frame, of its 1st and 2nd differences and of their absolute
deviations) and its 90th percentile were five to seven ``np.partition`` calls on arrays of a
frame's length (1250 samples at 5 kHz), each a few µs of dispatch and copy.  An idle channel's
counts span a few dozen codes, so one histogram (``np.bincount``) of the frame and its first
differences side by side, and its cumulative sum, give every order statistic by one
``searchsorted``; the absolute deviations' histogram is the differences' histogram re-binned
about their median.  The tonality (from the 2nd differences) is only read when the frame is
noisy, so the detector asks for it then (``_hf_int``), not here.

Every statistic is an order statistic of integers (or half the sum of two), combined with the
arithmetic of the references (:func:`station.health.detector._hf_int`, ``_median`` and
``_p90_int``), so the floats are the same bit for bit; ``tests/performance`` checks that on
random frames and edge cases.  A frame whose range exceeds :data:`MAX_RANGE` (a wheel pulse)
would need large histograms; :func:`frame_stats_int` then returns ``None`` and the caller
takes the partition path.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: widest frame range (max - min) taken by counting: the histograms have up to
#: 4 * MAX_RANGE + 1 bins, beyond which the partitions are quicker
MAX_RANGE = 2048
#: 0, 2, 4, ...: the doubled bin values of a histogram (sliced, never written)
_TWICE = np.arange(0, 2 * (2 * MAX_RANGE + 1), 2, dtype=np.int64)
_TWICE.flags.writeable = False
_SQRT2 = np.sqrt(2.0)


class FrameStats(NamedTuple):
    """High-frequency level ``h``, idle level (median) and 90th percentile of a frame."""

    h: float
    level: float
    p90: float


def _order(n: int) -> tuple[int, int]:
    """The 0-based ranks whose mean is the median of ``n`` values (one rank twice if odd)."""
    k = n // 2
    return (k, k) if n % 2 else (k - 1, k)


def _median_of(a: int, b: int) -> float:
    """``_median`` as the references compute it, from the two middle values (equal if odd)."""
    return float(a) if a == b else 0.5 * (a + b)


def frame_stats_int(x: np.ndarray, lo: int, hi: int) -> FrameStats | None:
    """:class:`FrameStats` of integer counts ``x`` (at least 2) whose minimum and maximum are
    ``lo`` and ``hi``, or None when ``hi - lo`` exceeds :data:`MAX_RANGE` (use the partitions).

    ``h`` is ``_hf_int(x)[0]``, ``level`` ``_median(x)``, ``p90`` ``_p90_int(x)`` (of
    station.health.detector), bit for bit.  One histogram holds ``x - lo`` in bins ``[0, r]``
    and the 1st differences ``d`` in bins ``[r + 1, 3r + 1]`` (``r = hi - lo``); the
    differences' bins, re-binned by their doubled distance to twice their median, are the
    histogram of ``|2 d - 2 median|``."""
    r = hi - lo
    if r > MAX_RANGE:
        return None
    n = x.shape[0]
    n1 = n - 1
    w = np.empty(n + n1, dtype=np.int64)
    w[:n] = x
    w[:n] -= lo
    np.subtract(w[1:n], w[:n1], out=w[n:])
    w[n:] += 2 * r + 1                    # d + r, after the r + 1 bins of x
    hist = np.bincount(w, minlength=3 * r + 2)
    c = hist.cumsum()
    vi = (n - 1) * 0.9                    # numpy's virtual index of the 90th percentile
    j = int(vi // 1)
    a0, b0 = _order(n)
    a1, b1 = _order(n1)
    q = c.searchsorted((a0, b0, j, min(j + 1, n - 1), n + a1, n + b1), side="right").tolist()
    level = _median_of(q[0] + lo, q[1] + lo)
    # numpy's two-sided lerp between the neighbours of the virtual index
    pa, pb = float(q[2] + lo), float(q[3] + lo)
    gamma = vi - j
    dp = pb - pa
    p90 = float(pb - dp * (1 - gamma)) if gamma >= 0.5 else float(pa + dp * gamma)
    # twice the median of d (an integer); bin i of d (value i - r) deviates by |2i - (2r + m)|
    m = q[4] + q[5] - 2 * (r + 1) - 2 * r
    dev = np.abs(_TWICE[: 2 * r + 1] - (2 * r + m))
    cd = np.bincount(dev, weights=hist[r + 1:], minlength=4 * r + 1).cumsum()   # exact counts
    s = cd.searchsorted((a1, b1), side="right").tolist()
    mad = _median_of(s[0], s[1]) / 2
    return FrameStats(float(1.4826 * mad / _SQRT2), level, p90)
