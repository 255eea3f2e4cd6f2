"""FM capacitance circuit with drift correction (brief §9): Table 6.1, timing, lock, drift study."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from protocols.sensors.capacitive_strip import FmCircuit
from sim_hw.boards.fm_circuit import DriftLoop, ReciprocalCounter, Tank, Timing
from sim_hw.studies import load_all
from sim_hw.truth.sensors import CapacitiveSim


def test_dac_follows_table_6_1():
    tm = Timing.from_config(FmCircuit())
    assert [tm.dac_volts(c) for c in range(16)] == [15.0 - 2.0 * c for c in range(16)]


def test_timebase_dividers_gate_and_cycle():
    fm = FmCircuit()
    assert fm.tick_s == pytest.approx(0.1)          # 1 MHz / 100 / 100 / 10
    assert fm.gate_s == pytest.approx(0.5)
    assert fm.cycle_s == pytest.approx(1.0)
    assert fm.count_hz == pytest.approx(2.0)
    assert fm.lock_step_hz == pytest.approx(32.0)


def test_oscillator_near_2_mhz_and_varicap_tunes_it_upwards():
    fm, sim = FmCircuit(), CapacitiveSim()
    tank = Tank.from_config(fm, sim)
    f_lo = float(tank.prescaled_hz(79.7e-12, sim.bias_min_v, 20.0))
    f_hi = float(tank.prescaled_hz(79.7e-12, sim.bias_max_v, 20.0))
    f_on = float(tank.prescaled_hz(79.7e-12, sim.power_on_bias_v, 20.0))
    assert 1.9e6 < f_on * fm.prescaler < 2.1e6
    assert f_hi > f_on > f_lo
    assert (f_hi - f_lo) / f_on > 0.10                   # enough range to correct the drift


def _loop(enabled=True, bias=None):
    fm, sim = FmCircuit(), CapacitiveSim()
    return DriftLoop(Tank.from_config(fm, sim), Timing.from_config(fm), sim.bias_min_v, sim.bias_max_v,
                     sim.power_on_bias_v if bias is None else bias, enabled)


def test_gate_count_is_frequency_times_gate_mod_16():
    loop = _loop(enabled=False)
    readings = loop.run_slow(5.0, 79.7e-12, lambda t: 20.0 + 0 * t)
    for r in readings:
        edges = r.mean_hz * 0.5
        assert r.count in {int(np.floor(edges)) % 16, int(np.ceil(edges)) % 16}
        assert r.t_latch_s % 1.0 == pytest.approx(0.6)


def test_closed_loop_settles_between_counts_7_and_8():
    loop = _loop(enabled=True)
    readings = loop.run_slow(120.0, 79.7e-12, lambda t: 20.0 + 0 * t)
    late = [r.count for r in readings if r.t_latch_s > 60]
    assert set(late) <= {6, 7, 8, 9} and {7, 8} <= set(late)


def test_reciprocal_counter_preserves_the_phase():
    """The reported frequencies telescope: their sum times the period is the counted phase."""
    rng = np.random.default_rng(0)
    t = np.arange(1, 2001) * 2e-4
    f = 20000.0 - 400.0 * np.exp(-((t - 0.2) / 0.004) ** 2)        # a wheel pulse
    phi = np.cumsum(f) * 2e-4
    c = ReciprocalCounter(2e8, 2e-9, rng)
    c.prime(0.0, 0.0, 20000.0)
    out = np.concatenate([c.read(t[:1000], phi[:1000]), c.read(t[1000:], phi[1000:])])
    assert np.sum(out) * 2e-4 == pytest.approx(phi[-1], abs=2e-3)    # within a few reference ticks
    assert np.abs(out[1500:] - 20000.0).max() < 2.0                  # ~0.5 Hz quantisation


def test_fm_drift_study_meets_the_acceptance():
    """The study's default figures on shorter runs: 1.5 h of warm-up and of heating (9 warm-up
    and 6 housing time constants of the default circuit, 600 s and 900 s) after a 1 h warm
    start (6 warm-up constants), where the defaults run 4 h after 2 h; each figure is within
    1 % of its 4 h value (measured: drift ratio 43.5, first-30-min share 0.946, heating open
    6.24 %, closed 0.019 %, lock step 32.02 Hz, 9 lock points)."""
    study = load_all()["fm-drift"]
    from sim_hw.studies._common import defaults
    args = defaults(study)
    args.hours, args.warm_s = "1.5", "3600"
    r = study.run(args)
    assert r["open_loop_drift_percent"] >= 10 * r["closed_loop_drift_percent"]
    # most of the warm-up drift comes in the first half hour
    assert r["open_loop_drift_first_30min_percent"] > 0.8 * r["open_loop_drift_percent"]
    assert r["heating_open_percent"] >= 5.0
    assert r["heating_closed_percent"] <= 0.5
    assert r["lock_step_hz"] == pytest.approx(32.0, abs=0.5)
    assert len(r["lock_points_hz"]) >= 3


def test_fm_drift_cli_json_and_bad_gate(capsys):
    ok = subprocess.run([sys.executable, "-m", "wim", "study", "fm-drift", "--json", "--hours", "0.5",
                         "--warm-s", "600", "--lock-starts", "5"], capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0, ok.stderr
    r = json.loads(ok.stdout)
    for key in ("open_loop_drift_percent", "closed_loop_drift_percent", "heating_open_percent",
                "heating_closed_percent", "lock_step_hz"):
        assert isinstance(r[key], float)
    # the refusals through the same entry point in this process (the run above is the whole
    # `python -m wim` path; these need no second and third interpreter start)
    from wim.cli import main
    assert main(["study", "fm-drift", "--gate-ticks", "12"]) == 2
    err = capsys.readouterr().err
    assert "gate_ticks" in err and "cycle" in err and len(err.strip().splitlines()) == 1
    assert main(["study", "fm-drift", "--sim", "varicap_c0_f=-1e-12"]) == 2
    err = capsys.readouterr().err
    assert "varicap_c0_f" in err and len(err.strip().splitlines()) == 1
