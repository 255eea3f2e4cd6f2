"""A loop under a crawling queue of tailgaters is occupied for minutes, and that is traffic, not
a fault: the occupancy rule (``max_occupied_s``: a level held above idle for longer is a drift)
starts again at each valley between two vehicles, so only a level that stays up is flagged."""
from __future__ import annotations

import numpy as np

from protocols.payloads.sample_block import SampleBlock
from protocols.sensors.loop import LoopSensor
from station.health import HealthMonitor

LOOP = LoopSensor(id="L", type="loop", position_m=12.0, length_m=2.0, lateral_m=(-1.0, 1.0),
                  sample_rate_hz=1000, adc_bits=12)


def _counts(pct: np.ndarray) -> np.ndarray:
    return np.rint(pct / LOOP.lsb_pct).astype(np.int16)


def _queue(seconds: float, v: float = 1.64, gap_m: float = 1.0, car_m: float = 4.5) -> np.ndarray:
    """% of L over the loop: 10 s idle, then cars ``gap_m`` apart crawling over it."""
    t = np.arange(0.0, seconds, 1e-3)
    x = np.zeros(t.size)
    pos = v * np.clip(t - 10.0, 0.0, None)          # the first car's front, from the loop start
    for k in range(int(v * seconds / (car_m + gap_m)) + 2):
        f = pos - k * (car_m + gap_m)
        x += 0.9 * np.clip(np.minimum(f, 2.0) - np.maximum(f - car_m, 0.0), 0.0, None) / 2.0
    return x + np.random.default_rng(3).normal(0.0, 0.01, t.size)


def _faults(pct: np.ndarray) -> list[str]:
    mon = HealthMonitor([LOOP])
    c = _counts(pct)
    out = []
    for k, i in enumerate(range(0, c.size, 100)):
        out += [d.fault for d in mon.update(SampleBlock("L", k, i * 1_000_000, 1_000_000, c[i:i + 100])) if d.active]
    return out


def test_a_crawling_queue_for_a_minute_is_no_fault() -> None:
    assert _faults(_queue(80.0)) == []


def test_a_level_held_up_for_a_minute_is_a_drift() -> None:
    pct = _queue(80.0)
    pct[12_000:] = 0.9 + np.random.default_rng(4).normal(0.0, 0.01, pct.size - 12_000)   # a car stays
    assert "drifting" in _faults(pct)
