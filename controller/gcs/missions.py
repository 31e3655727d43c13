"""The mission protocol (MAVLink devguide ``en/services/mission.md``): upload, download, clear.

The vehicle stores a mission (MAV_MISSION_TYPE_MISSION) and persists it to a JSON file, read
back at start; it does not fly it yet (AUTO is refused). Fences and rally points are not
stored: their requests are answered MAV_MISSION_UNSUPPORTED, and AUTOPILOT_VERSION does not
claim MISSION_FENCE / MISSION_RALLY, so QGroundControl does not ask.

Upload (GCS -> vehicle): MISSION_COUNT, then the vehicle requests each item in order with
MISSION_REQUEST_INT and the GCS answers MISSION_ITEM_INT (MISSION_ITEM too, its degrees turned
into degE7); an item out of order is dropped and the expected one requested again; a missing
one is requested again every ``ITEM_RETRY_S`` up to ``ITEM_RETRIES`` times, then the upload is
abandoned (MISSION_ACK OPERATION_CANCELLED and a STATUSTEXT) and the previous mission kept; an
invalid item ends it with the MISSION_ACK naming the field (the previous mission kept); the
last item's MISSION_ACK ACCEPTED stores the mission. One upload at a time: another partner's
MISSION_COUNT meanwhile gets MISSION_ACK DENIED; the same partner's restarts it.
Download: MISSION_REQUEST_LIST -> MISSION_COUNT; each MISSION_REQUEST_INT (or MISSION_REQUEST)
-> MISSION_ITEM_INT. Clear: MISSION_CLEAR_ALL -> MISSION_ACK.
"""

from __future__ import annotations

import json
import logging
import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from controller.gcs import px4

log = logging.getLogger(__name__)

MAX_ITEMS = 500
ITEM_RETRY_S = 0.5       # QGC's own retry is 250 ms, MAVProxy's 2 s: between them
ITEM_RETRIES = 5

FRAME_MISSION = 2
#: the frames an item may be in: global ones (lat/lon degE7) and MAV_FRAME_MISSION (no position)
GLOBAL_FRAMES = (0, 3, 5, 6, 10, 11)


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT as stored (x, y degE7 in a global frame)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float


def check_item(item: MissionItem) -> int | None:
    """The MAV_MISSION_RESULT that refuses ``item`` (None: it is valid). NaN in params 1-4
    means 'unused / default' (common.xml) and is accepted; an infinity is not."""
    if item.frame not in GLOBAL_FRAMES and item.frame != FRAME_MISSION:
        return px4.MISSION_UNSUPPORTED_FRAME
    for k, p in enumerate((item.param1, item.param2, item.param3, item.param4)):
        if math.isinf(p):
            return px4.MISSION_INVALID_PARAM1 + k
    if item.frame in GLOBAL_FRAMES:
        if not -900_000_000 <= item.x <= 900_000_000:
            return px4.MISSION_INVALID_PARAM1 + 4
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return px4.MISSION_INVALID_PARAM1 + 5
        if not math.isfinite(item.z):
            return px4.MISSION_INVALID_PARAM1 + 6
    return None


def item_of(msg: Any) -> MissionItem:
    """A MISSION_ITEM_INT or MISSION_ITEM as stored (MISSION_ITEM's degrees to degE7)."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":
        if msg.frame in GLOBAL_FRAMES:
            x = int(round(x * 1e7)) if math.isfinite(x) else 2**31 - 1
            y = int(round(y * 1e7)) if math.isfinite(y) else 2**31 - 1
        else:
            x = int(x) if math.isfinite(x) else 0
            y = int(y) if math.isfinite(y) else 0
    return MissionItem(msg.seq, msg.frame, msg.command, msg.current, msg.autocontinue,
                       float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                       int(x), int(y), float(msg.z))


@dataclass
class _Upload:
    partner: Any            # the client
    count: int
    items: list
    asked_s: float
    retries: int = 0


class Missions:
    """The protocol's vehicle side. ``send(client, frame)``, ``say(severity, text)``."""

    def __init__(self, mav: Any, path: Path | None, send: Callable[[Any, bytes], None],
                 say: Callable[[int, str], None], clock: Callable[[], float]) -> None:
        self.mav = mav
        self.path = path
        self._send = send
        self._say = say
        self._clock = clock
        self.items: list[MissionItem] = []
        self._upload: _Upload | None = None
        self.abandoned = 0
        if path is not None:
            self._load(path)

    def _pack(self, msg: Any) -> bytes:
        from link.mav import pack_message
        return pack_message(self.mav, msg)

    def _ack(self, client: Any, result: int, mission_type: int = px4.MISSION_TYPE_MISSION) -> None:
        self._send(client, self._pack(self.mav.mission_ack_encode(
            client.system_id or 0, client.component_id or 0, result, mission_type)))

    # --- incoming ----------------------------------------------------------------------------
    def handle(self, client: Any, msg: Any, may_write: bool) -> None:
        """One mission message; ``may_write`` False refuses writes (signing)."""
        kind = msg.get_type()
        mission_type = getattr(msg, "mission_type", 0)
        if kind in ("MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_ITEM_INT", "MISSION_ITEM",
                    "MISSION_SET_CURRENT") and not may_write:
            self._ack(client, px4.MISSION_DENIED, mission_type)
            return
        if kind == "MISSION_ACK":
            u = self._upload
            if u is not None and u.partner is client and msg.type != px4.MISSION_ACCEPTED:
                self._upload = None
                self._say(px4.SEVERITY_WARNING, "mission upload cancelled by the ground station: "
                          "the previous mission kept")
            return
        if kind == "MISSION_CLEAR_ALL":
            if mission_type not in (px4.MISSION_TYPE_MISSION, px4.MISSION_TYPE_ALL):
                self._ack(client, px4.MISSION_UNSUPPORTED, mission_type)
                return
            self.items = []
            self._upload = None
            self._save()
            self._ack(client, px4.MISSION_ACCEPTED, mission_type)
            return
        if mission_type != px4.MISSION_TYPE_MISSION:
            self._ack(client, px4.MISSION_UNSUPPORTED, mission_type)
            return
        if kind == "MISSION_REQUEST_LIST":
            self._send(client, self._pack(self.mav.mission_count_encode(
                client.system_id or 0, client.component_id or 0, len(self.items), mission_type)))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            if not 0 <= msg.seq < len(self.items):
                self._ack(client, px4.MISSION_INVALID_SEQUENCE)
                return
            it = self.items[msg.seq]
            self._send(client, self._pack(self.mav.mission_item_int_encode(
                client.system_id or 0, client.component_id or 0, it.seq, it.frame, it.command,
                it.current, it.autocontinue, it.param1, it.param2, it.param3, it.param4, it.x,
                it.y, it.z, mission_type)))
        elif kind == "MISSION_COUNT":
            self._count(client, msg.count)
        elif kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(client, msg)
        elif kind == "MISSION_SET_CURRENT":
            pass   # nothing is flown yet: the current item is always the first

    def _count(self, client: Any, count: int) -> None:
        u = self._upload
        if u is not None and u.partner is not client:
            self._ack(client, px4.MISSION_DENIED)   # another upload is on its way
            return
        if count == 0:
            self._upload = None
            self.items = []
            self._save()
            self._ack(client, px4.MISSION_ACCEPTED)
            return
        if count > MAX_ITEMS:
            self._ack(client, px4.MISSION_NO_SPACE)
            return
        self._upload = _Upload(client, count, [], self._clock())
        self._request(0)

    def _request(self, seq: int) -> None:
        u = self._upload
        u.asked_s = self._clock()
        self._send(u.partner, self._pack(self.mav.mission_request_int_encode(
            u.partner.system_id or 0, u.partner.component_id or 0, seq, px4.MISSION_TYPE_MISSION)))

    def _item(self, client: Any, msg: Any) -> None:
        u = self._upload
        if u is None or u.partner is not client:
            return   # not uploading: a stray or late item
        expected = len(u.items)
        if msg.seq != expected:
            self._request(expected)   # out of order: dropped, the expected one asked again
            return
        item = item_of(msg)
        why = check_item(item)
        if why is not None:
            self._upload = None
            self._ack(client, why)
            self._say(px4.SEVERITY_WARNING, f"mission item {item.seq} refused (MAV_MISSION_RESULT "
                      f"{why}): the previous mission kept")
            return
        u.items.append(item)
        u.retries = 0
        if len(u.items) < u.count:
            self._request(len(u.items))
            return
        self.items = u.items
        self._upload = None
        self._save()
        self._ack(client, px4.MISSION_ACCEPTED)
        self._say(px4.SEVERITY_INFO, f"mission of {len(self.items)} items stored (flying a "
                  "mission is the next step)")

    # --- timers ------------------------------------------------------------------------------
    def tick(self) -> None:
        """Ask again for a missing item, or abandon the upload after ITEM_RETRIES."""
        u = self._upload
        if u is None or self._clock() - u.asked_s < ITEM_RETRY_S:
            return
        if u.retries >= ITEM_RETRIES:
            self._upload = None
            self.abandoned += 1
            self._ack(u.partner, px4.MISSION_OPERATION_CANCELLED)
            self._say(px4.SEVERITY_WARNING, f"mission upload abandoned at item {len(u.items)} of "
                      f"{u.count} (no answer to {ITEM_RETRIES} requests): the previous mission kept")
            return
        u.retries += 1
        self._request(len(u.items))

    def forget(self, client: Any) -> None:
        """A client that went away: its upload too."""
        if self._upload is not None and self._upload.partner is client:
            self._upload = None

    # --- the file ----------------------------------------------------------------------------
    def _save(self) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"mission": [asdict(i) for i in self.items]}, indent=1)
        fd, tmp = tempfile.mkstemp(dir=self.path.parent, prefix=self.path.name, suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text + "\n")
            os.replace(tmp, self.path)
        except OSError as exc:
            Path(tmp).unlink(missing_ok=True)
            log.warning("mission: cannot write %s: %s", self.path, exc)

    def _load(self, path: Path) -> None:
        if not path.is_file():
            return
        try:
            items = [MissionItem(**d) for d in json.loads(path.read_text())["mission"]]
            if any(check_item(i) is not None or i.seq != k for k, i in enumerate(items)):
                raise ValueError("an item is invalid or out of order")
        except (OSError, ValueError, KeyError, TypeError) as exc:
            log.warning("mission: %s is unreadable (%s): no mission", path, exc)
            return
        self.items = items
