"""The one loop that feeds a Station: events in, end of stream, outputs to sinks.

Every way of running the station — the station process, a replay, an in-process run, a
calibration campaign — goes through :class:`StationDriver`, so the order "log the input →
handle it → hand the output to every sink → end the run when the stream has ended" exists once.

End of stream.  Every source ends with its own notice: zenoh with the emulator's (every
channel's last sequence number), each CAN bus with one after its last frame, an in-process run
or a replay with one after its last block.  The run is over once every source that delivered
anything has ended and, if a source whose notice may overtake its blocks (zenoh: other keys)
carried blocks, the announced last blocks are all in.  The merged notice is what the station
handles and the log records, once, where it acts.  A caller whose input stops without a
notice (a truncated log, an idle timeout, a signal, a lost peer or link) calls :meth:`end`.

Control messages are validated before they act (:mod:`protocols.payloads.control` for the
schema, :class:`~station.control_guard.ControlGuard` for what is plausible in this run); a bad
one is rejected, counted per reason in the diagnostics and logged once per reason.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from protocols.clock_sync import STREAM as SYNC_STREAM
from protocols.payloads.control import EndOfStream, LinkDown
from protocols.payloads.events import BlockEvent, ControlEvent, Event, JsonEvent, RejectEvent
from station.control_guard import ControlGuard
from station.event_log import EventLog, pipeline_reason
from station.ingest.stream_tracker import SEQ_MOD
from station.outputs.base import OutputSink
from station.pipeline import Output, Station

#: the source name of in-process runs, replays and campaigns (one ordered source)
LOCAL = "local"

#: why a run ended, and whether that is a failure (the process exits non-zero)
END_OK = frozenset({"eos", "input_ended", "idle_timeout"})


@dataclass
class EndState:
    """How the run ended: ``reason`` (see END_OK), ``detail`` (one line for the operator)."""

    reason: str = ""
    detail: str = ""

    @property
    def ok(self) -> bool:
        return self.reason in END_OK


class EndOfStreamGate:
    """The end-of-stream notices of every source, and when together they end the run."""

    def __init__(self, sources: Sequence[str], ordered: Iterable[str]):
        self.sources = list(sources)
        self.ordered = set(ordered)     # sources whose end of stream follows all their data
        self.active: set[str] = set()   # sources that delivered anything (added by reader threads)
        self.carried: set[str] = set()  # ... that delivered sample blocks
        self.ended: dict[str, EndOfStream] = {}

    def saw(self, source: str, ev: Event) -> None:
        """Called as an event leaves a source (before any queue): what the source has sent."""
        self.active.add(source)
        if isinstance(ev, BlockEvent):
            self.carried.add(source)

    def add(self, source: str, eos: EndOfStream) -> None:
        self.ended[source] = eos

    @property
    def pending(self) -> bool:
        return bool(self.ended)

    def merged(self) -> dict[str, Any]:
        """The one notice the station handles: every source's last sequence numbers, the
        latest end time (when any source gave one), the sources that ended."""
        last: dict[str, int] = {}
        ends = []
        for src in sorted(self.ended):
            e = self.ended[src]
            last.update(e.last_seq)
            if e.end_ns is not None:
                ends.append(e.end_ns)
        data: dict[str, Any] = {"last_seq": last, "sources": sorted(self.ended)}
        if ends:
            data["end_ns"] = max(ends)
        return data

    def ready(self, station: Station) -> bool:
        active, carried = set(self.active), list(self.carried)     # copies: reader threads add to them
        if not self.ended or not active <= set(self.ended):
            return False
        if all(s in self.ordered for s in carried):
            return True
        return all_delivered(station, self.merged()["last_seq"])


def all_delivered(station: Station, last_seq: dict[str, int]) -> bool:
    """Have all channels delivered up to the last sequence number announced at end of stream?"""
    for ch, seq in last_seq.items():
        st = station.channels.get(ch)
        if st is None:
            continue
        if st.tracker.expected is None or (st.tracker.expected - 1) % SEQ_MOD != seq:
            return False
    return True


@dataclass
class DriverCounts:
    events: int = 0
    blocks: int = 0
    records: int = 0
    controls_accepted: int = 0
    controls_rejected: int = 0
    by_kind: dict[str, int] = field(default_factory=dict)


class StationDriver:
    """Feeds ``station`` and hands everything to ``sinks`` (in order: the log first).

    ``sources``: the source names events come from (default: one, :data:`LOCAL`);
    ``ordered``: those whose end of stream follows all their data; ``eos_channels``: per
    source, the channels its end of stream must name (default: every channel of the site for
    each source); ``link_sources``: the sources that may report ``link_down`` (transports
    raise it inside the station; a network message cannot).
    """

    def __init__(self, station: Station, sinks: Sequence[OutputSink], *,
                 sources: Sequence[str] = (LOCAL,), ordered: Iterable[str] = (LOCAL,),
                 eos_channels: dict[str, set[str]] | None = None,
                 link_sources: Iterable[str] = (LOCAL,)):
        self.station = station
        self.sinks = list(sinks)
        self.gate = EndOfStreamGate(sources, ordered)
        self.counts = DriverCounts()
        self.events = EventLog(self._now_ns)
        every = set(station.channels)
        self.guard = ControlGuard(station, self.events,
                                  {s: set((eos_channels or {}).get(s, every)) for s in sources},
                                  set(link_sources))
        station.add_transport_stats("control", self.guard.stats)
        station.add_transport_stats("station_events", self.events.stats)
        self.end_state = EndState()
        self._closed = False

    def add_link(self, source: str) -> None:
        """``source`` delivers its end of stream after all its data, and is a link of the
        station's own (a CAN bus, a serial line) that may report ``link_down``."""
        self.gate.ordered.add(source)
        self.guard.link_sources.add(source)

    # -- feeding ----------------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.station.finished

    def _now_ns(self) -> int:
        """Site time of the latest data (events of the station process are stamped with it:
        no wall clock in what the station writes)."""
        t = self.station._latest_s
        return int(t * 1e9) if t > 0 else self.station.site.config.start_ns

    def feed(self, ev: Event, source: str = LOCAL) -> bool:
        """One event from ``source``; True once the run has finished."""
        if self.station.finished:
            return True
        self.counts.events += 1
        self.gate.saw(source, ev)
        if isinstance(ev, BlockEvent):
            self.counts.blocks += 1
            if self.station.knows(ev.lane, ev.block.channel):   # unknown channels: counted, not logged
                for s in self.sinks:
                    s.on_block(ev.lane, ev.block)
            self._emit(self.station.handle(ev))
        elif isinstance(ev, JsonEvent):
            if ev.stream == "truth":
                for s in self.sinks:
                    s.on_truth(ev.payload)
            elif ev.stream == SYNC_STREAM:        # an input that changes the output: logged in order
                for s in self.sinks:
                    s.on_sync(ev.payload)
            self._emit(self.station.handle(ev))
        elif isinstance(ev, RejectEvent):
            self._emit(self.station.handle(ev))
        elif isinstance(ev, ControlEvent):
            self._control(ev, source)
        self._flush_events()
        if not self.station.finished and self.gate.pending and self.gate.ready(self.station):
            self._end_of_stream()
        return self.station.finished

    def run(self, events: Iterable[Event], source: str = LOCAL, *, consume_all: bool = False) -> EndState:
        """Feed every event of ``events`` (one source) until the run finishes (``consume_all``:
        read the iterator to its end even then, e.g. a replay still collects the records
        logged after the end of stream); a stream that stops without an end of stream is
        finished as it stands."""
        for ev in events:
            if self.feed(ev, source) and not consume_all:
                break
        if not self.station.finished:
            self.end("input_ended", "the input ended without an end-of-stream notice")
        return self.end_state

    def _control(self, ev: ControlEvent, source: str) -> None:
        msg = self.guard.check(ev.kind, ev.data, source)
        if msg is None:
            self.counts.controls_rejected += 1
            return
        self.counts.controls_accepted += 1
        self.counts.by_kind[ev.kind] = self.counts.by_kind.get(ev.kind, 0) + 1
        if isinstance(msg, EndOfStream):
            self.gate.add(source, msg)
            self.events.add("eos", "info", f"end of stream from {source}")
        elif isinstance(msg, LinkDown):
            if source in self.gate.ended:
                self.events.add("link_closed", "info", f"{source} closed after its end of stream")
                return
            detail = f"link down on {source}: {msg.error or 'no detail'}"
            self.mark("link_down", "error", detail, source=source, error=msg.error)
            self.end("link_down", detail)

    def _end_of_stream(self) -> None:
        data = self.gate.merged()
        t_ns = int(data.get("end_ns", self._now_ns()))
        for s in self.sinks:
            s.on_control("eos", data, t_ns)
        self._emit(self.station.handle(ControlEvent("eos", data)))
        self.end_state = EndState("eos", f"end of stream from {', '.join(data['sources'])}")
        self._flush_events()

    def poll(self) -> bool:
        """Re-check the end of stream (after a source went idle); True once finished."""
        if not self.station.finished and self.gate.pending and self.gate.ready(self.station):
            self._end_of_stream()
        return self.station.finished

    def end(self, reason: str, detail: str = "") -> None:
        """Finish now: with the end-of-stream notices received so far, or without any (the
        lanes are closed as they stand).  ``reason`` says why (EndState)."""
        if self.station.finished:
            return
        if self.gate.pending:
            self._end_of_stream()
        else:
            self._emit(self.station.finish())
        self.end_state = EndState(reason, detail)
        self._flush_events()

    # -- output -----------------------------------------------------------------------------
    def _emit(self, out: Output) -> None:
        self.counts.records += len(out.records)
        if not (out.records or out.diagnostics or out.logs or out.calibration):
            return
        if out.logs:          # rate-limited by reason, counted in the diagnostics
            out.logs = [ln for ln in out.logs if self.events.admit(pipeline_reason(ln[2]))]
        for doc in out.calibration:
            self.events.add("calibration", "info", calibration_line(doc))
        for s in self.sinks:
            s.on_output(out)

    def mark(self, event: str, level: str, message: str, **detail: Any) -> None:
        """A marker of the station process: a diagnostics document carrying ``event`` (in the
        log, on zenoh) and a log line, both stamped with the latest data time."""
        t_ns = self._now_ns()
        doc = self.station.diagnostics(t_ns * 1e-9)
        doc["event"] = {"kind": event, "message": message, **detail}
        self._emit(Output(diagnostics=[doc], logs=[(t_ns, level, message)]))

    def log(self, event: str, level: str, message: str) -> None:
        """A line on ``/wim/log`` for an event of the station process, rate-limited by reason."""
        self.events.add(event, level, message)
        self._flush_events()

    def _flush_events(self) -> None:
        if not self.events.pending:      # the usual case after a block: nothing to hand on
            return
        for t_ns, level, msg in self.events.drain():
            for s in self.sinks:
                s.on_log(t_ns, level, msg)

    def close(self) -> list[str]:
        """Close every sink (each once, in order: the log first), even if one fails; returns
        the errors, one line each."""
        errors: list[str] = []
        if self._closed:
            return errors
        self._closed = True
        for s in self.sinks:
            try:
                s.close()
            except Exception as exc:  # noqa: BLE001 - one sink's failure must not keep the others open
                errors.append(f"closing {type(s).__name__}: {type(exc).__name__}: {exc}")
        return errors


def calibration_line(doc: dict[str, Any]) -> str:
    """One line for a calibration event (``/wim/calibration`` has the whole document)."""
    kind = doc.get("kind", "change")
    where = f" lane {doc['lane']}" if "lane" in doc else ""
    version = f" version {doc['version']}" if doc.get("version") is not None else ""
    return f"calibration {kind}{where}{version} (source {doc.get('source', '?')})"
