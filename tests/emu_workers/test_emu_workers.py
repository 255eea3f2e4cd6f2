"""The emulator's bulk paths and worker processes give exactly the one-process blocks (issue 12).

Same seed, same blocks, whatever the number of workers: compared with ``==`` (samples, status,
sequence numbers, times) and the truth documents too.  No timings here (``wim bench``).
"""
from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from protocols.errors import ConfigError
from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import LoadedSite, load_site_config
from sim_hw.site.lane import LaneSim
from sim_hw.site.site import VirtualSite
from sim_hw.site.workers import BATCH, DEPTH, ParallelSite, WorkerFailed, parse_workers, partition
from wim.cli import main
from wim.perf import scaled_site


def _site(lanes: int) -> LoadedSite:
    return scaled_site(load_site_config(None), lanes)


def _run(vs: VirtualSite | ParallelSite) -> tuple[list[tuple[int, SampleBlock]], list[dict], dict[str, int]]:
    blocks: list[tuple[int, SampleBlock]] = []
    truth: list[dict] = []
    while not vs.done:
        step = vs.step()
        blocks.extend(step.blocks)
        truth.extend(step.truth)
    return blocks, truth, vs.last_seqs()


def _assert_same(a: list[tuple[int, SampleBlock]], b: list[tuple[int, SampleBlock]]) -> None:
    assert len(a) == len(b)
    for (la, x), (lb, y) in zip(a, b):
        assert (la, x.channel, x.seq, x.t0_ns, x.period_ns, x.status) == (lb, y.channel, y.seq, y.t0_ns,
                                                                          y.period_ns, y.status)
        assert x.samples.dtype == y.samples.dtype
        assert np.array_equal(x.samples, y.samples), f"{x.channel} seq {x.seq} differs"


def test_vehicle_reach_shortcut_gives_the_reference_contacts(monkeypatch: pytest.MonkeyPatch) -> None:
    """Skipping constant-speed vehicles out of a sensor's reach changes no sample."""
    site = _site(2)
    fast = _run(VirtualSite(site, duration_s=8.0))
    monkeypatch.setattr(LaneSim, "fast", False)
    ref = _run(VirtualSite(site, duration_s=8.0))
    assert any(b.status or np.ptp(b.samples) > 200 for _, b in ref[0])     # vehicles did cross
    _assert_same(fast[0], ref[0])
    assert fast[1] == ref[1]


def test_two_workers_give_the_one_process_blocks_and_truth_and_a_killed_worker_is_a_clear_error() -> None:
    """Three lanes in two workers (lanes 1-2 | 3: lane 3's neighbour lane 2 is rendered by the
    other worker, admitted by both): blocks, truth and last sequence numbers as in one process.
    Then a worker killed mid-run (stepping on past the traffic): a one-line error naming it
    once the blocks it sent before dying are used up, not a hang; no worker outlives close()."""
    site = _site(3)
    one = _run(VirtualSite(site, duration_s=6.0))
    ps = ParallelSite(site, duration_s=6.0, workers=2)
    try:
        assert [w.lanes for w in ps._workers] == [[1, 2], [3]]
        procs = [w.process for w in ps._workers]
        two = _run(ps)
        os.kill(procs[1].pid, signal.SIGKILL)            # our own child
        with pytest.raises(WorkerFailed, match=r"\(lanes 3\) ended \(exit code -9\)"):
            for _ in range((DEPTH + 1) * BATCH + 1):    # the blocks it sent before dying come first
                ps.step()
    finally:
        ps.close()
    assert not any(p.is_alive() for p in procs)
    assert len(one[1]) > 0
    _assert_same(one[0], two[0])
    assert one[1] == two[1]
    assert one[2] == two[2]


def test_bad_workers_value_exits_2_naming_it(capsys: pytest.CaptureFixture[str]) -> None:
    for bad in ("0", "two", "-3"):
        with pytest.raises(SystemExit) as exc:
            main(["hw", "run", "--workers", bad])
        assert exc.value.code == 2
        assert f"workers {bad!r}" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="'1.5'"):
        parse_workers("1.5")
    assert parse_workers("auto") >= 1
    assert parse_workers("3") == 3


def test_partition_is_contiguous_and_balanced() -> None:
    lanes = [(i, 1.0) for i in range(1, 9)]
    assert partition(lanes, 2) == [[1, 2, 3, 4], [5, 6, 7, 8]]
    assert partition(lanes, 3) == [[1, 2, 3], [4, 5, 6], [7, 8]]
    assert partition(lanes[:2], 4) == [[1], [2]]
    assert partition([(1, 10.0), (2, 1.0), (3, 1.0)], 2) == [[1], [2, 3]]


_ORPHAN_PARENT = """
import os, sys
from protocols.site_config import load_site_config
from sim_hw.site.workers import ParallelSite
from wim.perf import scaled_site

if __name__ == "__main__":
    ps = ParallelSite(scaled_site(load_site_config(None), 1), duration_s=5.0, workers=1)
    ps.step()
    print(" ".join(str(w.process.pid) for w in ps._workers), flush=True)
    os.kill(os.getpid(), 9)          # the publisher dies without closing anything
"""


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a running process (a zombie, ended and not yet reaped, is not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_workers_end_when_the_publisher_dies(tmp_path) -> None:
    """No orphans: a publisher killed mid-run leaves no worker behind (its pipe closes)."""
    import subprocess
    import sys
    import time

    script = tmp_path / "parent.py"
    script.write_text(_ORPHAN_PARENT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == -9, proc.stderr[-2000:]
    pids = [int(p) for p in proc.stdout.split()]
    assert len(pids) == 1
    deadline = time.monotonic() + 120.0        # a bound on a hang, not a speed figure
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in pids if _alive(p)]
    for p in left:                             # never leave one behind, even when failing
        os.kill(p, signal.SIGKILL)
    assert not left, f"workers {left} outlived their publisher"
