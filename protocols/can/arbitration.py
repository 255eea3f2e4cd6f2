"""Arbitration: when each frame actually gets the bus.

CAN is a non-preemptive fixed-priority bus: when the bus goes idle, every node with a frame
waiting starts sending and the lowest identifier wins; a frame that has started is never
interrupted.  So a frame waits for the frame on the bus (blocking) and then for every
higher-priority frame that is ready, and at high load the low-priority frames' latency grows.

Two tools:

* :class:`BusScheduler` simulates this in site time: emulated boards submit frames with the
  time they are ready (a block is ready when its last sample is taken) and get back each
  frame's start and end of transmission.  The CAN sink stamps frames with the end time, so
  the latency is visible in the received (and logged) timestamps.
* :func:`response_times` is the classic worst-case response-time analysis (Tindell 1994, with
  Davis et al. 2007's blocking term) for a set of periodic flows.

Frame durations use worst-case stuffing (:mod:`protocols.can.busload`): conservative.
"""
from __future__ import annotations

import heapq
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from .busload import FrameFlow, frame_bits

T = TypeVar("T")


@dataclass(frozen=True)
class Sent(Generic[T]):
    item: T
    frame_id: int
    ready_ns: int
    start_ns: int
    end_ns: int

    @property
    def latency_ns(self) -> int:
        """Ready to end of transmission (what a receiver sees)."""
        return self.end_ns - self.ready_ns


class BusScheduler(Generic[T]):
    """Non-preemptive priority arbitration on one bus, in simulated nanoseconds.

    ``submit`` queues frames; ``release(horizon_ns)`` returns the frames whose start time lies
    before ``horizon_ns``, in bus order.  A frame starting at ``s`` can only lose arbitration to
    frames ready by ``s``, so if every frame ready before ``horizon_ns`` has been submitted, the
    released frames' times are final.  ``release()`` without a horizon sends everything.
    """

    def __init__(self, bitrate: int, data_bitrate: int):
        self.bitrate = bitrate
        self.data_bitrate = data_bitrate
        self.free_at_ns = 0
        self._waiting: list[tuple[int, int, int, int, Any]] = []   # (ready, seq, id, dur, item)
        self._ready: list[tuple[int, int, int, int, Any]] = []     # (id, seq, ready, dur, item)
        self._seq = itertools.count()
        self._dur: dict[tuple[int, bool, bool, bool], int] = {}
        self.busy_ns = 0

    def duration_ns(self, payload: int, fd: bool, brs: bool = True, extended: bool = False) -> int:
        key = (payload, fd, brs and fd, extended)
        d = self._dur.get(key)
        if d is None:
            bits = frame_bits(payload, fd=fd, brs=brs and fd, extended=extended)
            d = self._dur[key] = int(round(bits.seconds(self.bitrate, self.data_bitrate) * 1e9))
        return d

    def submit(self, ready_ns: int, frame_id: int, payload: int, fd: bool, item: T, *,
               brs: bool = True, extended: bool = False, then: Callable[[Sent[T]], None] | None = None) -> None:
        """Queue a frame ready at ``ready_ns``.  ``then`` is called with the frame's :class:`Sent`
        as soon as its place on the bus is known, inside ``release``: it may submit frames that
        depend on that time (a time master's stamp of its SYNC), which then arbitrate normally."""
        # arbitration compares the 11 base-id bits first; a standard frame beats an extended one
        # with the same base id (its RTR/SRR position is dominant), hence the key below
        key = (frame_id >> 18 << 1 | 1) if extended else (frame_id << 1)
        heapq.heappush(self._waiting, (ready_ns, next(self._seq), key,
                                       self.duration_ns(payload, fd, brs, extended), (frame_id, item, then)))

    @property
    def pending(self) -> int:
        return len(self._waiting) + len(self._ready)

    def release(self, horizon_ns: int | None = None) -> list[Sent[T]]:
        out: list[Sent[T]] = []
        while self._waiting or self._ready:
            t = self.free_at_ns
            if not self._ready:
                t = max(t, self._waiting[0][0])      # bus idle until the next frame is ready
            if horizon_ns is not None and t >= horizon_ns:
                break
            # frames move to the ready heap only when a transmission starts at t, so every
            # frame in it was ready by a start time <= free_at_ns
            while self._waiting and self._waiting[0][0] <= t:
                ready, seq, key, dur, item = heapq.heappop(self._waiting)
                heapq.heappush(self._ready, (key, seq, ready, dur, item))
            key, seq, ready, dur, (frame_id, item, then) = heapq.heappop(self._ready)
            end = t + dur
            self.free_at_ns = end
            self.busy_ns += dur
            sent = Sent(item, frame_id, ready, t, end)
            out.append(sent)
            if then is not None:
                then(sent)
        return out


@dataclass(frozen=True)
class Response:
    flow: FrameFlow
    frame_time_s: float
    worst_s: float | None      # None: does not converge within the flow's period (unschedulable)


def response_times(flows: list[FrameFlow], bitrate: int, data_bitrate: int) -> list[Response]:
    """Worst-case time from release to the end of the last frame of each flow's burst.

    ``R = w + C``, ``w = B + (burst - 1) C + sum over higher-priority flows of
    ceil((w + tau) / T_j) burst_j C_j``; ``B`` is the longest lower-priority frame, ``tau`` one bit.
    """
    tau = 1.0 / bitrate
    c = {id(f): f.frame_time(bitrate, data_bitrate) for f in flows}
    out = []
    for f in flows:
        period = f.burst / f.rate_hz
        hp = [g for g in flows if g.frame_id < f.frame_id]
        lp = [g for g in flows if g.frame_id > f.frame_id]
        blocking = max((c[id(g)] for g in lp), default=0.0)
        w = blocking + (f.burst - 1) * c[id(f)]
        worst: float | None = None
        for _ in range(1000):
            nxt = blocking + (f.burst - 1) * c[id(f)] + sum(
                math.ceil((w + tau) / (g.burst / g.rate_hz)) * g.burst * c[id(g)] for g in hp)
            if nxt + c[id(f)] > period:
                break
            if abs(nxt - w) < 1e-12:
                worst = nxt + c[id(f)]
                break
            w = nxt
        out.append(Response(f, c[id(f)], worst))
    return out
