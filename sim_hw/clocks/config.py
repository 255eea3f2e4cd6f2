"""``[sim.clocks]``: the boards' true oscillators and the time master, as the emulator plays them.

Absent (the default), every board runs from the ideal site clock and no sync report is sent, so
default sites keep their records.  Presets are datasheet-typical (docs/clocks.md): a plain
crystal ``xtal`` (+-50 ppm frequency tolerance, parabolic temperature curve -0.034 ppm/degC^2
about 25 degC) and a ``tcxo`` (+-2.5 ppm over temperature).
"""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from protocols.sensors.base import Strict


class OscillatorSim(Strict):
    """One board's oscillator: the truth of its clock."""

    offset_s: float = Field(default=0.0, ge=-10, le=10, description="board clock minus site clock at the run start, s")
    drift_ppm: float = Field(default=0.0, ge=-200, le=200, description="frequency error at the turnover temperature, ppm")
    temp_coeff_ppm_per_c2: float = Field(default=0.0, ge=-1, le=1,
                                         description="parabolic temperature coefficient, ppm/degC^2 (tuning-fork crystal: -0.034)")
    turnover_c: float = Field(default=25.0, ge=-40, le=85, description="turnover temperature of the parabola")
    jitter_s: float = Field(default=2e-6, ge=0, le=1e-3,
                            description="rms jitter of the board's timestamps of sync messages (interrupt latency), s")


class SyncFault(Strict):
    """A board that hears nothing from the time master for a while (its sync is lost)."""

    board: str = Field(min_length=1, max_length=64)
    start_s: float = Field(ge=0, le=1e6)
    duration_s: float = Field(gt=0, le=1e6)


class ClocksSim(Strict):
    """The site's clocks: per board (sensor id) an oscillator; the time master's settings."""

    enabled: bool = Field(default=False, description="boards run from their own oscillators (else the ideal site clock)")
    default: OscillatorSim = OscillatorSim()
    boards: dict[str, OscillatorSim] = Field(default_factory=dict, description="per sensor id (a board)")
    sync_protocol: Literal["ptp", "sync", "none"] = Field(default="ptp",
                                                 description="what the boards report: PTP-style exchanges, CANopen SYNC latches, or nothing")
    sync_period_s: float = Field(default=0.25, ge=0.01, le=60, description="one exchange per board this often")
    path_delay_s: float = Field(default=300e-6, ge=0, le=0.1, description="one-way network delay board <-> master")
    delay_jitter_s: float = Field(default=20e-6, ge=0, le=0.01, description="rms jitter of each one-way delay")
    turnaround_s: float = Field(default=50e-6, ge=0, le=0.1,
                                description="the master's time between receipt and answer (CAN: SYNC end to stamp and latch frames)")
    time_period_s: float = Field(default=1.0, ge=0.01, le=3600,
                                 description="CAN with sync_protocol 'sync': a CANopen TIME frame this often")
    truth_period_s: float = Field(default=1.0, ge=0.05, le=3600, description="true clock states on the truth topic this often")
    faults: list[SyncFault] = Field(default_factory=list, max_length=256)
