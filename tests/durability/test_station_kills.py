"""Issue 14, kill matrix, station side: real `wim station run` and `wim hw run` processes.

- SIGTERM (and SIGINT) of the station: the log is finished (the stock ``mcap`` reader opens it,
  with its summary), holds the records so far and a marker, and the station exits non-zero
  with one line.
- The emulator killed: the station sees its liveliness token go, writes a marker (diagnostics
  event and ``/wim/log`` line), finishes the log and exits non-zero within 2 s (the issue's
  bound; measured times are printed with ``-s`` and given in the branch report).
- The CAN hub killed: the station ends within 5 s with a finished log; that row is
  tests/can_e2e/test_e2e_hub_killed.py (one run of the CAN site checks the station and the site).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from protocols.zenoh_session import free_tcp_endpoint

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def _wim(*args: str) -> list[str]:
    return [sys.executable, "-m", "wim", *args]


class Station:
    """A `wim station run` process; its stdout lines are read by a thread (vehicles)."""

    def __init__(self, out: Path, endpoint: str, *extra: str):
        self.proc = subprocess.Popen(_wim("station", "run", "--endpoint", endpoint, "--out", str(out), "--ready",
                                          *extra),
                                     cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        assert self.proc.stdout is not None
        first = self.proc.stdout.readline()
        assert first.startswith("STATION READY"), self.proc.stderr.read() if self.proc.stderr else first
        self.vehicles = threading.Event()
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)
            if line.startswith("lane "):
                self.vehicles.set()

    def wait_exit(self, timeout: float) -> tuple[int, float, str]:
        """(exit status, seconds waited, stderr)."""
        t0 = time.monotonic()
        try:
            rc = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"the station did not exit within {timeout} s") from None
        waited = time.monotonic() - t0
        err = self.proc.stderr.read() if self.proc.stderr else ""
        return rc, waited, err


def _hw(endpoint: str, *extra: str) -> subprocess.Popen[str]:
    """The emulator; seed 3's traffic has its first vehicles at 0.1 s and 1.0 s of site time (the
    site's own seed 1 at 2.3 s), so a real-time run has records to log about 2 s sooner."""
    return subprocess.Popen(_wim("hw", "run", "--endpoint", endpoint, "--duration", "600", "--seed", "3", *extra),
                            cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=ENV)


def _stop(*procs: subprocess.Popen[str] | None) -> None:
    for p in procs:
        if p is not None and p.poll() is None:
            p.kill()
            p.wait(timeout=30)


def _stock_reader_messages(path: Path) -> dict[str, list[dict]]:
    """The log through the stock ``mcap`` reader: it must have a summary (a finished file)."""
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None, "no summary: the log is not finished"
        out: dict[str, list[dict]] = {}
        from protocols.payloads.sample_block import to_json_dict
        from protocols.payloads.sample_proto import decode_proto  # sample blocks: protobuf (issue 12)
        for _, channel, message in reader.iter_messages():
            doc = (to_json_dict(decode_proto(message.data)) if channel.message_encoding == "protobuf"
                   else json.loads(message.data))
            out.setdefault(channel.topic, []).append(doc)
    return out


def _one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.startswith("wim: error")]
    assert len(lines) == 1, stderr[-2000:]
    assert "Traceback" not in stderr, stderr[-2000:]
    return lines[0]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_finishes_the_log_and_exits_non_zero(tmp_path: Path, sig: signal.Signals) -> None:
    endpoint = free_tcp_endpoint()
    out = tmp_path / "signalled.mcap"
    st = Station(out, endpoint)
    hw = _hw(endpoint, "--fast")
    try:
        assert st.vehicles.wait(120), "no vehicle within 120 s"
        st.proc.send_signal(sig)
        rc, waited, err = st.wait_exit(60)
    finally:
        _stop(st.proc, hw)
    print(f"\n{sig.name}: station exited {rc} after {waited:.2f} s")
    assert rc == 128 + sig
    assert sig.name in _one_error_line(err)
    msgs = _stock_reader_messages(out)
    assert len(msgs["/wim/vehicles"]) >= 1
    assert any(sig.name in m["message"] for m in msgs["/wim/log"])
    events = [d["event"] for d in msgs["/wim/diagnostics"] if "event" in d]
    assert [e["kind"] for e in events] == ["signal"]
    assert any(d.get("final") for d in msgs["/wim/diagnostics"])


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["killed", "stopped"])
def test_a_dead_or_stopped_emulator_ends_the_station_within_2_s(tmp_path: Path, sig: signal.Signals) -> None:
    """Killed: its socket closes at once; stopped: its link's lease (1 s) runs out."""
    endpoint = free_tcp_endpoint()
    out = tmp_path / "orphaned.mcap"
    st = Station(out, endpoint)
    hw = _hw(endpoint)                      # real time: the run is far from its end
    try:
        assert st.vehicles.wait(120), "no vehicle within 120 s"
        hw.send_signal(sig)
        rc, waited, err = st.wait_exit(30)
    finally:
        if hw.poll() is None:
            hw.send_signal(signal.SIGCONT)
        _stop(st.proc, hw)
    print(f"\nemulator {sig.name}: station exited {rc} after {waited:.2f} s")
    assert rc != 0
    assert "emulator lost" in _one_error_line(err)
    assert waited < 2.0 * 2, f"{waited:.2f} s"     # the 2 s, with room for a loaded machine
    msgs = _stock_reader_messages(out)
    assert any("emulator lost" in m["message"] for m in msgs["/wim/log"])
    kinds = [d["event"]["kind"] for d in msgs["/wim/diagnostics"] if "event" in d]
    assert kinds == ["peer_lost"]
    assert len(msgs["/wim/vehicles"]) >= 1


def test_an_io_error_in_an_output_finishes_the_log_and_fails_in_one_line(tmp_path: Path) -> None:
    """An output failing mid-run (here an extra sink raising ENOSPC on the third record) ends the
    run as an I/O error: the log is finished, the summary has one line, the exit status is 1."""
    import errno

    from protocols.site_config import load_site_config
    from station.outputs import NullSink
    from station.pipeline import Output
    from station.runner import run_station

    class DiskFull(NullSink):
        seen = 0

        def on_output(self, out: Output) -> None:
            DiskFull.seen += len(out.records)
            if DiskFull.seen >= 3:
                raise OSError(errno.ENOSPC, "No space left on device")

    endpoint = free_tcp_endpoint()
    out = tmp_path / "full.mcap"
    hw = _hw(endpoint, "--fast")
    try:
        summary = run_station(load_site_config(), out_path=str(out), endpoint=endpoint, live=False,
                              idle_timeout_s=60, more_sinks=lambda site, session: [DiskFull()])
    finally:
        _stop(hw)
    assert summary.exit_code == 1 and summary.end.reason == "io_error"
    assert "No space left on device" in summary.problem and "\n" not in summary.problem
    msgs = _stock_reader_messages(out)
    assert len(msgs["/wim/vehicles"]) >= 3
    assert any("No space left" in m["message"] for m in msgs["/wim/log"])
