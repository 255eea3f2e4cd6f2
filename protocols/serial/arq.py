"""Short numbered frames and selective-repeat ARQ for sample boards on a noisy serial line.

Why: a whole block as one sentence (~1.4 kB for 0.1 s of a 5 kHz int16 channel) survives a line
with byte error rate ``p`` with probability ``(1 - p)^n``: 0.999^1400 = 25 %.  Real serial
links cut the data into short checksummed frames and repeat the ones that arrive damaged (HDLC's
selective reject, ISO/IEC 13239 and its LAPB use in ISO 7776; ZMODEM's ZRPOS does the same per
file offset).  Here (docs/hil.md, "Serial framing"):

* every message (a block, a sync report, a control notice: the body of a ``$WIMxx,...``
  sentence) is cut into fragments of at most :data:`FRAGMENT_CHARS` characters, each sent as one
  frame ``$WIMFR,<frame>,<i>,<n>,<chunk>*CCCC`` with a link-wide frame number (decimal, from 0,
  never wrapping), the fragment's index ``i`` of ``n``, and a CRC-16 (polynomial
  x^16 + x^12 + x^5 + 1, the CCITT polynomial of HDLC's frame check sequence; initial value
  FFFF, as four hex digits) over everything between ``$`` and ``*``; a 150-byte frame survives
  with 0.999^150 = 86 %;
* the receiver (the station) takes frames in order, keeps those after a gap in a bounded
  reorder buffer, and asks for the missing ones on the line's reverse direction:
  ``$WIMNK,<frame>[,<frame>...]*CCCC`` (selective reject), and acknowledges what it has in
  order with ``$WIMAK,<next>,<idle>,<seen>*CCCC`` (every :data:`ACK_EVERY` frames with idle 0,
  and with idle 1 whenever the line has been quiet for a read timeout; ``seen`` is one past the
  highest frame received);
* the sender (the board) keeps every unacknowledged frame in a bounded retransmit buffer,
  repeats a frame on its NAK, and repeats the frames the receiver has never seen (at or after
  ``seen``) when an idle ACK shows them overdue (:data:`RTO_S`: the last frames of a burst, whose loss no later frame
  reveals); the receiver repeats a NAK still unanswered after :data:`NAK_RETRY_S` (a NAK may
  be damaged too).  A full
  buffer blocks the sender (back-pressure) for up to ``block_s``; only then does it drop its
  oldest frames, counted (``give_ups``), and tells the receiver ``$WIMGU,<first frame held>``,
  so the receiver counts the lost message(s) and goes on rather than waiting for ever.

Both ends are plain objects: the caller feeds received lines in and writes out the bytes they
return (or the ``write`` callable they were given), so the protocol is tested without a line.
"""
from __future__ import annotations

import binascii
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

from protocols.errors import PayloadError

#: characters of a message per frame: a frame is then ~150 bytes on the line
FRAGMENT_CHARS = 128
#: frames the board may have unacknowledged (~38 kB, 2.3 s of a 5 kHz board): the sliding
#: window of HDLC / LAPB (its k).  It also bounds what is in flight on the line, so a repair
#: never waits behind seconds of data (a deeper pipe makes a damaged frame hold its board's
#: blocks back for longer than the station's merge waits for a source); a full window blocks
#: the sender (back-pressure)
SEND_WINDOW = 256
#: frames the station holds after a gap, waiting for the missing ones (> SEND_WINDOW: a board
#: with a larger window is still taken)
RECEIVE_WINDOW = 4096
#: the station acknowledges after this many frames taken in order (and when the line is idle)
ACK_EVERY = 32
#: a frame not acknowledged this long after it was (re)sent is sent again when an ACK shows it missing
RTO_S = 0.25
#: frames repeated at once on an overdue ACK
RTO_BURST = 16
#: a NAK of a still missing frame is repeated after the measured round trip (first NAK to
#: repair, so a repeat never shortens it) plus four deviations, as TCP's retransmission timer
#: (RFC 6298), doubled at every repeat of the same NAK (Karn's back-off); never sooner than this
NAK_RETRY_S = 0.25
#: ... and never later than this
NAK_RETRY_MAX_S = 5.0
#: a NAK older than this is repeated when the line is quiet (the read timeout of the station's
#: serial reader: a quiet line holds no repair in flight)
IDLE_S = 0.1
#: frame numbers per NAK line
NAK_MAX = 32

FRAME = "WIMFR"
ACK = "WIMAK"
NAK = "WIMNK"
GIVE_UP = "WIMGU"
ARQ_TAGS = (FRAME, ACK, NAK, GIVE_UP)


def crc16(body: bytes) -> int:
    """CRC-16 with the CCITT polynomial 0x1021, initial value 0xFFFF (binascii's C code)."""
    return binascii.crc_hqx(body, 0xFFFF)


def line(fields: list[str]) -> bytes:
    """``$<fields joined by ','>*CCCC<CR><LF>``."""
    body = ",".join(fields).encode("ascii")
    return b"$" + body + b"*%04X\r\n" % crc16(body)


def is_arq(line_: bytes) -> bool:
    """Whether ``line_`` is (or claims to be) a frame of this protocol."""
    return line_[1:6].decode("ascii", "replace") in ARQ_TAGS if line_.startswith(b"$") else False


def parse_line(raw: bytes) -> list[str]:
    """The fields of an ARQ line; PayloadError when it is damaged (CRC, shape)."""
    s = raw.strip(b"\r\n")
    if len(s) < 7 or s[:1] != b"$" or s[-5:-4] != b"*":
        raise PayloadError("serial frame: not a $...*CCCC frame")
    body, cs = s[1:-5], s[-4:]
    try:
        want = int(cs, 16)
    except ValueError:
        raise PayloadError("serial frame: checksum is not hex") from None
    if crc16(body) != want:      # one reason per kind of damage: the log's rate limit is per reason
        raise PayloadError("serial frame: CRC-16 mismatch")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise PayloadError("serial frame: not ASCII") from None
    tag = text[:5]
    if tag == FRAME:
        fields = text.split(",", 4)
        if len(fields) != 5:
            raise PayloadError(f"{FRAME}: {len(fields) - 1} fields, expected 4")
    else:
        fields = text.split(",")
    if fields[0] not in ARQ_TAGS:
        raise PayloadError(f"serial frame: unknown tag {fields[0]!r}")
    try:
        nums = [int(f) for f in (fields[1:4] if tag == FRAME else fields[1:])]
    except ValueError:
        raise PayloadError(f"{tag}: a frame number is not an integer") from None
    if any(n < 0 for n in nums) or not nums or (tag == FRAME and not 0 <= nums[1] < nums[2]):
        raise PayloadError(f"{tag}: numbers out of range")
    return fields


class ArqSender:
    """The board's end: ``send(body)`` frames a message; ``on_line`` takes the reverse traffic.

    ``write`` puts bytes on the line (the caller's lock makes it safe from two threads);
    ``clock`` is the wall clock of the retransmission timer (a transport timer, never data)."""

    def __init__(self, write: Callable[[bytes], object], *, window: int = SEND_WINDOW,
                 fragment_chars: int = FRAGMENT_CHARS, block_s: float = 60.0,
                 clock: Callable[[], float] = time.monotonic):
        self.write = write
        self.window = window
        self.fragment_chars = fragment_chars
        self.block_s = block_s
        self.clock = clock
        self.next = 0                                       # the next new frame number
        self.acked = 0                                      # every frame below this was acknowledged
        self.held: OrderedDict[int, tuple[bytes, float]] = OrderedDict()   # frame -> (bytes, last sent)
        self.stalled = False                                # the receiver let a whole block_s pass
        self.last_ack_at = clock()
        self._cond = threading.Condition()
        self.stats = {"messages": 0, "frames": 0, "retransmissions": 0, "naks": 0, "acks": 0,
                      "give_ups": 0, "waits": 0, "bad_reverse": 0}

    def send(self, body: str) -> None:
        """Frame one message body and write its frames (waiting while the buffer is full)."""
        n = max(1, -(-len(body) // self.fragment_chars))
        self.stats["messages"] += 1
        for i in range(n):
            chunk = body[i * self.fragment_chars:(i + 1) * self.fragment_chars]
            with self._cond:
                self._make_room()
                f = self.next
                self.next += 1
                data = line([FRAME, str(f), str(i), str(n), chunk])
                self.held[f] = (data, self.clock())
                self.stats["frames"] += 1
            self.write(data)

    def _make_room(self) -> None:
        """Back-pressure: wait for acknowledgements; after ``block_s``, give the oldest up.
        A receiver that stayed silent for a whole ``block_s`` is not waited for again until it
        acknowledges something (a dead station must not cost ``block_s`` per frame)."""
        if len(self.held) < self.window:
            return
        if not self.stalled:
            self.stats["waits"] += 1
            if not self._cond.wait_for(lambda: len(self.held) < self.window, self.block_s):
                self.stalled = True
        while len(self.held) >= self.window:
            self.held.popitem(last=False)
            self.stats["give_ups"] += 1

    def on_line(self, raw: bytes) -> None:
        """An ACK, NAK (or damaged line) from the receiver."""
        try:
            fields = parse_line(raw)
        except PayloadError:
            self.stats["bad_reverse"] += 1
            return
        nums = [int(x) for x in fields[1:]]
        out: list[bytes] = []
        with self._cond:
            now = self.clock()
            if fields[0] == ACK:
                self.stats["acks"] += 1
                self.stalled = False
                self.last_ack_at = now
                upto = min(nums[0], self.next)
                while self.held and next(iter(self.held)) < upto:
                    self.held.popitem(last=False)
                self.acked = max(self.acked, upto)
                self._cond.notify_all()
                idle = len(nums) > 2 and nums[1] == 1
                seen = nums[2] if idle else self.next        # the gaps below are the NAKs' job
                tail = [f for f in self.held if f >= seen][:RTO_BURST] if seen < self.next else []
                for f in tail:                               # overdue on a quiet line: the tail
                    data, sent = self.held[f]
                    if now - sent >= RTO_S:
                        out.append(self._resend(f, data, now))
            elif fields[0] == NAK:
                for f in nums:
                    self.stats["naks"] += 1
                    held = self.held.get(f)
                    if held is not None:
                        out.append(self._resend(f, held[0], now))
                    elif f < self.next and f >= self.acked:       # given up: say where we stand
                        first = next(iter(self.held)) if self.held else self.next
                        out.append(line([GIVE_UP, str(first)]))
        for data in out:
            self.write(data)

    def _resend(self, f: int, data: bytes, now: float) -> bytes:
        self.held[f] = (data, now)
        self.stats["retransmissions"] += 1
        return data

    def drain(self, timeout_s: float, silent_s: float = 2.0) -> bool:
        """Wait until every frame is acknowledged (the end of a run); False on timeout, or as
        soon as the receiver has acknowledged nothing for ``silent_s`` (it idles with an ACK
        every read timeout while it is there)."""
        end = self.clock() + timeout_s
        with self._cond:
            while self.held:
                now = self.clock()
                if now >= end or now - self.last_ack_at > silent_s:
                    return False
                self._cond.wait(min(0.1, end - now))
            return True

    @property
    def unacked(self) -> int:
        return len(self.held)


#: a frame the sender gave up, in the receiver's buffer
_LOST = (-1, 0, "")


@dataclass
class _Gap:
    nak_at: float         # when it was last asked for
    first_at: float       # when it was first asked for
    asked: int = 1


class ArqReceiver:
    """The station's end: ``on_line`` takes a frame line and returns the message bodies now
    complete, in order; ``idle`` is called when the line is quiet.  Replies (ACK/NAK) go to
    ``write``; a failing write is counted, never raised (the data path must go on)."""

    def __init__(self, write: Callable[[bytes], object], *, window: int = RECEIVE_WINDOW,
                 clock: Callable[[], float] = time.monotonic):
        self.write = write
        self.window = window
        self.clock = clock
        self.next = 0                                      # the next frame to take in order
        self.buffer: dict[int, tuple[int, int, str]] = {}  # frames after a gap: f -> (i, n, chunk)
        self.gaps: dict[int, _Gap] = {}                    # missing frames asked for
        self.parts: list[str] = []
        self.parts_n = 0
        self._since_ack = 0
        self._lost_run: set[int] = set()
        self.seen = 0                                      # one past the highest frame received
        self.srtt: float | None = None
        self.rttvar = 0.0
        self.retry_s = NAK_RETRY_S
        self.stats = {"frames": 0, "recovered_frames": 0, "duplicate_frames": 0, "naks_sent": 0,
                      "acks_sent": 0, "given_up_frames": 0, "lost_messages": 0, "overrun_frames": 0,
                      "reply_errors": 0}

    def on_line(self, fields: list[str]) -> list[str]:
        """A parsed frame (:func:`parse_line`); the message bodies it completes."""
        if fields[0] == GIVE_UP:
            return self._give_up(int(fields[1]))
        if fields[0] != FRAME:
            return []
        f, i, n, chunk = int(fields[1]), int(fields[2]), int(fields[3]), fields[4]
        self.stats["frames"] += 1
        if f < self.next or f in self.buffer:
            self.stats["duplicate_frames"] += 1
            return []
        gap = self.gaps.pop(f, None)
        if gap is not None:
            self.stats["recovered_frames"] += 1
            self._rtt(self.clock() - gap.first_at)     # from the first NAK: never too short
        if f >= self.next + self.window:
            self.stats["overrun_frames"] += 1       # beyond what we hold: NAKed again later
            return []
        self.buffer[f] = (i, n, chunk)
        self.seen = max(self.seen, f + 1)
        if f > self.next:
            now = self.clock()
            new = [g for g in range(self.next, f) if g not in self.buffer and g not in self.gaps]
            for g in new:
                self.gaps[g] = _Gap(now, now)
            self._nak(new)
        return self._take()

    def _take(self) -> list[str]:
        out: list[str] = []
        while self.next in self.buffer:
            i, n, chunk = self.buffer.pop(self.next)
            self.next += 1
            self._since_ack += 1
            if i < 0:                       # given up by the sender
                if self.next - 1 not in self._lost_run:
                    self.stats["lost_messages"] += 1
                self._lost_run = {self.next}
                self.parts = []
                continue
            if i == 0:
                if self.parts:
                    self.stats["lost_messages"] += 1
                self.parts, self.parts_n = [], n
            elif i != len(self.parts) or n != self.parts_n:    # a message whose start was given up
                self.parts = []
                continue
            self.parts.append(chunk)
            if len(self.parts) == self.parts_n:
                out.append("".join(self.parts))
                self.parts = []
        if self._since_ack >= ACK_EVERY:
            self._ack()
        return out

    def _give_up(self, first: int) -> list[str]:
        """The sender holds nothing before ``first``: the frames still missing there are lost
        (each run of them costs the message(s) it cut, counted in ``lost_messages``)."""
        lost = [g for g in range(self.next, min(first, self.next + self.window)) if g not in self.buffer]
        self.stats["given_up_frames"] += len(lost)
        for g in lost:
            self.gaps.pop(g, None)
            self.buffer[g] = _LOST
        return self._take()

    def _rtt(self, sample: float) -> None:
        """RFC 6298's smoothed round trip and its deviation, from one NAK-to-repair time."""
        if self.srtt is None:
            self.srtt, self.rttvar = sample, sample / 2
        else:
            self.rttvar = 0.75 * self.rttvar + 0.25 * abs(self.srtt - sample)
            self.srtt = 0.875 * self.srtt + 0.125 * sample
        self.retry_s = min(max(NAK_RETRY_S, self.srtt + 4 * self.rttvar), NAK_RETRY_MAX_S)

    def idle(self) -> None:
        """The line has been quiet for a read timeout: nothing is in flight, so a repair not
        here by now was lost (damaged, or its NAK was): ask again at once, and acknowledge."""
        if self.gaps:
            now = self.clock()
            again = sorted(g for g, gap in self.gaps.items() if now - gap.nak_at >= IDLE_S)
            for g in again:
                self.gaps[g].nak_at = now
                self.gaps[g].asked += 1
            self._nak(again)
        if self.stats["frames"]:
            self._ack(idle=True)

    def tick(self) -> None:
        """Repeat the NAKs whose repair is overdue (a NAK, or its repair, may be damaged too)."""
        if self.gaps:
            now = self.clock()
            again = [g for g, gap in self.gaps.items()       # backing off per repeat (Karn)
                     if now - gap.nak_at >= min(self.retry_s * 2 ** (gap.asked - 1), NAK_RETRY_MAX_S)]
            for g in again:
                self.gaps[g].nak_at = now
                self.gaps[g].asked += 1
            self._nak(sorted(again))

    def _nak(self, frames: list[int]) -> None:
        for k in range(0, len(frames), NAK_MAX):
            part = frames[k:k + NAK_MAX]
            self.stats["naks_sent"] += len(part)
            self._reply(line([NAK, *map(str, part)]))

    def _ack(self, idle: bool = False) -> None:
        self._since_ack = 0
        self.stats["acks_sent"] += 1
        self._reply(line([ACK, str(self.next), "1" if idle else "0", str(self.seen)]))

    def _reply(self, data: bytes) -> None:
        try:
            self.write(data)
        except Exception:  # noqa: BLE001 - a dead reverse line must not stop the data path
            self.stats["reply_errors"] += 1
