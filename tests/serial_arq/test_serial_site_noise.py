"""Issue 15 acceptance, short: lane 1 on serial (socket:// and rfc2217://) with 0.1 % of the
board's bytes corrupted gives the records of the same seed without serial; the damage is counted
and repaired (two processes: the emulator hosts the ports, the station connects)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from protocols.mcaplog import topics
from protocols.mcaplog.reader import iter_json_messages
from protocols.payloads.records import dumps
from protocols.site_config import load_site_config
from tests.serial_arq.lines import free_port
from wim.inprocess import run_inprocess

ROOT = Path(__file__).resolve().parents[2]
DURATION = 10.0


def noisy_site(tmp: Path) -> Path:
    """configs/sites/serial-lane.toml on free ports, with [sim.links] 0.1 % corrupted bytes."""
    text = (ROOT / "configs/sites/serial-lane.toml").read_text()
    for port in range(7611, 7616):
        text = text.replace(f"127.0.0.1:{port}\"", f"127.0.0.1:{free_port()}\"")
    text = text.replace("[sim.road]", "[sim.links]\nserial_byte_error_rate = 0.001\n\n[sim.road]", 1)
    p = tmp / "serial-noise.toml"
    p.write_text(text)
    return p


def test_a_noisy_serial_lane_gives_the_records_of_the_clean_run(tmp_path: Path) -> None:
    site = noisy_site(tmp_path)
    out = tmp_path / "noisy.mcap"
    r = subprocess.run([sys.executable, "-m", "wim", "site", "run", "--config", str(site), "--fast",
                        "--duration", str(DURATION), "--out", str(out), "--json"],
                       cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads(r.stdout)
    # the reference: the same seed with every block handed over intact (as zenoh does)
    ref = run_inprocess(load_site_config(str(site)), DURATION)
    got = sorted(dumps(m) for _, _, m in iter_json_messages(out, [topics.VEHICLES]))
    assert ref.records and got == sorted(dumps(rec) for rec in ref.records)
    links = {k: v for k, v in summary["diagnostics"]["transports"].items() if k.startswith("serial:")}
    assert {k.split(":")[1] for k in links} == {"socket", "rfc2217"}
    for spec, st in links.items():
        assert st["bad_frames"] > 0 and st["recovered_frames"] > 0, (spec, st)
        assert st["lost_messages"] == st["given_up_frames"] == 0, (spec, st)
    ing = summary["diagnostics"]["ingest"]
    assert ing["gaps"] == ing["lost_blocks"] == 0 and ing["rejected_payloads"] > 0
