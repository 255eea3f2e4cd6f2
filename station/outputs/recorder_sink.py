"""The MCAP log as a sink: samples, sync reports, truth, control, records, diagnostics, calibration events
and log lines go to :class:`station.recorder.Recorder` in the order the driver hands them."""
from __future__ import annotations

from typing import Any

from protocols.payloads.sample_block import SampleBlock
from station.outputs.base import NullSink
from station.pipeline import Output
from station.recorder import Recorder


class RecorderSink(NullSink):
    """Writes to ``recorder``; ``close`` finishes the log (footer, index) exactly once."""

    def __init__(self, recorder: Recorder) -> None:
        self.recorder = recorder
        self._closed = False

    def on_block(self, lane: int, block: SampleBlock) -> None:
        self.recorder.block(lane, block)

    def on_truth(self, payload: bytes) -> None:
        self.recorder.truth(payload)

    def on_sync(self, payload: bytes) -> None:
        self.recorder.sync(payload)

    def on_control(self, kind: str, data: dict[str, Any], t_ns: int) -> None:
        self.recorder.control(kind, data, t_ns)

    def on_output(self, out: Output) -> None:
        for rec in out.records:
            self.recorder.record(rec)
        for doc in out.preselection:
            self.recorder.preselection(doc)
        for doc in out.calibration:
            self.recorder.calibration(doc)
        for doc in out.diagnostics:
            self.recorder.diagnostics(doc)
        for t_ns, level, msg in out.logs:
            self.recorder.text(t_ns, level, msg)

    def on_log(self, t_ns: int, level: str, message: str) -> None:
        self.recorder.text(t_ns, level, message)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.recorder.close()
