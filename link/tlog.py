"""Telemetry log (.tlog) writer: every MAVLink frame, both directions, with a timestamp.

Format (what QGroundControl, MAVProxy and ``mavlogdump.py`` read): for each frame an 8-byte
big-endian unsigned timestamp in microseconds followed by the raw frame bytes.  pymavlink's
``setup_logfile`` writes nothing on UDP links, hence this writer.

Readers: ``mavutil.mavlink_connection(path)`` takes the timestamp as UNIX time in seconds
(``msg._timestamp``) and the low two bits of it as a link id; after a bad frame it rescans
for a timestamp within 3 days of the last good one.  Pass wall-clock µs for logs meant for
ground-station tools, simulated µs for logs meant for analysis; keep one choice per file.
"""

from __future__ import annotations

import logging
import os
import struct
import time
from typing import BinaryIO, Callable

from .mav import MAVLinkMessage

log = logging.getLogger(__name__)

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Append-only .tlog writer.

    Data is handed to the OS (``flush``) after ``flush_every_n`` frames or when the oldest
    unflushed frame is ``flush_interval_s`` old, checked on each write and on
    :meth:`flush_if_due` (call it from an idle loop), and always on close; a killed process
    loses at most that much.  ``fsync`` on close is optional (power loss, not process death).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        append: bool = False,
        flush_interval_s: float = 0.5,
        flush_every_n: int = 200,
        fsync_on_close: bool = False,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = os.fspath(path)
        self._file: BinaryIO | None = open(self.path, "ab" if append else "wb")
        self._flush_interval_s = flush_interval_s
        self._flush_every_n = max(1, flush_every_n)
        self._fsync_on_close = fsync_on_close
        self._clock = clock
        self._unflushed = 0
        self._oldest_unflushed_s = 0.0
        self.frames_written = 0

    def write(self, frame: bytes | bytearray | MAVLinkMessage, time_usec: int) -> None:
        """Log one frame (raw bytes as sent/received, or a decoded message) at ``time_usec``."""
        if self._file is None:
            raise ValueError(f"tlog {self.path} is closed")
        if not 0 <= time_usec < 2**64:
            raise ValueError(f"time_usec {time_usec} does not fit the 8-byte tlog stamp")
        data = frame.get_msgbuf() if isinstance(frame, MAVLinkMessage) else frame
        self._file.write(_STAMP.pack(time_usec) + data)  # one write: record stays contiguous
        self.frames_written += 1
        self._unflushed += 1
        if self._unflushed == 1:
            self._oldest_unflushed_s = self._clock()
        if self._unflushed >= self._flush_every_n:
            self.flush()
        elif self._clock() - self._oldest_unflushed_s >= self._flush_interval_s:
            self.flush()

    def flush_if_due(self) -> None:
        """Flush if the oldest unflushed frame is older than the flush interval."""
        if self._unflushed and self._clock() - self._oldest_unflushed_s >= self._flush_interval_s:
            self.flush()

    def flush(self) -> None:
        if self._file is not None and self._unflushed:
            self._file.flush()
            self._unflushed = 0

    @property
    def closed(self) -> bool:
        return self._file is None

    def close(self) -> None:
        """Flush and close; idempotent."""
        if self._file is None:
            return
        file, self._file = self._file, None
        try:
            file.flush()
            if self._fsync_on_close:
                os.fsync(file.fileno())
        finally:
            file.close()
        log.debug("tlog %s closed after %d frames", self.path, self.frames_written)

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
