"""`wim sweep`: override paths, the spec, the grid, and the Dask runs (1 vs 2 workers, a
worker killed mid-sweep)."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path

import psutil
import pytest

from protocols.errors import ConfigError
from sweep.grid import cells
from sweep.overrides import apply_override
from sweep.runner import run_sweep
from sweep.spec import load_spec
from sweep.table import read_table, write_table

ROOT = Path(__file__).resolve().parents[2]
DOC = {"seed": 1, "sim": {"road": {"roughness_c": 3e-8}},
       "lanes": [{"index": 1, "sensors": [{"id": "a", "row": "A", "position_m": 10.0},
                                           {"id": "b", "row": "B", "position_m": 14.0}]},
                 {"index": 2, "sensors": [{"id": "c", "row": "B", "position_m": 14.0}]}]}


def test_override_paths_reach_keys_indexes_wildcards_and_selectors() -> None:
    assert apply_override(DOC, "sim.road.roughness_c", 2e-7)["sim"]["road"]["roughness_c"] == 2e-7
    out = apply_override(DOC, "lanes.*.sensors[row=B].position_m", 18.0)
    assert [s["position_m"] for lane in out["lanes"] for s in lane["sensors"]] == [10.0, 18.0, 18.0]
    out = apply_override(DOC, "lanes[1].sensors[0].position_m", 9.0)
    assert out["lanes"][1]["sensors"][0]["position_m"] == 9.0
    assert out["lanes"][0]["sensors"][1]["position_m"] == 14.0
    assert DOC["lanes"][1]["sensors"][0]["position_m"] == 14.0  # the input is not changed


@pytest.mark.parametrize("path", ["sim.road.roughnes_c", "lanes[5].index", "lanes.*.nope",
                                  "lanes.*", "lanes.*.sensors[row=Z].position_m", "a..b"])
def test_override_paths_that_match_nothing_are_errors_naming_the_path(path: str) -> None:
    with pytest.raises(ConfigError, match="override path"):
        apply_override(DOC, path, 1.0)


def _spec(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(f'layouts = {{ default = "{ROOT}/configs/sites/default.toml" }}\n' + body)
    return p


def test_grid_is_layouts_then_parameters_then_seeds(tmp_path: Path) -> None:
    spec = load_spec(_spec(tmp_path, 'seeds = [3, 4]\n[parameters]\n"sim.road.roughness_c" = [1e-8, 2e-8]\n'
                                     '"lanes.*.traffic.flow_veh_per_h" = [600]\n')).spec
    got = [(c.index, c.parameters["sim.road.roughness_c"], c.seed) for c in cells(spec)]
    assert got == [(0, 1e-8, 3), (1, 1e-8, 4), (2, 2e-8, 3), (3, 2e-8, 4)]


@pytest.mark.parametrize("body, word", [
    ("duration_s = -1\n", "duration_s"),
    ("seeds = []\n", "seeds"),
    ("colour = 3\n", "colour"),
    ('[parameters]\n"sim.road.roughness_c" = []\n', "no values"),
])
def test_bad_specs_exit_2_with_one_line(tmp_path: Path, capfd: pytest.CaptureFixture[str], body: str,
                                       word: str) -> None:
    """Through ``wim.cli.main`` in process (what ``python -m wim`` runs); the real interpreter's
    exit 2 is the next test's."""
    from wim.cli import main
    p = _spec(tmp_path, body)
    capfd.readouterr()
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert main(["sweep", str(p), "--out", str(tmp_path / "t.csv")]) == 2
    err = capfd.readouterr().err + "".join(f"{w.category.__name__}: {w.message}\n" for w in seen if not issubclass(
        w.category, (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)))  # unprinted
    lines = err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], err
    assert not (tmp_path / "t.csv").exists()


def test_a_missing_layout_file_and_a_bad_scheduler_are_named(tmp_path: Path) -> None:
    p = tmp_path / "s.toml"
    p.write_text('layouts = { mine = "nope.toml" }\n')
    with pytest.raises(ConfigError, match="layouts.mine"):
        load_spec(p)
    r = subprocess.run([sys.executable, "-m", "wim", "sweep", str(ROOT / "configs/sweeps/layout-vs-roughness.toml"),
                        "--scheduler", "http://x"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "--scheduler" in r.stderr


SMALL = ('name = "small"\nduration_s = 15.0\nseeds = [1, 2]\n'
         '[parameters]\n"sim.road.roughness_c" = [3e-8, 2e-7]\n')


def test_one_and_two_workers_give_identical_tables_and_a_killed_worker_is_redone(tmp_path: Path) -> None:
    loaded = load_spec(_spec(tmp_path, SMALL))
    one = run_sweep(loaded, workers=1)
    assert [r["cell"] for r in one] == [0, 1, 2, 3]
    assert all(r["truth_vehicles"] > 0 and r["matched"] > 0 for r in one)
    # rougher roads load the wheels more dynamically: the GVW spread cannot shrink
    assert one[2]["gross_std_percent"] > one[0]["gross_std_percent"]

    killed: list[int] = []
    listening: list[str] = []

    def kill_one_busy_worker(client, futures) -> None:  # type: ignore[no-untyped-def]
        from distributed import wait
        wait(futures, return_when="FIRST_COMPLETED")
        for w_pid in client.run(os.getpid).values():  # nothing of the cluster listens beyond loopback
            for pid in (w_pid, psutil.Process(w_pid).ppid(), os.getpid()):
                for c in psutil.Process(pid).net_connections(kind="inet"):
                    if c.status == psutil.CONN_LISTEN:
                        listening.append(c.laddr.ip)
        busy = [w for w, keys in client.processing().items() if keys]
        assert busy, "no cell left running to kill"
        pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
        os.kill(pid, signal.SIGKILL)
        killed.append(pid)

    two = run_sweep(loaded, workers=2, on_submitted=kill_one_busy_worker)
    assert killed
    assert listening and set(listening) == {"127.0.0.1"}, listening
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    assert two == one

    out = tmp_path / "t.parquet"
    write_table(two, out)
    back = read_table(out)
    assert [r["cost323_class"] for r in back] == [r["cost323_class"] for r in one]
    assert back[3]["sim.road.roughness_c"] == 2e-7
