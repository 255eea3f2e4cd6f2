"""Identifier plan and DBC: no collisions, priority order, the DBC matches the plan and cantools reads it."""
from __future__ import annotations

import cantools
import pytest

from protocols.can import dbcgen, ids
from protocols.can.codec import DBC_PATH


def test_plan_has_no_collisions_and_fits_11_bits():
    ids.check_plan()
    every = [fid for k in ids.KINDS for fid in k.ids()]
    assert len(every) == len(set(every)) == len(ids.all_frame_ids())
    assert max(every) <= 0x7FF


def test_collision_check_catches_an_overlap():
    clash = ids.FrameKind("Clash", 0x700 - 4, "node", "board", False, 8, "overlaps Heartbeat")
    with pytest.raises(ValueError, match="used by both"):
        ids.check_plan(ids.KINDS + (clash,))


def test_priority_order_commands_first_emulator_last():
    order = ["BoardCommandAll", "BoardCommand", "AxleEvent", "CommandAck", "SampleFragment", "FmCounter",
             "Temperature", "BoardStatus", "Heartbeat", "SimTransfer"]
    ranges = [(min(ids.KIND_BY_NAME[n].ids()), max(ids.KIND_BY_NAME[n].ids())) for n in order]
    for (_, hi_a), (lo_b, _) in zip(ranges, ranges[1:]):
        assert hi_a < lo_b


def test_frame_id_helpers_round_trip():
    for node in (1, 17, 31):
        for s in range(ids.STREAMS_PER_NODE):
            p = ids.parse_frame_id(ids.sample_frame_id(node, s))
            assert (p.kind.name, p.node, p.index) == ("SampleFragment", node, s)
        assert ids.parse_frame_id(ids.node_frame_id("Heartbeat", node)).node == node
    assert ids.node_frame_id("Heartbeat", 3) == 0x703
    assert ids.parse_frame_id(0x703, is_extended=True) is None
    assert ids.parse_frame_id(0x7F0) is None          # a hole of the plan
    with pytest.raises(ValueError):
        ids.sample_frame_id(32, 0)


def test_checked_in_dbc_is_the_generated_one():
    assert DBC_PATH.read_text() == dbcgen.generate(), \
        "regenerate: python -m protocols.can.dbcgen > protocols/can/wim.dbc"


def test_cantools_reads_every_planned_frame_with_its_format():
    db = cantools.database.load_file(str(DBC_PATH))
    assert sorted(m.frame_id for m in db.messages) == ids.all_frame_ids()
    for m in db.messages:
        kind = ids.parse_frame_id(m.frame_id).kind
        assert m.name == ids.message_name(m.frame_id)
        assert not m.is_extended_frame
        if kind.name in ("SampleFragment", "SimTransfer"):
            assert m.is_fd and m.length == 64
            assert m.dbc.attributes["CANFD_BRS"].value == 1
        elif kind.name in ("Sync", "Time"):          # CANopen's own objects (CiA 301): no E2E bytes
            assert not m.is_fd and m.length == {"Sync": 1, "Time": 6}[kind.name]
        elif kind.name in ("SyncStamp", "SyncLatch"):  # a u64 time and a counter: CAN FD 12 bytes
            assert m.is_fd and m.length == 12
            assert [s.name for s in m.signals][:2] == ["Crc", "Counter"]
        else:
            assert not m.is_fd and m.length == 8
            assert [s.name for s in m.signals][:2] == ["Crc", "Counter"]
    names = {m.name for m in db.messages}
    for needed in ("BoardCommandAll", "BoardCommand_N01", "AxleEvent_N05", "FmCounter_N02",
                   "Temperature_N09", "BoardStatus_N31", "Heartbeat_N01", "SampleFragment_N31_C3",
                   "CommandAck_N04", "SimTransfer_K0"):
        assert needed in names
    cmd = db.get_message_by_name("BoardCommand_N07")
    assert dict(cmd.get_signal_by_name("Command").choices) == {1: "START", 2: "STOP", 3: "ZERO", 4: "SET_GAIN"}


def test_every_signal_range_is_exactly_its_raw_range():
    """Regression: the 64-bit Payload signals declared a maximum of 2**64 (a float rounding),
    one more than 64 bits hold.  Read from the DBC text, not through a float."""
    import re
    text = DBC_PATH.read_text()
    rows = re.findall(r"SG_ (\w+) : (\d+)\|(\d+)@1([+-]) \(([^,]+),([^)]+)\) \[([^|]+)\|([^\]]+)\]", text)
    assert len(rows) == sum(len(dbcgen.LAYOUTS[k.name]) * len(k.ids()) for k in ids.KINDS)
    payload64 = [r for r in rows if r[0].startswith("Payload") and r[2] == "64"]
    assert payload64 and {r[7] for r in payload64} == {str(2**64 - 1)}
    for name, _, length, sign, scale, offset, lo, hi in rows:
        if scale in ("1", "1.0") and offset in ("0", "0.0") and name not in ("Humidity", "SyncCounter", "Ms"):
            raw_hi = (1 << int(length) - 1) - 1 if sign == "-" else (1 << int(length)) - 1
            assert int(hi) == raw_hi, (name, hi)
            assert int(lo) == (-(1 << int(length) - 1) if sign == "-" else 0), (name, lo)
