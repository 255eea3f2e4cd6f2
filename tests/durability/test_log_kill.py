"""The log against kills and a second station (issue 14's kill matrix), with real processes.

* SIGKILL of the station mid-run in real time: at least 99 % of the sample blocks whose t0 is
  more than 1 s before the kill are in the partial log, and `wim recover` makes of it an MCAP
  that the stock reader opens with its summary.
* A second `wim station run` with the same --out is refused (one line, exit 2) before it
  touches anything, and the first station's log is finished and intact.
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from protocols.mcaplog import topics
from protocols.mcaplog.durable import partial_path

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
WIM = [sys.executable, "-m", "wim"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_station(out: Path, endpoint: str, *extra: str) -> subprocess.Popen:
    p = subprocess.Popen([*WIM, "station", "run", "--out", str(out), "--endpoint", endpoint, "--ready",
                          "--quiet", "--idle-timeout", "30", *extra], cwd=ROOT, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, env=os.environ.copy())
    line = p.stdout.readline()
    assert "STATION READY" in line, p.stderr.read() if p.poll() is not None else line
    return p


def stop(p: subprocess.Popen) -> None:
    if p.poll() is None:
        p.kill()
    p.wait(timeout=30)


@pytest.mark.slow
def test_sigkill_of_the_station_loses_at_most_the_last_second(tmp_path):
    out = tmp_path / "killed.mcap"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    station = start_station(out, endpoint)
    emu = subprocess.Popen([sys.executable, str(HERE / "paced_emulator.py"), "", endpoint, "60"], cwd=ROOT,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sent: list[tuple[str, int, int]] = []
    try:
        start_ns = int(emu.stdout.readline().split()[1])
        deadline = time.monotonic() + 120
        latest = start_ns
        while latest < start_ns + 20_000_000_000:     # 20 s of site time, paced in real time
            assert time.monotonic() < deadline and emu.poll() is None, emu.stderr.read()
            ch, seq, t0, end = emu.stdout.readline().split()
            sent.append((ch, int(seq), int(t0)))
            latest = max(latest, int(end))
        station.send_signal(signal.SIGKILL)
        kill_ns = latest
        station.wait(timeout=30)
    finally:
        stop(station)
        stop(emu)
    assert station.returncode == -signal.SIGKILL
    part = partial_path(out)
    assert part.exists() and not out.exists()
    p = subprocess.run([*WIM, "recover", str(part), "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    rep = json.loads(p.stdout)
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.chunk_indexes
        from protocols.payloads.sample_proto import decode_proto  # samples are protobuf since issue 12
        logged = {(c.topic.rsplit("/", 1)[1],
                   decode_proto(m.data).seq if c.message_encoding == "protobuf" else json.loads(m.data)["seq"])
                  for _, c, m in reader.iter_messages(log_time_order=False) if c.topic.startswith(topics.SAMPLES_PREFIX)}
    old = [(ch, seq) for ch, seq, t0 in sent if t0 < kill_ns - 1_000_000_000]
    kept = sum((ch, seq) in logged for ch, seq in old)
    print(f"kill at {(kill_ns - start_ns) / 1e9:.2f} s: {kept} of {len(old)} blocks older than 1 s kept "
          f"({kept / len(old):.2%}); recover: {rep['messages']} messages, cut: {rep['cut']}")
    assert len(old) > 1000
    assert kept >= 0.99 * len(old)
    v = subprocess.run([*WIM, "verify", str(out), "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    doc = json.loads(v.stdout)
    assert v.returncode == 1 and doc["first_broken"] is None and doc["signature"].startswith("checkpoint only"), doc


@pytest.mark.slow
def test_a_second_station_on_the_same_out_is_refused_and_the_first_log_stays_intact(tmp_path):
    out = tmp_path / "shared.mcap"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    first = start_station(out, endpoint)
    try:
        size_before = partial_path(out).stat().st_size
        second = subprocess.run([*WIM, "station", "run", "--out", str(out), "--endpoint",
                                 f"tcp/127.0.0.1:{free_port()}", "--quiet"], cwd=ROOT, capture_output=True,
                                text=True, timeout=120)
        assert second.returncode == 2
        lines = second.stderr.strip().splitlines()
        assert len(lines) == 1 and "another writer" in lines[0] and str(out) in lines[0], second.stderr
        assert partial_path(out).stat().st_size >= size_before         # untouched, still growing
        hw = subprocess.run([*WIM, "hw", "run", "--duration", "8", "--fast", "--endpoint", endpoint],
                            cwd=ROOT, capture_output=True, text=True, timeout=180)
        assert hw.returncode == 0, hw.stderr[-2000:]
        first.wait(timeout=120)
    finally:
        stop(first)
    assert first.returncode == 0, first.stderr.read()[-2000:]
    assert out.exists() and not partial_path(out).exists()
    with open(out, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        n = sum(1 for _ in reader.iter_messages(topics=[topics.VEHICLES]))
    assert n > 0
    v = subprocess.run([*WIM, "verify", str(out), "--json"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert v.returncode == 0 and json.loads(v.stdout)["records"] == n, v.stdout + v.stderr
