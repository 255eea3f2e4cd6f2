"""Authenticated zenoh (issue 14): mutual TLS per site, and access control by identity.

The listening side here is a session opened exactly as the station opens its own
(:func:`protocols.zenoh_session.open_session` with the station's identity); every hostile peer
is its own process (``zenoh_peer.py``).  The end-to-end test runs a whole authenticated
``wim site run --fast`` under attack and compares its records with an undisturbed run
(in process).
"""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from protocols import keys
from protocols.mcaplog import topics
from protocols.mcaplog.reader import iter_json_messages
from protocols.security.credentials import generate, load_identity
from protocols.zenoh_session import free_tcp_endpoint, open_session

HERE = Path(__file__).resolve().parent
PEER = HERE / "zenoh_peer.py"
SITE = "demo-a1"
DURATION_S = 20.0       # the attacked site run: 9 vehicles at seed 11


class Listener:
    """The station's side of the link: counts what arrives on the emulator's keys."""

    def __init__(self, endpoint: str, identity_dir: Path):
        self.session = open_session(listen=[endpoint], identity=load_identity(identity_dir, SITE))
        self.count = {"samples": 0, "truth": 0, "control": 0}
        self._lock = threading.Lock()
        for what, key in (("samples", keys.all_samples(SITE)), ("truth", keys.truth_vehicles(SITE)),
                          ("control", keys.control(SITE, "*"))):
            self.session.declare_subscriber(key, self._counter(what))

    def _counter(self, what: str):
        def on(_sample) -> None:
            with self._lock:
                self.count[what] += 1
        return on

    def close(self) -> None:
        self.session.close()


def run_peer(endpoint: str, mode: str, seconds: float, directory: Path | None = None) -> dict:
    cmd = [sys.executable, str(PEER), endpoint, SITE, mode, str(seconds)] + ([str(directory)] if directory else [])
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture()
def creds(tmp_path: Path) -> Path:
    generate(tmp_path / "site", SITE)
    return tmp_path / "site"


def test_credentials_are_private_and_bound_to_site_and_role(creds: Path, tmp_path: Path):
    assert (creds.stat().st_mode & 0o777) == 0o700
    for role in ("station", "emulator"):
        assert ((creds / role / "key.pem").stat().st_mode & 0o777) == 0o600
        ident = load_identity(creds / role, SITE)
        assert ident.role == role and ident.common_name == f"{role}.{SITE}.wim"
    with pytest.raises(ValueError, match="not the station's or the emulator's of site 'other'"):
        load_identity(creds / "station", "other")
    (creds / "station" / "key.pem").chmod(0o644)
    with pytest.raises(ValueError, match="lets others read the key"):
        load_identity(creds / "station", SITE)
    with pytest.raises(ValueError, match="already there"):
        generate(creds, SITE)


@pytest.mark.parametrize("mode", ["plain", "anon-tls", "foreign"])
def test_a_peer_without_the_sites_credentials_cannot_connect(creds: Path, mode: str):
    ep = free_tcp_endpoint("tls")
    listener = Listener(ep, creds / "station")
    try:
        got = run_peer(ep, mode, 2.0, creds / "station" if mode != "plain" else creds)
    finally:
        time.sleep(0.2)
        listener.close()
    assert got["sent"] > 0
    assert got["matched"] is False                  # it never saw the station's subscriptions
    assert listener.count == {"samples": 0, "truth": 0, "control": 0}


def test_the_stations_credentials_cannot_publish_samples_but_the_emulators_can(creds: Path):
    ep = free_tcp_endpoint("tls")
    listener = Listener(ep, creds / "station")
    try:
        as_station = run_peer(ep, "creds", 2.0, creds / "station")
        time.sleep(0.3)
        refused = dict(listener.count)
        as_emulator = run_peer(ep, "creds", 1.0, creds / "emulator")   # the control case
        time.sleep(0.3)
    finally:
        listener.close()
    assert as_station["matched"] is True            # connected and may subscribe ...
    assert refused == {"samples": 0, "truth": 0, "control": 0}     # ... but puts nothing
    assert as_emulator["matched"] is True
    assert listener.count["samples"] > 0 and listener.count["truth"] > 0 and listener.count["control"] > 0


def _records(path: Path) -> tuple[list[str], list[str]]:
    recs = [json.dumps(m, sort_keys=True) for _, _, m in iter_json_messages(path, [topics.VEHICLES])]
    truth = [json.dumps(m, sort_keys=True) for _, _, m in iter_json_messages(path, [topics.TRUTH])]
    return recs, truth


def _site_run(out: Path, creds: Path, endpoint: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "wim", "site", "run", "--fast", "--duration", str(DURATION_S),
                             "--seed", "11", "--out", str(out), "--json", "--credentials", str(creds),
                             "--endpoint", endpoint], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_an_attacked_site_run_gives_the_records_of_the_undisturbed_run(creds: Path, tmp_path: Path):
    """The undisturbed run is the in-process run of the same site and seed (``wim site run``
    gives its records and truth exactly, in the same order: the other security tests rely on it
    too)."""
    from protocols.site_config import load_site_config
    from wim.inprocess import run_inprocess

    ep = free_tcp_endpoint("tls")
    attacked = _site_run(tmp_path / "attacked.mcap", creds, ep)
    # attackers from the start of the run to past its end: the station's identity and none
    peers = [subprocess.Popen([sys.executable, str(PEER), ep, SITE, mode, "25", str(creds / "station")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for mode in ("creds", "plain")]
    a_out, a_err = attacked.communicate(timeout=240)
    for p in peers:
        p.kill()
        p.wait()
    assert attacked.returncode == 0, a_err[-2000:]
    clean = run_inprocess(load_site_config().with_overrides(seed=11), DURATION_S)
    clean_recs = [json.dumps(m, sort_keys=True) for m in clean.records]
    clean_truth = [json.dumps(m, sort_keys=True) for m in clean.truth]
    hit_recs, hit_truth = _records(tmp_path / "attacked.mcap")
    assert len(clean_recs) > 5
    assert hit_truth == clean_truth                 # no forged truth in the log
    assert hit_recs == clean_recs                   # no ghost, no early end
    assert json.loads(a_out)["authenticated"] is True
