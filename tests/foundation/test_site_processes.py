"""Emulator and station as separate OS processes over zenoh on loopback, the MCAP log, replay."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from metrology.matching import match
from metrology.vehicles import from_message
from protocols.mcaplog import topics
from protocols.mcaplog.reader import iter_json_messages, read_json_messages, read_metadata

ROOT = Path(__file__).resolve().parents[2]
WIM = [sys.executable, "-m", "wim"]
SITE_S = "30"   # site time of the two-process runs (17 vehicles at seed 1)


def wim(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*WIM, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def site_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("site") / "run.mcap"
    p = wim("site", "run", "--fast", "--duration", SITE_S, "--seed", "1", "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr[-3000:]
    return out, json.loads(p.stdout)


def test_run_summary_shows_no_loss(site_log):
    _, summary = site_log
    ing = summary["diagnostics"]["ingest"]
    assert summary["records"] > 10
    assert ing["received"] == ing["processed"] == summary["hw"]["blocks"]
    assert ing["gaps"] == ing["lost_blocks"] == ing["rejected"] == 0


def test_log_has_the_contract_topics_and_provenance(site_log):
    path, summary = site_log
    msgs, rep = read_json_messages(path)
    assert not rep.truncated
    seen = {t for t, _, _ in msgs}
    for t in (topics.VEHICLES, topics.TRUTH, topics.DIAGNOSTICS, topics.LOG):
        assert t in seen
    assert any(t.startswith("/wim/samples/1/") for t in seen) and any(t.startswith("/wim/samples/2/") for t in seen)
    diags = [m for t, _, m in msgs if t == topics.DIAGNOSTICS]
    assert diags[-1]["final"] and diags[-1]["ingest"]["gaps"] == 0
    md = read_metadata(path)
    prov = md["provenance"]
    for k in ("site_config_sha256", "seed", "code_version", "recorded_at", "package.numpy", "package.eclipse-zenoh"):
        assert prov[k]
    assert "toml" in md["site_config"]
    assert len([m for t, _, m in msgs if t == topics.VEHICLES]) == summary["records"]


def test_records_match_the_truth(site_log):
    path, _ = site_log
    msgs, _ = read_json_messages(path, [topics.VEHICLES, topics.TRUTH])
    recs = [from_message(m, False) for t, _, m in msgs if t == topics.VEHICLES]
    truth = [from_message(m, True) for t, _, m in msgs if t == topics.TRUTH]
    m = match(recs, truth)
    assert len(m.pairs) >= 0.99 * len(truth) and not m.phantom


def test_replay_check_reproduces_the_records(site_log):
    path, _ = site_log
    p = wim("replay", str(path), "--check", "--json")
    assert p.returncode == 0, p.stderr[-2000:]
    doc = json.loads(p.stdout)
    assert doc["check"] == "pass" and doc["records"] == doc["recorded_records"] > 0


def test_replay_check_fails_on_a_tampered_log(site_log, tmp_path):
    """--check must be able to fail: alter one recorded record and expect exit 1."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    path, _ = site_log
    bad = tmp_path / "tampered.mcap"
    with open(path, "rb") as src, open(bad, "wb") as dst:
        reader = make_reader(src)
        w = Writer(dst)
        w.start()
        summary = reader.get_summary()
        for md in reader.iter_metadata():
            w.add_metadata(md.name, dict(md.metadata))
        sids, cids = {}, {}
        for sid, sc in summary.schemas.items():
            sids[sid] = w.register_schema(sc.name, sc.encoding, sc.data)
        for cid, ch in summary.channels.items():
            cids[cid] = w.register_channel(ch.topic, ch.message_encoding, sids[ch.schema_id])
        done = False
        for _sc, ch, msg in reader.iter_messages():
            data = msg.data
            if ch.topic == topics.VEHICLES and not done:
                rec = json.loads(data)
                rec["gvw_kg"] += 1.0
                data = json.dumps(rec).encode()
                done = True
            w.add_message(cids[ch.id], msg.log_time, data, msg.publish_time)
        w.finish()
    p = wim("replay", str(bad), "--check", "--json")
    assert p.returncode == 1
    assert json.loads(p.stdout)["check"] == "fail"


def test_truncated_log_still_replays(site_log, tmp_path):
    path, _ = site_log
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.6)])
    p = wim("replay", str(cut), "--json")
    assert p.returncode == 0, p.stderr[-2000:]
    doc = json.loads(p.stdout)
    assert doc["truncated"] and doc["records"] > 0 and doc["blocks"] > 0


def test_same_seed_same_records_across_process_runs(site_log, tmp_path):
    path, _ = site_log
    out = tmp_path / "again.mcap"
    p = wim("site", "run", "--fast", "--duration", SITE_S, "--seed", "1", "--out", str(out), "--json")
    assert p.returncode == 0, p.stderr[-2000:]
    a = [m for _, _, m in iter_json_messages(path, [topics.VEHICLES])]
    b = [m for _, _, m in iter_json_messages(out, [topics.VEHICLES])]
    key = lambda r: (r["lane"], r["time"])  # noqa: E731
    assert sorted(a, key=key) == sorted(b, key=key)


def test_garbled_payloads_are_rejected_and_counted_while_records_stay_right(tmp_path):
    """A third party publishes garbage on the sample keys during a run."""
    import zenoh

    from protocols import keys
    from protocols.zenoh_session import free_tcp_endpoint, open_session

    ep = free_tcp_endpoint()
    out = tmp_path / "garbled.mcap"
    station = subprocess.Popen([*WIM, "station", "run", "--endpoint", ep, "--out", str(out), "--ready", "--json",
                                "--idle-timeout", "60"], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    hw = None
    try:
        assert station.stdout.readline().startswith("STATION READY")
        attacker = open_session(connect=[ep])
        pubs = [attacker.declare_publisher(keys.samples("demo-a1", 1, ch), congestion_control=zenoh.CongestionControl.BLOCK)
                for ch in ("L1-A-left", "L1-B-right", "L1-loop")]
        time.sleep(0.5)
        # real time, so the garbage is interleaved with the traffic and all of it arrives
        # before the end of stream
        # 10 s of traffic (5 vehicles); the garbage stops 6 s after the emulator is launched, at
        # least 4 s (plus its start-up) before its end of stream
        hw = subprocess.Popen([*WIM, "hw", "run", "--endpoint", ep, "--duration", "10"], cwd=ROOT)
        sent = 0
        junk = [b"", b"WS", b"\x00" * 40, b"WS\x01\x00" + b"\xff" * 60, bytes(range(256))]
        t_end = time.monotonic() + 6
        while hw.poll() is None and time.monotonic() < t_end:
            pubs[sent % 3].put(junk[sent % len(junk)])
            sent += 1
            time.sleep(0.05)
        assert hw.wait(timeout=120) == 0
        stdout, _ = station.communicate(timeout=120)
        attacker.close()
    finally:
        for p in (hw, station):
            if p is not None and p.poll() is None:
                p.kill()
    assert station.returncode == 0
    diag = json.loads(stdout)["diagnostics"]
    assert diag["ingest"]["rejected_payloads"] == sent > 0
    assert diag["ingest"]["gaps"] == 0
    msgs, _ = read_json_messages(out, [topics.VEHICLES, topics.TRUTH, topics.LOG])
    recs = [from_message(m, False) for t, _, m in msgs if t == topics.VEHICLES]
    truth = [from_message(m, True) for t, _, m in msgs if t == topics.TRUTH]
    m = match(recs, truth)
    assert len(truth) >= 3 and len(m.pairs) == len(truth) and not m.phantom
    assert any(mm["message"].startswith("rejected on ") for t, _, mm in msgs if t == topics.LOG)
