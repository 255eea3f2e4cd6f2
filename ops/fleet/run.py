"""Run a fleet: N virtual sites (emulator and station each, as `wim site run` runs them), one
zenoh router and the back office, all on loopback ports; then the database against the logs.

Every child is started with ``subprocess`` in its own session (process group), so a site can be
killed as a whole (``kill_station``: its station and emulator, SIGKILL, then started again with
the same seed into a second log) and the office too (``kill_office``: SIGKILL, started again on
the same database): the fault injections the acceptance asks for.  Everything ends by the pids
started here.  Site files are generated from one template (distinct ``site_id`` and seed per
site) in ``work/sites/``, beside links to the shared tables so their relative paths resolve.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from protocols.errors import UserInputError
from protocols.site_config import DEFAULT_SITE, REPO_ROOT, load_site_config
from protocols.zenoh_session import free_tcp_endpoint

SHARED_TABLES = ("fleets", "classification", "limits", "campaigns", "calibration", "scenarios")
READY_TIMEOUT_S = 60.0


@dataclass
class Child:
    name: str
    cmd: list[str]
    log: Path
    proc: subprocess.Popen[str] | None = None
    _fh: IO[str] | None = None

    def start(self, ready: str | None = None) -> None:
        self._fh = open(self.log, "a")
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.PIPE if ready else self._fh, stderr=self._fh,
                                     text=True, start_new_session=True,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1"))
        if ready:
            assert self.proc.stdout is not None
            end = time.monotonic() + READY_TIMEOUT_S
            while time.monotonic() < end:
                line = self.proc.stdout.readline()
                if not line:
                    break
                if line.startswith(ready):
                    return
            raise RuntimeError(f"{self.name} did not start (see {self.log})")

    def kill(self, sig: int = signal.SIGKILL) -> None:
        """Signal this child's process group (its pid is the group id) and reap it."""
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass
        if self.proc is not None:
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait(timeout=10)

    def close(self) -> None:
        if self.proc is not None and self.proc.stdout is not None:
            self.proc.stdout.close()
        if self._fh is not None:
            self._fh.close()


@dataclass
class Site:
    site_id: str
    config: Path
    endpoint: str
    queue: Path
    logs: list[Path] = field(default_factory=list)
    station: Child | None = None
    hw: Child | None = None
    restarts: int = 0


@dataclass
class FleetPlan:
    sites: int
    duration_s: float
    fast: bool
    work: Path
    db_url: str
    template: Path = DEFAULT_SITE
    kill_station: tuple[int, float] | None = None     # (site number, wall seconds after start)
    kill_office: float | None = None                  # wall seconds after start
    restart_after_s: float = 2.0
    hold: float = 0.0                                  # keep everything running this long at the end
    #: zenoh lease of every site: a machine running many sites at full speed can starve a
    #: process's keep-alive threads for over a second, which the sites' 1 s default would
    #: take for a dead peer (and stop the site)
    lease_ms: int = 5000


def _wim() -> list[str]:
    return [sys.executable, "-m", "wim"]


def _with_lease(body: str, lease_ms: int) -> str:
    """The site text with ``[zenoh] lease_ms`` set (in the template's [zenoh] table if it has one)."""
    body = re.sub(r'(?m)^lease_ms\s*=.*\n', "", body)
    if re.search(r'(?m)^\[zenoh\]\s*$', body):
        return re.sub(r'(?m)^\[zenoh\]\s*$', f"[zenoh]\nlease_ms = {lease_ms}", body, count=1)
    return body.rstrip("\n") + f"\n\n[zenoh]\nlease_ms = {lease_ms}\n"


def write_sites(plan: FleetPlan) -> list[Site]:
    """Site files ``fleet-01`` .. from the template, with links to the shared tables."""
    base = load_site_config(plan.template)
    text = base.text
    if not re.search(r'(?m)^site_id\s*=', text):
        raise UserInputError(f"{plan.template}: no top-level site_id line to vary")
    sites_dir = plan.work / "sites"
    sites_dir.mkdir(parents=True, exist_ok=True)
    for name in SHARED_TABLES:
        link = plan.work / name
        target = REPO_ROOT / "configs" / name
        if target.exists() and not link.exists():
            link.symlink_to(target)
    out = []
    for k in range(1, plan.sites + 1):
        sid = f"fleet-{k:02d}"
        body = re.sub(r'(?m)^site_id\s*=.*$', f'site_id = "{sid}"', text, count=1)
        if re.search(r'(?m)^seed\s*=', body):
            body = re.sub(r'(?m)^seed\s*=.*$', f"seed = {k}", body, count=1)
        else:
            body = body.replace(f'site_id = "{sid}"', f'site_id = "{sid}"\nseed = {k}', 1)
        body = _with_lease(body, plan.lease_ms)
        path = sites_dir / f"{sid}.toml"
        path.write_text(body)
        load_site_config(path)                       # validate before anything starts (exit 2)
        out.append(Site(sid, path, free_tcp_endpoint(), plan.work / "queues" / sid))
    return out


def _site_children(plan: FleetPlan, site: Site, router: str) -> tuple[Child, Child]:
    n = len(site.logs) + 1
    log = plan.work / "logs" / (f"{site.site_id}.mcap" if n == 1 else f"{site.site_id}.run{n}.mcap")
    site.logs.append(log)
    station = Child(f"{site.site_id} station", _wim() + [
        "station", "run", "--config", str(site.config), "--endpoint", site.endpoint, "--out", str(log),
        "--ready", "--quiet", "--office", router, "--office-queue", str(site.queue), "--idle-timeout", "60"],
        plan.work / "logs" / f"{site.site_id}.station.txt")
    hw = Child(f"{site.site_id} emulator", _wim() + [
        "hw", "run", "--config", str(site.config), "--endpoint", site.endpoint,
        "--duration", str(plan.duration_s)] + (["--fast"] if plan.fast else []),
        plan.work / "logs" / f"{site.site_id}.hw.txt")
    return station, hw


def recover_killed_log(log: Path) -> str | None:
    """Finish the log a killed station left unfinished (``F.mcap.partial`` -> ``F.mcap``), as an
    operator would with `wim recover`; one line saying what was kept, or None if nothing was left.

    A station killed before its log was finished leaves only the partial; without this the cut
    run's records would be in the office (sent from its queue) and in no finished log."""
    from protocols.errors import UserInputError
    from protocols.mcaplog.durable import partial_path, reserve_path
    from protocols.mcaplog.recover import recover

    part = partial_path(log)
    if log.exists() or not part.exists():
        return None
    try:
        rep = recover(part, log)
    except UserInputError as exc:          # killed before its header was out: nothing to keep
        return f"could not recover {part.name}: {exc}"
    part.unlink()
    reserve_path(log).unlink(missing_ok=True)    # the dead writer's disk reserve
    return f"recovered {log.name}: {rep.messages} messages kept ({rep.cut or 'no cut'})"


def _start_site(plan: FleetPlan, site: Site, router: str) -> None:
    site.station, site.hw = _site_children(plan, site, router)
    site.station.start(ready="STATION READY")
    site.hw.start()


def run_fleet(plan: FleetPlan, progress: IO[str] | None = None) -> dict[str, Any]:
    """Run the plan; the comparison of the database with the logs and the run's figures."""
    def say(msg: str) -> None:
        if progress is not None:
            print(f"[fleet] {msg}", file=progress, flush=True)

    (plan.work / "logs").mkdir(parents=True, exist_ok=True)
    sites = write_sites(plan)
    router_ep = free_tcp_endpoint()
    router = Child("router", _wim() + ["office", "router", "--listen", router_ep, "--ready"],
                   plan.work / "logs" / "router.txt")
    office_cmd = _wim() + ["office", "run", "--db", plan.db_url, "--router", router_ep, "--ready", "--json"]
    office = Child("office", office_cmd, plan.work / "logs" / "office.txt")
    wall0 = time.monotonic()
    events: list[str] = []
    offices: list[Child] = [office]
    try:
        router.start(ready="ROUTER READY")
        office.start(ready="OFFICE READY")
        say(f"router on {router_ep}, office on {plan.db_url}")
        for site in sites:
            _start_site(plan, site, router_ep)
            say(f"{site.site_id}: station on {site.endpoint}, log {site.logs[-1]}")
        t0 = time.monotonic()
        pending_station_kill = plan.kill_station
        pending_office_kill = plan.kill_office
        while True:
            now = time.monotonic() - t0
            if pending_station_kill is not None and now >= pending_station_kill[1]:
                site = sites[pending_station_kill[0] - 1]
                assert site.station is not None and site.hw is not None
                site.station.kill()
                site.hw.kill()
                site.station.close()
                site.hw.close()
                events.append(f"{now:.1f}s: killed {site.site_id} (station and emulator)")
                say(events[-1])
                recovered = recover_killed_log(site.logs[-1])
                if recovered is not None:
                    events.append(f"{time.monotonic() - t0:.1f}s: {recovered}")
                    say(events[-1])
                time.sleep(plan.restart_after_s)
                _start_site(plan, site, router_ep)
                site.restarts += 1
                events.append(f"{time.monotonic() - t0:.1f}s: restarted {site.site_id} into {site.logs[-1].name}")
                say(events[-1])
                pending_station_kill = None
            if pending_office_kill is not None and now >= pending_office_kill:
                offices[-1].kill()
                offices[-1].close()
                events.append(f"{now:.1f}s: killed the office")
                say(events[-1])
                time.sleep(plan.restart_after_s)
                offices.append(Child("office", office_cmd, plan.work / "logs" / "office.txt"))
                offices[-1].start(ready="OFFICE READY")
                events.append(f"{time.monotonic() - t0:.1f}s: restarted the office")
                say(events[-1])
                pending_office_kill = None
            running = [s for s in sites if s.station is not None and s.station.proc is not None
                       and s.station.proc.poll() is None]
            if not running and pending_station_kill is None and pending_office_kill is None:
                break
            time.sleep(0.2)
        if plan.hold > 0:
            time.sleep(plan.hold)
        failed = {f"{s.site_id} {c.name.split()[-1]}": c.proc.returncode for s in sites for c in (s.station, s.hw)
                  if c is not None and c.proc is not None and c.proc.wait(timeout=120) != 0}
        offices[-1].kill(signal.SIGTERM)             # drains its queue, commits, exits
    finally:
        for s in sites:
            for child in (s.hw, s.station):
                if child is not None:
                    child.kill(signal.SIGTERM)
                    child.close()
        for child in (*offices, router):
            child.kill(signal.SIGTERM)
            child.close()
    from ops.fleet.compare import compare
    from ops.office.db import connect

    for s in sites:                              # a station that died on its own: its log too
        for log in s.logs:
            recovered = recover_killed_log(log)
            if recovered is not None:
                events.append(f"end: {recovered}")

    db = connect(plan.db_url)
    try:
        cmp = compare(db, [(s.site_id, log) for s in sites for log in s.logs if log.exists()])
    finally:
        db.close()
    doc = cmp.to_dict()
    doc.update({"sites_run": plan.sites, "duration_s": plan.duration_s, "fast": plan.fast, "db": plan.db_url,
                "router": router_ep, "wall_s": time.monotonic() - wall0, "events": events,
                "station_failures": failed, "logs": [str(p) for s in sites for p in s.logs],
                "work": str(plan.work)})
    return doc
