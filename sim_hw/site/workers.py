"""The virtual site rendered by worker processes: lanes in groups, one group per worker.

Why: on a large site (8 lanes, 40 boards) the emulator's work is the boards' samples and the
wheels' contacts, lane by lane; one Python process uses one core.  Each lane's traffic, road
and boards are seeded by the site seed and the lane alone (``LaneSim``), so a lane renders the
same blocks in whichever process steps it.

How: every worker (``spawn``: a child forked after a zenoh session exists can hang) builds the
same deterministic :class:`~sim_hw.site.site.VirtualSite` and steps it with
:meth:`~sim_hw.site.site.VirtualSite.step_lanes`: it admits the vehicles of its own lanes and of
their neighbours (whose wheels reach its sensors), and renders and reports its own lanes only.
The publishing process (:class:`ParallelSite`) collects every worker's block in a fixed order
(lane order, as :meth:`VirtualSite.step`), numbers the blocks per channel and hands out
:class:`SiteStep` exactly as the one-process site does: the same blocks and truth for the
same seed whatever the number of workers (tests/emu_workers).

Back-pressure: a worker renders a batch of :data:`BATCH` blocks only against a credit; the
publisher keeps at most :data:`DEPTH` credits out per worker, so a slow station slows the
workers instead of filling memory.  A worker ends when it is told to, when the publisher's end of its pipe closes (the
publisher died: ``recv`` fails), or with the publisher's exit (daemon processes).  A worker that
fails or dies is reported in one line (:class:`WorkerFailed`), never waited for forever.
"""
from __future__ import annotations

import multiprocessing as mp
import traceback
from collections import deque
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from typing import Any

from protocols.errors import ConfigError
from protocols.payloads.sample_block import SampleBlock
from protocols.site_config import LoadedSite
from sim_hw.boards.base import Environment

from .site import SiteStep, VirtualSite
from .worker_count import parse_workers

__all__ = ["ParallelSite", "WorkerFailed", "close_site", "open_site", "parse_workers", "partition"]

#: blocks a worker renders per message: a worker woken for one block at a time runs on cold
#: caches (measured: ~1.5x the CPU of the same blocks in one process on a loaded machine)
BATCH = 8
#: batches a worker may render ahead of the publisher (credits out per worker)
DEPTH = 2
#: longest wait for one worker's block before the run is stopped as hung (s): a block of a
#: whole lane group takes milliseconds; start-up (imports, site build) a few seconds
REPLY_TIMEOUT_S = 300.0


class WorkerFailed(RuntimeError):
    """A worker process failed or died; the message (one line) names it and its lanes,
    ``detail`` holds the worker's traceback when it had one."""

    def __init__(self, message: str, detail: str = ""):
        super().__init__(message)
        self.detail = detail


def partition(weights: list[tuple[int, float]], n: int) -> list[list[int]]:
    """Lanes (index, weight) in ``n`` contiguous groups of about equal weight (fewer groups
    than ``n`` when there are fewer lanes).  Contiguous: a group's neighbours are few."""
    n = max(1, min(n, len(weights)))
    total = sum(w for _, w in weights) or 1.0
    groups: list[list[int]] = [[] for _ in range(n)]
    acc = 0.0
    for k, (idx, w) in enumerate(weights):
        g = min(int(acc / total * n + 1e-9), n - 1)
        # every later group must still get one lane
        g = max(g, n - (len(weights) - k))
        groups[g].append(idx)
        acc += w
    return [g for g in groups if g]


def _worker_main(conn: Connection, site: LoadedSite, duration_s: float, own: list[int]) -> None:
    """One worker: build the site, then render a block of ``own`` per credit until told to stop."""
    try:
        from sim_hw.traffic.geometry import SiteGeometry
        own_set = frozenset(own)
        geometry = SiteGeometry.of(site.config.lanes)
        admit_set = frozenset({n for idx in own_set for n in geometry.neighbours(idx)} | own_set)
        # only the lanes it steps get their traffic and road (the road of a lane: ~0.2 s to draw)
        vs = VirtualSite(site, duration_s=duration_s, build_lanes=admit_set)
        while True:
            msg = conn.recv()             # EOFError: the publisher is gone
            if msg != "step":
                break
            batch = []
            for _ in range(BATCH):
                step = vs.step_lanes(own_set, admit_set)
                outputs = {lane: [(o.channel, o.samples, o.status) for o in outs]
                           for lane, outs in step.outputs.items()}
                batch.append((step.truth, outputs, step.drained))
            conn.send(("steps", batch))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        return
    except BaseException:                 # reported to the publisher, which stops the run
        try:
            conn.send(("error", traceback.format_exc()))
        except (OSError, EOFError):
            pass


@dataclass
class _Worker:
    process: BaseProcess
    conn: Connection
    lanes: list[int]
    credits: int = 0
    #: blocks received and not yet used, oldest first
    ready: deque[Any] = field(default_factory=deque)

    @property
    def name(self) -> str:
        return f"emulator worker pid {self.process.pid} (lanes {', '.join(map(str, self.lanes))})"


class ParallelSite:
    """A :class:`VirtualSite` stepped by worker processes (the interface the runners use:
    ``step``, ``done``, ``time_s``, ``env``, ``lanes``, ``truth``, ``last_seqs``; and ``close``).

    The publisher keeps a site of its own, never rendered, for what the runners read: the
    lanes and boards (channels, transports), the truth tables, the environment (computed, as in
    every worker, from the site time alone)."""

    def __init__(self, site: LoadedSite, duration_s: float = float("inf"), workers: int = 2):
        from sim_hw.truth.overlay import load_truth
        if load_truth(site).sim.sumo is not None:
            raise ConfigError("workers > 1: a SUMO-driven site ([sim.sumo]) is emulated in one process")
        self.site = site
        self._workers: list[_Worker] = []
        self._start(site, duration_s, workers)
        try:   # built while the workers start (imports and site: seconds each)
            self.local = VirtualSite(site, duration_s=duration_s, build_lanes=frozenset())   # boards only
        except BaseException:
            self.close()
            raise
        self.truth = self.local.truth
        self.start_ns = self.local.start_ns
        self.lanes = self.local.lanes
        self.duration_s = duration_s
        self.k = 0
        self._seq: dict[str, int] = {}
        self._period_ns = self.local._period_ns
        self._drained = {ln.lane.index: False for ln in self.lanes}

    def _start(self, site: LoadedSite, duration_s: float, workers: int) -> None:
        """Spawn the workers, each with a contiguous group of lanes of about equal sample rate."""
        weights = [(ln.index, sum(float(s.sample_rate_hz) for s in ln.sensors)) for ln in site.config.lanes]
        ctx = mp.get_context("spawn")
        try:
            for group in partition(weights, workers):
                parent_end, child_end = ctx.Pipe(duplex=True)
                p = ctx.Process(target=_worker_main, args=(child_end, site, duration_s, group),
                                name=f"wim-emu-worker-{group[0]}", daemon=True)
                p.start()
                child_end.close()        # only the child holds it: its death is EOF here
                w = _Worker(p, parent_end, group)
                self._workers.append(w)
                self._credit(w)          # it renders its first blocks as soon as it is up
        except BaseException:
            self.close()
            raise

    @property
    def workers(self) -> int:
        return len(self._workers)

    @property
    def block_s(self) -> float:
        return self.site.config.block_s

    @property
    def time_s(self) -> float:
        return self.k * self.block_s

    @property
    def env(self) -> Environment:
        return self.local.env

    @property
    def done(self) -> bool:
        return self.time_s >= self.duration_s and all(self._drained.values())

    def last_seqs(self) -> dict[str, int]:
        return {ch: (s - 1) & 0xFFFFFFFF for ch, s in self._seq.items()}

    def _receive(self, w: _Worker) -> Any:
        """The next reply of ``w``; :class:`WorkerFailed` if it died, failed or hung."""
        while True:
            ready = wait([w.conn, w.process.sentinel], timeout=REPLY_TIMEOUT_S)
            if not ready:
                raise WorkerFailed(f"{w.name} sent nothing for {REPLY_TIMEOUT_S:.0f} s")
            if w.conn in ready:
                try:
                    kind, body = w.conn.recv()
                except (EOFError, OSError):
                    w.process.join(1.0)
                    raise WorkerFailed(f"{w.name} ended (exit code {w.process.exitcode})") from None
                if kind == "error":
                    last = body.strip().splitlines()[-1] if body.strip() else "unknown error"
                    raise WorkerFailed(f"{w.name} failed: {last}", body)
                return body
            # the process ended; a reply it sent before may still be in the pipe
            if not w.conn.poll(0):
                w.process.join(1.0)
                raise WorkerFailed(f"{w.name} ended (exit code {w.process.exitcode})")

    @staticmethod
    def _credit(w: _Worker) -> None:
        """Let ``w`` render up to :data:`DEPTH` batches ahead of the publisher."""
        while w.credits < DEPTH:
            w.conn.send("step")
            w.credits += 1

    def step(self) -> SiteStep:
        """One block of every lane, as :meth:`VirtualSite.step` gives it."""
        for w in self._workers:           # keep DEPTH blocks in hand per worker (back-pressure)
            self._credit(w)
        truth_by: dict[int, list[dict]] = {}
        outputs_by: dict[int, list[tuple[str, Any, int]]] = {}
        for w in self._workers:           # a fixed order; the merge below is by lane anyway
            if not w.ready:
                w.ready.extend(self._receive(w))
                w.credits -= 1
            truth, outputs, drained = w.ready.popleft()
            truth_by.update(truth)
            outputs_by.update(outputs)
            self._drained.update(drained)
        self.local._environment(self.k * self.block_s)       # the runners' env of this block
        t0_ns = self.start_ns + int(round(self.k * self.block_s * 1e9))
        blocks: list[tuple[int, SampleBlock]] = []
        all_truth: list[dict] = []
        for lane in self.lanes:
            idx = lane.lane.index
            all_truth.extend(truth_by.get(idx, []))
            for channel, samples, status in outputs_by.get(idx, []):
                seq = self._seq.get(channel, 0)
                self._seq[channel] = (seq + 1) & 0xFFFFFFFF
                blocks.append((idx, SampleBlock(channel, seq, t0_ns, self._period_ns[channel], samples, status)))
        self.k += 1
        return SiteStep(blocks, all_truth)

    def close(self) -> None:
        """Stop every worker (politely, then by force) and wait for it: no orphans."""
        for w in self._workers:
            try:
                w.conn.send("stop")
                for _ in range(w.credits):    # the blocks it rendered ahead: it may wait to send one
                    if not w.conn.poll(2.0):
                        break
                    w.conn.recv()
            except (OSError, ValueError, EOFError):
                pass
        for w in self._workers:
            w.process.join(2.0)
            if w.process.is_alive():
                w.process.terminate()
                w.process.join(2.0)
            if w.process.is_alive():
                w.process.kill()
                w.process.join(1.0)
            w.conn.close()
        self._workers = []

    def __enter__(self) -> ParallelSite:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_site(site: LoadedSite, duration_s: float = float("inf"), workers: int = 1) -> VirtualSite | ParallelSite:
    """The site of a run: in this process (``workers`` 1, today's path) or in worker processes."""
    if workers <= 1:
        return VirtualSite(site, duration_s=duration_s)
    return ParallelSite(site, duration_s=duration_s, workers=workers)


def close_site(vs: object) -> None:
    """End a site's workers, if it has any."""
    close = getattr(vs, "close", None)
    if callable(close):
        close()
