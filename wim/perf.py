"""The measurements behind ``wim bench`` (issue 12): station, emulator, end to end, replay, log size.

Everything here measures, nothing asserts: the figures depend on the machine and its load, so
they are compared only side by side (``wim bench --compare A.json``).  CPU time
(``time.process_time``) is reported beside wall time: on a shared machine the wall clock
measures the neighbours too.

* :func:`scaled_site` builds an N-lane site by repeating the lanes of a site file (sensor ids
  renamed ``L<k>-...``, each lane its own traffic seed), the bench's 4- and 8-lane sites;
* :func:`bench_lanes`: the emulator producing the blocks, then the station pipeline alone on
  them (one core), per lane count: samples per second and times faster than real time;
* :func:`bench_end_to_end`: ``wim site run --fast`` (two processes over zenoh), its ratio, the
  peak RSS of each process, then ``wim replay --check`` of its log and the log's bytes per
  sample;
* :func:`compare`: this run against a saved ``--json`` document, figure by figure.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from pathlib import Path
from typing import Any

from protocols.site_config import LoadedSite, load_site_config, site_from_text


def scaled_site(base: LoadedSite, lanes: int) -> LoadedSite:
    """``base`` with ``lanes`` lanes: its lanes repeated in order, lane ``k`` indexed ``k`` and
    its sensor ids prefixed ``L<k>-`` (the default site's ``L1-A-left`` becomes ``L5-A-left``)."""
    import tomli_w

    data = tomllib.loads(base.text)
    src = data.get("lanes", [])
    if not src:
        raise ValueError("the site has no lanes to repeat")
    out = []
    for k in range(lanes):
        lane = json.loads(json.dumps(src[k % len(src)]))
        old = lane["index"]
        lane["index"] = k + 1
        for s in lane.get("sensors", []):
            sid = s["id"]
            tail = sid.split("-", 1)[1] if sid.startswith(f"L{old}-") else sid
            s["id"] = f"L{k + 1}-{tail}"
        out.append(lane)
    data["lanes"] = out
    data["site_id"] = f"{data.get('site_id', 'site')}-x{lanes}"
    return site_from_text(tomli_w.dumps(data), f"{base.path or 'site'} x{lanes} lanes", path=base.path)


def _cpu() -> float:
    return time.process_time()


def bench_lanes(config: str | None, seconds: float, lane_counts: list[int]) -> dict[str, Any]:
    """Emulator and station alone, per lane count (see the module doc)."""
    from protocols.payloads.events import BlockEvent, ControlEvent, Event
    from sim_hw.site.site import VirtualSite
    from station.driver import StationDriver
    from station.outputs import CollectSink
    from station.pipeline import Station

    base = load_site_config(config)
    out: dict[str, Any] = {}
    for n in lane_counts:
        site = base if n == len(base.config.lanes) else scaled_site(base, n)
        vs = VirtualSite(site, duration_s=seconds)
        w0, c0 = time.perf_counter(), _cpu()
        blocks = []
        while not vs.done:
            blocks.extend(vs.step().blocks)
        emu_wall, emu_cpu = time.perf_counter() - w0, _cpu() - c0
        samples = sum(b.n for _, b in blocks)
        sink = CollectSink(keep_records=0)
        driver = StationDriver(Station(site), [sink])
        events: list[Event] = [*(BlockEvent(lane, b) for lane, b in blocks),
                               ControlEvent("eos", {"last_seq": vs.last_seqs()})]
        w0, c0 = time.perf_counter(), _cpu()
        driver.run(events)
        driver.close()
        st_wall, st_cpu = time.perf_counter() - w0, _cpu() - c0
        out[str(n)] = {
            "lanes": n, "site_s": vs.time_s, "samples": samples, "blocks": len(blocks),
            "samples_per_site_s": samples / vs.time_s, "records": sink.record_count,
            "emulator": {"wall_s": emu_wall, "cpu_s": emu_cpu, "x_realtime": vs.time_s / emu_wall,
                         "x_realtime_cpu": vs.time_s / emu_cpu},
            "station": {"wall_s": st_wall, "cpu_s": st_cpu, "x_realtime": vs.time_s / st_wall,
                        "x_realtime_cpu": vs.time_s / st_cpu, "msps": samples / st_wall / 1e6,
                        "msps_cpu": samples / st_cpu / 1e6},
        }
    return out


class _PeakRss:
    """Polls the peak RSS (``VmHWM``) of every descendant of a process, by name of its command
    (``station`` / ``hw``), until stopped: the figure a process reports at its very end."""

    def __init__(self, pid: int, period_s: float = 0.2) -> None:
        self.pid, self.period_s = pid, period_s
        self.peak_mb: dict[str, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> _PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        try:
            import psutil
        except ImportError:        # no figure without psutil (a dependency of dask.distributed)
            return
        while not self._stop.is_set():
            try:
                kids = psutil.Process(self.pid).children(recursive=True)
            except psutil.Error:
                return
            for p in kids:
                try:
                    cmd = p.cmdline()
                    with open(f"/proc/{p.pid}/status") as f:
                        hwm = next((int(line.split()[1]) for line in f if line.startswith("VmHWM:")), 0)
                except (psutil.Error, OSError, StopIteration, ValueError):
                    continue
                role = "station" if "station" in cmd else "emulator" if "hw" in cmd else None
                if role is not None:
                    self.peak_mb[role] = max(self.peak_mb.get(role, 0.0), hwm / 1024)
            self._stop.wait(self.period_s)


def _proc_cpu_s(pids: list[int]) -> float:
    """CPU seconds (user + system) used so far by the live processes ``pids`` (Linux /proc)."""
    import os
    total = 0.0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def bench_emulator_workers(config: str | None, seconds: float, lane_counts: list[int],
                           workers: list[int]) -> dict[str, Any]:
    """The emulator alone (sim_hw.site.workers) per lane count and number of worker processes:
    start-up (spawn, imports, site build: until the first block) apart from the steady rate;
    wall and CPU time of the publisher and of the workers."""
    from sim_hw.site.workers import open_site

    base = load_site_config(config)
    out: dict[str, Any] = {}
    for n in lane_counts:
        site = base if n == len(base.config.lanes) else scaled_site(base, n)
        for w in workers:
            w0 = time.perf_counter()
            vs = open_site(site, duration_s=seconds, workers=w)
            try:
                vs.step()
                start_s = time.perf_counter() - w0
                pids = [x.process.pid for x in getattr(vs, "_workers", [])]
                w1, c1, cw1 = time.perf_counter(), _cpu(), _proc_cpu_s(pids)
                blocks = 0
                while not vs.done:
                    blocks += len(vs.step().blocks)
                wall, cpu, cpu_w = time.perf_counter() - w1, _cpu() - c1, _proc_cpu_s(pids) - cw1
                site_s = vs.time_s - site.config.block_s
            finally:
                close = getattr(vs, "close", None)
                if close is not None:
                    close()
            out[f"{n}x{w}"] = {"lanes": n, "workers": w, "start_s": start_s, "site_s": site_s, "blocks": blocks,
                               "wall_s": wall, "cpu_publisher_s": cpu, "cpu_workers_s": cpu_w,
                               "x_realtime": site_s / wall, "x_realtime_cpu": site_s / (cpu + cpu_w)}
    return out


def profile_emulator(config: str | None, seconds: float, path: str, top: int = 30) -> dict[str, Any]:
    """cProfile (CPU clock) of the virtual site of ``config`` stepping ``seconds``; writes ``path``."""
    import cProfile
    import io
    import pstats

    from sim_hw.site.site import VirtualSite

    vs = VirtualSite(load_site_config(config), duration_s=seconds)

    def run() -> None:
        while not vs.done:
            vs.step()

    prof = cProfile.Profile(time.process_time)
    prof.runcall(run)
    prof.dump_stats(path)
    text = io.StringIO()
    pstats.Stats(path, stream=text).sort_stats("tottime").print_stats(top)
    return {"path": path, "site_s": vs.time_s, "top": text.getvalue()}


def bench_end_to_end(config: str | None, seconds: float, lanes: int, workers: int = 1) -> dict[str, Any]:
    """``wim site run --fast`` of ``lanes`` lanes (``workers`` emulator processes), then
    ``wim replay --check`` of its log."""
    import resource

    from protocols.mcaplog.reader import ReadReport, iter_log_messages
    from protocols.mcaplog.topics import SAMPLES_PREFIX
    from protocols.payloads.sample_block import SampleBlock
    from station.replay import replay

    base = load_site_config(config)
    site = base if lanes == len(base.config.lanes) else scaled_site(base, lanes)
    doc: dict[str, Any] = {"lanes": lanes, "site_s": seconds}
    with tempfile.TemporaryDirectory(prefix="wim-bench-e2e-") as tmp:
        cfg = Path(tmp) / "site.toml"       # shipped names (fleet, scheme, limits) resolve anywhere
        cfg.write_text(site.text)
        log = Path(tmp) / "run.mcap"
        cmd = [sys.executable, "-m", "wim", "site", "run", "--fast", "--duration", str(seconds),
               "--config", str(cfg), "--out", str(log)] + (["--workers", str(workers)] if workers != 1 else [])
        t0 = time.perf_counter()
        ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        with _PeakRss(proc.pid) as rss:
            _, err = proc.communicate()
        wall = time.perf_counter() - t0
        ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_tree = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)
        doc["site_run"] = {"exit_status": proc.returncode, "wall_s": wall, "x_realtime": seconds / wall,
                           "peak_rss_mb": rss.peak_mb, "workers": workers, "cpu_s": cpu_tree}
        if proc.returncode != 0 or not log.exists():
            doc["site_run"]["error"] = err.strip().splitlines()[-1:] if err else []
            return doc
        size = log.stat().st_size
        samples = 0
        sample_msgs = 0
        rep = ReadReport(str(log))
        for topic, _, msg in iter_log_messages(log, report=rep):
            if topic.startswith(SAMPLES_PREFIX) and isinstance(msg, SampleBlock):
                samples += msg.n
                sample_msgs += 1
        doc["log"] = {"bytes": size, "samples": samples, "blocks": sample_msgs,
                      "bytes_per_sample": size / samples if samples else None,
                      "mb_per_hour": size / seconds * 3600 / 1e6}
        w0, c0 = time.perf_counter(), _cpu()
        res = replay(log)
        diffs = res.differences()
        doc["replay"] = {"wall_s": time.perf_counter() - w0, "cpu_s": _cpu() - c0, "records": len(res.records),
                         "check_passed": not diffs and res.blocks > 0}
        doc["replay"]["x_realtime"] = seconds / doc["replay"]["wall_s"]
        doc["replay"]["x_realtime_cpu"] = seconds / doc["replay"]["cpu_s"]
        final = res.diagnostics.get("ingest", {}) if isinstance(res.diagnostics, dict) else {}
        doc["replay"]["gaps"] = final.get("gaps")
    return doc


def _leaves(doc: Any, prefix: str = "") -> dict[str, float]:
    """Numeric leaves of a JSON document by dotted path."""
    out: dict[str, float] = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.update(_leaves(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(doc, (int, float)) and not isinstance(doc, bool):
        out[prefix] = float(doc)
    return out


#: the figures a comparison shows (dotted-path suffixes): ratios, rates, sizes, memory
COMPARED = ("x_realtime", "x_realtime_cpu", "msps", "msps_cpu", "bytes_per_sample", "mb_per_hour",
            "peak_rss_mb.station", "peak_rss_mb.emulator", "encode_us", "decode_us", "bytes")


def compare(before: dict[str, Any], now: dict[str, Any]) -> list[tuple[str, float | None, float | None]]:
    """``(figure, before, now)`` for every compared figure present in either document."""
    a, b = _leaves(before), _leaves(now)
    keys = sorted(k for k in set(a) | set(b) if k.endswith(COMPARED))
    return [(k, a.get(k), b.get(k)) for k in keys]


def format_compare(rows: list[tuple[str, float | None, float | None]]) -> str:
    """The comparison as an aligned table with the ratio now/before."""
    lines = [f"{'figure':58s} {'before':>12s} {'now':>12s} {'now/before':>10s}"]
    for k, x, y in rows:
        ratio = f"{y / x:10.2f}" if x and y is not None else f"{'':>10s}"
        lines.append(f"{k:58s} {'' if x is None else f'{x:12.4g}':>12s} {'' if y is None else f'{y:12.4g}':>12s} {ratio}")
    return "\n".join(lines)


def _variant(base: LoadedSite, name: str, edit: Any) -> LoadedSite:
    """``base`` with its TOML data changed by ``edit(data)`` (a scaling study's variant)."""
    import tomli_w

    data = tomllib.loads(base.text)
    edit(data)
    return site_from_text(tomli_w.dumps(data), f"{base.path or 'site'} [{name}]", path=base.path)


def _scale_rate(factor: float) -> Any:
    def edit(data: dict[str, Any]) -> None:
        for lane in data["lanes"]:
            for s in lane["sensors"]:
                if s.get("type") == "line":
                    s["sample_rate_hz"] = int(s["sample_rate_hz"] * factor)
    return edit


def _scale_flow(factor: float) -> Any:
    def edit(data: dict[str, Any]) -> None:
        for lane in data["lanes"]:
            lane["traffic"]["flow_veh_per_h"] = lane["traffic"]["flow_veh_per_h"] * factor
    return edit


def _third_row(data: dict[str, Any]) -> None:
    """A row C 4 m after row B: the row-B line sensors repeated."""
    for lane in data["lanes"]:
        extra = []
        for s in lane["sensors"]:
            if s.get("row") == "B":
                c = dict(s)
                c["row"], c["id"] = "C", s["id"].replace("-B-", "-C-")
                c["position_m"] = s["position_m"] + 4.0
                extra.append(c)
        lane["sensors"] += extra


def scaling(config: str | None, seconds: float) -> list[dict[str, Any]]:
    """Station and emulator CPU per second of site time as lanes, rows, sample rate and flow
    grow, one factor at a time from the site (``docs/performance.md``: the table and plot)."""
    base = load_site_config(config)
    variants: list[tuple[str, str, float, LoadedSite]] = []
    for n in (1, 2, 4, 8):
        variants.append(("lanes", f"{n} lanes", n, scaled_site(base, n)))
    for f in (0.5, 2.0):
        variants.append(("sample rate", f"line sensors x{f:g}", f, _variant(base, f"rate x{f:g}", _scale_rate(f))))
    variants.append(("sample rate", "line sensors x1", 1.0, base))
    for f in (0.5, 1.0, 2.0):
        variants.append(("flow", f"flow x{f:g}", f, _variant(base, f"flow x{f:g}", _scale_flow(f))))
    variants.append(("rows", "2 rows", 2, base))
    try:
        variants.append(("rows", "3 rows", 3, _variant(base, "3 rows", _third_row)))
    except Exception:           # a site whose layout takes no third row: that point is left out
        pass
    out = []
    for factor, label, x, site in variants:
        d = _measure(site, seconds)
        out.append({"factor": factor, "variant": label, "x": x, **d})
    return out


def _measure(site: LoadedSite, seconds: float) -> dict[str, Any]:
    from protocols.payloads.events import BlockEvent, ControlEvent, Event
    from sim_hw.site.site import VirtualSite
    from station.driver import StationDriver
    from station.outputs import CollectSink
    from station.pipeline import Station

    vs = VirtualSite(site, duration_s=seconds)
    c0 = _cpu()
    blocks = []
    while not vs.done:
        blocks.extend(vs.step().blocks)
    emu = _cpu() - c0
    sink = CollectSink(keep_records=0)
    driver = StationDriver(Station(site), [sink])
    events: list[Event] = [*(BlockEvent(lane, b) for lane, b in blocks),
                           ControlEvent("eos", {"last_seq": vs.last_seqs()})]
    c0 = _cpu()
    driver.run(events)
    driver.close()
    st = _cpu() - c0
    samples = sum(b.n for _, b in blocks)
    return {"samples_per_site_s": samples / vs.time_s, "blocks_per_site_s": len(blocks) / vs.time_s,
            "records": sink.record_count, "station_cpu_per_site_s": st / vs.time_s,
            "emulator_cpu_per_site_s": emu / vs.time_s, "station_ns_per_sample": st / samples * 1e9,
            "station_us_per_block": st / len(blocks) * 1e6}


def plot_scaling(rows: list[dict[str, Any]], path: str | Path) -> None:
    """Station and emulator CPU per site second against each factor (one panel per factor)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    factors = list(dict.fromkeys(r["factor"] for r in rows))
    fig, axes = plt.subplots(1, len(factors), figsize=(3.2 * len(factors), 3.2), squeeze=False)
    for ax, factor in zip(axes[0], factors):
        pts = sorted((r for r in rows if r["factor"] == factor), key=lambda r: r["x"])
        xs = [r["x"] for r in pts]
        ax.plot(xs, [r["station_cpu_per_site_s"] for r in pts], "o-", label="station")
        ax.plot(xs, [r["emulator_cpu_per_site_s"] for r in pts], "s--", label="emulator")
        ax.set_xlabel(factor + (" (x default)" if factor in ("sample rate", "flow") else ""))
        ax.set_ylabel("CPU s per site s")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[0][0].legend()
    fig.suptitle("cost per second of site time (one core); 1.0 = real time")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
