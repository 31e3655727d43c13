"""MAVLink 2 objects and a hardened receive-side frame parser.

Both processes pack with a :class:`MAVLink` object from ``pymavlink.dialects.v20.common``
(importing the v20 module directly gives MAVLink 2 framing without the ``MAVLINK20``
environment variable that ``mavutil`` needs) and receive through :class:`FrameParser`.

Behaviour of pymavlink that this module relies on (verified in tests/test_link.py for the
releases pyproject.toml allows, 2.4.38 to 2.4.50):

* ``MAVLink.parse_buffer`` is a loop around ``parse_char``: each call extends ``buf`` and
  decodes at most one frame; an incomplete frame stays in ``buf`` until more bytes come, so a
  frame split across two reads is reassembled.
* With ``robust_parsing`` no exception escapes: a run of bytes that are not a frame start
  comes back as one ``MAVLink_bad_data`` ("Bad prefix"), a frame with a wrong CRC or bad
  incompat flags as ``MAVLink_bad_data`` whose reason names it.
* A frame with a message id absent from the dialect comes back as ``MAVLink_unknown``
  (``get_msgId() == -2``, type ``UNKNOWN_<id>``) **without any CRC check**, because the
  CRC_EXTRA byte of an unknown message is not known.  It is not ``MAVLink_bad_data``.
* After a bad frame pymavlink skips the whole length the bad header claimed, so one stray
  0xFD in garbage can swallow the good frames that follow it (a single 0xFD byte before a
  frame is enough).  FrameParser rewinds and rescans from the byte after the false start
  instead (rate-limited against floods, see FrameParser).
* Signed frames (incompat flag 0x01) are accepted without verification while no signing
  key is set; the link does not use signing.
* ``buf`` is only reset when it is fully consumed: if every read ends inside a frame it grows
  without bound (measured: 74 kB after 1000 split HIL_SENSOR frames).  FrameParser compacts it
  after each feed, so at most one incomplete frame (< 280 bytes) is held between feeds.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Callable

from pymavlink.dialects.v20 import common as mavlink2

from .codec import decode_frame

log = logging.getLogger(__name__)

MAVLink = mavlink2.MAVLink
MAVLinkMessage = mavlink2.MAVLink_message

#: Largest MAVLink 2 frame: 10 header + 255 payload + 2 CRC + 13 signature bytes.
MAX_FRAME_BYTES = mavlink2.HEADER_LEN_V2 + 255 + 2 + mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN

_MARKERS = (mavlink2.PROTOCOL_MARKER_V1, mavlink2.PROTOCOL_MARKER_V2)
_ID_BAD_DATA = mavlink2.MAVLINK_MSG_ID_BAD_DATA
_ID_UNKNOWN = mavlink2.MAVLINK_MSG_ID_UNKNOWN


def _crc_step_terms() -> frozenset[int]:
    """All 256 values of the byte-dependent term of one X.25 (CRC-16/MCRF4XX) update.

    One update is ``crc' = (crc >> 8) ^ T(tmp)`` with ``tmp`` a bijection of the input byte,
    so a final CRC is reachable by *some* CRC_EXTRA byte iff ``crc' ^ (crc >> 8)`` is in this set.
    """
    terms = set()
    for tmp in range(256):
        terms.add(((tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF)
    return frozenset(terms)


_CRC_STEP_TERMS = _crc_step_terms()


def new_mavlink(system_id: int, component_id: int) -> MAVLink:
    """A MAVLink 2 packer/parser with our ids; robust parsing so bad input never raises."""
    for name, value in (("system_id", system_id), ("component_id", component_id)):
        if not 0 <= value <= 255:
            raise ValueError(f"{name} must be 0..255, got {value}")
    mav = MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    mav.robust_parsing = True
    return mav


def pack_message(mav: MAVLink, msg: MAVLinkMessage) -> bytes:
    """Pack ``msg`` as one MAVLink 2 frame and advance the sequence number.

    ``MAVLink_message.pack`` alone reuses ``mav.seq``; ``MAVLink.send`` would advance it but
    needs a file object, so we do its bookkeeping here.
    """
    frame = msg.pack(mav)
    mav.seq = (mav.seq + 1) & 0xFF
    mav.total_packets_sent += 1
    mav.total_bytes_sent += len(frame)
    return frame


def unknown_frame_crc_plausible(frame: bytes | bytearray) -> bool:
    """Whether a frame of unknown message id could have a correct CRC for *some* CRC_EXTRA.

    A genuine frame of a message outside our dialect always passes; random bytes pass with
    probability 1/256.  Used only to tell "peer speaks another dialect" from garbage.
    """
    if len(frame) < mavlink2.HEADER_LEN_V1 + 2 or frame[0] not in _MARKERS:
        return False
    sig_len = 0
    if frame[0] == mavlink2.PROTOCOL_MARKER_V2 and frame[2] & mavlink2.MAVLINK_IFLAG_SIGNED:
        sig_len = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN
    end = len(frame) - 2 - sig_len
    if end < 1:
        return False
    received = frame[end] | (frame[end + 1] << 8)
    state = mavlink2.x25crc(bytes(frame[1:end])).crc
    return (received ^ (state >> 8)) in _CRC_STEP_TERMS


@dataclass(frozen=True)
class LinkStats:
    """Counts of what a :class:`FrameParser` accepted and rejected (a snapshot)."""

    good: int = 0
    bad_crc: int = 0
    #: garbage runs, truncated or malformed frames, frames of unknown id with impossible CRC
    bad_data: int = 0
    #: well-formed frames of a message id outside the common dialect
    unknown_msgid: int = 0
    wrong_sysid: int = 0
    #: commands the caller refused (see link.hil.validate_actuator_controls)
    rejected_commands: int = 0

    @property
    def rejected(self) -> int:
        return self.bad_crc + self.bad_data + self.unknown_msgid + self.wrong_sysid + self.rejected_commands


_KINDS = ("bad_crc", "bad_data", "unknown_msgid", "wrong_sysid", "rejected_commands")


class FrameParser:
    """Receive side of one MAVLink stream: bytes in, good messages out, rejects counted.

    Use one parser per stream (TCP connection, UDP socket): it holds the tail of an
    incomplete frame between feeds.

    Clean frames of the HIL link's messages (HIL_SENSOR, HIL_ACTUATOR_CONTROLS, HIL_GPS,
    HIL_STATE_QUATERNION) at the head of a feed are decoded by :mod:`link.codec` into the same
    pymavlink message objects; every other byte goes through
    pymavlink, so the rejection rules below are unchanged.

    Rescanning after a false frame start costs ~5 us per start, so a flood of 0xFD bytes
    would cost ~300 ms per 64 kB where pymavlink's skip costs 1 ms.  Rescans are therefore
    rate-limited (token bucket, ``max_rescans_per_s``, far above any honest corruption);
    beyond it the parser falls back to pymavlink's skip for as long as the flood lasts.
    """

    def __init__(
        self,
        expected_sysid: int | None = None,
        *,
        name: str = "link",
        log_interval_s: float = 1.0,
        max_rescans_per_s: float = 2000.0,
        clock: Callable[[], float] = time.monotonic,
        signing_key: bytes | None = None,
    ) -> None:
        self._signing_key = signing_key
        self._mav = self._new_mav()
        self.expected_sysid = expected_sysid
        self.name = name
        self._log_interval_s = log_interval_s
        self._clock = clock
        self._good = 0
        self._counts = dict.fromkeys(_KINDS, 0)
        self._last_log_s: dict[str, float] = {}
        self._suppressed: dict[str, int] = dict.fromkeys(_KINDS, 0)
        self._rescan_rate_per_s = max_rescans_per_s
        self._rescan_tokens = max_rescans_per_s
        self._rescan_stamp_s = clock()
        self.rescans_skipped = 0

    def _new_mav(self) -> MAVLink:
        """The parser's MAVLink object. With a signing key (the ground-station link's
        ``--signing-key``) signatures are checked, and a frame that is unsigned or wrongly signed
        is still decoded, with ``get_signed()`` False, for the caller to refuse what it must
        (pymavlink counts them in ``signing``); a good signature's timestamp must be newer
        than the last of its stream (replays fail)."""
        mav = new_mavlink(0, 0)
        if self._signing_key is not None:
            mav.signing.secret_key = self._signing_key
            mav.signing.sign_outgoing = False
            mav.signing.allow_unsigned_callback = lambda _mav, _msg_id: True
        return mav

    @property
    def signing(self):
        """pymavlink's signing state of the parser (its counters), or None without a key."""
        return self._mav.signing if self._signing_key is not None else None

    @property
    def stats(self) -> LinkStats:
        return LinkStats(good=self._good, **self._counts)

    @property
    def pending_bytes(self) -> int:
        """Bytes of an incomplete frame held for the next feed (always < MAX_FRAME_BYTES)."""
        return len(self._mav.buf) - self._mav.buf_index

    def feed(self, data: bytes | bytearray | memoryview) -> list[MAVLinkMessage]:
        """Parse a whole buffer; return its good messages in order.  Never raises on any input.

        Same loop as ``MAVLink.parse_buffer`` (one ``parse_char`` with the data, then
        ``parse_char(b"")`` until nothing more decodes), written out so that a rejected frame
        can be rescanned before the bytes after it are parsed.
        """
        mav = self._mav
        good: list[MAVLinkMessage] = []
        expected = self.expected_sysid
        if len(mav.buf) == mav.buf_index:
            # Nothing pending: the HIL frames at the head of the data are decoded by
            # link.codec (7x faster); from the first frame it does not take on, pymavlink parses.
            start, end = 0, len(data)
            while start < end:
                msg = decode_frame(data, start, end)
                if msg is None:
                    break
                start += len(msg._msgbuf)
                if expected is None or msg._header.srcSystem == expected:
                    self._good += 1
                    good.append(msg)
                else:
                    self._reject("wrong_sysid", msg)
            if start == end:
                return good
            if start:
                data = data[start:]
        try:
            msg = mav.parse_char(data)
            while msg is not None:
                msg_id = msg.get_msgId()
                if msg_id >= 0:
                    if expected is None or msg.get_srcSystem() == expected:
                        self._good += 1
                        good.append(msg)
                    else:
                        self._reject("wrong_sysid", msg)
                else:
                    self._classify_and_resync(msg, msg_id)
                msg = mav.parse_char(b"")
        except Exception as exc:  # robust_parsing should make this unreachable; stay alive if not
            self._reject("bad_data", f"parser error {exc!r}; buffer dropped")
            self._mav = self._new_mav()
            return good
        if mav.buf_index:
            # pymavlink only resets buf when fully consumed; keep just the unparsed tail
            del mav.buf[: mav.buf_index]
            mav.buf_index = 0
        return good

    def flush_pending(self) -> int:
        """Drop an incomplete frame (e.g. at the end of a UDP datagram); return bytes dropped."""
        mav = self._mav
        dropped = len(mav.buf) - mav.buf_index
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2
        if dropped:
            self._reject("bad_data", f"{dropped} bytes of an incomplete frame dropped")
        return dropped

    def count_rejected_command(self, reason: str) -> None:
        """Count (and rate-limit the log of) a decoded message the caller refused."""
        self._reject("rejected_commands", reason)

    def _classify_and_resync(self, msg: MAVLinkMessage, msg_id: int) -> None:
        data = msg.get_msgbuf()
        if msg_id == _ID_UNKNOWN:
            kind = "unknown_msgid" if unknown_frame_crc_plausible(data) else "bad_data"
        elif msg_id == _ID_BAD_DATA and getattr(msg, "reason", "").startswith("invalid MAVLink CRC"):
            kind = "bad_crc"
        else:
            kind = "bad_data"
        self._reject(kind, msg)
        if len(data) > 1 and data[0] in _MARKERS:
            if self._take_rescan_token():
                self._rescan_after(data)
            else:
                self.rescans_skipped += 1
                self._log_limited("rescan_skipped", self.rescans_skipped, "flood of false frame starts")

    def _take_rescan_token(self) -> bool:
        now = self._clock()
        refill = (now - self._rescan_stamp_s) * self._rescan_rate_per_s
        self._rescan_tokens = min(self._rescan_rate_per_s, self._rescan_tokens + refill)
        self._rescan_stamp_s = now
        if self._rescan_tokens >= 1.0:
            self._rescan_tokens -= 1.0
            return True
        return False

    def _rescan_after(self, frame: bytearray) -> None:
        """Re-parse a rejected frame from its second byte: a false start must not swallow frames.

        A genuine unknown-id frame is rescanned too (its CRC cannot be verified); that only
        costs counts, since its payload will not pass another CRC check by chance (2^-16).
        """
        mav = self._mav
        n = len(frame)
        start = mav.buf_index - n
        if start >= 0 and mav.buf[start : mav.buf_index] == frame:
            mav.buf_index = start + 1  # the frame is still in buf just before the read index
        else:
            # pymavlink dropped buf because the frame was its last bytes
            mav.buf = bytearray(frame[1:]) + mav.buf[mav.buf_index :]
            mav.buf_index = 0
        mav.expected_length = mavlink2.HEADER_LEN_V1 + 2

    def _reject(self, kind: str, what: object) -> None:
        self._counts[kind] += 1
        self._log_limited(kind, self._counts[kind], what)

    def _log_limited(self, kind: str, total: int, what: object) -> None:
        """Log at most once per ``log_interval_s`` per kind: a hostile peer must not flood the log."""
        now = self._clock()
        last = self._last_log_s.get(kind)
        if last is not None and now - last < self._log_interval_s:
            self._suppressed[kind] = self._suppressed.get(kind, 0) + 1
            return
        suppressed = self._suppressed.get(kind, 0)
        self._suppressed[kind] = 0
        self._last_log_s[kind] = now
        log.warning(
            "%s: %s (total %d, %d not logged since last report): %s",
            self.name,
            kind,
            total,
            suppressed,
            _describe(what),
        )


def _describe(what: object) -> str:
    if isinstance(what, str):
        return what
    if isinstance(what, MAVLinkMessage):
        reason = getattr(what, "reason", None)
        text = f"{what.get_type()} from sysid {what.get_srcSystem()}" if reason is None else reason
        return text[:200]
    return repr(what)[:200]
