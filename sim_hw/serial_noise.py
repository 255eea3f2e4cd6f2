"""Line noise on an emulated serial link: a fraction of the bytes written arrive corrupted.

``[sim.links] serial_byte_error_rate`` (the truth; 0 by default): every byte written by a board
on a serial transport is, independently with that probability, replaced by a byte with one
random bit flipped (a binary-symmetric channel per byte: the simplest model of impulse noise on
an RS-232/RS-485 line, docs/hil.md).  The same rate hits what the station sends back (its ACKs
and NAKs, protocols/serial/arq.py) when the port hands those over (``on_receive``).  Seeded, one
generator per direction, so a line's noise is repeatable (how many bytes cross it depends on
the repairs).  The station must reject each damaged frame, count it, and lose nothing else.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from protocols.sensors.base import Strict


class LinksSim(Strict):
    serial_byte_error_rate: float = Field(default=0.0, ge=0, le=0.1,
                                          description="fraction of bytes on serial links corrupted (one bit flipped)")


def _flip(data: bytes, rate: float, rng: np.random.Generator) -> tuple[bytes, int]:
    """``data`` with each byte, with probability ``rate``, one random bit flipped; the count."""
    buf = np.frombuffer(data, dtype=np.uint8).copy()
    hit = np.flatnonzero(rng.random(buf.size) < rate)
    if hit.size:
        buf[hit] ^= (1 << rng.integers(0, 8, hit.size)).astype(np.uint8)
    return buf.tobytes(), int(hit.size)


class NoisyPort:
    """Wraps a port's ``write``: corrupts bytes at ``rate``; counts what it did."""

    def __init__(self, port: Any, rate: float, seed: int):
        self.port = port
        self.rate = rate
        self.rng, back = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
        self.bytes = 0
        self.corrupted = 0
        self.reverse_bytes = 0
        self.reverse_corrupted = 0
        inner = getattr(port, "on_receive", None)
        if inner is not None:                 # the reverse direction, through its own generator
            def receive(data: bytes) -> None:
                out, hits = _flip(data, self.rate, back)
                self.reverse_bytes += len(data)
                self.reverse_corrupted += hits
                inner(out)
            port.on_receive = receive

    def write(self, data: bytes) -> int:
        out, hits = _flip(data, self.rate, self.rng)
        self.bytes += len(data)
        self.corrupted += hits
        return int(self.port.write(out))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.port, name)
