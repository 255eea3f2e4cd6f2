"""The output sink interface: everything a station produces goes to sinks through these calls.

One driver (:mod:`station.driver`) feeds a :class:`~station.pipeline.Station` and hands what
comes in and out to every sink of the run, in one order: the MCAP log, the zenoh publishers,
the console, a roadside display, and whatever a live view or a back office adds.  A sink sees

- ``on_block(lane, block)``: a sample block as it enters the pipeline (the log keeps the raw
  samples, enough to replay),
- ``on_truth(payload)``: a ground-truth document, verbatim (the station never interprets it),
- ``on_sync(payload)``: a board's clock-sync report, as it enters the pipeline (an input that
  changes the output: the log keeps it among the blocks so a replay consumes it in order),
- ``on_control(kind, data, t_ns)``: a control notice the station acted on (the merged end of
  stream; a replay reads it back),
- ``on_output(out)``: what the pipeline produced for one event (records, diagnostics, log
  lines, calibration events),
- ``on_log(t_ns, level, message)``: an event of the station process itself (start, stop, a
  rejected control message, a lost link or peer), already rate-limited by the driver,
- ``close()``: the run is over; release what the sink holds.  Called once, even after an error.

The interface is kept small and stable on purpose: other branches write sinks against it.
:class:`NullSink` gives every call a no-op, so a sink implements only what it needs.
"""
from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

from protocols.payloads.sample_block import SampleBlock
from station.pipeline import Output


@runtime_checkable
class OutputSink(Protocol):
    """Where the station's inputs worth keeping and its outputs go (see the module docstring)."""

    def on_block(self, lane: int, block: SampleBlock) -> None: ...

    def on_truth(self, payload: bytes) -> None: ...

    def on_sync(self, payload: bytes) -> None: ...

    def on_control(self, kind: str, data: dict[str, Any], t_ns: int) -> None: ...

    def on_output(self, out: Output) -> None: ...

    def on_log(self, t_ns: int, level: str, message: str) -> None: ...

    def close(self) -> None: ...


class NullSink:
    """Every sink call as a no-op: subclass and override what the sink cares about."""

    def on_block(self, lane: int, block: SampleBlock) -> None:
        return None

    def on_truth(self, payload: bytes) -> None:
        return None

    def on_sync(self, payload: bytes) -> None:
        return None

    def on_control(self, kind: str, data: dict[str, Any], t_ns: int) -> None:
        return None

    def on_output(self, out: Output) -> None:
        return None

    def on_log(self, t_ns: int, level: str, message: str) -> None:
        return None

    def close(self) -> None:
        return None
