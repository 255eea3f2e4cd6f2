"""The CAN side of ``wim site run``: the loopback hub, and optional python-can captures.

The site runner (the parent of the station and emulator processes) calls :meth:`SiteCan.start`
before it starts either of them and :meth:`SiteCan.stop` after both have ended:

* the hub (:func:`canwire.hub.start_hub_process`) serves every ``remote`` bus with
  ``hub = true`` on the port its ``channel`` names; a port already in use is a user error
  naming the bus and the URL (another site run on the same configuration?);
* ``capture_dir``: one ``python -m can.logger -i remote -c <url> --fd -f DIR/<bus>.blf`` per
  bus, started before the boards and connected before the site starts, so the capture is
  complete; at the end the hub is drained into the loggers, each logger is given until it
  has gone idle, and is then stopped with SIGINT (python-can's documented way; the BLF file
  is finished on close).

Processes are this runner's own children and are ended by their handles only.
"""
from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from protocols.errors import UserInputError

from .hub import HubProcess, hub_buses, start_hub_process


def _cpu_ticks(pid: int) -> int | None:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[11]) + int(fields[12])
    except (OSError, IndexError, ValueError):
        return None


class SiteCan:
    def __init__(self, site: Any, capture_dir: str | Path | None = None, *, quiet: bool = False):
        self.cfg = site.config if hasattr(site, "config") else site
        self.capture_dir = Path(capture_dir) if capture_dir else None
        self.quiet = quiet
        self.hub: HubProcess | None = None
        self.loggers: dict[str, tuple[subprocess.Popen[str], Path]] = {}
        self.hub_stats: dict[str, Any] | None = None

    @property
    def buses(self) -> dict[str, Any]:
        """The buses some sensor of the site publishes on (the others need no hub)."""
        used = {s.transport[4:] for lane in self.cfg.lanes for s in lane.sensors if s.transport.startswith("can:")}
        return {name: bus for name, bus in self.cfg.can.buses.items() if name in used}

    def start(self) -> SiteCan:
        if not self.buses:
            if self.capture_dir is not None:
                raise UserInputError(f"--can-log {str(self.capture_dir)!r}: no board of this site is on a CAN bus")
            return self
        can_cfg = self.cfg.can.model_copy(update={"buses": self.buses})
        try:
            self.hub = start_hub_process(can_cfg)
        except RuntimeError as exc:
            msg = str(exc)
            for name, (host, port) in hub_buses(can_cfg).items():
                if f":{port} " in msg or f"{host}:{port}" in msg:
                    raise UserInputError(f"can.buses.{name}.channel {self.buses[name].channel!r}: cannot start the "
                                         f"loopback hub there ({msg.split(': ', 1)[-1]})") from None
            raise
        if self.capture_dir is not None:
            self._start_loggers()
        return self

    def _start_loggers(self) -> None:
        assert self.capture_dir is not None
        self.capture_dir.mkdir(parents=True, exist_ok=True)
        for name, bus in self.buses.items():
            if bus.interface != "remote":
                raise UserInputError(f"--can-log: bus {name!r} uses interface {bus.interface!r}; the capture "
                                     f"runs on the loopback hub (interface \"remote\") only")
            out = self.capture_dir / f"{name}.blf"
            # the stock can.logger, with SIGINT handled even when we were started with it ignored
            # (a background job, CI): canwire.logger_launch
            cmd = [sys.executable, "-m", "canwire.logger_launch", "-i", "remote", "-c", bus.channel, "--fd",
                   "-f", str(out)]
            # (a Ctrl-C in the terminal reaches the loggers too: python-can then closes the file)
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            self.loggers[name] = (proc, out)
        for name, (proc, _) in self.loggers.items():
            line = proc.stdout.readline() if proc.stdout else ""
            if not line.startswith("Connected to"):
                err = proc.stderr.read()[-400:] if proc.poll() is not None and proc.stderr else ""
                self.stop()
                raise RuntimeError(f"can.logger on bus {name!r} did not connect: {line.strip() or err.strip()}")

    def _stop_loggers(self, idle_s: float = 0.5, timeout_s: float = 60.0) -> list[dict[str, Any]]:
        if self.hub is not None and self.loggers:
            self.hub.drain(timeout_s)
        out = []
        for name, (proc, path) in self.loggers.items():
            # after the drain only the sockets hold frames: wait until the logger stops using CPU
            end = time.monotonic() + timeout_s
            last, since = _cpu_ticks(proc.pid), time.monotonic()
            while proc.poll() is None and time.monotonic() < end:
                time.sleep(0.1)
                now = _cpu_ticks(proc.pid)
                if now != last:
                    last, since = now, time.monotonic()
                elif time.monotonic() - since >= idle_s:
                    break
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)          # our own child, by its handle
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
            for stream in (proc.stdout, proc.stderr):
                if stream is not None:
                    stream.close()
            out.append({"bus": name, "file": str(path), "bytes": path.stat().st_size if path.exists() else 0,
                        "exit": proc.returncode})
        self.loggers = {}
        return out

    def stop(self) -> dict[str, Any]:
        """Stop captures and hub; returns what they report (hub counters, capture files)."""
        if not self.buses:
            return {}
        captures = self._stop_loggers() if self.loggers else []
        if self.hub is not None:
            self.hub_stats = self.hub.stop()
            self.hub = None
        doc: dict[str, Any] = {"hub": self.hub_stats or {}}
        if captures:
            doc["captures"] = captures
        return doc

    def describe(self) -> str:
        if not self.buses:
            return ""
        parts = [f"{name} {bus.channel}" for name, bus in self.buses.items()]
        return "CAN buses: " + ", ".join(parts)
