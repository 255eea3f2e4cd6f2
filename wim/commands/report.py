"""`wim report F.mcap`: accuracy of the station's records against the ground truth.

The computation lives in :mod:`metrology`; this module only parses options, loads the inputs,
and prints: ``--json`` writes exactly one JSON document on stdout (notes such as a truncated
log go to stderr), otherwise a human summary goes to stdout.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from protocols.errors import UserInputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "report",
        help="accuracy of the records against the truth: detection, COST 323, ASTM E1318",
        description="Match the vehicle records of a station log with the ground truth (the "
                    "log's /wim/truth/vehicles, or --truth FILE.csv) and report detection, "
                    "classification, speed, spacing and weight errors, the COST 323 class per "
                    "criterion and ASTM E1318 Type I/II conformity.  See docs/metrology.md.")
    p.add_argument("log", metavar="F.mcap",
                   help="station log (a truncated log is read up to the cut)")
    p.add_argument("--truth", metavar="FILE.csv",
                   help="truth CSV of static weighings instead of the log's simulated truth")
    p.add_argument("--conditions", default="r2", metavar="r1|r2|RR1|RR2",
                   help="COST 323 test conditions (default r2)")
    p.add_argument("--environment", default="I", metavar="I|II|III",
                   help="COST 323 environment (default I)")
    p.add_argument("--verification", default="in-service", metavar="initial|in-service",
                   help="COST 323 verification: initial narrows tolerances by 0.8 "
                        "(default in-service)")
    p.add_argument("--min-gvw-kg", default="3500", metavar="KG",
                   help="weight criteria count vehicles of static GVW >= KG (default 3500)")
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    p.add_argument("--plots", metavar="DIR", help="write PNG figures and index.html into DIR")
    p.set_defaults(func=run)


def _settings(args: argparse.Namespace):
    from metrology import cost323
    from metrology.report import Settings

    try:
        min_gvw = float(args.min_gvw_kg)
    except ValueError:
        min_gvw = math.nan
    if not math.isfinite(min_gvw) or min_gvw < 0:
        raise UserInputError(f"--min-gvw-kg {args.min_gvw_kg!r} is not a mass >= 0 in kg")
    return Settings(
        conditions=cost323.canonical_choice(args.conditions, cost323.CONDITIONS,
                                            "--conditions"),
        environment=cost323.canonical_choice(args.environment, cost323.ENVIRONMENTS,
                                             "--environment"),
        verification=cost323.canonical_choice(args.verification, cost323.VERIFICATIONS,
                                              "--verification"),
        min_gvw_kg=min_gvw,
    )


def run(args: argparse.Namespace) -> int:
    from metrology.logfile import load_log
    from metrology.report import analyse, summary_text
    from metrology.truth_csv import read_truth_csv

    settings = _settings(args)
    truth_csv = read_truth_csv(args.truth) if args.truth else None
    log = load_log(args.log, need_truth=truth_csv is None)
    if log.read.truncated:
        print(f"wim report: note: {log.read.describe()}", file=sys.stderr)
    for topic, rej in log.rejections().items():
        if rej["count"]:
            reasons = "; ".join(f"{n} x {why}" for why, n in rej["by_reason"].items())  # type: ignore[attr-defined]
            print(f"wim report: note: {rej['count']} message(s) on {topic} rejected: {reasons}", file=sys.stderr)
    truth = truth_csv if truth_csv is not None else log.truth
    analysis = analyse(log.records, truth, settings, limits=_limits(log.metadata), decisions=log.preselection)
    report = analysis.report
    report["source"] = {
        "log": args.log,
        "truth": args.truth or "/wim/truth/vehicles",
        "truncated": log.read.truncated,
        "read_detail": log.read.detail,
        "messages_read": log.read.messages,
        "unusable_records": log.unusable_records,
        "unusable_truth": log.unusable_truth,
        "rejected": log.rejections(),
        "provenance": log.metadata.get("provenance"),
    }
    if truth_csv is None:
        from metrology.fusion import fusion_section
        from metrology.logfile import vehicle_documents
        from metrology.weight_floor import floor_section
        docs = vehicle_documents(args.log)      # the sections' fields the Vehicles do not carry
        # fusion vs averaging on the same trucks (docs/weighing.md)
        if (fusion := fusion_section(*docs, settings.min_gvw_kg)) is not None:
            report["fusion"] = fusion
        if (floor := floor_section(args.log, *docs, settings.min_gvw_kg)) is not None:
            report["weight_floor"] = floor
    if args.plots:
        from metrology.plots import write_plots

        try:
            report["plots"] = write_plots(analysis, args.plots)
        except OSError as exc:
            raise UserInputError(f"--plots {args.plots}: cannot write ({exc.strerror})") from None
        print(f"wim report: plots in {args.plots}/index.html", file=sys.stderr)
    if args.json:
        json.dump(_clean(report), sys.stdout, indent=2, sort_keys=False, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(summary_text(report))
        if "fusion" in report:
            from metrology.fusion import summary_text as fusion_text
            print(fusion_text(report["fusion"]))
        if "weight_floor" in report:
            from metrology.weight_floor import summary_text as floor_text
            print(floor_text(report["weight_floor"]))
    return 0


def _limits(metadata: dict) -> object:
    """The legal limits the run used (embedded in the log), else the shipped EU limits."""
    from protocols.errors import ConfigError
    from protocols.site_config import CONFIGS
    from station.classify.limits import limits_from_text, load_limits

    text = (metadata.get("station_tables") or {}).get("limits_toml")
    if text:
        try:
            return limits_from_text(text, "the log's legal limits")
        except ConfigError:
            pass                 # an older log's limits format: the shipped ones
    return load_limits(CONFIGS / "limits" / "eu.toml")


def _clean(x):
    """NaN/inf become null so the document is strict JSON."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x
