"""What the serial tests share: a free loopback port, and sample blocks of one channel."""
from __future__ import annotations

import socket

import numpy as np

from protocols.payloads.sample_block import SampleBlock


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def blocks(n: int) -> list[SampleBlock]:
    rng = np.random.default_rng(3)
    return [SampleBlock("L1-A-left", k, 1_780_300_800_000_000_000 + k * 100_000_000, 200_000,
                        rng.integers(-2000, 30000, 500).astype(np.int16)) for k in range(n)]
