"""Issue 5 end to end: the default site with every board on CAN, run as real processes.

One ``wim site run --fast`` on configs/sites/default-can.toml (loopback hub started by the site
runner, both buses captured with ``python -m can.logger``, the roadside display on a pty) and
the same site and seed with every board on zenoh.  The tests compare what came out.
"""
from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections import Counter

import pytest
from e2e_helpers import (
    ROOT,
    WIM,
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

DURATION = 15.0
SEED = 10          # 11 vehicles in 15 s (seed 11 has 6)


class PtyReader:
    """The client end of a pty: what a roadside display would read from its serial line."""

    def __init__(self) -> None:
        self.master, self.slave = os.openpty()
        self.path = os.ttyname(self.slave)
        self.data = bytearray()
        self._stop = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        import select
        while not self._stop:
            r, _, _ = select.select([self.master], [], [], 0.1)
            if r:
                try:
                    chunk = os.read(self.master, 65536)
                except OSError:
                    return
                self.data += chunk

    def close(self) -> bytes:
        time.sleep(0.3)
        self._stop = True
        self.thread.join(2)
        os.close(self.master)
        os.close(self.slave)
        return bytes(self.data)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("can_site")
    pty = PtyReader()
    can_cfg = write_site(tmp, "can.toml", can_site_text({"lane1": free_port(), "lane2": free_port()},
                                                        extra=f'[display]\nurl = "{pty.path}"\n'))
    zenoh_cfg = write_site(tmp, "zenoh.toml", can_site_text({"lane1": free_port(), "lane2": free_port()}, can=False))
    can_doc = site_run(can_cfg, tmp / "can.mcap", DURATION, SEED, "--can-log", str(tmp / "capture"))
    display = pty.close()
    zenoh_doc = site_run(zenoh_cfg, tmp / "zenoh.mcap", DURATION, SEED)
    return {"tmp": tmp, "can_cfg": can_cfg, "zenoh_cfg": zenoh_cfg, "can": can_doc, "zenoh": zenoh_doc,
            "can_log": tmp / "can.mcap", "zenoh_log": tmp / "zenoh.mcap", "display": display}


def test_every_board_on_can_gives_the_records_of_zenoh(runs):
    can_recs, zenoh_recs = log_records(runs["can_log"]), log_records(runs["zenoh_log"])
    assert len(can_recs) >= 10 and runs["can"]["records"] == len(can_recs)
    assert canonical(can_recs) == canonical(zenoh_recs)
    # and both are what the pipeline gives without any transport at all
    assert canonical(can_recs) == canonical(reference_records(runs["can_cfg"], DURATION, SEED))


def test_the_can_run_really_went_over_can_and_lost_nothing(runs):
    diag = final_diagnostics(runs["can_log"])
    assert diag["ingest"]["lost_blocks"] == 0 and diag["ingest"]["gaps"] == 0
    assert diag["ingest"]["rejected_payloads"] == 0
    # the two buses' blocks went through the data-time merge (how often a starved machine made it
    # release on its 1 s wall-clock timeout is timing, not asserted: the records above are equal)
    assert diag["transports"]["merge"]["sources"] == ["can:lane1", "can:lane2"]
    # every board's heartbeat was heard about once a second, and none was lost
    boards = diag["can_boards"]["boards"]
    assert len(boards) == 10 and not any(b["faults"] or b["lost"] for b in boards.values())
    assert all(b["heartbeats"] >= DURATION - 1 for b in boards.values())
    blocks = Counter(t.split("/")[3] for t, _, _ in log_messages(runs["can_log"])
                     if t.startswith("/wim/samples/"))
    for bus, lane in (("lane1", "1"), ("lane2", "2")):
        st = diag["transports"][f"can:{bus}"]
        assert st["blocks"] == blocks[lane] == runs["can"]["hw"]["blocks"] // 2 >= 5 * DURATION / 0.1
        assert st["rejects"] == 0 and st["reject_reasons"] == {} and st["link_errors"] == 0
        assert st["controls"] == 1                             # this bus's own end of stream
        assert 0 < st["latency_mean_s"] <= st["latency_max_s"] < 0.040
        hub = runs["can"]["can"]["hub"][bus]
        assert hub["frames"] == st["frames"] and hub["overruns"] == 0
    assert sorted(k for k in diag["transports"] if k.startswith("can:")) == ["can:lane1", "can:lane2"]
    zdiag = final_diagnostics(runs["zenoh_log"])
    assert not any(k.startswith("can:") for k in zdiag["transports"]) and "can" not in runs["zenoh"]
    # every frame received is also in the log, on its bus's topic
    logged = Counter()
    for t, _, m in log_messages(runs["can_log"]):
        if t.startswith("/wim/can/"):
            logged[t] += len(m["frames"])
    assert logged == {f"/wim/can/{b}": diag["transports"][f"can:{b}"]["frames"] for b in ("lane1", "lane2")}


def test_live_bus_load_agrees_with_the_budget_calculation(runs):
    """The live figure (modelled frame timestamps) against the budget: every configured flow,
    the boards' 1 Hz heartbeat and status frames included, now that the boards send them (the
    0.1 Hz temperature frames, not budgeted, are 0.03 % of the bus)."""
    from protocols.can.busload import site_bus_loads
    from protocols.site_config import load_site_config
    loads = site_bus_loads(load_site_config(runs["can_cfg"]).config)
    diag = final_diagnostics(runs["can_log"])
    for bus in ("lane1", "lane2"):
        expected = loads[bus].load
        live = diag["transports"][f"can:{bus}"]["load_mean"]
        assert abs(live - expected) / expected < 0.02, (bus, live, expected)


def test_a_can_run_replays_and_its_logged_frames_are_its_samples(runs):
    r = run_wim(["replay", str(runs["can_log"]), "--check", "--json"], timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    from canwire.logframes import blocks_from_log
    from protocols.payloads.sample_block import from_json_dict
    from_frames = blocks_from_log(runs["can_log"])
    logged: dict[str, list] = {}
    for t, _, m in log_messages(runs["can_log"]):
        if t.startswith("/wim/samples/"):
            b = from_json_dict(m)
            logged.setdefault(b.channel, []).append(b)
    assert len(logged) == 10
    for ch, blocks in logged.items():
        assert sorted(from_frames[ch], key=lambda b: b.seq) == sorted(blocks, key=lambda b: b.seq), ch


def test_the_can_logger_capture_decodes_completely_with_the_dbc(runs):
    import can
    import cantools

    from protocols.can.codec import DBC_PATH
    db = cantools.database.load_file(str(DBC_PATH))
    diag = final_diagnostics(runs["can_log"])
    captures = {c["bus"]: c for c in runs["can"]["can"]["captures"]}
    for bus in ("lane1", "lane2"):
        n = 0
        names = Counter()
        with can.LogReader(captures[bus]["file"]) as reader:
            for m in reader:
                names[db.decode_message(m.arbitration_id, bytes(m.data)) and
                      db.get_message_by_frame_id(m.arbitration_id).name.split("_")[0]] += 1
                n += 1
        assert n == diag["transports"][f"can:{bus}"]["frames"]      # every frame of the run, nothing else
        # the boards' housekeeping frames are on the wire too, named by the DBC
        assert set(names) == {"SampleFragment", "SimTransfer", "Heartbeat", "BoardStatus", "Temperature"}
        assert names["Heartbeat"] == names["BoardStatus"] + 5 >= 5 * DURATION   # 5 boards, 1 Hz, + boot-up
        assert names["Temperature"] == 5 * int(DURATION // 10)                 # every 10 s


def test_the_capture_played_back_with_can_player_reproduces_the_records(runs):
    from canwire.hub import HubProcess
    tmp = runs["tmp"]
    ports = {"lane1": free_port(), "lane2": free_port()}
    cfg = write_site(tmp, "playback.toml", can_site_text(ports))
    captures = {c["bus"]: c["file"] for c in runs["can"]["can"]["captures"]}
    out = tmp / "playback.mcap"
    with HubProcess({b: ("127.0.0.1", p) for b, p in ports.items()}) as hub:
        station = subprocess.Popen(WIM + ["station", "run", "--config", str(cfg), "--out", str(out), "--ready",
                                          "--quiet", "--idle-timeout", "60", "--endpoint",
                                          f"tcp/127.0.0.1:{free_port()}"],
                                   cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        players = []
        try:
            assert station.stdout.readline().startswith("STATION READY")
            players = [subprocess.Popen([sys.executable, "-m", "can.player", "-i", "remote", "-c", hub.urls[b],
                                         "--fd", "--ignore-timestamps", "-g", "0", captures[b]],
                                        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                       for b in ("lane1", "lane2")]
            for p in players:
                assert p.wait(90) == 0, p.stderr.read()[-1000:]
            assert station.wait(90) == 0, station.stderr.read()[-2000:]
        finally:
            for p in [*players, station]:
                if p.poll() is None:
                    p.kill()             # our own children, by handle
                    p.wait(10)
    assert canonical(log_records(out)) == canonical(log_records(runs["can_log"]))
    diag = final_diagnostics(out)
    assert diag["ingest"]["lost_blocks"] == 0 and diag["ingest"]["truth_seen"] == 0   # truth is not on CAN


def test_the_display_line_of_every_vehicle_reached_the_serial_port(runs):
    from protocols.serial.display import encode_line, parse_line
    lines = [ln for ln in runs["display"].split(b"\r\n") if ln]
    records = sorted(log_records(runs["can_log"]), key=lambda r: (r["time"], r["lane"]))
    assert len(lines) == len(records)
    parsed = {p.vehicle_id: (p, ln) for ln in lines for p in [parse_line(ln)]}
    for rec in records:
        p, ln = parsed[rec["vehicle_id"]]
        assert ln.decode() == encode_line(rec)
        assert p.lane == rec["lane"] and abs(p.time - rec["time"]) < 5e-4
        assert abs(p.speed_mps - rec["speed_mps"]) < 0.05 / 3.6
        assert p.gvw_kg == round(rec["gvw_kg"]) and p.axle_count == rec["axle_count"]
        assert p.axle_loads_kg == [round(x) for x in rec["axle_loads_kg"]]
        assert p.overspeed == ("overspeed" in rec["flags"])
    st = final_diagnostics(runs["can_log"])["transports"]["display"]
    # (the final diagnostics are made before the last records are shown)
    assert 0 < st["queued"] <= len(records) and st["dropped"] == 0 and st["errors"] == 0 and st["opens"] == 1


def test_every_can_frame_message_in_the_log_validates_against_its_embedded_schema(runs):
    """Regression (issue 9): every /wim/can/<bus> message failed its own wim.CanFrames schema,
    330 of 330 (``frames[0]: 'bus' is a required property``).  Each message is checked against
    the schema the log itself carries for its channel."""
    import json

    import jsonschema
    from mcap.reader import make_reader
    checked = 0
    with open(runs["can_log"], "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            if not channel.topic.startswith("/wim/can/"):
                continue
            validator = jsonschema.Draft202012Validator(json.loads(schema.data))
            errors = [f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
                      for e in validator.iter_errors(json.loads(message.data))]
            assert not errors, f"{channel.topic} message {checked}: {errors[:3]}"
            checked += 1
    assert checked > 10
