"""Vehicle separation inside one loop occupancy: where tailgating vehicles' bodies follow so
closely that the loop never falls below its off threshold between them.

An inductive loop reads the metal over it.  When the gap between two vehicles is shorter than
the loop (a 2 m loop, 1 m bumper to bumper in a crawling queue), the loop never empties, but
the signal falls while the gap passes: with a body of uniform signature it reaches the part of
the following vehicle over the loop, ``(loop - gap) / loop`` of that vehicle's plateau (half of
it for 1 m in 2 m), then rises again to its plateau.  Loop detectors separate vehicles there by
the depth of that valley against the peaks on both sides (the FHWA Traffic Detector Handbook,
3rd ed. 2006, ch. 2: detectors' "vehicle separation" at short gaps needs the loop shorter than
the gap, or a drop of the signal between the vehicles).  Here a valley splits the occupancy
when it is below ``ratio`` times the highest level before it and below ``ratio`` times a level
the signal reaches after it, and at least ``depth`` below both (the detector passes its on
threshold: a dip smaller than what starts a presence is noise or a body's own profile); with
``ratio`` 0.7 that separates gaps down to 0.6 m on a 2 m loop, and neither a body's plateau
nor the ramps at its ends split under noise (tests/foundation/test_triggers.py).

Both functions are pure and take the baseline-corrected samples of one occupancy from its
first sample above the on threshold.  The scan restarts from each cut as from a new
occupancy, so a stream cut into blocks (an open occupancy scanned again as it grows) finds the
same cuts as the whole segment at once.
"""
from __future__ import annotations

import numpy as np

#: a valley below this share of the highest level before it and of a level after it separates
#: two vehicles (see the module docstring)
SEPARATION_RATIO = 0.7


def valley_cuts_reference(seg: np.ndarray, ratio: float = SEPARATION_RATIO, depth: float = 0.0) -> list[int]:
    """The rule, sample by sample: indices where one vehicle ends and the next begins."""
    y = seg.tolist()
    cuts: list[int] = []
    start = 0
    while start < len(y):
        peak = float("-inf")
        low, at = float("inf"), -1
        cut = -1
        for i in range(start, len(y)):
            v = y[i]
            if v >= peak:
                peak, low, at = v, v, i
            elif v < low:
                low, at = v, i
            elif low < ratio * peak and v * ratio > low and peak - low > depth and v - low > depth and at > start:
                cut = at
                break
        if cut < 0:
            break
        cuts.append(cut)
        start = cut
    return cuts


def valley_cuts(seg: np.ndarray, ratio: float = SEPARATION_RATIO, depth: float = 0.0) -> list[int]:
    """:func:`valley_cuts_reference`, with an exact shortcut for the common case: a cut needs a
    sample below ``ratio`` times, and ``depth`` below, the highest level before it and the
    highest level after it; when no sample is (one vehicle, most occupancies) there is none."""
    if seg.shape[0] < 3:
        return []
    before = np.maximum.accumulate(seg)
    after = np.maximum.accumulate(seg[::-1])[::-1]
    if not np.any((seg < ratio * before) & (after * ratio > seg) & (before - seg > depth) & (after - seg > depth)):
        return []
    return valley_cuts_reference(seg, ratio, depth)
