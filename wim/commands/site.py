"""`wim site run`: a whole virtual roadside site — emulator and station as two OS processes
talking zenoh over loopback, the station writing the MCAP log.  `wim site credentials DIR`:
the per-site identities for running the two sides by hand with authentication.

By default the two sides authenticate with mutual TLS: a fresh private CA and one certificate
per side are generated into a private temporary directory (mode 0700) for the run and removed
after it, and zenoh's access control lets only the emulator put samples, truth and control and
only the station put records (:mod:`protocols.security`).  ``--insecure`` runs plain TCP.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import IO, Any

from protocols.errors import UserInputError
from protocols.mcaplog import topics
from protocols.security.loopback import check_loopback
from protocols.site_config import LoadedSite, load_site_config
from protocols.zenoh_session import free_tcp_endpoint
from wim.commands.common import non_negative_int, positive_float, preflight, print_json, workers_arg
from wim.supervise import Interrupted, Supervisor, signals_interrupt

READY_WAIT_S = 60.0     # for the station's STATION READY line


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("site", help="run a virtual roadside site (emulator + station)")
    s = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = s.add_parser("run", help="run the site and log it to MCAP")
    r.add_argument("--config", help="site file (default: configs/sites/default.toml)")
    r.add_argument("--scenario", metavar="NAME", help="run the named scenario (configs/scenarios/NAME.toml) "
                                                      "instead of a site file; its duration unless --duration")
    r.add_argument("--duration", type=positive_float, default=None,
                   help="seconds of traffic (site time; default 60, or the scenario's)")
    r.add_argument("--fast", action="store_true", help="as fast as the machine allows instead of real time")
    r.add_argument("--workers", type=workers_arg, default=1, metavar="N",
                   help="emulator processes rendering the lanes: N or 'auto' (the cores); default 1")
    r.add_argument("--seed", type=non_negative_int, help="override the site's seed")
    r.add_argument("--out", default="site.mcap", help="MCAP log to write (default: site.mcap)")
    r.add_argument("--endpoint", help="zenoh endpoint (default: a free loopback port; tls/ unless --insecure)")
    r.add_argument("--credentials", metavar="DIR", help="use the identities in DIR (from `wim site "
                   "credentials DIR`) instead of fresh ones for this run")
    r.add_argument("--insecure", action="store_true", help="plain TCP, no authentication (debugging only)")
    r.add_argument("--can-log", metavar="DIR", help="capture every CAN bus of the site with python-can's "
                                                    "logger (python -m can.logger) into DIR/<bus>.blf")
    r.add_argument("--json", action="store_true", help="print a JSON summary instead of vehicle lines")
    r.add_argument("--board-off", action="append", default=[], metavar="SENSOR",
                   help="the emulator leaves this sensor's board out (a foreign board takes its place; docs/hil.md)")
    r.add_argument("--tui", action="store_true", help="terminal dashboard (Textual) instead of vehicle lines")
    r.add_argument("--foxglove", type=int, nargs="?", const=8765, metavar="PORT",
                   help="Foxglove live view of the station on ws://127.0.0.1:PORT (default 8765)")
    r.set_defaults(func=_run)
    c = s.add_parser("credentials", help="make the site's CA and the station's and emulator's identities")
    c.add_argument("dir", metavar="DIR", help="new directory (mode 0700): DIR/station, DIR/emulator")
    c.add_argument("--config", help="site file (default: configs/sites/default.toml): its site id")
    c.set_defaults(func=_credentials)


def _credentials(args: argparse.Namespace) -> int:
    from protocols.security.credentials import generate

    site = load_site_config(args.config)
    ids = generate(args.dir, site.config.site_id)
    for role, ident in ids.items():
        print(f"{role}: {ident.cert.parent}  ({ident.common_name})")
    return 0


def _forward(stream: IO[str], sink: IO[str] | None, lines: list[str]) -> None:
    for line in iter(stream.readline, ""):
        lines.append(line)
        if sink is not None and not line.startswith("STATION READY"):
            sink.write(line)
            sink.flush()


def _first_line(stream: IO[str], timeout_s: float) -> str:
    """The first line of a child's output, or "" if none comes within ``timeout_s``."""
    got: list[str] = []
    reader = threading.Thread(target=lambda: got.append(stream.readline()), daemon=True)
    reader.start()
    reader.join(timeout_s)
    return got[0] if got else ""


def _endpoint(args: argparse.Namespace) -> str:
    """The endpoint, checked before anything starts: loopback, and tls/ unless --insecure."""
    endpoint: str = args.endpoint or free_tcp_endpoint("tcp" if args.insecure else "tls")
    check_loopback(endpoint)
    if args.insecure and endpoint.startswith("tls/"):
        raise UserInputError(f"--endpoint {endpoint!r}: --insecure runs plain tcp/, not tls/")
    if not args.insecure and not endpoint.startswith("tls/"):
        raise UserInputError(f"--endpoint {endpoint!r}: authenticated runs use tls/127.0.0.1:PORT "
                             "(or add --insecure for plain TCP)")
    return endpoint


def _identities(args: argparse.Namespace, site: LoadedSite) -> tuple[dict[str, Path], str | None]:
    """(role -> identity directory, temporary directory to remove afterwards or None)."""
    from protocols.security.credentials import ROLES, generate, load_identity

    if args.insecure:
        return {}, None
    if args.credentials:
        dirs = {role: Path(args.credentials) / role for role in ROLES}
        for role, d in dirs.items():
            load_identity(d, site.config.site_id, role)   # exit 2 with one line if unusable
        return dirs, None
    tmp = tempfile.mkdtemp(prefix="wim-credentials-")  # mode 0700
    ids = generate(Path(tmp) / "site", site.config.site_id)
    return {role: ident.cert.parent for role, ident in ids.items()}, tmp


def _scenario(args: argparse.Namespace) -> None:
    """Resolve ``--scenario`` into ``--config`` and the default ``--duration`` (exit 2 naming a bad one)."""
    if args.scenario is not None:
        if args.config is not None:
            raise UserInputError("--scenario and --config: give one of them")
        from sim_hw.site.scenarios import load_scenario

        site, sc = load_scenario(args.scenario)
        args.config = str(site.path)
        if args.duration is None:
            args.duration = sc.duration_s
    if args.duration is None:
        args.duration = 60.0


def _run(args: argparse.Namespace) -> int:
    _scenario(args)
    site = preflight(args.config, seed=args.seed, out=args.out, endpoint=args.endpoint, duration_s=args.duration,
                     station=True, emulator=True,
                     boards_off=frozenset(args.board_off))  # everything checked before anything starts (exit 2)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    endpoint = _endpoint(args)
    id_dirs, tmp = _identities(args, site)
    try:
        return _supervise(args, site, out, endpoint, id_dirs)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _commands(args: argparse.Namespace, site: LoadedSite, out: Path, endpoint: str,
              id_dirs: dict[str, Path]) -> tuple[list[str], list[str]]:
    common = ["--endpoint", endpoint] + (["--config", str(site.path)] if site.path else [])
    if args.seed is not None:
        common += ["--seed", str(args.seed)]
    py = [sys.executable, "-m", "wim"]
    station_cmd = py + ["station", "run", *common, "--out", str(out), "--ready", "--json",
                        "--idle-timeout", "60"]
    if args.foxglove is not None:
        station_cmd += ["--foxglove", str(args.foxglove)]
    if args.tui:
        from ops.live.run import need_terminal
        need_terminal()
        station_cmd.append("--quiet")
    if not args.json:
        station_cmd.remove("--json")
        if args.fast:
            station_cmd += ["--expect-duration", str(args.duration)]
    hw_cmd = py + ["hw", "run", *common, "--duration", str(args.duration)] + (["--fast"] if args.fast else [])
    if args.workers != 1:
        hw_cmd += ["--workers", str(args.workers)]
    for b in args.board_off:
        hw_cmd += ["--board-off", b]
    if args.json:
        hw_cmd.append("--json")
    if id_dirs:
        station_cmd += ["--credentials", str(id_dirs["station"])]
        hw_cmd += ["--credentials", str(id_dirs["emulator"])]
    return station_cmd, hw_cmd


def _supervise(args: argparse.Namespace, site: LoadedSite, out: Path, endpoint: str,
               id_dirs: dict[str, Path]) -> int:
    import subprocess

    station_cmd, hw_cmd = _commands(args, site, out, endpoint, id_dirs)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    wall0 = time.monotonic()
    from canwire.siterun import SiteCan
    sup = Supervisor()
    lines: list[str] = []
    hw_lines: list[str] = []
    can_doc: dict[str, Any] = {}
    with signals_interrupt():
        can = None
        try:
            can = SiteCan(site, args.can_log).start()  # the loopback CAN hub (and captures) before either side
            station = sup.start("station", station_cmd, env=env, stdout=subprocess.PIPE)
            # the emulator starts beside the station: it sends nothing before it sees the station's
            # zenoh subscription, which the station opens after its other links (CAN buses)
            hw = sup.start("emulator", hw_cmd, env=env, stdout=subprocess.PIPE if args.json else None)
            assert station.proc.stdout is not None
            ready = _first_line(station.proc.stdout, READY_WAIT_S)
            if not ready.startswith("STATION READY"):
                sup.stop_all()
                print(f"wim: error: the station did not start ({sup.describe_failures() or 'no ready line'})",
                      file=sys.stderr)
                return 1
            print(f"[site] {site.config.site_id}: station listening on {endpoint}, emulator connecting; "
                  f"log -> {out}", file=sys.stderr, flush=True)
            fwd = threading.Thread(target=_forward, args=(station.proc.stdout, None if (args.json or args.tui)
                                                          else sys.stdout, lines), daemon=True)
            fwd.start()
            hw_fwd = threading.Thread(target=_forward, args=(hw.proc.stdout, None, hw_lines), daemon=True)
            if hw.proc.stdout is not None:
                hw_fwd.start()
            if args.tui:
                from ops.live.run import run_dashboard
                run_dashboard(site.config.site_id, [lane.index for lane in site.config.lanes], endpoint,
                              [hw.proc, station.proc], where=f"station on {endpoint}")
            sup.wait_all()
            fwd.join(timeout=5)
            if hw_fwd.is_alive():
                hw_fwd.join(timeout=5)
        except Interrupted as exc:
            sup.stop_all(exc.signum)
            print(f"[site] {exc}: stopped the emulator and the station", file=sys.stderr)
            return 128 + exc.signum
        finally:
            sup.stop_all()                              # no-op when all have ended
            if can is not None:
                can_doc = can.stop()                    # after both sides: drain the captures, stop the hub
    if sup.failed():
        print(f"wim: error: {sup.describe_failures()}", file=sys.stderr)
        return 1
    if args.json:
        st = json.loads("".join(lines))
        print_json({"out": str(out.resolve()), "records": st["records"], "wall_s": time.monotonic() - wall0,
                    "site_time_s": args.duration, "hw": json.loads("".join(hw_lines)),
                    "diagnostics": st["diagnostics"], "authenticated": bool(id_dirs),
                    "topics": [topics.VEHICLES, topics.TRUTH, topics.DIAGNOSTICS, topics.LOG],
                    **({"can": can_doc} if can_doc else {})})
    else:
        print(f"[site] log written to {out}  (open it in Foxglove, or `wim report {out}`)", file=sys.stderr)
    return 0
