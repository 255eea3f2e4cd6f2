"""Loss and corruption on a CAN bus of a running site (issue 5 acceptance).

Lane 1's bus loses 1 % of its frames, has 0.5 % with one payload byte changed and 0.5 % with a
wrong (shorter) length, emulated by the loopback hub (``[can.buses.lane1.faults]``, seeded);
lane 2's bus is clean.  The run must finish normally, count every bad frame by reason, flag the
vehicles whose data has gaps, leave lane 2 untouched, and replay exactly.  The roadside display
is a TCP client (``socket://``) here, read by a server in this test.
"""
from __future__ import annotations

import socket
import threading

import pytest
from e2e_helpers import (
    can_site_text,
    canonical,
    final_diagnostics,
    free_port,
    log_messages,
    log_records,
    reference_records,
    run_wim,
    site_run,
    write_site,
)

DURATION = 15.0          # 8 vehicles (4 a lane); lane 1's bus drops or garbles ~240 of ~12,000 frames
SEED = 12
FAULTS = "[can.buses.lane1.faults]\ndrop = 0.01\ncorrupt = 0.005\ntruncate = 0.005\nseed = 3\n"


class LineServer:
    """A display device server: accepts the station's connection and keeps what it sends."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(1)
        self.port = self.sock.getsockname()[1]
        self.data = bytearray()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        self.sock.settimeout(120)
        try:
            conn, _ = self.sock.accept()
        except OSError:
            return
        with conn:
            while chunk := conn.recv(65536):
                self.data += chunk

    def close(self) -> bytes:
        self.thread.join(5)
        self.sock.close()
        return bytes(self.data)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("can_faults")
    server = LineServer()
    cfg = write_site(tmp, "faulty.toml", can_site_text(
        {"lane1": free_port(), "lane2": free_port()},
        extra=FAULTS + f'[display]\nurl = "socket://127.0.0.1:{server.port}"\n'))
    doc = site_run(cfg, tmp / "faulty.mcap", DURATION, SEED)
    return {"cfg": cfg, "doc": doc, "log": tmp / "faulty.mcap", "display": server.close()}


def missing_blocks(log) -> dict[str, list[tuple[float, float]]]:
    """Per channel, the site-time intervals of the blocks absent from the log's samples (the
    emulator numbers every channel's blocks from 0; the end of stream names the last)."""
    from protocols.payloads.sample_block import from_json_dict
    seen: dict[str, dict[int, tuple[float, float]]] = {}
    last: dict[str, int] = {}
    for t, _, m in log_messages(log):
        if t.startswith("/wim/samples/"):
            b = from_json_dict(m)
            seen.setdefault(b.channel, {})[b.seq] = (b.t0_ns * 1e-9, b.end_ns * 1e-9)
        elif t == "/wim/control" and m.get("kind") == "eos":
            last = m["last_seq"]
    out = {}
    for ch, by_seq in seen.items():
        s0 = min(by_seq)
        t0, t1 = by_seq[s0]
        d = t1 - t0
        out[ch] = [(t0 + (s - s0) * d, t0 + (s - s0 + 1) * d) for s in range(0, last[ch] + 1) if s not in by_seq]
    return out


def first_blocks(log) -> dict[str, float]:
    from protocols.payloads.sample_block import from_json_dict
    out: dict[str, float] = {}
    for t, _, m in log_messages(log):
        if t.startswith("/wim/samples/"):
            b = from_json_dict(m)
            out[b.channel] = min(out.get(b.channel, float("inf")), b.t0_ns * 1e-9)
    return out


def test_the_faulty_run_finishes_and_counts_every_bad_frame(run):
    hub = run["doc"]["can"]["hub"]
    faults = hub["lane1"]["faults"]
    print(f"\nlane 1 faults: {faults} of {hub['lane1']['frames']} frames delivered")
    assert faults["dropped"] > 50 and faults["corrupted"] > 20 and faults["truncated"] > 20
    assert "faults" not in hub["lane2"]
    diag = final_diagnostics(run["log"])
    lane1, lane2 = diag["transports"]["can:lane1"], diag["transports"]["can:lane2"]
    assert lane1["frames"] == hub["lane1"]["frames"]                       # delivered = sent - dropped
    assert lane1["reject_reasons"]["wrong_length"] == faults["truncated"]   # every wrong length, once
    assert lane1["reject_reasons"]["transfer"] > 0                         # lost and garbled fragments
    assert lane1["rejects"] == sum(lane1["reject_reasons"].values())
    assert lane2["rejects"] == 0 and lane2["reject_reasons"] == {}
    assert diag["ingest"]["rejected_payloads"] == lane1["rejects"]
    missing = missing_blocks(run["log"])
    lost = sum(len(v) for v in missing.values())
    # the station counts the gaps after a channel's first block (it cannot know what came before)
    first = first_blocks(run["log"])
    assert diag["ingest"]["lost_blocks"] == sum(1 for ch, v in missing.items() for a, _ in v if a > first[ch]) > 0
    assert all(not v for ch, v in missing.items() if ch.startswith("L2-"))
    # each bad frame costs at most the one block (or document) it belonged to
    assert lost <= faults["dropped"] + faults["corrupted"] + faults["truncated"]
    assert lane1["blocks"] + lost == lane2["blocks"]


def test_vehicles_over_lost_data_are_flagged_and_the_clean_lane_is_untouched(run):
    recs = log_records(run["log"])
    ref = reference_records(run["cfg"], DURATION, SEED)
    lane2 = [r for r in recs if r["lane"] == 2]
    assert lane2 and canonical(lane2) == canonical([r for r in ref if r["lane"] == 2])
    missing = missing_blocks(run["log"])
    weigh = [iv for ch, v in missing.items() if ch.startswith("L1-") and "loop" not in ch for iv in v]
    lane1 = [r for r in recs if r["lane"] == 1]
    assert lane1
    affected = 0
    for r in lane1:
        v = r["speed_mps"]
        over = (r["time"] + 10.0 / v, r["time"] + (14.0 + sum(r["axle_spacings_m"])) / v)   # over the rows
        if any(a < over[1] and b > over[0] for a, b in weigh):
            affected += 1
            assert {"data_gap", "low_confidence"} <= set(r["flags"]), r["vehicle_id"]
        if "data_gap" in r["flags"]:     # never flagged without a gap near it
            assert any(a < over[1] + 3 and b > over[0] - 3 for ivs in missing.values() for a, b in ivs)
    print(f"\nlane 1: {affected} of {len(lane1)} vehicles over lost weigh data")
    assert affected > 0
    assert not any("data_gap" in r["flags"] for r in lane2)


def test_a_faulty_run_still_replays_exactly(run):
    r = run_wim(["replay", str(run["log"]), "--check", "--json"], timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]


def test_the_socket_display_client_got_every_line(run):
    from protocols.serial.display import encode_line, parse_line
    lines = [ln for ln in run["display"].split(b"\r\n") if ln]
    recs = log_records(run["log"])
    assert sorted(ln.decode() for ln in lines) == sorted(encode_line(r) for r in recs)
    assert all(parse_line(ln).vehicle_id for ln in lines)
