"""100,000 random frames on the buses of a running site (issue 5 acceptance).

A hostile node (e2e_fuzzer.py, its own process) joins both buses of a ``wim site run`` (in real
time, so the random frames spread over the whole run) through the loopback hub and, paced by
the real traffic it sees, sends random frames between the boards' frames: random 11- and 29-bit identifiers, classic and FD, every length, remote and
error frames, 5 % aimed at the real sample-stream identifiers.  The station must not crash,
must count them, and must give exactly the records of the same run without them.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from e2e_helpers import (
    ROOT,
    can_site_text,
    canonical,
    final_diagnostics,
    free_port,
    log_records,
    reference_records,
    site_run,
    write_site,
)

# real time: the fuzzer (its own process) must get its 100,000 frames out before the end, even on a
# loaded machine.  Paced by the real traffic (about 780 frames/s a bus, 7 random frames after each),
# it is through them about 9 s into the run: 20 s leaves it more than that again.
DURATION = 20.0
SEED = 13
FRAMES = 100_000
FUZZER = Path(__file__).with_name("e2e_fuzzer.py")


def test_random_frames_between_the_real_ones_change_nothing(tmp_path):
    ports = {"lane1": free_port(), "lane2": free_port()}
    cfg = write_site(tmp_path, "fuzz.toml", can_site_text(ports))
    fuzzer = subprocess.Popen([sys.executable, str(FUZZER), "--frames", str(FRAMES), "--per-frame", "7",
                               *[a for p in ports.values() for a in ("--bus", f"ws://127.0.0.1:{p}/")]],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        doc = site_run(cfg, tmp_path / "fuzz.mcap", DURATION, SEED, fast=False)
        out, err = fuzzer.communicate(timeout=60)
    finally:
        if fuzzer.poll() is None:
            fuzzer.kill()                  # our own child, by handle
            fuzzer.wait(10)
    assert fuzzer.returncode == 0, err[-2000:]
    sent = json.loads(out.strip().splitlines()[-1])
    print(f"\nfuzzer: {sent}; hub: {doc['can']['hub']}")
    assert sent["sent"] == FRAMES, sent
    diag = final_diagnostics(tmp_path / "fuzz.mcap")
    hub = doc["can"]["hub"]
    total_rejects = 0
    for bus in ("lane1", "lane2"):
        st = diag["transports"][f"can:{bus}"]
        assert st["frames"] == hub[bus]["frames"] and hub[bus]["overruns"] == 0    # the station saw them all
        assert st["rejects"] == sum(st["reject_reasons"].values())
        assert st["link_errors"] == 0 and st["controls"] == 1
        total_rejects += st["rejects"]
    assert total_rejects > 0.95 * FRAMES and diag["ingest"]["rejected_payloads"] == total_rejects
    assert diag["ingest"]["lost_blocks"] == 0 and diag["ingest"]["gaps"] == 0     # the real traffic intact
    recs = log_records(tmp_path / "fuzz.mcap")
    assert len(recs) >= 5
    assert canonical(recs) == canonical(reference_records(cfg, DURATION, SEED))
