"""`wim hw run`: the hardware emulator alone (for hardware-in-the-loop use and tests)."""
from __future__ import annotations

import argparse
import os
import sys

from wim.commands.common import non_negative_int, positive_float, preflight, print_json, workers_arg


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("hw", help="run the virtual roadside hardware alone")
    s = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = s.add_parser("run", help="emulate the site's boards and publish their samples")
    r.add_argument("--config", help="site file (default: configs/sites/default.toml)")
    r.add_argument("--duration", type=positive_float, default=60.0, help="seconds of traffic (site time)")
    r.add_argument("--fast", action="store_true", help="as fast as the station accepts, not real time")
    r.add_argument("--seed", type=non_negative_int, help="override the site's seed")
    r.add_argument("--endpoint", help="zenoh endpoint of the station (default: the site's)")
    r.add_argument("--credentials", metavar="DIR",
                   help="the emulator's identity (DIR/emulator of `wim site credentials DIR`): "
                        "mutual TLS and the site's access control; the endpoint must be tls/")
    r.add_argument("--wait", type=positive_float, default=30.0, metavar="S",
                   help="seconds to wait for the station before giving up (default 30)")
    r.add_argument("--json", action="store_true", help="print a JSON summary")
    r.add_argument("--board-off", action="append", default=[], metavar="SENSOR",
                   help="do not emulate this sensor's board (a real or foreign board sends its channels; docs/hil.md)")
    r.add_argument("--workers", type=workers_arg, default=1, metavar="N",
                   help="processes rendering the lanes: N or 'auto' (the cores); default 1 (this process)")
    r.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from protocols.security.credentials import load_identity
    from sim_hw.runner import StationUnavailable, run_hw

    boards_off = frozenset(args.board_off)
    site = preflight(args.config, seed=args.seed, endpoint=args.endpoint, duration_s=args.duration,
                     station=False, emulator=True, boards_off=boards_off)
    identity = load_identity(args.credentials, site.config.site_id, "emulator") if args.credentials else None
    try:
        summary = run_hw(site, duration_s=args.duration, realtime=not args.fast, endpoint=args.endpoint,
                         quiet=args.json, identity=identity, wait_s=args.wait, boards_off=boards_off, workers=args.workers)
    except StationUnavailable as exc:
        print(f"wim: error: {exc}", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        # Exit now: dropping a zenoh session whose peer stopped (SIGSTOP) waits for zenoh's
        # 10 s close timeout at interpreter exit; the emulator has no file to finish, and the OS
        # closes its sockets.
        os._exit(1)
    except RuntimeError as exc:
        from sim_hw.site.workers import WorkerFailed
        if not isinstance(exc, WorkerFailed):
            raise
        print(f"wim: error: {exc}", file=sys.stderr)       # an emulator worker died or failed
        if exc.detail:
            print(exc.detail, file=sys.stderr)
        return 1
    if args.json:
        print_json(summary.__dict__)
    return 0
