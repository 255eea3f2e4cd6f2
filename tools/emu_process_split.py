"""CPU of each side of a fast two-process run: the station process and the emulator (with its
workers), for docs/performance.md ("Split by process").  A measurement, not a test.

    python tools/emu_process_split.py SECONDS WORKERS [SITE.toml]

The station runs as ``wim station run`` under ``/usr/bin/time`` (its whole life); the emulator
is :func:`sim_hw.runner.run_hw` in this process (CPU from before the site is built), its
workers' CPU from this process's reaped children.  Loopback plain TCP only.
"""
from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from sim_hw.runner import run_hw
from wim.commands.common import preflight


def main() -> None:
    secs, workers = float(sys.argv[1]), int(sys.argv[2])
    cfg = sys.argv[3] if len(sys.argv) > 3 else "configs/sites/motorway-8.toml"
    ep = f"tcp/127.0.0.1:{7300 + os.getpid() % 300}"
    with tempfile.TemporaryDirectory(prefix="wim-split-") as tmp:
        st = subprocess.Popen(["/usr/bin/time", "-f", "STATION_CPU %U %S", sys.executable, "-m", "wim", "station",
                               "run", "--config", cfg, "--endpoint", ep, "--out", str(Path(tmp) / "run.mcap"),
                               "--idle-timeout", "60", "--json"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        site = preflight(cfg, endpoint=ep, duration_s=secs, station=False, emulator=True)
        c0 = time.process_time()
        s = run_hw(site, duration_s=secs, realtime=False, endpoint=ep, quiet=True, workers=workers)
        hw = time.process_time() - c0
        ru = resource.getrusage(resource.RUSAGE_CHILDREN)      # the workers (joined); the station not yet
        _, err = st.communicate()
    fields = [ln for ln in err.splitlines() if ln.startswith("STATION_CPU")][-1].split()
    print(f"workers {workers}: emulator process {hw:.1f} s CPU, its workers {ru.ru_utime + ru.ru_stime:.1f} s; "
          f"station process {float(fields[1]) + float(fields[2]):.1f} s CPU; site {s.virtual_s:.0f} s, "
          f"emulator wall {s.wall_s:.1f} s, blocks {s.blocks}")


if __name__ == "__main__":
    main()
