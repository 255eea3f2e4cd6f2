"""The sequence tracker's in-order shortcut agrees exactly with the reference path.

``StreamTracker.fast = False`` sends every block through the pending map and ``_release`` (as
first written); the shortcut hands the expected block straight on when nothing waits.  Random
streams with reordering, duplicates, late blocks, losses and a wrap of the sequence numbers
must give the same blocks, gaps, counters and state.
"""
from __future__ import annotations

import numpy as np
import pytest

from protocols.payloads.sample_block import SampleBlock
from station.ingest.stream_tracker import SEQ_MOD, StreamTracker


class ReferenceTracker(StreamTracker):
    fast = False


def _arrivals(rng: np.random.Generator, start: int) -> list[int]:
    """Sequence numbers as a transport may deliver them: mostly in order, some swapped,
    repeated, lost or very late."""
    seqs = [(start + i) % SEQ_MOD for i in range(400)]
    out: list[int] = []
    for i, s in enumerate(seqs):
        r = rng.random()
        if r < 0.05:
            continue                                   # lost
        out.append(s)
        if r < 0.10:
            out.append(s)                              # duplicate
        elif r < 0.15 and i > 20:
            out.append(seqs[i - int(rng.integers(1, 20))])   # late or duplicate
    for _ in range(40):                                # local reordering
        j = int(rng.integers(0, len(out) - 3))
        k = j + int(rng.integers(1, 4))
        out[j], out[k] = out[k], out[j]
    return out


@pytest.mark.parametrize("seed", range(10))
def test_in_order_shortcut_gives_the_reference_blocks_gaps_and_counters(seed: int) -> None:
    rng = np.random.default_rng(seed)
    start = SEQ_MOD - 150 if seed % 2 else int(rng.integers(0, 1000))   # odd seeds wrap
    reorder = int(rng.integers(1, 9))
    fast, ref = StreamTracker(reorder), ReferenceTracker(reorder)
    x = np.zeros(5, dtype=np.int16)
    for s in _arrivals(rng, start):
        blk = SampleBlock("c", s, ((s - start) % SEQ_MOD) * 5_000, 1_000, x)
        assert fast.push(blk) == ref.push(blk)
        assert (fast.expected, fast.last_end_ns, sorted(fast.pending), list(fast._lost)) == \
               (ref.expected, ref.last_end_ns, sorted(ref.pending), list(ref._lost))
        assert fast.stats == ref.stats
    assert fast.finish((start + 450) % SEQ_MOD) == ref.finish((start + 450) % SEQ_MOD)
    assert fast.stats == ref.stats and fast.stats.processed > 300
