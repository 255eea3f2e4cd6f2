"""Sync reports in the log (``/wim/sync``): what the station consumed, so a replay can consume it again.

The station is a deterministic function of its inputs, and with ``[station.sync] mode = "on"``
the sync reports are inputs: they map every block's stamp and move the lockstep horizon of
:mod:`station.sync.mapper`.  So the log keeps each report at the place the station consumed it
among the sample blocks (the driver hands both to the log in that order), and a replay feeds
them back in file order.  A report is logged verbatim when it is JSON (so any MCAP viewer reads
it); one that is not (the station counts it as rejected) is kept as ``{"invalid_payload":
base64}``, so a replay rejects the same bytes for the same reason.
"""
from __future__ import annotations

import base64
import binascii
import json
from typing import Any

INVALID = "invalid_payload"


def encode_report(payload: bytes) -> bytes:
    """The bytes to log for a received report ``payload``."""
    try:
        doc = json.loads(payload)
    except (ValueError, RecursionError):
        doc = None
    if isinstance(doc, dict) and INVALID not in doc:
        return payload
    return json.dumps({INVALID: base64.b64encode(payload).decode()}, separators=(",", ":")).encode()


def decode_report(msg: Any) -> bytes | None:
    """The report bytes the station received, from a logged ``/wim/sync`` message (as the
    reader decoded it); None for a message this module did not write."""
    if not isinstance(msg, dict):
        return None
    if INVALID in msg:
        try:
            return base64.b64decode(str(msg[INVALID]), validate=True)
        except (binascii.Error, ValueError):
            return None
    return json.dumps(msg, separators=(",", ":")).encode()
