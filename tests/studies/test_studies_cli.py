"""`wim study ...` end to end through `wim.cli.main`: keys, plots, exit 2 on bad input, `all`."""
from __future__ import annotations

import json
import os

import pytest

from wim.cli import main


def _run_json(capsys, *argv):
    rc = main(["study", *argv, "--json"])
    out = capsys.readouterr().out
    assert rc == 0
    return json.loads(out)


def test_step_json_keys_and_thesis_comparison(capsys):
    r = _run_json(capsys, "step", "--speed-kmh", "80", "--height-m", "0.01")
    for k in ("first_positive", "first_negative", "second_positive", "first_body_bounce"):
        assert isinstance(r[k], float)
    assert r["thesis"]["table"] == "5.1"
    assert r["first_positive"] == pytest.approx(1.51, abs=0.05)


def test_step_with_params_and_parallel_tyre(capsys):
    r = _run_json(capsys, "step", "--param", "m1=336", "--param", "k1=1564e3", "--tyre",
                  "parallel", "--elements", "4", "--speed-kmh", "30")
    assert r["elements"] == 4 and r["tyre"] == "parallel"
    assert r["first_positive"] < 1.377  # smoother than the point contact at 30 km/h


def test_bump_json(capsys, tmp_path):
    png = tmp_path / "bump.png"
    r = _run_json(capsys, "bump", "--bump-length-m", "0.5", "--plot", str(png))
    assert r["bump_length_m"] == 0.5 and r["first_negative"] < 1
    assert png.stat().st_size > 1000


def test_modes_json(capsys):
    r = _run_json(capsys, "modes")
    assert r["frequencies_hz"][0] == pytest.approx(11.69, abs=0.01)
    assert r["damping_ratios"][1] == pytest.approx(0.065, abs=0.002)
    r = _run_json(capsys, "modes", "--model", "tandem")
    assert len(r["frequencies_hz"]) == 9


def test_dlc_json(capsys):
    r = _run_json(capsys, "dlc", "--speeds-kmh", "20,80,140", "--roughness-c", "1e-7",
                  "--waviness-k", "2.5", "--time-s", "300")
    assert r["speeds_kmh"] == [20.0, 80.0, 140.0]
    assert len(r["dlc_percent_frequency"]) == len(r["dlc_percent_time"]) == 3
    assert r["speed_exponent"] == pytest.approx(0.75, abs=1e-3)


def test_platform_json(capsys):
    r = _run_json(capsys, "platform", "--speeds-kmh", "40,140", "--damping-ratios", "0.1,0.3")
    assert r["first_resonance_hz"] == pytest.approx(317, rel=0.02)
    assert len(r["dynamic_ratio"]) == 4 and "frequencies_hz" in r


def test_peak_bias_attenuation_clearance_json(capsys):
    r = _run_json(capsys, "peak-bias")
    assert {round(x["bias_percent"], 2) for x in r["rows"]} == {9.05, 1.33}
    r = _run_json(capsys, "attenuation")
    assert r["eq_2_9"][0]["exact"] == pytest.approx(5.47, abs=0.01)
    r = _run_json(capsys, "clearance", "--kind", "step", "--speeds-kmh", "80", "--ratios", "1/8,1")
    assert r["distances_m"]["step"][0][0] > r["distances_m"]["step"][0][1] > 0


@pytest.mark.parametrize("argv, word", [
    (["step", "--param", "m1=-336"], "m1"),
    (["step", "--param", "b2=-4000"], "b2"),
    (["step", "--param", "k9=1"], "k9"),
    (["step", "--param", "m2"], "m2"),
    (["bump", "--speed-kmh", "fast"], "fast"),
    (["step", "--tyre", "radial"], "radial"),
    (["step", "--tyre", "parallel", "--elements", "0"], "elements"),
    (["dlc", "--roughness-c=-1e-7", "--no-time-domain"], "roughness-c"),
    (["dlc", "--iso-class", "Q", "--no-time-domain"], "Q"),
    (["platform", "--damping-ratios", "-0.1"], "negative"),
    (["platform", "--platform-param", "cell_b=-5"], "cell_b"),
    (["platform", "--platform-param", "mass=5"], "mass"),
    (["modes", "--model", "bicycle"], "bicycle"),
    (["all"], "--out"),
])
def test_bad_input_exits_2_naming_it(capsys, argv, word):
    assert main(["study", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and err.count("\n") == 0


#: `study all` runs each study at its defaults; the two long ones are run shorter here (their
#: default-length runs are tests/boards' fm-drift acceptance and `wim bench --with studies`):
#: what this test proves is that `all` runs every registered study and writes its files and index
SHORTER = {"fm-drift": ["--hours", "0.5", "--warm-s", "600", "--lock-starts", "5"],
           "dlc": ["--time-s", "300"]}


def test_all_regenerates_everything_with_an_index(capsys, tmp_path, monkeypatch):
    import argparse

    from sim_hw.studies import STUDIES
    from sim_hw.studies import _common as common

    full = common.defaults
    ran = []

    def shorter_defaults(study):
        ran.append(study.name)
        if study.name not in SHORTER:
            return full(study)
        p = argparse.ArgumentParser(add_help=False)
        study.add_arguments(p)
        ns = p.parse_args(SHORTER[study.name])
        ns.json, ns.plot = True, None
        return ns

    monkeypatch.setattr(common, "defaults", shorter_defaults)
    out = tmp_path / "site"
    # how long it takes is a figure of `wim bench --with studies` (target 120 s), not asserted
    assert main(["study", "all", "--out", str(out)]) == 0
    names = {"step", "bump", "dlc", "modes", "platform", "peak-bias", "attenuation",
             "clearance", "tables", "extensions", "fm-drift"}
    assert names <= set(STUDIES) and sorted(ran) == sorted(set(STUDIES) - {"all"})
    files = set(os.listdir(out))
    for n in set(STUDIES) - {"all"}:
        assert f"{n}.json" in files and f"{n}.png" in files and f"{n}.txt" in files
    index = (out / "index.html").read_text()
    assert all(f"id='{n}'" in index for n in set(STUDIES) - {"all"})
    capsys.readouterr()
