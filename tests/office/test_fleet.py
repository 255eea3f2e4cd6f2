"""`wim fleet run` across real processes: the database equals the union of the stations' MCAP
logs, in DuckDB and in PostgreSQL, with one station killed and restarted mid-run and the back
office killed and restarted mid-run; and nothing of a running fleet listens beyond loopback."""
from __future__ import annotations

import ipaddress
import json
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from ops.office.db import connect
from protocols.mcaplog.reader import iter_json_messages

pytestmark = pytest.mark.slow


def _loopback(ip: str) -> bool:
    return ipaddress.ip_address(ip.split("%")[0]).is_loopback


def _bound_sockets(pid: int) -> list[tuple[str, str, int, str]]:
    """(process, ip, port, status) of every listening TCP or bound UDP socket of ``pid``'s tree."""
    out = []
    try:
        procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    except psutil.NoSuchProcess:
        return out
    for p in procs:
        try:             # a process may end (or be a zombie) while it is looked at: skip it
            conns = p.net_connections(kind="inet")
            name = " ".join(p.cmdline()[2:5])
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
        for c in conns:
            if c.status == psutil.CONN_LISTEN or c.type == 2:      # SOCK_DGRAM: bound UDP
                out.append((name, c.laddr.ip, c.laddr.port, c.status))
    return out


def _db_equals_union_of_logs(db_url: str, logs: list[str]) -> int:
    """The test's own comparison: (site, vehicle id) -> record, from the logs and from the database."""
    logged: dict[tuple[str, str], dict] = {}
    for path in logs:
        site = Path(path).name.split(".")[0]
        for _, _, rec in iter_json_messages(path, ["/wim/vehicles"]):
            logged[(site, rec["vehicle_id"])] = rec
    db = connect(db_url)
    try:
        rows = db.query("SELECT site_id, vehicle_id, doc FROM records")
        n_hourly = db.query("SELECT SUM(vehicles) FROM hourly_stats")[0][0]
    finally:
        db.close()
    stored = {(s, v): json.loads(d) for s, v, d in rows}
    assert len(rows) == len(stored)                          # no duplicates
    assert stored.keys() == logged.keys()                    # nothing missing, nothing extra
    assert all(stored[k] == logged[k] for k in logged)       # stored as logged
    assert int(n_hourly) == len(stored)                      # statistics counted each record once
    return len(stored)


def _run_fleet(tmp_path: Path, db_url: str, watch_sockets: bool) -> tuple[dict, list]:
    # real time, so the kill at 3 s is mid-run on any machine (with --fast a quick machine has
    # finished the run by then, and a slow one has not: the kill would test different things)
    cmd = [sys.executable, "-m", "wim", "fleet", "run", "--sites", "2", "--duration", "10",
           "--work", str(tmp_path / "fleet"), "--db", db_url, "--kill-station", "1@3", "--kill-office", "7",
           "--json"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    seen: list = []
    if watch_sockets:
        while proc.poll() is None:
            seen.extend(_bound_sockets(proc.pid))
            time.sleep(0.5)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]
    return json.loads(out), seen


def _check(doc: dict) -> None:
    assert doc["equal"] and doc["records_logged"] == doc["records_stored"] > 0
    assert doc["truth_logged"] == doc["truth_stored"] == doc["records_logged"] or doc["truth_stored"] > 0
    assert any("killed fleet-01" in e for e in doc["events"]) and any("restarted fleet-01" in e for e in doc["events"])
    assert any("killed the office" in e for e in doc["events"]) and any("restarted the office" in e for e in doc["events"])
    assert any(".run2.mcap" in p for p in doc["logs"])        # the killed site's second log
    assert any("recovered fleet-01.mcap" in e for e in doc["events"])  # killed mid-run: its log was cut
    assert all(Path(p).exists() for p in doc["logs"])


def test_fleet_duckdb_with_kills_and_loopback_only(tmp_path: Path) -> None:
    url = str(tmp_path / "office.duckdb")
    doc, sockets = _run_fleet(tmp_path, url, watch_sockets=True)
    _check(doc)
    assert _db_equals_union_of_logs(url, doc["logs"]) == doc["records_stored"]
    listening = [s for s in sockets if s[3] == psutil.CONN_LISTEN]
    assert listening, "the router and the stations must have been seen listening"
    kinds = {p for p, *_ in listening}
    assert "wim office router" in kinds and "wim station run" in kinds
    assert [s for s in sockets if not _loopback(s[1])] == []


def test_fleet_postgresql_with_kills(tmp_path: Path, fresh_postgres: str) -> None:
    doc, _ = _run_fleet(tmp_path, fresh_postgres, watch_sockets=False)
    _check(doc)
    assert _db_equals_union_of_logs(fresh_postgres, doc["logs"]) == doc["records_stored"]
