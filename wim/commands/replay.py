"""`wim replay F.mcap [--out G.mcap] [--check]`: re-run the station on a log's samples."""
from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from tqdm import tqdm

from protocols.errors import UserInputError
from protocols.site_config import LoadedSite
from station.console import vehicle_line
from station.outputs import RecorderSink
from station.recorder import Recorder
from station.replay import replay
from wim.commands.common import need_file, print_json


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("replay", help="re-run the station on the samples recorded in a log")
    p.add_argument("log", help="MCAP log with /wim/samples/... channels")
    p.add_argument("--out", help="write the replayed run to this MCAP file")
    p.add_argument("--check", action="store_true", help="exit 1 unless the records equal the recorded ones")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--quiet", action="store_true", help="no line per vehicle")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    need_file(args.log, "log")
    if args.check:
        from protocols.mcaplog.reader import read_metadata
        if read_metadata(args.log).get("sample_log", {}).get("mode") == "vehicles":
            raise UserInputError(f"{args.log}: its samples were logged around vehicles only ([log] samples_around = "
                                 "\"vehicles\"), so a replay misses the samples between them and --check cannot "
                                 "pass; replay it without --check (docs/performance.md)")
    wall0 = time.monotonic()
    bar = None if args.json else tqdm(desc="replay", unit=" s site", file=sys.stderr, mininterval=0.5,
                                      disable=None)   # drawn only on a terminal
    shown = 0.0
    first: float | None = None

    def progress(t: float) -> None:
        nonlocal shown, first
        if bar is None:
            return
        if first is None:
            first = t
        done = t - first
        if done - shown >= 1:
            bar.update(done - shown)
            shown = done

    def on_record(r: dict[str, Any]) -> None:
        if not (args.json or args.quiet or args.check):
            (bar.write if bar else print)(vehicle_line(r))

    res = replay(args.log, on_record=on_record, on_progress=progress,
                 sinks_for=(lambda site: [_new_log(args.out, site)]) if args.out else None)
    if bar is not None:
        bar.close()
    wall = time.monotonic() - wall0
    diffs = res.differences() if args.check else []
    if args.check and res.bad_records:
        diffs = [f"{res.bad_records} recorded /wim/vehicles message(s) are not records", *diffs]
    ok = not diffs
    doc = {"log": args.log, "records": len(res.records), "recorded_records": len(res.recorded),
           "blocks": res.blocks, "bad_blocks": res.bad_blocks,
           "bad_records": res.bad_records, "bad_record_reasons": res.bad_record_reasons, "control_rejected": res.control_rejected,
           "sync_reports": res.sync_reports, "bad_sync": res.bad_sync, "after_cut": res.after_cut, "site_time_s": res.site_time_s,
           "wall_s": wall, "speed_x_realtime": res.site_time_s / wall if wall > 0 else None,
           "truncated": bool(res.report and res.report.truncated),
           "check": ("pass" if ok else "fail") if args.check else None, "differences": diffs}
    if args.json:
        print_json(doc)
    else:
        if res.report and res.report.truncated:
            print(f"[replay] {res.report.describe()}", file=sys.stderr)
        print(f"[replay] {len(res.records)} records from {res.blocks} blocks, {res.site_time_s:.1f} s of site "
              f"time in {wall:.1f} s ({doc['speed_x_realtime'] or 0:.0f}x real time)", file=sys.stderr)
        if args.check:
            print(f"[replay] check {'passed' if ok else 'FAILED'}: {len(res.records)} replayed vs "
                  f"{len(res.recorded)} recorded records", file=sys.stderr)
            for d in diffs:
                print(f"  {d}", file=sys.stderr)
    return 0 if ok else 1


def _new_log(path: str, site: LoadedSite) -> RecorderSink:
    """The replayed run's own log (samples, truth, control, records, diagnostics, log lines),
    written by the same sink as a live station's."""
    try:
        return RecorderSink(Recorder(path, site, role="replay"))
    except OSError as exc:
        raise UserInputError(f"--out {path!r}: cannot write: {exc.strerror or exc}") from None
