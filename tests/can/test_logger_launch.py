"""``canwire.logger_launch`` stops on SIGINT and writes its file even when started with SIGINT
ignored (a background job, CI), where the stock ``python -m can.logger`` does not."""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run(module: str, out: Path, wait_s: float = 10.0) -> tuple[int | None, float]:
    proc = subprocess.Popen([sys.executable, "-m", module, "-i", "virtual", "-c", "launch-test", "-f", str(out)],
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            preexec_fn=_ignore_sigint)   # no threads in this test: preexec_fn is safe
    deadline = time.monotonic() + 30
    while not out.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(signal.SIGINT)          # our own child, by its handle
    try:
        return proc.wait(wait_s), out.stat().st_size if out.exists() else 0
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)
        return None, out.stat().st_size if out.exists() else 0


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_the_launcher_stops_on_sigint_when_started_with_it_ignored(tmp_path: Path) -> None:
    code, size = _run("canwire.logger_launch", tmp_path / "a.blf")
    assert code is not None, "the launched logger ignored SIGINT"
    assert size > 0                              # python-can closed its BLF (header and summary)
    # the stock logger, started the same way, does not stop: what the launcher is for
    stock, _ = _run("can.logger", tmp_path / "b.blf", wait_s=3.0)
    assert stock is None
