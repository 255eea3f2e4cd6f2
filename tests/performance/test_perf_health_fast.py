"""The health detector's fast paths agree exactly with their references.

``frame_stats_int`` (a frame's statistics by counting) against ``_hf_int`` / ``_median`` /
``_p90_int`` and the float references; the vectorised dropout count against the loop; and a
whole ``ChannelHealth`` with ``fast = True`` against ``fast = False`` (the detector as first
written) on random block streams with every fault kind, gaps and a dtype change.  Comparisons
are ``==``: the golden records depend on these floats bit for bit.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from protocols.payloads.sample_block import STATUS_SATURATED, STATUS_WARMUP, SampleBlock
from station.health import ChannelHealth, ChannelLimits, HealthSettings
from station.health.count_stats import MAX_RANGE, frame_stats_int
from station.health.detector import _hf_int, _hf_reference, _median, _p90_int


def _check_stats(x: np.ndarray) -> None:
    """frame_stats_int(x) is the references' value (or None beyond MAX_RANGE)."""
    lo, hi = int(x.min()), int(x.max())
    got = frame_stats_int(x, lo, hi)
    if hi - lo > MAX_RANGE:
        assert got is None
        return
    assert got is not None
    xf = x.astype(np.float64)
    assert got.level == _median(x.astype(np.int32)) == float(np.median(xf))
    assert got.p90 == _p90_int(x) == float(np.percentile(xf, 90))
    if x.size >= 3:
        assert got.h == _hf_int(x)[0] == _hf_reference(xf)[0]


def test_frame_stats_by_counting_match_the_references_on_random_frames() -> None:
    rng = np.random.default_rng(11)
    for _ in range(1500):
        n = int(rng.integers(2, 1300))
        kind = int(rng.integers(0, 5))
        if kind == 0:      # idle noise around a level
            x = np.round(rng.standard_normal(n) * rng.uniform(0.2, 15)) + rng.integers(-3000, 3000)
        elif kind == 1:    # few codes, many ties
            x = rng.integers(-3, 4, n)
        elif kind == 2:    # a pulse on the noise: a wide range, counted or not
            x = np.round(rng.standard_normal(n) * 3)
            c = int(rng.integers(0, n))
            x[c: c + 20] += rng.integers(100, 5000)
        elif kind == 3:    # uniform over a random range
            x = rng.integers(0, int(rng.integers(1, 2 * MAX_RANGE)), n)
        else:              # near the rails of a 16-bit converter
            x = np.clip(np.round(rng.standard_normal(n) * 4) + rng.choice([-32766, 32765]), -32768, 32767)
        _check_stats(x.astype(np.int16))


@pytest.mark.parametrize("x", [
    np.array([5, 5], dtype=np.int16),                       # two samples, flat
    np.array([1, 2, 3], dtype=np.int16),                    # three samples
    np.full(1250, 7, dtype=np.int16),                       # flat frame (range 0)
    np.array([-32768] * 600 + [32767] * 650, dtype=np.int16),   # both rails: beyond the range
    np.array([32767] * 1249 + [32766], dtype=np.int16),     # saturated high
    np.array([-32768, -32767] * 400, dtype=np.int16),       # saturated low, alternating
    np.array([0, MAX_RANGE] * 50, dtype=np.int16),          # exactly the widest counted range
    np.array([0, MAX_RANGE + 1] * 50, dtype=np.int16),      # one beyond: the partitions
    np.array([65535, 65534, 0, 1], dtype=np.uint16)[:2],    # unsigned 16-bit at its top
    np.arange(1001, dtype=np.int16),                        # every value once
], ids=lambda x: f"n{x.size}")
def test_frame_stats_by_counting_edge_cases(x: np.ndarray) -> None:
    _check_stats(x)


@pytest.mark.parametrize("seed", range(6))
def test_vectorised_dropout_count_matches_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    lim = ChannelLimits(-32768, 32767, 65536.0, min_dropout_samples=int(rng.integers(1, 10)))
    fast, ref = ChannelHealth("b", "c", lim), ChannelHealth("b", "c", lim)
    for det in (fast, ref):
        det._period = 200_000
        det._min_run = lim.min_dropout_samples
    t0 = 1_000_000_000
    for _ in range(200):
        n = int(rng.integers(1, 300))
        mask = rng.random(n) < rng.choice([0.05, 0.5, 0.95, 1.0])
        if rng.random() < 0.2:
            mask[:] = True
        assert fast._count_dropouts(mask, t0) == ref._count_dropouts_reference(mask, t0)
        assert fast._run == ref._run and list(fast._dropouts) == list(ref._dropouts)
        t0 += n * 200_000


SPELLS = ("idle", "dead", "dropouts", "rail", "stuck", "tone", "noise", "pulses", "drift")


def _stream(rng: np.random.Generator, loop: bool) -> list[SampleBlock]:
    """A channel's blocks of odd lengths: spells (a second or more) of idle noise, of every
    fault and of traffic, a gap now and then, a saturated or warming-up status at times."""
    period = 1_000_000 if loop else 200_000
    blocks: list[SampleBlock] = []
    t0, seq = 1_700_000_000_000_000_000, 0
    level = 0.0 if loop else 1000.0
    for spell in ["idle"] * 3 + list(rng.choice(SPELLS, 14)):
        for _ in range(int(rng.integers(5, 40))):
            n = int(rng.integers(1, 400))
            x = level + np.round(rng.standard_normal(n) * (2.0 if loop else 4.0))
            if spell == "dead":
                x[:] = 0
            elif spell == "dropouts":
                x[rng.random(n) < 0.05] = 0
            elif spell == "rail":
                x[:] = 32767
            elif spell == "stuck":
                x[:] = 77
            elif spell == "tone":
                x += np.round(400 * np.sin(np.arange(n) * 0.5))     # tonal: EMI
            elif spell == "noise":
                x += np.round(rng.standard_normal(n) * 300)
            elif spell == "pulses" and rng.random() < 0.5:
                c = int(rng.integers(0, n))
                x[c: c + 30] += 3000 if not loop else 400
            elif spell == "drift":
                level += 150.0
            status = STATUS_SATURATED if rng.random() < 0.05 else (STATUS_WARMUP if rng.random() < 0.03 else 0)
            if rng.random() < 0.01:
                t0 += int(rng.integers(1, 50)) * period          # a gap: framing restarts
            blocks.append(SampleBlock("c", seq, t0, period, np.clip(x, -32768, 32767).astype(np.int16), status))
            t0 += n * period
            seq += 1
    return blocks


def _state(det: ChannelHealth) -> tuple[Any, ...]:
    return (det._buf_t0, det._run, list(det._dropouts), list(det._levels), det._occupied_since,
            det._floor, list(det._floor_samples), det._status, det._int16,
            [(k, t.streak, t.first_ns, t.active, t.last_seen_ns) for k, t in det._tracks.items()])


@pytest.mark.parametrize("seed", range(10))
@pytest.mark.parametrize("loop", [False, True])
def test_channel_health_fast_path_gives_the_reference_diagnostics_and_state(seed: int, loop: bool) -> None:
    rng = np.random.default_rng(1000 + seed)
    lim = (ChannelLimits(-32768, 32767, 65536.0, 0.0, min_dropout_samples=8, occupied_above=150.0) if loop
           else ChannelLimits(-32768, 32767, 65536.0, wander=30.0))
    settings = HealthSettings(learn_s=1.0)
    fast, ref = ChannelHealth("b", "c", lim, settings), ChannelHealth("b", "c", lim, settings)
    ref.fast = False
    blocks = _stream(rng, loop)
    if seed % 3 == 0:      # the channel turns to float samples half way: the float statistics
        half = len(blocks) // 2
        blocks[half:] = [SampleBlock(b.channel, b.seq, b.t0_ns, b.period_ns, b.samples.astype(np.float32),
                                     b.status) for b in blocks[half:]]
    raised = 0
    for b in blocks:
        got, want = fast.update(b), ref.update(b)
        assert got == want
        assert _state(fast) == _state(ref)
        raised += len(got)
    assert raised > 0     # the stream exercised the decisions, not only the idle path
