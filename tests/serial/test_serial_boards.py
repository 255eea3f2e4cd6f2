"""Sample boards on serial links (issue 15): hosted socket:// and rfc2217:// ports, framing that
resynchronises after garbage, counted bad frames, site validation of serial transports."""
from __future__ import annotations

import socket
import time

import numpy as np
import pytest

from protocols.errors import ConfigError, UserInputError
from protocols.payloads.events import BlockEvent, Event, RejectEvent
from protocols.payloads.sample_block import SampleBlock
from protocols.serial.link import SerialSource, open_sink
from protocols.site_config import load_site_config
from protocols.transport import TransportContext
from sim_hw.serial_noise import NoisyPort
from tests.serial_arq.lines import blocks, free_port
from wim.commands.common import check_serial_links


def wait(pred, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not pred():
        time.sleep(0.01)


@pytest.mark.parametrize("scheme", ["socket", "rfc2217"])
def test_hosted_port_carries_blocks_bit_exact(scheme):
    url = f"{scheme}://127.0.0.1:{free_port()}"
    sink = open_sink(url, TransportContext("demo"))       # the board hosts its port
    src = SerialSource(url, "demo")                         # the station connects (retrying)
    got: list[Event] = []
    src.start(got.append)
    sent = blocks(40)
    try:
        for b in sent:
            sink.send_block(1, b)
        wait(lambda: len(got) >= len(sent))
    finally:
        src.close()
        sink.close()
    assert [type(e) for e in got] == [BlockEvent] * len(sent)
    assert all(e.block == b and e.lane == 1 for e, b in zip(got, sent, strict=True))
    assert src.stats["bad_frames"] == 0


def test_line_noise_is_counted_and_resynchronised():
    """0.1 % of the bytes corrupted, one sentence per block (no ARQ: a board without a reverse
    channel): each damaged sentence is rejected and counted, every intact one still arrives
    (the reader finds the next sentence after garbage).  With ARQ: tests/serial_arq."""
    url = f"socket://127.0.0.1:{free_port()}"
    sink = open_sink(url, TransportContext("demo"), arq=False)
    sink.port = noisy = NoisyPort(sink.port, 0.001, seed=5)   # type: ignore[assignment]
    src = SerialSource(url, "demo")
    got: list[Event] = []
    src.start(got.append)
    sent = blocks(200)
    intact = 0
    try:
        for b in sent:
            before = noisy.corrupted
            sink.send_block(1, b)
            intact += noisy.corrupted == before
        sink.port.write(b"\x00\xffgarbage without a dollar\r\n")
        sink.send_block(1, SampleBlock("L1-A-left", 999, 0, 200_000, np.zeros(10, np.int16)))
        wait(lambda: any(isinstance(e, BlockEvent) and e.block.seq == 999 for e in got))
    finally:
        src.close()
        sink.close()
    good = [e for e in got if isinstance(e, BlockEvent)]
    bad = [e for e in got if isinstance(e, RejectEvent)]
    assert noisy.corrupted > 100                  # ~1.4 kB a sentence: most are hit at least once
    assert len(good) == intact + 1                # nothing intact lost, nothing damaged taken
    assert all(e.block == sent[e.block.seq] for e in good if e.block.seq != 999)
    assert src.stats["bad_frames"] == len(bad) >= len(sent) - intact


@pytest.mark.parametrize("transport, words", [
    ("serial:socket://10.0.0.5:7600", "not the loopback"),
    ("serial:ftp://127.0.0.1:7600", "unknown URL scheme"),
    ("serial:socket://127.0.0.1:99999", "port must be"),
    ("serial:COM3", "a /dev/ path"),
    ("serial:/dev/ttyUSB0@7", "baud rate 7"),
])
def test_bad_serial_urls_are_one_error_naming_the_sensor(tmp_path, transport, words):
    text = open("configs/sites/serial-lane.toml").read().replace("serial:socket://127.0.0.1:7611", transport)
    p = tmp_path / "site.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_site_config(str(p))
    assert words in str(e.value) and "sensors[0].transport" in str(e.value)


def test_unreachable_ports_and_devices_are_refused_before_start(tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    text = open("configs/sites/serial-lane.toml").read()
    p = tmp_path / "site.toml"
    p.write_text(text.replace("socket://127.0.0.1:7613", f"socket://127.0.0.1:{port}"))
    try:
        with pytest.raises(UserInputError, match=f"sensor 'L1-loop'.*cannot host 127.0.0.1:{port}"):
            check_serial_links(load_site_config(str(p)), host=True)
    finally:
        busy.close()
    p.write_text(text.replace("socket://127.0.0.1:7613", "/dev/ttyWIMNONE"))
    with pytest.raises(UserInputError, match="sensor 'L1-loop'.*no such device"):
        check_serial_links(load_site_config(str(p)), host=False)


def test_site_run_refuses_a_port_it_cannot_host_with_exit_2(tmp_path):
    """Before any process starts: one line naming the sensor, exit status 2, no log file."""
    import subprocess
    import sys
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    p = tmp_path / "site.toml"
    p.write_text(open("configs/sites/serial-lane.toml").read().replace("rfc2217://127.0.0.1:7614",
                                                                        f"rfc2217://127.0.0.1:{port}"))
    out = tmp_path / "run.mcap"
    try:
        r = subprocess.run([sys.executable, "-m", "wim", "site", "run", "--config", str(p), "--fast",
                            "--duration", "5", "--out", str(out)], capture_output=True, text=True, timeout=120)
    finally:
        busy.close()
    assert r.returncode == 2, r.stderr
    assert "sensor 'L1-B-left'" in r.stderr and f"cannot host 127.0.0.1:{port}" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
