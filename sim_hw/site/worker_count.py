"""How many emulator worker processes a run asks for (``--workers N|auto``).

Kept apart from :mod:`sim_hw.site.workers` so the command line checks the value (exit 2 naming
it) without importing the site model (scipy: seconds)."""
from __future__ import annotations

import os

from protocols.errors import ConfigError


def parse_workers(text: str | int) -> int:
    """``N`` (>= 1) or ``"auto"`` (the cores this process may use); a bad value is a
    :class:`ConfigError` naming it."""
    if isinstance(text, str) and text.strip().lower() == "auto":
        return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1), 1)
    try:
        n = int(text)
    except (TypeError, ValueError):
        raise ConfigError(f"workers {text!r}: a whole number >= 1 or 'auto'") from None
    if n < 1 or n > 256:
        raise ConfigError(f"workers {text!r}: a whole number from 1 to 256 or 'auto'")
    return n
