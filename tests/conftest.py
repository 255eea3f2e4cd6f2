"""Marks the tests that must run alone (`serial`): see ``dev.py`` (two phases, the in-process
tests on two xdist workers).

A test module is serial when its source, or the source of a test-helper module it imports
from its own folder, starts processes, opens sockets or servers, runs threads or event loops,
or waits on the wall clock: such a test shares the machine badly (leases, real-time pacing,
ports), so it runs alone as it always did.  The rest are pure in-process computations whose
results do not depend on the machine's load.
"""
from __future__ import annotations

import re
from functools import cache
from pathlib import Path

import pytest

#: what makes a test module serial (matched in its source and its folder's helper modules)
SERIAL_SOURCE = re.compile(
    r"subprocess|Popen|multiprocessing|zenoh|\bsocket\b|socket\.|import threading|threading\.|Thread\(|"
    r"asyncio|websocket|LocalCluster|distributed|postgres|time\.sleep|time\.monotonic|serial_for_url|"
    r"can\.Bus|can\.interface|import signal|signal\.SIG|SIGKILL|SIGTERM|SIGINT|psutil|open_session|"
    r"foxglove|run_test\(|duckdb|rfc2217|pexpect|\bpty\b")


@cache
def _helpers_of(folder: Path) -> tuple[tuple[str, str], ...]:
    """(module name, source) of the non-test Python files beside the tests of ``folder``."""
    return tuple((f.stem, f.read_text(errors="replace")) for f in sorted(folder.glob("*.py"))
                 if not f.name.startswith("test_") and f.name != "conftest.py")


@cache
def _is_serial(path: Path) -> bool:
    src = path.read_text(errors="replace")
    if SERIAL_SOURCE.search(src):
        return True
    for name, helper in _helpers_of(path.parent):
        if re.search(rf"\b(from|import)\s+\.?{re.escape(name)}\b", src) and SERIAL_SOURCE.search(helper):
            return True
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if _is_serial(Path(str(item.fspath))):
            item.add_marker(pytest.mark.serial)
