"""Hysteresis triggers (fast vs reference), pulse integration across blocks, presence."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from station.triggers.hysteresis import hysteresis_triggers, hysteresis_triggers_reference
from station.triggers.presence import PresenceDetector
from station.triggers.pulse_detector import PulseDetector


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 10_000), active=st.booleans())
def test_fast_trigger_equals_reference(seed, active):
    rng = np.random.default_rng(seed)
    f = np.cumsum(rng.normal(0, 1, rng.integers(1, 400)))
    assert hysteresis_triggers(f, 2.0, 0.5, active) == hysteresis_triggers_reference(f, 2.0, 0.5, active)


def test_hysteresis_does_not_chatter():
    f = np.array([0, 3, 1.5, 3, 1.5, 0.2, 0, 3, 0.1])
    assert hysteresis_triggers(f, 2.0, 1.0) == [(1, 5), (7, 8)]
    with pytest.raises(ValueError):
        hysteresis_triggers(f, 1.0, 2.0)


def trapezoid(n_total: int, start: int, rise: int, flat: int, height: float) -> np.ndarray:
    x = np.zeros(n_total)
    ramp = np.linspace(0, height, rise + 1)[1:]
    x[start:start + rise] = ramp
    x[start + rise:start + rise + flat] = height
    x[start + rise + flat:start + 2 * rise + flat] = ramp[::-1]
    return x


FS = 5000
PERIOD = 200_000


@pytest.mark.parametrize("block", [10_000, 500, 137, 31])
def test_pulse_area_and_centroid_do_not_depend_on_block_boundaries(block):
    x = 1000.0 + trapezoid(10_000, 4000, 8, 30, 2000.0)
    det = PulseDetector("c", on_n=150, off_n=60, baseline_tau_s=2.0)
    hits = []
    for i in range(0, x.size, block):
        hits += det.process(i * PERIOD, PERIOD, x[i:i + block])
    assert len(hits) == 1
    h = hits[0]
    assert h.area_ns == pytest.approx(float(np.sum(x - 1000.0)) / FS, rel=1e-9)
    centre = 4000 + (2 * 8 + 30 - 1) / 2
    assert h.t_s == pytest.approx(centre / FS, abs=1e-9)


def test_baseline_follows_drift_but_not_pulses():
    n = 5000 * 20
    t = np.arange(n) / FS
    x = 500 + 10 * t          # slow drift: 10 N/s
    x = x + trapezoid(n, 50_000, 8, 40, 3000)
    det = PulseDetector("c", on_n=150, off_n=60, baseline_tau_s=1.0)
    hits = []
    for i in range(0, n, 500):
        hits += det.process(i * PERIOD, PERIOD, x[i:i + 500])
    assert len(hits) == 1
    assert det.baseline == pytest.approx(x[-1], abs=15.0)   # tracked within 1.5 s of drift
    assert hits[0].area_ns == pytest.approx(np.sum(trapezoid(n, 50_000, 8, 40, 3000)) / FS, rel=0.01)


def test_stuck_high_channel_is_bounded():
    det = PulseDetector("c", on_n=150, off_n=60, baseline_tau_s=1.0, max_pulse_s=0.5)
    det.process(0, PERIOD, np.zeros(500))
    for k in range(1, 40):
        det.process(k * 500 * PERIOD, PERIOD, np.full(500, 5000.0))
    assert det.too_long >= 1
    assert det._buf.size <= 0.5 * FS + 2 * det.guard + 500


def test_presence_and_half_height_length():
    n = 6000
    x = np.zeros(n)
    # body 10 m long at 20 m/s over a 2 m loop: ramp 0.1 s, plateau 0.4 s, ramp 0.1 s
    x[1000:1100] = np.linspace(0, 1.0, 100)
    x[1100:1500] = 1.0
    x[1500:1600] = np.linspace(1.0, 0, 100)
    det = PresenceDetector("loop", on=0.25, off=0.12, baseline_tau_s=2.0)
    ps = []
    for i in range(0, n, 100):
        ps += det.process(i * 1_000_000, 1_000_000, x[i:i + 100])
    assert len(ps) == 1
    p = ps[0]
    assert (p.t_fall_half_s - p.t_rise_half_s) * 20.0 == pytest.approx(10.0, abs=0.05)


def _queue_over_loop(gap_m: float, n_cars: int = 3, v: float = 1.64, noise: float = 0.01,
                     seed: int = 1) -> tuple[np.ndarray, list[float]]:
    """1 kHz inductance change (% of L) of ``n_cars`` 4.5 m bodies (0.9 % each when covering a
    2 m loop) crawling over it ``gap_m`` apart, and the times each one's rear leaves the loop."""
    L, car, fs = 2.0, 4.5, 1000
    t = np.arange(0, (n_cars * (car + gap_m) + L + 2.0) / v + 1.0, 1 / fs)
    front = v * t - 1.0
    x = np.zeros(t.size)
    leave = []
    for k in range(n_cars):
        f = front - k * (car + gap_m)
        x += 0.9 * np.clip(np.minimum(f, L) - np.maximum(f - car, 0.0), 0.0, None) / L
        leave.append((L + car + 1.0 + k * (car + gap_m)) / v)
    return x + np.random.default_rng(seed).normal(0.0, noise, t.size), leave


@pytest.mark.parametrize("seed", range(20))
def test_valley_cuts_fast_equals_reference(seed):
    from station.triggers.separation import valley_cuts, valley_cuts_reference
    rng = np.random.default_rng(seed)
    x = np.abs(np.cumsum(rng.normal(0, 0.05, 2000))) + rng.uniform(0, 0.2, 2000)
    for depth in (0.0, 0.1, 0.25):
        assert valley_cuts(x, depth=depth) == valley_cuts_reference(x, depth=depth)
    assert valley_cuts(x[:1]) == valley_cuts_reference(x[:1]) == []
    assert valley_cuts_reference(x) != []        # the random walk has valleys to find


def test_tailgaters_closer_than_the_loop_become_one_presence_each():
    """Three cars 1 m apart over a 2 m loop keep it occupied throughout: one presence per car,
    each cut in the valley while the gap crosses the loop (after the car ahead's rear leaves the
    loop's far half, before the next one's front reaches the loop's centre), however the samples
    come in blocks; with the separation off it is one presence."""
    x, leave = _queue_over_loop(1.0)
    for block in (100, 37, x.size):
        det = PresenceDetector("loop", on=0.25, off=0.12, baseline_tau_s=30.0)
        det.baseline = 0.0
        ps = []
        for i in range(0, x.size, block):
            ps += det.process(i * 1_000_000, 1_000_000, x[i:i + block])
        assert len(ps) == 3, block
        for p, q, t_rear in zip(ps, ps[1:], leave):
            assert p.t_off_s == q.t_on_s
            # the gap's middle is over the loop's middle 0.5 m / v after the rear left the centre
            assert t_rear - 1.0 / 1.64 <= p.t_off_s <= t_rear + 0.05
    det = PresenceDetector("loop", on=0.25, off=0.12, baseline_tau_s=30.0, separation_ratio=None)
    det.baseline = 0.0
    assert len(det.process(0, 1_000_000, x)) == 1


def test_a_gap_too_short_for_the_loop_to_see_and_a_noisy_plateau_do_not_split():
    x, _ = _queue_over_loop(0.4)            # valley at 80 % of the plateau
    det = PresenceDetector("loop", on=0.25, off=0.12, baseline_tau_s=30.0)
    det.baseline = 0.0
    assert len(det.process(0, 1_000_000, x)) == 1
    for seed in range(10):                  # twice the emulator's loop noise, on one car
        x, _ = _queue_over_loop(1.0, n_cars=1, noise=0.02, seed=seed)
        det = PresenceDetector("loop", on=0.25, off=0.12, baseline_tau_s=30.0)
        det.baseline = 0.0
        assert len(det.process(0, 1_000_000, x)) == 1
