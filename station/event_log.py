"""Events of the station process for ``/wim/log``, rate-limited by reason.

The log should tell an operator what happened — start and stop, ends of stream, rejected
control messages, lost links and peers — without letting a flood of one kind bury the rest or
grow the log without bound.  Limits count by *reason* (a fixed word such as
``control_rejected``), never by a key an attacker can vary: the first :data:`FIRST_N` events of
a reason are logged, then one in :data:`EVERY_N`, and every event is counted.
"""
from __future__ import annotations

from collections import deque
from collections.abc import Callable

FIRST_N = 10
#: the pipeline's lines (faults raised and cleared, gaps, rejections, lane notes) get more
PIPELINE_FIRST_N = 50
EVERY_N = 1000
#: distinct reasons tracked; further ones share one counter (the vocabulary is small)
MAX_REASONS = 64
#: lines waiting to be written (drained after every event)
MAX_PENDING = 256


class EventLog:
    """Collects log lines by reason; ``drain()`` hands them to the sinks."""

    def __init__(self, now_ns: Callable[[], int]):
        self._now_ns = now_ns
        self.counts: dict[str, int] = {}
        self.suppressed = 0
        self.overflow = 0
        self._pending: deque[tuple[int, str, str]] = deque()

    def add(self, reason: str, level: str, message: str, *, once: bool = False) -> bool:
        """Count one event of ``reason``; queue its line unless rate-limited (``once``: only
        the first of this reason is logged).  True if the line will be written."""
        if reason not in self.counts and len(self.counts) >= MAX_REASONS:
            reason = "other"
        n = self.counts.get(reason, 0) + 1
        self.counts[reason] = n
        logged = n == 1 if once else (n <= FIRST_N or n % EVERY_N == 0)
        if not logged:
            self.suppressed += 1
            return False
        if len(self._pending) >= MAX_PENDING:
            self.overflow += 1
            return False
        suffix = f" (#{n})" if n > 1 else ""
        self._pending.append((self._now_ns(), level, message + suffix))
        return True

    def admit(self, reason: str) -> bool:
        """Count one line of ``reason`` that someone else writes (the pipeline's); True unless
        rate-limited."""
        if reason not in self.counts and len(self.counts) >= MAX_REASONS:
            reason = "other"
        n = self.counts.get(reason, 0) + 1
        self.counts[reason] = n
        if n <= PIPELINE_FIRST_N or n % EVERY_N == 0:
            return True
        self.suppressed += 1
        return False

    @property
    def pending(self) -> bool:
        """Are lines waiting (the driver asks after every event; usually none are)?"""
        return bool(self._pending)

    def drain(self) -> list[tuple[int, str, str]]:
        out = list(self._pending)
        self._pending.clear()
        return out

    def stats(self) -> dict[str, object]:
        return {"by_reason": dict(self.counts), "suppressed": self.suppressed, "overflow": self.overflow}


#: the reasons of the pipeline's log lines, by how each kind of line starts or what it says
_PIPELINE_REASONS = (
    ("sensor fault cleared:", "fault cleared"),
    ("sensor fault:", "fault raised"),
    ("rejected on ", "payload rejected"),    # station/ingest/rejections.py's lines
    ("block(s) lost", "gap"),
    ("not weighed", "axle not weighed"),
)


def pipeline_reason(message: str) -> str:
    """The reason a pipeline log line is counted under (a fixed word, never a key or a
    channel name, so varying keys cannot defeat the limit)."""
    for marker, reason in _PIPELINE_REASONS:
        if message.startswith(marker) or marker in message:
            return reason
    return "pipeline"
