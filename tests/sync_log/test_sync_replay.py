"""Sync reports in the log (issue 15): a drifting-clocks run replays to identical records,
whole or cut short, because the log keeps the reports where the station consumed them."""
from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import pytest

from protocols.mcaplog import sync_log, topics
from protocols.mcaplog.reader import iter_json_messages
from protocols.mcaplog.recover import recover
from protocols.site_config import load_site_config
from station.outputs import RecorderSink
from station.recorder import Recorder
from station.replay import replay
from wim.inprocess import run_inprocess

ROOT = Path(__file__).resolve().parents[2]
DURATION = 15.0


@cache
def drifting_log(folder: str) -> tuple[Path, int]:
    """A drifting-clocks run fed in-process through the live driver, logged by the live sink."""
    site = load_site_config(str(ROOT / "configs/sites/drifting-clocks.toml"))
    path = Path(folder) / "drift.mcap"
    res = run_inprocess(site, DURATION, sinks=[RecorderSink(Recorder(path, site))])
    return path, len(res.records)


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    return drifting_log(str(tmp_path_factory.mktemp("drift")))


def test_the_log_holds_the_reports_interleaved_with_the_blocks(log: tuple[Path, int]) -> None:
    path, n = log
    order = [t for t, _, _ in iter_json_messages(path, None)
             if t == topics.SYNC or t.startswith(topics.SAMPLES_PREFIX)]
    first_sync = order.index(topics.SYNC)
    assert n > 0
    assert order.count(topics.SYNC) >= 10 * 4 * DURATION * 0.9      # 10 boards at 4 Hz
    assert any(t.startswith(topics.SAMPLES_PREFIX) for t in order[first_sync:first_sync + 50])


def test_replay_of_a_drifting_clocks_log_gives_identical_records(log: tuple[Path, int]) -> None:
    path, n = log
    res = replay(path)
    assert res.sync_reports > 0 and res.bad_sync == 0
    assert len(res.records) == len(res.recorded) == n
    assert res.differences() == []
    assert not res.cut_short


def test_replay_without_the_reports_maps_no_clock_and_differs(log: tuple[Path, int], tmp_path: Path) -> None:
    """The check can fail: the same log with /wim/sync dropped does not reproduce the records."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    path, _ = log
    bad = tmp_path / "nosync.mcap"
    with open(path, "rb") as src, open(bad, "wb") as dst:
        reader = make_reader(src)
        w = Writer(dst)
        w.start()
        summary = reader.get_summary()
        assert summary is not None
        for md in reader.iter_metadata():
            w.add_metadata(md.name, dict(md.metadata))
        sids = {sid: w.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in summary.schemas.items()}
        cids = {cid: w.register_channel(ch.topic, ch.message_encoding, sids[ch.schema_id])
                for cid, ch in summary.channels.items()}
        for _sc, ch, msg in reader.iter_messages(log_time_order=False):
            if ch.topic != topics.SYNC:
                w.add_message(cids[ch.id], msg.log_time, msg.data, msg.publish_time)
        w.finish()
    res = replay(bad)
    assert res.sync_reports == 0 and res.differences() != []


@pytest.mark.parametrize("fraction", [0.7, 0.9])
def test_a_cut_short_log_replays_to_the_records_it_holds(log: tuple[Path, int], tmp_path: Path,
                                                         fraction: float) -> None:
    path, _ = log
    cut = tmp_path / "cut.mcap"
    data = path.read_bytes()
    cut.write_bytes(data[: int(len(data) * fraction)])
    res = replay(cut)
    assert res.cut_short and res.report is not None and res.report.truncated
    assert res.recorded and res.differences() == [] and res.after_cut > 0
    fixed = tmp_path / "cut.recovered.mcap"
    recover(cut, fixed)
    again = replay(fixed)
    assert again.cut_short and not (again.report and again.report.truncated)
    assert len(again.recorded) == len(res.recorded) and again.differences() == []


def test_a_report_that_is_not_json_is_kept_as_bytes() -> None:
    for payload in (b'{"board":"x","kind":"ptp","seq":1,"t1":1,"t2":2,"t3":3,"t4":4}', b"\xff junk", b"[1,2]"):
        logged = sync_log.encode_report(payload)
        assert sync_log.decode_report(json.loads(logged)) == payload
    assert sync_log.decode_report([1]) is None
