"""`wim bench` keeps the speed figures that tests used to assert: they are measured and
reported, never asserted (wall time depends on the machine)."""
from __future__ import annotations

from wim.commands.bench import REPORT_TARGET_S, STUDIES_TARGET_S, bench_report, bench_studies


def test_report_bench_runs_the_report_on_a_synthetic_log():
    r = bench_report(n_vehicles=120, duration_s=120.0)
    assert r["exit_status"] == 0 and r["vehicles"] == 120 and r["wall_s"] > 0
    assert r["target_s"] == REPORT_TARGET_S == 30.0 and r["ok"] == (r["wall_s"] < 30.0)


def test_studies_bench_times_each_study():
    r = bench_studies(only="tables")
    assert list(r["per_study_s"]) == ["tables"] and r["wall_s"] > 0 and r["per_study_s"]["tables"] > 0
    assert r["target_s"] == STUDIES_TARGET_S == 120.0
