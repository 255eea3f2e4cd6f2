"""Frame codec driven by ``wim.dbc`` through cantools.

Every frame is encoded and decoded by cantools from the DBC, sample fragments included (a
fragment's 61 payload bytes are eight unsigned signals ``Payload0..7``).  At load the codec
checks the DBC against the identifier plan (:mod:`protocols.can.ids`): same identifiers, names,
lengths and frame formats, E2E fields where the small frames need them, fragment payload
signals tiling bytes 3..63.  A DBC edited out of step with the code therefore stops every
program at start instead of mis-decoding frames later.

Decoding never trusts a frame: unknown or extended identifiers, a frame format (classic/FD) or
length other than the DBC's, a failed E2E CRC, a value outside its signal's range or choices
all raise :class:`~protocols.errors.PayloadError` with a reason naming the frame.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cantools

from protocols.errors import PayloadError

from . import e2e
from .ids import KINDS, FrameKind, ParsedId, all_frame_ids, message_name, parse_frame_id

DBC_PATH = Path(__file__).with_name("wim.dbc")
_FRAGMENT_KINDS = {"SampleFragment", "SimTransfer"}


@dataclass(frozen=True)
class Decoded:
    """A decoded small frame."""

    name: str                 # DBC message name, e.g. "Heartbeat_N03"
    kind: str                 # plan kind, e.g. "Heartbeat"
    node: int
    signals: dict[str, Any]   # physical values; Crc and Counter included


class Codec:
    """cantools database plus the plan checks and E2E handling of this project."""

    def __init__(self, path: str | Path = DBC_PATH):
        self.path = Path(path)
        db = cantools.database.load_file(str(self.path), strict=True)
        if not isinstance(db, cantools.database.can.Database):
            raise RuntimeError(f"{self.path}: not a CAN database")
        self.db = db
        self._messages: dict[int, Any] = {}
        self._fragments: dict[int, Any] = {}     # fragment identifiers -> message: the hot path of decode_fragment
        self._verify()

    # ------------------------------------------------------------------ load-time checks
    def _verify(self) -> None:
        planned = set(all_frame_ids())
        in_dbc = {m.frame_id for m in self.db.messages}
        if planned != in_dbc:
            extra = sorted(in_dbc - planned)[:5]
            missing = sorted(planned - in_dbc)[:5]
            raise RuntimeError(f"{self.path}: identifiers out of step with protocols/can/ids.py "
                               f"(missing {[hex(i) for i in missing]}, extra {[hex(i) for i in extra]})")
        for fid in planned:
            p = parse_frame_id(fid)
            assert p is not None
            m = self.db.get_message_by_frame_id(fid)
            want = message_name(fid)
            if m.name != want or m.length != p.kind.length or bool(m.is_fd) != p.kind.fd or m.is_extended_frame:
                raise RuntimeError(f"{self.path}: message 0x{fid:03X} is {m.name} ({m.length} bytes, fd={m.is_fd}); "
                                   f"the plan wants {want} ({p.kind.length} bytes, fd={p.kind.fd})")
            sig = {s.name: s for s in m.signals}
            if p.kind.name in _FRAGMENT_KINDS:
                self._verify_fragment(m, sig)
            elif p.kind.e2e:
                for name, start, length in (("Crc", 0, 8), ("Counter", 8, 4)):
                    s = sig.get(name)
                    if s is None or s.start != start or s.length != length or s.byte_order != "little_endian":
                        raise RuntimeError(f"{self.path}: {m.name} needs {name} at bit {start}, {length} bits")
            self._messages[fid] = m
            if p.kind.name in _FRAGMENT_KINDS:
                self._fragments[fid] = m

    def _verify_fragment(self, m: Any, sig: dict[str, Any]) -> None:
        layout = [("Xfer", 0, 8), ("Frag", 8, 16)]
        bit = 24
        i = 0
        while bit < 512:
            length = min(64, 512 - bit)
            layout.append((f"Payload{i}", bit, length))
            bit += length
            i += 1
        for name, start, length in layout:
            s = sig.get(name)
            if (s is None or s.start != start or s.length != length or s.is_signed
                    or s.byte_order != "little_endian" or s.scale != 1 or s.offset != 0):
                raise RuntimeError(f"{self.path}: {m.name} needs unsigned little-endian {name} at bit {start}, {length} bits")
        self._payload_sizes = [(f"Payload{k}", (ln // 8)) for k, (_, _, ln) in enumerate(layout[2:])]

    # ------------------------------------------------------------------ small frames
    def encode(self, frame_id: int, signals: dict[str, Any], counter: int) -> bytes:
        """Encode a small frame: physical signal values, Counter and Crc filled in here."""
        m = self._messages.get(frame_id)
        if m is None:
            raise PayloadError(f"frame 0x{frame_id:03X}: not in the DBC")
        values = {s.name: 0 for s in m.signals}
        values.update(signals)
        p = parse_frame_id(frame_id)
        if p is not None and not p.kind.e2e:        # a CANopen object: its own layout, no E2E bytes
            return bytes(m.encode(values, strict=True))
        values["Counter"] = counter & 0xF
        values["Crc"] = 0
        data = bytearray(m.encode(values, strict=True))
        return bytes(e2e.seal(frame_id, data))

    def decode(self, frame_id: int, data: bytes | bytearray, *, is_fd: bool = False,
               is_extended: bool = False) -> Decoded:
        """Decode and check a small frame (not a fragment)."""
        p, m = self._lookup(frame_id, data, is_fd, is_extended)
        if p.kind.name in _FRAGMENT_KINDS:
            raise PayloadError(f"{m.name}: a fragment, decode it with decode_fragment")
        if p.kind.e2e and not e2e.check(frame_id, data):
            raise PayloadError(f"{m.name}: E2E CRC mismatch")
        values = m.decode(bytes(data), decode_choices=False)
        for s in m.signals:
            v = values[s.name]
            if s.choices and int(v) not in s.choices:
                raise PayloadError(f"{m.name}: {s.name} = {v} is not one of its choices")
            if (s.minimum is not None and v < s.minimum - 1e-9) or (s.maximum is not None and v > s.maximum + 1e-9):
                raise PayloadError(f"{m.name}: {s.name} = {v} outside [{s.minimum}, {s.maximum}]")
        return Decoded(m.name, p.kind.name, p.node, dict(values))

    # ------------------------------------------------------------------ fragments
    def encode_fragment(self, frame_id: int, fragment: bytes) -> bytes:
        """A 64-byte fragment (see :mod:`protocols.can.transfer`) encoded through its DBC signals."""
        m = self._messages.get(frame_id)
        if m is None or len(fragment) != m.length:
            raise PayloadError(f"fragment for 0x{frame_id:03X}: bad identifier or length {len(fragment)}")
        values = {"Xfer": fragment[0], "Frag": fragment[1] | fragment[2] << 8}
        off = 3
        for name, size in self._payload_sizes:
            values[name] = int.from_bytes(fragment[off:off + size], "little")
            off += size
        # strict range checks skipped: every value was cut from the bytes, so it fits its signal
        return bytes(m.encode(values, scaling=False, strict=False))

    def decode_fragment(self, frame_id: int, data: bytes | bytearray, *, is_fd: bool = True,
                        is_extended: bool = False) -> tuple[int, int, bytes]:
        """(xfer, frag, 61 payload bytes) of a fragment frame, decoded by cantools."""
        m = None if is_extended or not is_fd else self._fragments.get(frame_id)
        if m is None or len(data) != m.length:       # not a well-formed fragment: say exactly why
            p, m = self._lookup(frame_id, data, is_fd, is_extended)
            if p.kind.name not in _FRAGMENT_KINDS:
                raise PayloadError(f"{m.name}: not a fragment")
        v = m.decode(data if type(data) is bytes else bytes(data), decode_choices=False, scaling=False)
        chunk = b"".join([v[name].to_bytes(size, "little") for name, size in self._payload_sizes])
        return int(v["Xfer"]), int(v["Frag"]), chunk

    # ------------------------------------------------------------------ helpers
    def _lookup(self, frame_id: int, data: bytes | bytearray, is_fd: bool, is_extended: bool
                ) -> tuple[ParsedId, Any]:
        p = parse_frame_id(frame_id, is_extended)
        if p is None:
            raise PayloadError(f"frame {'extended ' if is_extended else ''}0x{frame_id:X}: not in the CAN plan")
        m = self._messages[frame_id]
        if bool(is_fd) != bool(m.is_fd):
            raise PayloadError(f"{m.name}: {'CAN FD' if is_fd else 'classic'} frame, the DBC says "
                               f"{'CAN FD' if m.is_fd else 'classic'}")
        if len(data) != m.length:
            raise PayloadError(f"{m.name}: {len(data)} bytes, the DBC says {m.length}")
        return p, m

    def kind(self, frame_id: int) -> FrameKind | None:
        p = parse_frame_id(frame_id)
        return p.kind if p else None


@functools.lru_cache(maxsize=4)
def load_codec(path: str | None = None) -> Codec:
    """The codec of ``path`` (default: the shipped ``wim.dbc``), parsed once per process."""
    return Codec(path or DBC_PATH)


__all__ = ["Codec", "Decoded", "load_codec", "DBC_PATH", "KINDS"]
