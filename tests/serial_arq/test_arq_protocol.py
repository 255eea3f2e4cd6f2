"""Selective-repeat ARQ over short frames (protocols/serial/arq.py), without a line: both ends
joined by an in-memory channel that corrupts bytes, on a fake clock."""
from __future__ import annotations

import numpy as np

from protocols.errors import PayloadError
from protocols.serial import arq


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def noisy(rate: float, seed: int):
    rng = np.random.default_rng(seed)

    def corrupt(data: bytes) -> bytes:
        buf = np.frombuffer(data, np.uint8).copy()
        hit = rng.random(buf.size) < rate
        buf[hit] ^= (1 << rng.integers(0, 8, int(hit.sum()))).astype(np.uint8)
        return buf.tobytes()
    return corrupt


class Link:
    """Sender -> receiver and back, each direction a FIFO of lines through its own noise (one
    thread: the window is wide enough that the sender never waits)."""

    def __init__(self, rate: float, *, window: int = 4096, block_s: float = 60.0) -> None:
        self.clock = Clock()
        self.fwd: list[bytes] = []
        self.back: list[bytes] = []
        down, up = noisy(rate, 1), noisy(rate, 2)
        self.tx = arq.ArqSender(lambda b: self.fwd.append(down(b)), window=window, block_s=block_s,
                                clock=self.clock)
        self.rx = arq.ArqReceiver(lambda b: self.back.append(up(b)), clock=self.clock)
        self.got: list[str] = []
        self.bad = 0

    def pump(self) -> None:
        """Deliver everything in flight, both ways (the receiver sees line by line)."""
        while self.fwd or self.back:
            fwd, self.fwd = self.fwd, []
            for ln in fwd:
                try:
                    fields = arq.parse_line(ln)
                except PayloadError:
                    self.bad += 1
                    continue
                self.got += self.rx.on_line(fields)
                self.rx.tick()
            back, self.back = self.back, []
            for ln in back:
                self.tx.on_line(ln)

    def settle(self, rounds: int = 200) -> None:
        """The line goes quiet: idle ACKs and repeated NAKs until everything is through."""
        for _ in range(rounds):
            if not self.tx.unacked:
                return
            self.clock.t += 0.3
            self.rx.idle()
            self.pump()


def messages(n: int, seed: int = 0) -> list[str]:
    rng = np.random.default_rng(seed)
    alphabet = np.array(list("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/,="))
    return [f"WIMBK,1,{''.join(rng.choice(alphabet, int(rng.integers(1, 1500))))}" for _ in range(n)]


def test_a_clean_line_delivers_every_message_in_order_without_repeats() -> None:
    link = Link(0.0)
    sent = messages(50)
    for m in sent:
        link.tx.send(m)
        link.pump()
    link.settle()
    assert link.got == sent
    assert link.tx.stats["retransmissions"] == 0 and link.rx.stats["naks_sent"] == 0
    assert link.tx.unacked == 0 and link.bad == 0


def test_one_in_a_thousand_bytes_corrupted_both_ways_loses_nothing() -> None:
    link = Link(0.001)
    sent = messages(300)
    for m in sent:
        link.tx.send(m)
        link.pump()
    link.settle()
    assert link.got == sent                                   # complete, in order, bit-exact
    assert link.bad > 20                                      # damaged frames were seen and dropped
    assert link.tx.stats["retransmissions"] >= link.rx.stats["recovered_frames"] > 20
    assert link.tx.stats["give_ups"] == 0 and link.rx.stats["lost_messages"] == 0


def test_the_last_frames_lost_are_repeated_when_the_line_goes_quiet() -> None:
    link = Link(0.0)
    link.tx.send("WIMCT,eos," + "x" * 300)          # three frames, none arrives
    link.fwd.clear()
    link.tx.send("WIMCT,eos,again")                 # arrives: its number shows the gap
    link.fwd[-1:] = []                              # ... no: lost as well; nothing reveals the gap
    link.rx.on_line(arq.parse_line(arq.line([arq.FRAME, "0", "0", "3", "WIMCT,eos," + "x" * 118])))
    link.settle()
    assert link.got == ["WIMCT,eos," + "x" * 300, "WIMCT,eos,again"]
    assert link.tx.stats["retransmissions"] >= 3


def test_a_full_buffer_blocks_then_gives_up_counted_and_the_receiver_goes_on() -> None:
    """Back-pressure first (block_s); only then the oldest frames are dropped, counted, and a
    NAK for one of them is answered with a give-up so the receiver does not wait for ever."""
    link = Link(0.0, window=8, block_s=0.0)
    first = "WIMBK,1," + "a" * 500               # 5 frames, lost on the line
    link.tx.send(first)
    link.fwd.clear()
    later = ["WIMBK,1," + "b" * 100, "WIMBK,1," + "c" * 700]
    for m in later:
        link.tx.send(m)                          # the window of 8 overflows: the oldest go
    assert link.tx.stats["give_ups"] >= 1 and link.tx.stats["waits"] >= 1
    link.pump()
    link.settle()
    assert link.got == later                     # the first is lost, the others come whole
    assert link.rx.stats["given_up_frames"] == link.tx.stats["give_ups"] == 3
    assert link.rx.stats["lost_messages"] == 1


def test_damaged_frames_are_refused() -> None:
    good = arq.line([arq.FRAME, "7", "0", "1", "WIMBK,1,QUJD"])
    assert arq.parse_line(good)[1:4] == ["7", "0", "1"]
    for bad in (good.replace(b"QUJD", b"QUJE"), good[:-3], b"$WIMFR,7,0*0000\r\n",
                arq.line([arq.FRAME, "7", "2", "1", "x"]), arq.line([arq.FRAME, "-1", "0", "1", "x"])):
        try:
            arq.parse_line(bad)
        except PayloadError:
            continue
        raise AssertionError(f"{bad!r} accepted")
