"""Generic line-sensor board: a strip whose output is the force it carries, plus an ADC.

Transduction: a tyre print of length ``l_t`` with uniform pressure puts ``F * o(x) / l_t`` on a
strip of width ``w`` along travel, where ``o(x)`` is the overlap of the print with the strip;
integrated over the passage that is ``F w / U`` — the basis of ``W = U * integral(V dt)``
(brief Eq 1.4).  Laterally the strip carries the share of the tyre width it covers.

Across its length the strip follows :mod:`.lateral` (sensitivity profile, end fall-off,
crosstalk, broken segment); ageing scales its sensitivity; electromagnetic spikes
(:mod:`.interference`) are added at the converter input.

Converter: signed ADC of ``adc_bits`` with the nominal LSB of the configuration, the true gain
error, white noise, a zero offset and a slow drift of the sim table; saturation is clipped and
reported in the block status.  Faults of ``sim.faults`` act on the ADC codes (sim_hw/boards/faults.py;
span = the full ADC range, no-signal code 0).
"""
from __future__ import annotations

import numpy as np

from protocols.payloads.sample_block import STATUS_SATURATED
from protocols.sensors.line import LineSensor
from sim_hw.truth.sensors import LineSim

from .base import BlockGrid, BodyContact, ChannelOutput, Environment, WheelContact
from .contact import along_fraction
from .faults import ConverterRange, FaultInjector, SensorLife
from .interference import SpikeTrain
from .lateral import LateralResponse, SensitivityProfile


def interval_overlap(a0: np.ndarray | float, a1: np.ndarray | float, b0: float, b1: float) -> np.ndarray:
    """Length of the overlap of intervals [a0, a1] and [b0, b1] (elementwise, >= 0)."""
    return np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0.0, None)


def strip_force(sensor_width_m: float, lateral: tuple[float, float], wheel: WheelContact) -> np.ndarray:
    """Force carried by an *ideal* line sensor from one wheel contact (N, per sample of the
    contact): uniform sensitivity to its very ends, no crosstalk (the reference geometry)."""
    lat = float(interval_overlap(wheel.y_m - wheel.print_width_m / 2, wheel.y_m + wheel.print_width_m / 2,
                                 lateral[0], lateral[1])) / wheel.print_width_m
    if lat <= 0:
        return np.zeros_like(wheel.x_m)
    half = sensor_width_m / 2
    along = interval_overlap(wheel.x_m - wheel.print_length_m / 2, wheel.x_m + wheel.print_length_m / 2,
                             -half, half) / wheel.print_length_m
    return wheel.force_n * along * lat


class Adc:
    """A signed ADC with gain error, offset, drift and white noise (the board's converter)."""

    def __init__(self, bits: int, lsb: float, *, gain_error: float, noise_rms: float,
                 offset_counts: float, drift_counts_per_h: float, rng: np.random.Generator):
        self.lo, self.hi = -(2 ** (bits - 1)), 2 ** (bits - 1) - 1
        self.lsb = lsb
        self.gain = 1.0 + gain_error
        self.noise = noise_rms
        self.offset = offset_counts
        self.drift = drift_counts_per_h / 3600.0
        self.rng = rng
        self.dtype = np.int16 if bits <= 16 else np.int32

    def convert(self, value: np.ndarray, t_s: np.ndarray) -> tuple[np.ndarray, bool]:
        noisy = value * self.gain + self.rng.normal(0.0, self.noise, value.shape) if self.noise > 0 else value * self.gain
        counts = np.rint(noisy / self.lsb + self.offset + self.drift * t_s)
        saturated = bool(counts.min() < self.lo or counts.max() > self.hi) if counts.size else False
        return counts.clip(self.lo, self.hi).astype(self.dtype), saturated


class LineBoard:
    def __init__(self, sensor: LineSensor, rng: np.random.Generator, run_start_ns: int, truth: LineSim | None = None):
        self.sensor = sensor
        self.channels = [sensor.id]
        self.period_ns = int(round(1e9 / sensor.sample_rate_hz))
        sim = self.truth = truth if truth is not None else LineSim()
        self.adc = Adc(sensor.adc_bits, sensor.lsb_n, gain_error=sim.gain_error, noise_rms=sim.noise_rms_n,
                       offset_counts=sim.offset_counts, drift_counts_per_h=sim.drift_counts_per_h, rng=rng)
        self.run_start_ns = run_start_ns
        # the strip across its length; its generator is a child of the board's (spawning leaves
        # the parent's noise stream as it is)
        r_life = rng.spawn(1)[0]
        self.lateral = LateralResponse(sensor.lateral_m,
                                       SensitivityProfile(sim.sensitivity_variation, sim.variation_length_m, r_life),
                                       edge_falloff_m=sim.edge_falloff_m, crosstalk_coupling=sim.crosstalk_coupling,
                                       crosstalk_length_m=sim.crosstalk_length_m)
        self.life = SensorLife(sim.faults)
        self.spikes = SpikeTrain(sim.spike_rate_hz, sim.spike_amplitude_fraction * sensor.full_scale_n,
                                 r_life.spawn(1)[0] if sim.spike_rate_hz > 0 else None)
        # faults act on the ADC codes (span: the full range); their generator is a child of the
        # board's, spawned only when there are faults (spawning leaves the parent's stream as is)
        lo, hi = self.adc.lo, self.adc.hi
        self.faults = FaultInjector(sim.faults, rng.spawn(1)[0] if sim.faults else None,
                                    ConverterRange(lo, hi, float(hi - lo)), sensor.sample_rate_hz)

    def physical(self, grid: BlockGrid, wheels: list[WheelContact]) -> np.ndarray:
        """Transduced force on the strip (N) over the block, before the converter: each wheel's
        force times its share on the strip (:mod:`.lateral`) and the along-travel overlap."""
        out = np.zeros(grid.n)
        t_block = (grid.t0_ns - self.run_start_ns) * 1e-9
        broken = self.life.broken(t_block) if not self.life.empty else []
        for w in wheels:
            if not self.lateral.reaches(w):
                continue
            direct, cross = self.lateral.factors(w, broken)
            if direct + cross <= 0.0:
                continue
            f = w.force_n * along_fraction(w.x_m, w.print_length_m, self.sensor.width_m) * (direct + cross)
            out[w.start: w.start + f.size] += f
        if not self.life.empty:
            out *= self.life.gain(t_block)
        return out

    def render(self, grid: BlockGrid, wheels: list[WheelContact], bodies: list[BodyContact],
               env: Environment) -> list[ChannelOutput]:
        t_run = (grid.t0_ns - self.run_start_ns) * 1e-9 + np.arange(grid.n) * grid.period_ns * 1e-9
        value = self.physical(grid, wheels) * self.gain_scale(grid, env)
        if self.spikes.active:
            value = value + self.spikes.render(t_run) / self.adc.gain
        counts, sat = self.adc.convert(value, t_run)
        if not self.faults.empty:
            counts = np.rint(self.faults.apply(t_run, counts)).astype(self.adc.dtype)
        return [ChannelOutput(self.sensor.id, counts, STATUS_SATURATED if sat else 0)]

    def gain_scale(self, grid: BlockGrid, env: Environment) -> float:
        """True sensitivity over ``1 + gain_error`` for this block: the linear drift since
        ``sim.gain_epoch`` and the temperature coefficient at the pavement temperature."""
        sim = self.truth
        if sim.gain_drift_per_day == 0 and sim.gain_per_degc == 0:
            return 1.0
        epoch_ns = int(round(sim.gain_epoch.timestamp() * 1e9)) if sim.gain_epoch else self.run_start_ns
        days = (grid.t0_ns - epoch_ns) * 1e-9 / 86400.0
        drift = (1.0 + sim.gain_error + sim.gain_drift_per_day * days) / (1.0 + sim.gain_error)
        temp = 1.0 + sim.gain_per_degc * (env.pavement_temperature_c - sim.reference_temperature_c)
        return drift * temp
