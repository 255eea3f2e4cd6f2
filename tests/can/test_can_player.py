"""python-can logs: a capture decodes completely with the DBC through cantools, and played back
through python-can's LogReader/MessageSync it gives the station the same blocks."""
from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import cantools
import pytest
from canhelpers import real_traffic

from protocols.can.codec import DBC_PATH
from protocols.payloads.events import BlockEvent, ControlEvent, JsonEvent, RejectEvent
from protocols.transport import TransportContext, open_sink, open_source

ROOT = Path(__file__).resolve().parents[2]
CHANNELS = ["L1-A-left", "L1-A-right", "L1-loop"]


def write_log(path: Path, frames) -> None:
    with can.Logger(str(path)) as logger:
        for m in frames:
            logger(m)


def play(path: Path, **kw) -> list:
    got = []
    src = open_source(f"can:log={path}", TransportContext("demo", **kw))
    src.start(got.append)
    assert src.done.wait(30)
    src.close()
    return got


def decode_all(path: Path) -> int:
    db = cantools.database.load_file(str(DBC_PATH))
    n = 0
    with can.LogReader(str(path)) as reader:
        for m in reader:
            decoded = db.decode_message(m.arbitration_id, m.data)   # raises on anything not in the DBC
            assert decoded
            n += 1
    return n


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_log_file_decodes_completely_and_replays_the_blocks(tmp_path, suffix):
    frames, blocks = real_traffic(CHANNELS, 20)
    path = tmp_path / f"run{suffix}"
    write_log(path, frames)
    assert decode_all(path) == len(frames)
    got = play(path)
    assert [e.block for e in got if isinstance(e, BlockEvent)] == blocks
    assert not [e for e in got if isinstance(e, RejectEvent)]
    assert sum(isinstance(e, ControlEvent) and e.kind == "eos" for e in got) == 1
    hb = [json.loads(e.payload) for e in got if isinstance(e, JsonEvent) and e.stream == "can/Heartbeat"]
    assert len(hb) == 20 * len(CHANNELS) and hb[0]["signals"]["State"] == 5


def test_realtime_playback_follows_the_recorded_timestamps(tmp_path):
    frames, blocks = real_traffic(CHANNELS[:1], 4, heartbeats=False)   # 0.4 s of site time
    path = tmp_path / "run.blf"
    write_log(path, frames)
    t = time.monotonic()
    got = play(path, realtime=True)
    assert time.monotonic() - t >= 0.25
    assert [e.block for e in got if isinstance(e, BlockEvent)] == blocks


def test_can_logger_captures_the_hub_and_the_capture_replays(tmp_path, hub):
    """python-can's stock logger on the loopback hub, as ``wim site run --can-log`` runs it
    (``canwire.logger_launch``: ``can.logger`` with SIGINT handled even when this suite runs
    with SIGINT ignored, as a background job or a CI runner does; before, the logger then
    never stopped on SIGINT and left an empty file)."""
    out = tmp_path / "capture.blf"
    err_path = tmp_path / "logger.err"
    err = err_path.open("wb")            # a file, not a pipe: a chatty logger can never block on it
    logger = subprocess.Popen([sys.executable, "-m", "canwire.logger_launch", "-i", "remote", "-c", hub.url, "--fd",
                               "-f", str(out)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 20
        while hub.clients() < 1:                   # wait until the logger's client is connected
            if logger.poll() is not None:
                pytest.fail(f"can.logger exited: {err_path.read_text(errors='replace')[-500:]}")
            assert time.monotonic() < deadline, "can.logger did not connect"
            time.sleep(0.05)
        while not out.exists():                    # and has opened its writer (SIGINT before that ends it unwritten)
            assert time.monotonic() < deadline, "can.logger did not open its file"
            time.sleep(0.05)
        time.sleep(0.5)
        frames, blocks = real_traffic(CHANNELS, 10, heartbeats=False)
        sink = open_sink(f"can:lane1?interface=remote&channel={hub.url}&fd=1", "demo")
        for b in blocks:
            sink.send_block(1, b)
        sink.send_control("eos", {})
        sink.close()
        time.sleep(1.0)                            # frames in flight to the logger (BLF is written on close)
    finally:
        logger.send_signal(signal.SIGINT)          # our own child, by its handle
        try:
            logger.wait(60)             # a loaded machine: the BLF is written on exit
        except subprocess.TimeoutExpired:
            logger.kill()
            logger.wait(5)
        err.close()
    assert out.exists()
    assert out.stat().st_size > 0, f"can.logger wrote nothing: {err_path.read_text(errors='replace')[-500:]}"
    assert decode_all(out) == len(frames)
    got = play(out)
    assert [e.block for e in got if isinstance(e, BlockEvent)] == blocks
    assert sum(isinstance(e, ControlEvent) and e.kind == "eos" for e in got) == 1


def test_frames_recorded_as_mcap_json_replay_like_the_bus():
    from protocols.can.decoder import FrameDecoder
    from protocols.can.mcap_frames import FRAME_SCHEMA, frame_to_json, json_to_message
    frames, blocks = real_traffic(CHANNELS, 3)
    records = [json.loads(json.dumps(frame_to_json("lane1", m))) for m in frames]
    assert set(FRAME_SCHEMA["required"]) <= set(records[0])
    dec = FrameDecoder("lane1")
    got = []
    for r in records:
        m = json_to_message(r)
        got += dec.feed(m.arbitration_id, m.data, is_fd=m.is_fd, is_extended=m.is_extended_id)
    assert [e.block for e in got if isinstance(e, BlockEvent)] == blocks
