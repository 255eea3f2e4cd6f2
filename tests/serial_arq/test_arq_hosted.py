"""ARQ over the emulator's hosted serial ports (socket:// and rfc2217://) with 0.1 % of the
board's bytes corrupted: every block arrives, bit-exact and in order; damage is counted."""
from __future__ import annotations

import time

import pytest

from protocols.payloads.events import BlockEvent, ControlEvent, Event
from protocols.serial.link import SerialSource, open_sink
from protocols.transport import TransportContext
from sim_hw.serial_noise import NoisyPort
from tests.serial_arq.lines import blocks, free_port


@pytest.mark.parametrize("scheme", ["socket", "rfc2217"])
def test_noisy_hosted_line_delivers_every_block_and_counts_the_damage(scheme: str) -> None:
    url = f"{scheme}://127.0.0.1:{free_port()}"
    sink = open_sink(url, TransportContext("demo"))
    sink.port = noisy = NoisyPort(sink.port, 0.001, seed=5)   # type: ignore[assignment]
    src = SerialSource(url, "demo")
    got: list[Event] = []
    src.start(got.append)
    sent = blocks(80)
    try:
        for b in sent:
            sink.send_block(1, b)
        sink.send_control("eos", {"last_seq": {"L1-A-left": 79}})
        end = time.monotonic() + 30
        while time.monotonic() < end and not any(isinstance(e, ControlEvent) for e in got):
            time.sleep(0.01)
        assert sink.arq is not None and sink.arq.drain(10)
    finally:
        src.close()
        sink.close()
    received = [e.block for e in got if isinstance(e, BlockEvent)]
    assert received == sent                                       # all, in order, bit-exact
    assert noisy.corrupted > 30 and src.stats["bad_frames"] > 10 and noisy.reverse_bytes > 0
    assert sink.stats["retransmissions"] >= src.stats["recovered_frames"] > 10
    assert src.stats["lost_messages"] == src.stats["given_up_frames"] == sink.stats["give_ups"] == 0
