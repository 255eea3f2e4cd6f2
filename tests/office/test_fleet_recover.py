"""The fleet finishes a killed station's unfinished log before comparing (ops.fleet.run)."""
from __future__ import annotations

from pathlib import Path

from ops.fleet.run import recover_killed_log


def test_nothing_to_do_when_the_log_is_finished_or_absent(tmp_path: Path) -> None:
    done = tmp_path / "a.mcap"
    done.write_bytes(b"finished")
    assert recover_killed_log(done) is None and done.read_bytes() == b"finished"
    assert recover_killed_log(tmp_path / "never.mcap") is None


def test_a_partial_killed_before_its_header_is_one_line_not_a_crash(tmp_path: Path) -> None:
    log = tmp_path / "b.mcap"
    (tmp_path / "b.mcap.partial").write_bytes(b"")
    line = recover_killed_log(log)
    assert line is not None and line.startswith("could not recover b.mcap.partial") and "\n" not in line
    assert not log.exists()
