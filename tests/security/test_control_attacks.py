"""Issue 14, control findings re-run: every forged or malformed control message is rejected,
counted per reason and logged once per reason; none crashes the station, ends it early or
changes a record.

In process through the one driver (configured as the live station is: a zenoh source that
may not report ``link_down``), and across processes: an attacker's zenoh peer publishing on
the control keys of a running ``wim station run``.
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from collections import Counter
from functools import cache
from pathlib import Path

import pytest

from protocols.payloads.control import ControlRejected, EndOfStream, parse_control
from protocols.payloads.events import ControlEvent, Event
from protocols.site_config import LoadedSite, load_site_config
from sim_hw.site.site import VirtualSite
from station.driver import StationDriver
from station.live_input import eos_channels
from station.outputs import CollectSink, NullSink
from station.pipeline import Station
from wim.inprocess import InProcessRun, site_events

ROOT = Path(__file__).resolve().parents[2]
ZENOH = "zenoh:listen=tcp/127.0.0.1:7447"
DURATION = 20.0

#: the findings of issue 14: each used to crash the station, end it early or break its log
MALFORMED = [
    ("eos", {"last_seq": "x"}, "eos: last_seq: dict_type"),
    ("eos", {"end_ns": "abc"}, "eos: end_ns: int_type"),
    ("eos", {"last_seq": {"L1-A-left": "abc"}}, "eos: last_seq: int_type"),
    ("eos", {"end_ns": 1e30}, "eos: end_ns: int_type"),
    ("eos", {"last_seq": {}, "end_ns": 0}, "eos: does not name every channel"),
    ("link_down", {"bus": "lane1", "error": "forged"}, "link_down: not from a link of the station"),
]


class LogLines(NullSink):
    def __init__(self) -> None:
        self.lines: list[tuple[int, str, str]] = []

    def on_log(self, t_ns: int, level: str, message: str) -> None:
        self.lines.append((t_ns, level, message))


def live_like_driver(site: LoadedSite, *sinks: NullSink | CollectSink) -> StationDriver:
    """A driver set up as ``wim station run`` sets it up for a zenoh-only site."""
    return StationDriver(Station(site), list(sinks), sources=[ZENOH], ordered=[],
                         eos_channels=eos_channels(site, [ZENOH]), link_sources=[])


@cache
def default_site_events() -> tuple[Event, ...]:
    """The default site's events, emulated once for the module: every run below feeds the same
    events (the station does not change them: a run fed twice gives the same records)."""
    return tuple(site_events(VirtualSite(load_site_config(), duration_s=DURATION), InProcessRun()))


def attacked_run(site: LoadedSite, attacks: list[tuple[str, object]], at_block: int = 400,
                 repeat: int = 1) -> tuple[CollectSink, LogLines, StationDriver]:
    """The (default) site's events through a live-like driver, ``attacks`` injected
    (``repeat`` times each) after ``at_block`` blocks."""
    collect, logs = CollectSink(), LogLines()
    driver = live_like_driver(site, collect, logs)
    n = 0
    for ev in default_site_events():
        n += 1
        if n == at_block:
            for _ in range(repeat):
                for kind, data in attacks:
                    assert not driver.feed(ControlEvent(kind, data), ZENOH), f"{kind} {data} ended the run"
        if driver.feed(ev, ZENOH):
            break
    assert driver.finished and driver.end_state.reason == "eos"
    driver.close()
    return collect, logs, driver


@cache
def reference() -> list[dict]:
    collect, _, driver = attacked_run(load_site_config(), [])
    assert driver.guard.stats()["rejected"] == 0
    return collect.records


@pytest.mark.parametrize(("kind", "data", "reason"), MALFORMED, ids=[json.dumps(m[1]) for m in MALFORMED])
def test_each_finding_is_rejected_by_reason_and_changes_no_record(kind: str, data: object, reason: str) -> None:
    collect, logs, driver = attacked_run(load_site_config(), [(kind, data)])
    stats = collect.diagnostics["transports"]["control"]
    assert stats["rejected_by_reason"] == {reason: 1}
    assert [m for _, lvl, m in logs.lines if "rejected" in m and lvl == "warning"], logs.lines
    assert collect.records == reference() and len(collect.records) > 5


def test_a_flood_is_counted_in_full_and_logged_once_per_reason() -> None:
    attacks = [(k, d) for k, d, _ in MALFORMED] + [("reboot", {}), ("eos_ack", {"records": 3})]
    collect, logs, _ = attacked_run(load_site_config(), attacks, repeat=50)
    stats = collect.diagnostics["transports"]["control"]
    want = Counter(r for _, _, r in MALFORMED) + Counter({"unknown control kind": 1, "eos_ack: not for the station": 1})
    reasons = set(want)
    assert stats["rejected_by_reason"] == {r: 50 * n for r, n in want.items()}
    rejected_lines = [m for _, _, m in logs.lines if "control message rejected" in m]
    assert len(rejected_lines) == len(reasons)          # once per reason, not per message
    assert collect.records == reference()


def test_implausible_ends_of_stream_are_rejected() -> None:
    """Schema-valid but impossible now: sequence numbers behind the data received, an end
    time before data already seen, a channel the site does not have, a changed repeat."""
    site = load_site_config()
    collect, logs = CollectSink(), LogLines()
    driver = live_like_driver(site, collect, logs)
    for ev in default_site_events()[:600]:
        driver.feed(ev, ZENOH)
    chans = sorted(eos_channels(site, [ZENOH])[ZENOH])
    t_ns = int(driver.station._latest_s * 1e9)
    behind = {ch: 0 for ch in chans}
    ahead = {ch: 10**6 for ch in chans}
    for data in ({"last_seq": behind},                                   # sequence behind
                 {"last_seq": ahead, "end_ns": t_ns - 10**9},            # end before data
                 {"last_seq": ahead, "end_ns": t_ns + 10**18},           # implausibly far ahead
                 {"last_seq": {**ahead, "L9-ghost": 1}}):               # unknown channel
        assert not driver.feed(ControlEvent("eos", data), ZENOH)
    assert not driver.feed(ControlEvent("eos", {"last_seq": ahead}), ZENOH)           # accepted, waits
    assert not driver.feed(ControlEvent("eos", {"last_seq": {**ahead, chans[0]: 10**6 + 1}}), ZENOH)
    got = driver.guard.stats()["rejected_by_reason"]
    assert got == {"eos: sequence behind data received": 1, "eos: end before data received": 1,
                   "eos: end implausibly far ahead": 1, "eos: unknown channel": 1,
                   "eos: repeated with other content": 1}
    assert not driver.finished                      # the announced blocks have not come
    driver.end("input_ended")
    assert driver.finished


def test_the_schema_rejects_without_coercion() -> None:
    for kind, data, reason in MALFORMED[:4]:
        with pytest.raises(ControlRejected) as exc:
            parse_control(kind, data)
        assert exc.value.reason == reason
    with pytest.raises(ControlRejected, match="unexpected field"):
        parse_control("eos", {"last_seq": {}, "bogus": 1})
    with pytest.raises(ControlRejected, match="not an object"):
        parse_control("eos", [1, 2])
    with pytest.raises(ControlRejected):
        parse_control("eos", {"last_seq": {"L1-A-left": True}})            # no bool for an int
    with pytest.raises(ControlRejected):
        parse_control("eos", {"last_seq": {"L1-A-left": 2**32}})           # beyond 32 bits
    ok = parse_control("eos", {"last_seq": {"L1-A-left": 7}, "end_ns": 5})
    assert isinstance(ok, EndOfStream) and ok.last_seq == {"L1-A-left": 7} and ok.end_ns == 5


# -- across processes -------------------------------------------------------------------------

def _wim(*args: str) -> list[str]:
    return [sys.executable, "-m", "wim", *args]


def test_an_attacker_peer_cannot_crash_or_end_the_station(tmp_path: Path) -> None:
    """A local process publishes every finding on the station's control keys while a run is
    on: the station takes no notice beyond counting, exits 0 after the real end of stream, and
    its records equal an undisturbed in-process run's."""
    import zenoh

    from protocols import keys
    from protocols.zenoh_session import free_tcp_endpoint, open_session
    from wim.inprocess import run_inprocess

    site = load_site_config().with_overrides(seed=3)
    endpoint = free_tcp_endpoint()
    out = tmp_path / "attacked.mcap"
    station = subprocess.Popen(_wim("station", "run", "--endpoint", endpoint, "--seed", "3", "--out", str(out),
                                    "--ready", "--json", "--idle-timeout", "60"),
                               cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    hw = None
    try:
        assert station.stdout is not None
        assert station.stdout.readline().startswith("STATION READY")
        attacker = open_session(connect=[endpoint])
        try:
            deadline = time.monotonic() + 20
            pub = attacker.declare_publisher(keys.control(site.config.site_id, "eos"))
            while not pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.05)
            hw = subprocess.Popen(_wim("hw", "run", "--endpoint", endpoint, "--seed", "3", "--fast",
                                       "--duration", str(DURATION)),
                                  cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            for _ in range(3):                       # before and while the emulator sends
                for kind, data, _ in MALFORMED:
                    attacker.put(keys.control(site.config.site_id, kind), json.dumps(data).encode(),
                                 congestion_control=zenoh.CongestionControl.BLOCK)
                time.sleep(0.3)
            pub.undeclare()
        finally:
            attacker.close()
        stdout, stderr = station.communicate(timeout=180)
        assert hw.wait(timeout=60) == 0
    finally:
        for p in (station, hw):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    assert station.returncode == 0, stderr[-2000:]
    doc = json.loads(stdout)
    assert doc["end"] == "eos"
    control = doc["diagnostics"]["transports"]["control"]
    for _, _, reason in MALFORMED:
        assert control["rejected_by_reason"].get(reason, 0) >= 1, control
    ref = run_inprocess(site, DURATION).records
    from protocols.mcaplog.reader import read_json_messages
    msgs, rep = read_json_messages(out, ["/wim/vehicles"])
    assert not rep.truncated
    assert [m for _, _, m in msgs] == ref and len(ref) > 5


@pytest.mark.parametrize(("kind", "data"), [
    ("eos", {"last_seq": {"L1-A-left": 4}, "end_ns": 10, "transport": "can:lane1"}),   # sim_hw/runner, per link
    ("eos", {"source": "x.blf", "reason": "end of CAN log"}),                         # a CAN log played
    ("link_down", {"bus": "lane1", "channel": "ws://127.0.0.1:1/", "error": "closed"}),  # can_source
    ("link_down", {"url": "socket://127.0.0.1:1", "error": "gone"}),                   # serial link
    ("eos_ack", {"records": 3}),                                                      # the station's own
])
def test_what_the_project_itself_sends_passes_the_schema(kind: str, data: dict) -> None:
    assert parse_control(kind, data).kind == kind
