"""The boards' housekeeping frames: sent at the DBC's rates, decodable by cantools from the DBC."""
from __future__ import annotations

from collections import Counter

import cantools
from canhelpers import CaptureBus, make_block

from protocols.can.codec import DBC_PATH
from protocols.can.config import CanBusConfig
from protocols.can.housekeeping import STATE_BOOT, STATE_OPERATIONAL, Housekeeping
from protocols.can.plan import BoardNode, BusPlan
from protocols.payloads.sample_block import STATUS_SATURATED
from protocols.transport.can_sink import CanSink

BOARDS = {"L1-A-left": 1, "L1-A-right": 2}
SECONDS = 20           # 200 blocks of 0.1 s per board: 21 heartbeats (the counter wraps at 16), 2 temperatures


def _sink(environment=None) -> tuple[CanSink, CaptureBus]:
    plan = BusPlan("lane1", {sid: BoardNode(sid, 1, node, 5000.0, 16, (sid,), "line_sensor")
                             for sid, node in BOARDS.items()})
    bus = CaptureBus()
    return CanSink("lane1", CanBusConfig(interface="virtual", channel="hk", hub=False), "demo", plan, bus=bus,
                   environment=environment), bus


def _run(environment=None, saturate_seq: int | None = None) -> list:
    sink, bus = _sink(environment)
    for seq in range(SECONDS * 10):
        for sid in BOARDS:
            status = STATUS_SATURATED if seq == saturate_seq and sid == "L1-A-right" else 0
            sink.send_block(1, make_block(sid, seq, status=status))       # 500 samples at 5 kHz: 0.1 s
    sink.close()
    return bus.sent


def test_heartbeat_and_status_once_a_second_per_board_and_every_frame_decodes():
    frames = _run(environment=lambda t: (12.5, 18.0, 61.0))
    db = cantools.database.load_file(str(DBC_PATH))
    kinds: Counter[tuple[str, int]] = Counter()
    for m in frames:
        msg = db.get_message_by_frame_id(m.arbitration_id)      # every frame is a DBC message
        decoded = msg.decode(bytes(m.data))
        kind = msg.name.rsplit("_N", 1)[0] if not msg.name.startswith("SampleFragment") else "SampleFragment"
        if kind != "SampleFragment":
            kinds[(kind, int(msg.name[-2:]))] += 1
        if kind == "Temperature":
            assert (decoded["SensorTemp"], decoded["BoardTemp"], decoded["Humidity"]) == (12.5, 18.0, 61.0)
    for node in BOARDS.values():
        # ticks at the first sample + k s, k = 0..SECONDS (the last block ends at exactly SECONDS)
        assert kinds[("Heartbeat", node)] == SECONDS + 1
        assert kinds[("BoardStatus", node)] == SECONDS
        assert kinds[("Temperature", node)] == SECONDS // 10


def test_heartbeat_contents_boot_then_operational_with_uptime():
    db = cantools.database.load_file(str(DBC_PATH))
    beats = [db.decode_message(m.arbitration_id, bytes(m.data), decode_choices=False)
             for m in _run() if m.arbitration_id == 0x701]
    assert [b["State"] for b in beats[:3]] == [STATE_BOOT, STATE_OPERATIONAL, STATE_OPERATIONAL]
    assert [b["UptimeS"] for b in beats] == list(range(SECONDS + 1))
    assert {b["Streams"] for b in beats} == {1}
    assert [b["Counter"] for b in beats[:17]] == [*range(16), 0]            # alive counter mod 16


def test_status_reports_the_blocks_status_bits_once():
    db = cantools.database.load_file(str(DBC_PATH))
    status = [db.decode_message(m.arbitration_id, bytes(m.data))["Status"]
              for m in _run(saturate_seq=55) if m.arbitration_id == 0x402]
    assert status[5] == STATUS_SATURATED and status.count(STATUS_SATURATED) == 1   # block 55 is in second 5


def test_housekeeping_frames_are_stamped_on_their_ticks():
    hk = Housekeeping()
    due = hk.due(3, 2, t0_ns=1_000_000_000, end_ns=1_100_000_000, status=0, tx_queue=7)
    assert [(k, n, t) for k, n, _, t in due] == [("Heartbeat", 3, 1_000_000_000)]
    assert hk.due(3, 2, 1_100_000_000, 1_900_000_000, 0, 7) == []
    due = hk.due(3, 2, 1_900_000_000, 2_000_000_000, 0, 300)
    assert [(k, t) for k, _, _, t in due] == [("Heartbeat", 2_000_000_000), ("BoardStatus", 2_000_000_000)]
    assert due[1][2]["TxQueue"] == 255                                        # saturating 8-bit counter


def test_an_adhoc_sink_sends_no_housekeeping_unless_asked():
    bus = CaptureBus()
    sink = CanSink("x", CanBusConfig(interface="virtual", channel="hk2", hub=False), "demo", bus=bus)
    sink.send_block(1, make_block("L1-A-left", 0))
    sink.close()
    assert all(m.is_fd for m in bus.sent)
