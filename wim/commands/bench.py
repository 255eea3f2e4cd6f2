"""`wim bench [--json]`: performance figures of the station and the emulator.

Measured here, not asserted in tests: throughput depends on the machine.  Figures:

* ``station``: the pipeline alone on pre-generated blocks of the default site (samples per
  second, times faster than real time), and its peak Python memory;
* ``emulator``: the virtual site stepping its boards (times faster than real time);
* ``lanes`` (issue 12): emulator and station alone for 2, 4 and 8 lanes (``--lanes``; the
  default site's lanes repeated, :func:`wim.perf.scaled_site`), wall and CPU time: the station's
  M samples/s per core and whether its cost per sample grows with lanes;
* ``e2e`` (``--with e2e``): ``wim site run --fast`` per lane count (``--e2e-lanes``), its ratio
  and each process's peak RSS, then ``wim replay --check`` of the log, its ratio, and the log's
  bytes per sample (:func:`wim.perf.bench_end_to_end`);
* ``profile`` (``--profile FILE``): a cProfile of the station on the default site's blocks,
  its top functions printed (``docs/performance.md`` summarises one);
* ``codec``: wire encode/decode per block;
* ``physics``: one axle over 100 m of road at 5 kHz output (issue limit 20 ms);
* ``boards``: each physical board model, times faster than real time;
* ``can``: CAN link throughput, the decoder under 100,000 random frames, a whole CAN site run
  (:mod:`canwire.bench`);
* ``report`` (``--with report``): ``wim report --json --plots`` on a synthetic hour of traffic
  (6000 vehicles, two 500 Hz sample channels; target 30 s), the figure the report test once
  asserted;
* ``studies`` (``--with studies``): ``wim study all`` at the studies' defaults (target 120 s),
  per study and in total;
* ``latency`` (``--latency``, alone): a real-time ``wim site run`` of ``--config`` for
  ``--seconds`` of site time (1800 for the issue's 30-minute figure), then the station's output
  latency from its final ``/wim/diagnostics`` (``transports.latency``, station/outputs/latency.py):
  p50/p90/p99 from the last axle leaving the sensors to the record and the pre-selection
  decision being published, against the targets p50 <= 50 ms and p99 <= 250 ms.

The long parts take minutes on a loaded machine, so they run only when asked for.
``--compare A.json`` prints this run's figures beside those of a saved ``--json`` run.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path
from typing import Any

from protocols.errors import UserInputError
from wim.commands.common import positive_float, print_json, workers_arg


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("bench", help="performance figures of the station and the emulator")
    p.add_argument("--config", help="site file (default: configs/sites/default.toml)")
    p.add_argument("--seconds", type=positive_float, default=60.0, help="site time to process")
    p.add_argument("--json", action="store_true", help="print one JSON document")
    p.add_argument("--skip", action="append", default=[], choices=["physics", "boards", "codec", "can"],
                   help="leave a part out")
    p.add_argument("--latency", action="store_true",
                   help="only the output latency: a real-time site run of --seconds (e.g. 1800) of --config")
    p.add_argument("--with", dest="extra", action="append", default=[], choices=["report", "studies", "e2e", "scaling"],
                   help="add a long part: the report on an hour of traffic, every thesis study, or "
                        "two-process site runs and their replays")
    p.add_argument("--lanes", type=_lane_list, default=[2, 4, 8],
                   help="lane counts of the emulator/station figures, e.g. 2,4,8 (default)")
    p.add_argument("--e2e-lanes", type=_lane_list, default=[2, 8], help="lane counts of --with e2e (default 2,8)")
    p.add_argument("--e2e-seconds", type=positive_float, default=120.0, help="site time of each --with e2e run")
    p.add_argument("--profile", metavar="FILE", help="write a cProfile of the station (pstats file) and "
                                                     "print its top functions")
    p.add_argument("--emu-workers", type=_lane_list, default=[], metavar="N,M",
                   help="the emulator alone with N, M ... worker processes, per --lanes count (e.g. 1,2)")
    p.add_argument("--e2e-workers", type=workers_arg, default=1, metavar="N",
                   help="emulator workers of --with e2e runs (N or 'auto')")
    p.add_argument("--profile-emulator", metavar="FILE", help="write a cProfile of the emulator on --config "
                                                              "(pstats file) and print its top functions")
    p.add_argument("--plot", metavar="PNG", help="with --with scaling: write the scaling plot here")
    p.add_argument("--compare", metavar="A.json", help="show this run beside a saved `wim bench --json` output")
    p.set_defaults(func=_run)


def _lane_list(text: str) -> list[int]:
    if text.strip().lower() in ("", "none"):
        return []
    try:
        out = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: lane counts separated by commas, e.g. 2,4,8") from None
    if not out or any(n < 1 or n > 64 for n in out):
        raise argparse.ArgumentTypeError(f"{text!r}: each lane count in 1..64")
    return out


def profile_station(config: str | None, seconds: float, path: str, top: int = 25) -> dict[str, Any]:
    """cProfile of the station pipeline (CPU time) on pre-generated blocks; writes ``path``."""
    import cProfile
    import pstats

    from protocols.payloads.events import BlockEvent, ControlEvent
    from protocols.site_config import load_site_config
    from sim_hw.site.site import VirtualSite
    from station.pipeline import Station

    site = load_site_config(config)
    vs = VirtualSite(site, duration_s=seconds)
    blocks = []
    while not vs.done:
        blocks.extend(vs.step().blocks)
    station = Station(site)

    def run() -> None:
        for lane, b in blocks:
            station.handle(BlockEvent(lane, b))
        station.handle(ControlEvent("eos", {"last_seq": vs.last_seqs()}))

    prof = cProfile.Profile(time.process_time)
    prof.runcall(run)
    prof.dump_stats(path)
    text = io.StringIO()
    pstats.Stats(path, stream=text).sort_stats("tottime").print_stats(top)
    return {"path": path, "blocks": len(blocks), "top": text.getvalue()}


def bench_site(config: str | None, seconds: float) -> dict[str, Any]:
    from protocols.payloads.events import BlockEvent, ControlEvent
    from protocols.site_config import load_site_config
    from sim_hw.site.site import VirtualSite
    from station.driver import StationDriver
    from station.outputs import CollectSink
    from station.pipeline import Station

    site = load_site_config(config)
    vs = VirtualSite(site, duration_s=seconds)
    t0 = time.perf_counter()
    blocks = []
    while not vs.done:
        blocks.extend(vs.step().blocks)
    emu_s = time.perf_counter() - t0
    samples = sum(b.n for _, b in blocks)

    def run_station() -> tuple[int, float]:
        """The station as every run drives it (station.driver), on the pre-generated blocks."""
        sink = CollectSink(keep_records=0)
        driver = StationDriver(Station(site), [sink])
        t1 = time.perf_counter()
        driver.run([*(BlockEvent(lane, b) for lane, b in blocks),
                    ControlEvent("eos", {"last_seq": vs.last_seqs()})])
        driver.close()
        return sink.record_count, time.perf_counter() - t1

    records, st_s = run_station()
    tracemalloc.start()           # a second, traced pass: the station's own allocations
    run_station()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return {
        "emulator": {"site_s": vs.time_s, "wall_s": emu_s, "x_realtime": vs.time_s / emu_s,
                     "blocks": len(blocks), "samples": samples},
        "station": {"site_s": vs.time_s, "wall_s": st_s, "x_realtime": vs.time_s / st_s,
                    "samples_per_s": samples / st_s, "records": records,
                    "peak_traced_memory_mb": peak / 2**20},
    }


def bench_codec(n: int = 5000) -> dict[str, Any]:
    import numpy as np

    from protocols.payloads.sample_block import (
        SampleBlock,
        decode_json,
        decode_wire,
        encode_json,
        encode_wire,
    )
    from protocols.payloads.sample_proto import decode_proto, encode_proto
    # counts of a sensor at rest: its idle level and a few counts of noise (the log's usual block)
    idle = (1000 + 8 * np.random.default_rng(0).standard_normal(500)).astype(np.int16)
    b = SampleBlock("L1-A-left", 1, 0, 200_000, idle)
    out = {}
    for name, enc, dec in (("wire", encode_wire, decode_wire), ("json", encode_json, decode_json),
                           ("protobuf", encode_proto, decode_proto)):
        raw = enc(b)
        t0 = time.perf_counter()
        for _ in range(n):
            enc(b)
        t1 = time.perf_counter()
        for _ in range(n):
            dec(raw)
        t2 = time.perf_counter()
        out[name] = {"bytes": len(raw), "encode_us": (t1 - t0) / n * 1e6, "decode_us": (t2 - t1) / n * 1e6}
    return out


#: targets of the long parts (the issue's figures), seconds
REPORT_TARGET_S = 30.0
STUDIES_TARGET_S = 120.0


def bench_report(n_vehicles: int = 6000, duration_s: float = 3600.0) -> dict[str, Any]:
    """``wim report --json --plots`` on a synthetic log of ``duration_s`` of traffic."""
    from metrology.synthetic import generate, write_log
    from wim.cli import main

    records, truth = generate(n_vehicles=n_vehicles, duration_s=duration_s, seed=3)
    with tempfile.TemporaryDirectory(prefix="wim-bench-report-") as tmp:
        log = str(Path(tmp) / "hour.mcap")
        write_log(log, records, truth, sample_channels=2, sample_rate_hz=500.0)
        out = io.StringIO()
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            code = main(["report", log, "--json", "--plots", str(Path(tmp) / "plots")])
        wall = time.perf_counter() - t0
    return {"vehicles": n_vehicles, "site_s": duration_s, "exit_status": code, "wall_s": wall,
            "target_s": REPORT_TARGET_S, "ok": code == 0 and wall < REPORT_TARGET_S}


def bench_studies(only: str | None = None) -> dict[str, Any]:
    """``wim study all`` into a temporary directory: seconds per study and in total."""
    from sim_hw.studies import load_all

    study = load_all()["all"]
    with tempfile.TemporaryDirectory(prefix="wim-bench-studies-") as tmp:
        t0 = time.perf_counter()
        res = study.run(argparse.Namespace(out=tmp, only=only))
        wall = time.perf_counter() - t0
    return {"wall_s": wall, "target_s": STUDIES_TARGET_S, "ok": wall < STUDIES_TARGET_S,
            "per_study_s": {e["study"]: e["seconds"] for e in res["studies"]}}


#: output latency targets of issue 11, ms
LATENCY_P50_MS = 50.0
LATENCY_P99_MS = 250.0


def bench_latency(config: str | None, seconds: float) -> dict[str, Any]:
    """A real-time two-process site run (``wim site run``), and the latency figures of its
    station (from the final diagnostics document it printed)."""
    import json
    import subprocess

    with tempfile.TemporaryDirectory(prefix="wim-bench-latency-") as tmp:
        cmd = [sys.executable, "-m", "wim", "site", "run", "--duration", f"{seconds:g}",
               "--out", str(Path(tmp) / "latency.mcap"), "--json"]
        if config:
            cmd += ["--config", config]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
    if proc.returncode != 0:
        lines = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()] or ["no output"]
        return {"exit_status": proc.returncode, "error": " | ".join(lines[-4:]), "wall_s": wall}
    summary = json.loads(proc.stdout)
    lat = summary.get("diagnostics", {}).get("transports", {}).get("latency", {})
    out: dict[str, Any] = {"config": config or "configs/sites/default.toml", "site_s": summary.get("site_time_s"),
                           "wall_s": wall, "record_count": summary.get("records"), "exit_status": 0,
                           "target": {"p50_ms": LATENCY_P50_MS, "p99_ms": LATENCY_P99_MS}}
    for what in ("records", "preselection"):
        h = lat.get(what) or {}
        out[what] = {**h, "ok": (h.get("p50_ms") is not None and h["p50_ms"] <= LATENCY_P50_MS
                                 and h["p99_ms"] <= LATENCY_P99_MS)}
    out["by_lane"] = lat.get("by_lane", {})
    queue = summary.get("diagnostics", {}).get("transports", {}).get("queue", {})
    out["station_queue"] = queue        # a full queue: the station did not keep up with real time
    return out


def _print_latency(doc: dict[str, Any]) -> None:
    if doc.get("exit_status"):
        print(f"latency  : the site run failed (exit {doc['exit_status']}): {doc.get('error')}")
        return
    print(f"latency  : {doc['config']}, {doc['site_s']:.0f} s real time in {doc['wall_s']:.0f} s wall, "
          f"{doc.get('record_count')} records, station queue {doc.get('station_queue')}")
    for what in ("records", "preselection"):
        h = doc[what]
        print(f"  {what:12s}: n {h.get('n')}, p50 {h.get('p50_ms')} ms, p90 {h.get('p90_ms')} ms, "
              f"p99 {h.get('p99_ms')} ms, max {h.get('max_ms')} ms "
              f"(target p50 <= {LATENCY_P50_MS:g}, p99 <= {LATENCY_P99_MS:g}: {'ok' if h['ok'] else 'NOT MET'})")


def _run(args: argparse.Namespace) -> int:
    doc: dict[str, Any] = {}
    if args.latency:
        if not args.json:
            print(f"[bench] real-time site run, {args.seconds:.0f} s ...", file=sys.stderr)
        lat = bench_latency(args.config, args.seconds)
        if args.json:
            print_json({"latency": lat})
        else:
            _print_latency(lat)
        return 0 if not lat.get("exit_status") else 1

    def say(message: str) -> None:
        if not args.json:
            print(message, file=sys.stderr)

    say(f"[bench] default site, {args.seconds:.0f} s of traffic ...")
    doc.update(bench_site(args.config, args.seconds))
    if "codec" not in args.skip:
        doc["codec"] = bench_codec()
    if "physics" not in args.skip:
        from sim_hw.physics.bench import bench as physics_bench
        doc["physics"] = physics_bench()
    if "boards" not in args.skip:
        try:
            from sim_hw.boards.bench import bench as boards_bench
        except ImportError:
            pass
        else:
            say("[bench] board models ...")
            doc["boards"] = boards_bench()
    if "can" not in args.skip:
        from canwire.bench import bench as can_bench  # link, decoder under junk, a CAN site run
        say("[bench] CAN link, decoder and a CAN site run ...")
        doc["can"] = can_bench()
    if "report" in args.extra:
        say("[bench] wim report on an hour of traffic ...")
        doc["report"] = bench_report()
    if "studies" in args.extra:
        say("[bench] wim study all ...")
        doc["studies"] = bench_studies()
    if args.lanes:
        from wim.perf import bench_lanes
        say(f"[bench] emulator and station alone, {', '.join(map(str, args.lanes))} lanes ...")
        doc["lanes"] = bench_lanes(args.config, args.seconds, args.lanes)
    if "e2e" in args.extra:
        from wim.perf import bench_end_to_end
        doc["e2e"] = {}
        for n in args.e2e_lanes:
            say(f"[bench] wim site run --fast, {n} lanes, {args.e2e_seconds:g} s, then its replay --check ...")
            doc["e2e"][str(n)] = bench_end_to_end(args.config, args.e2e_seconds, n, workers=args.e2e_workers)
    if "scaling" in args.extra:
        from wim.perf import plot_scaling, scaling
        say("[bench] cost against lanes, rows, sample rate and flow ...")
        doc["scaling"] = scaling(args.config, args.seconds)
        if args.plot:
            plot_scaling(doc["scaling"], args.plot)
    if args.emu_workers:
        from wim.perf import bench_emulator_workers
        say(f"[bench] emulator alone, workers {args.emu_workers}, lanes {args.lanes or [2, 4, 8]} ...")
        doc["emu_workers"] = bench_emulator_workers(args.config, args.seconds, args.lanes or [2, 4, 8],
                                                    args.emu_workers)
    if args.profile_emulator:
        from wim.perf import profile_emulator
        say("[bench] cProfile of the emulator ...")
        doc["profile_emulator"] = profile_emulator(args.config, args.seconds, args.profile_emulator)
    if args.profile:
        say("[bench] cProfile of the station ...")
        doc["profile"] = profile_station(args.config, args.seconds, args.profile)
    if args.json:
        print_json(doc)
        return 0
    if args.compare:
        from wim.perf import compare, format_compare
        try:
            before = json.loads(Path(args.compare).read_text())
        except (OSError, ValueError) as exc:
            raise UserInputError(f"--compare {args.compare}: {exc}") from None
        print(format_compare(compare(before, doc)))
        return 0
    e, s = doc["emulator"], doc["station"]
    print(f"emulator : {e['x_realtime']:8.1f} x real time  ({e['samples'] / e['wall_s'] / 1e6:.2f} M samples/s)")
    print(f"station  : {s['x_realtime']:8.1f} x real time  ({s['samples_per_s'] / 1e6:.2f} M samples/s, "
          f"peak {s['peak_traced_memory_mb']:.1f} MB traced)")
    if "codec" in doc:
        for k, v in doc["codec"].items():
            print(f"codec {k:8s}: {v['bytes']} B/block, encode {v['encode_us']:.1f} us, decode {v['decode_us']:.1f} us")
    if "physics" in doc:
        ph = doc["physics"]
        worst = ph.get("worst_ms", ph.get("max_ms"))
        print(f"physics  : one axle over 100 m at 5 kHz: {worst} ms (limit 20 ms)" if worst is not None
              else f"physics  : {ph}")
    if "can" in doc:
        c = doc["can"]
        print(f"can link : {c['link']['speedup']:8.1f} x real time ({c['link']['frames_per_wall_s']} frames/s); "
              f"decoder {c['decoder']['frames_per_s']} frames/s; site run {c['site'].get('x_realtime')} x real time")
    if "boards" in doc:
        for k, v in doc["boards"].items():
            if isinstance(v, dict) and "speedup" in v:
                print(f"board {k:30s}: {v['speedup']:8.0f} x real time")
    if "report" in doc:
        r = doc["report"]
        print(f"report   : {r['vehicles']} vehicles, {r['site_s'] / 3600:g} h: {r['wall_s']:.1f} s "
              f"(target {r['target_s']:g} s)")
    for n, d in doc.get("lanes", {}).items():
        print(f"{n} lanes  : emulator {d['emulator']['x_realtime']:7.1f} x real time; station "
              f"{d['station']['x_realtime']:7.1f} x ({d['station']['msps']:.2f} M samples/s wall, "
              f"{d['station']['msps_cpu']:.2f} per CPU-second)")
    for n, d in doc.get("e2e", {}).items():
        r = d["site_run"]
        line = (f"e2e {n} lanes: site run --fast {r['x_realtime']:.1f} x real time (exit {r['exit_status']}, "
                f"{r.get('workers', 1)} emulator worker(s), {r.get('cpu_s', 0.0):.1f} s CPU), "
                f"peak RSS " + ", ".join(f"{k} {v:.0f} MB" for k, v in sorted(r["peak_rss_mb"].items())))
        if "log" in d:
            line += (f"; log {d['log']['bytes_per_sample']:.3f} B/sample ({d['log']['mb_per_hour']:.0f} MB/h); "
                     f"replay --check {d['replay']['x_realtime']:.1f} x "
                     f"({'passed' if d['replay']['check_passed'] else 'FAILED'})")
        print(line)
    if "scaling" in doc:
        print(f"{'factor':12s} {'variant':22s} {'ksps':>7s} {'station CPU/site s':>19s} {'ns/sample':>10s} "
              f"{'us/block':>9s} {'emulator CPU/site s':>20s}")
        for r in doc["scaling"]:
            print(f"{r['factor']:12s} {r['variant']:22s} {r['samples_per_site_s'] / 1e3:7.1f} "
                  f"{r['station_cpu_per_site_s']:19.4f} {r['station_ns_per_sample']:10.0f} "
                  f"{r['station_us_per_block']:9.0f} {r['emulator_cpu_per_site_s']:20.4f}")
    for d in doc.get("emu_workers", {}).values():
        print(f"emulator {d['lanes']} lanes, {d['workers']} worker(s): {d['x_realtime']:6.1f} x real time wall, "
              f"{d['x_realtime_cpu']:6.1f} x per CPU-second (publisher {d['cpu_publisher_s']:.2f} s, workers "
              f"{d['cpu_workers_s']:.2f} s CPU for {d['site_s']:.0f} s); start-up {d['start_s']:.1f} s")
    if "profile_emulator" in doc:
        print(doc["profile_emulator"]["top"])
    if "profile" in doc:
        print(doc["profile"]["top"])
    if "studies" in doc:
        st = doc["studies"]
        print(f"studies  : all in {st['wall_s']:.1f} s (target {st['target_s']:g} s); "
              + ", ".join(f"{k} {v:.1f} s" for k, v in st["per_study_s"].items()))
    return 0
