"""Temperature conditioning: ADC counts → degC (linear over the sensor's ``range_c``).

The conditioned pavement temperature is what the station feeds into
``StationEnvironment.pavement_temperature_c`` for the piezo temperature compensation (the air
temperature into ``air_temperature_c``).  :func:`block_temperature` gives the one value per block
that the environment needs: the median, so a spike or a dropout does not move it.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from protocols.payloads.sample_block import SampleBlock
from protocols.sensors.temperature import TemperatureSensor

from .base import StationEnvironment, conditioner_for


class TemperatureConditioner:
    unit = "degC"

    def __init__(self, sensor: TemperatureSensor) -> None:
        self.sensor = sensor

    def condition(self, block: SampleBlock, env: StationEnvironment) -> np.ndarray:
        """degC per sample; code 0 (no signal) gives NaN."""
        codes = block.samples.astype(np.float64)
        return np.where(codes > 0, self.sensor.temperature(codes), np.nan)


def block_temperature(values_c: np.ndarray) -> float | None:
    """One robust temperature for a block of conditioned samples (None if none is valid)."""
    v = np.asarray(values_c, dtype=float)
    v = v[np.isfinite(v)]
    return float(np.median(v)) if v.size else None


@conditioner_for("temperature")
def _temperature(sensor: TemperatureSensor) -> TemperatureConditioner:
    return TemperatureConditioner(sensor)


class EnvironmentHistory:
    """Recent site temperatures by quantity ("pavement", "air"), looked up by time.

    A block starting at ``t`` is conditioned with the reading of the latest temperature block
    that ended at least ``delay_s`` before ``t`` (None before the first such reading: the first
    second of a run is uncompensated), so what a weighing channel sees does not depend on how
    the transport interleaved the temperature board's blocks with its own.  Bounded (``maxlen``
    readings per quantity; a block older than all of them gets the oldest).
    """

    def __init__(self, delay_s: float = 1.0, maxlen: int = 512):
        self.delay_ns = int(delay_s * 1e9)
        self._hist: dict[str, deque[tuple[int, float]]] = {}
        self.maxlen = maxlen

    def add(self, quantity: str, t_end_ns: int, value_c: float) -> None:
        h = self._hist.setdefault(quantity, deque(maxlen=self.maxlen))
        if h and t_end_ns <= h[-1][0]:
            return                       # out of order: keep the history sorted
        h.append((t_end_ns, float(value_c)))

    def value(self, quantity: str, t_ns: int) -> float | None:
        h = self._hist.get(quantity)
        if not h:
            return None
        limit = t_ns - self.delay_ns
        for t, v in reversed(h):         # the answer is usually among the last few readings
            if t <= limit:
                return v
        return h[0][1] if len(h) == h.maxlen else None

    def at(self, t_ns: int) -> StationEnvironment:
        if not self._hist:               # no reading yet (or no temperature board): both None
            return StationEnvironment()
        return StationEnvironment(self.value("pavement", t_ns), self.value("air", t_ns))
