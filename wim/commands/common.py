"""Helpers shared by the subcommands, and the pre-flight check every process-starting command runs.

:func:`preflight` is the one place that decides whether a run may start: the site file, every
file it names, the emulator's truth overlay, the run's time span and the output path are all
checked *before* any process, socket or output file exists.  Any problem is a
:class:`~protocols.errors.UserInputError` (one line on stderr, exit 2, nothing started), never a
traceback or an exit 1 half-way through a run.
"""
from __future__ import annotations

import argparse
import json
import os
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from protocols.errors import UserInputError
from protocols.site_config import LATEST_START, LoadedSite, ZenohConfig, load_site_config

#: the longest run a site command accepts (a year and a month of site time): block times stay
#: far inside 64-bit nanoseconds and a drift study still fits
MAX_DURATION_S = 400 * 86_400.0


def positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v > 0 or v == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return v


def non_negative_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return v


def workers_arg(text: str) -> int:
    """``--workers``: N >= 1 or ``auto`` (sim_hw.site.workers.parse_workers); exit 2 naming a bad value."""
    from protocols.errors import ConfigError
    from sim_hw.site.worker_count import parse_workers
    try:
        return parse_workers(text)
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def print_json(doc: Any) -> None:
    json.dump(doc, sys.stdout, indent=2, sort_keys=True, default=str)
    sys.stdout.write("\n")


def need_file(path: str, what: str) -> None:
    if not os.path.exists(path):
        raise UserInputError(f"{what} {path!r}: no such file")


def check_output_path(path: str, option: str = "--out", suffix: str = ".mcap") -> Path:
    """The output file ``path`` can be created (or replaced) by this process: its suffix, that
    it is not a directory or a read-only file, and that its folder (or the nearest folder that
    exists, the rest being created at start) takes a new file.  The probe file is removed: no
    output exists after a refusal."""
    out = Path(path)
    if out.suffix != suffix:
        raise UserInputError(f"{option} {path!r}: must end in {suffix}")
    if out.is_dir():
        raise UserInputError(f"{option} {path!r}: is a directory")
    if out.exists():
        mode = out.stat().st_mode
        if not stat.S_ISREG(mode):
            raise UserInputError(f"{option} {path!r}: exists and is not a regular file")
        if not mode & 0o222 or not os.access(out, os.W_OK):
            raise UserInputError(f"{option} {path!r}: is read-only")
    folder = out.parent if str(out.parent) else Path(".")
    while not folder.exists():
        if folder.parent == folder:
            break
        folder = folder.parent
    if not folder.is_dir():
        raise UserInputError(f"{option} {path!r}: {folder} is not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".wim-preflight-", dir=folder)
    except OSError as exc:
        raise UserInputError(f"{option} {path!r}: cannot write in {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
    if suffix == ".mcap":      # another writer's running log, or a dead run's unfinished one
        from protocols.mcaplog.durable import check_out_path
        check_out_path(out)
    return out


def check_duration(duration_s: float, start: LoadedSite) -> None:
    """The run's site time fits the site clock (64-bit ns block times, the config's range)."""
    if not 0 < duration_s <= MAX_DURATION_S:
        raise UserInputError(f"--duration {duration_s:g}: must be > 0 and at most {MAX_DURATION_S:g} s (400 days)")
    end_s = start.config.start_time.timestamp() + duration_s
    if end_s >= LATEST_START.timestamp():
        raise UserInputError(f"--duration {duration_s:g}: the run would end after {LATEST_START.date()} (start_time "
                             f"{start.config.start_time.isoformat()})")


def check_serial_links(site: LoadedSite, *, host: bool, boards_off: frozenset[str] = frozenset()) -> None:
    """Every ``serial:`` transport of the site can be used: a device exists; a loopback port
    the emulator hosts (``host``) is free to bind, and no two URLs share a port.  One line
    naming the sensor otherwise (the URL itself was checked with the site)."""
    import socket

    from protocols.serial_url import network_address, split_transport
    seen: dict[int, str] = {}
    for lane in site.config.lanes:
        for s in lane.sensors:
            if not s.transport.startswith("serial:"):
                continue
            url, _ = split_transport(s.transport)
            addr = network_address(url)
            if addr is None:
                if not os.path.exists(url):
                    raise UserInputError(f"sensor {s.id!r}: transport {s.transport!r}: no such device {url!r}")
                continue
            port = addr[2]
            if seen.setdefault(port, url) != url:
                raise UserInputError(f"sensor {s.id!r}: transport {s.transport!r}: port {port} is also "
                                     f"{seen[port]!r}")
            if host and s.id not in boards_off and seen.get(-port) is None:
                seen[-port] = url
                probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                try:
                    probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                    probe.bind(("127.0.0.1", port))
                except OSError as exc:
                    raise UserInputError(f"sensor {s.id!r}: transport {s.transport!r}: cannot host 127.0.0.1:{port} "
                                         f"({exc.strerror or exc})") from None
                finally:
                    probe.close()


def check_boards_off(site: LoadedSite, boards_off: frozenset[str]) -> None:
    ids = {s.id for lane in site.config.lanes for s in lane.sensors}
    for b in sorted(boards_off - ids):
        raise UserInputError(f"--board-off {b!r}: no such sensor in the site")


def preflight(config: str | None, *, seed: int | None = None, out: str | None = None,
              endpoint: str | None = None, duration_s: float | None = None,
              station: bool = True, emulator: bool = False,
              boards_off: frozenset[str] = frozenset()) -> LoadedSite:
    """Everything a run needs, checked before anything starts; the site to run.

    ``station``/``emulator``: which side(s) this command will start — the station's files
    (classification scheme, legal limits, calibration set) and the emulator's (truth overlay,
    fleets, board models) are each loaded once here, exactly as the processes will."""
    site = load_site_config(config)
    if seed is not None:
        site = site.with_overrides(seed=seed)
    if endpoint is not None:
        try:
            ZenohConfig(endpoint=endpoint)
        except ValidationError as exc:
            rule = str(exc.errors()[0]["msg"]).removeprefix("Value error, ")
            raise UserInputError(f"--endpoint {endpoint!r}: {rule}") from None
    if duration_s is not None:
        check_duration(duration_s, site)
    check_boards_off(site, boards_off)
    check_serial_links(site, host=emulator, boards_off=boards_off)
    if station:
        from station.pipeline import Station
        Station(site)                                 # scheme, limits, calibration set, conditioners
    if emulator:
        from sim_hw.site.site import VirtualSite
        VirtualSite(site, duration_s=duration_s if duration_s is not None else float("inf"))  # truth, fleets, boards
    if out is not None:
        check_output_path(out)
    return site

