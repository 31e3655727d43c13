"""The ground-station link's sockets and clients, as PX4 SITL's: UDP, several clients at once.

Two forms of endpoint (``--gcs``, repeatable):

* ``udp:HOST:PORT`` sends to a ground station that listens there (QGroundControl on 14550, an
  offboard API such as MAVSDK on 14540), from a socket bound to ``--gcs-bind`` (127.0.0.1 unless
  told otherwise) on PX4's local port for the instance (18570 + N for the first, 14580 + N for
  the second, any free port for more), as PX4 does (``ROMFS/px4fmu_common/init.d-posix/
  px4-rc.mavlink``);
* ``udpin:HOST:PORT`` listens there for clients that connect in (MAVProxy's ``udpout:``, a
  script's ``mavutil.mavlink_connection('udpout:…')``).

Every address that sends a good frame to either is a client, answered at its source address;
telemetry goes to every client heard within ``CLIENT_TIMEOUT_S`` and always to the configured
remote of a ``udp:`` endpoint. A flood is shed, not queued: each client's datagrams pass a token
bucket (``CLIENT_RATE_PER_S``) and all clients' a common one (``TOTAL_RATE_PER_S``); a datagram
beyond either is read and dropped unparsed, and counted; at most ``MAX_CLIENTS`` clients are
kept; each client's outgoing queue is bounded (``OUT_QUEUE_FRAMES``, the oldest dropped).
"""

from __future__ import annotations

import collections
import logging
import socket
import time
from dataclasses import dataclass, field
from typing import Callable

from link.mav import FrameParser, MAVLinkMessage

log = logging.getLogger(__name__)

CLIENT_TIMEOUT_S = 10.0
CLIENT_RATE_PER_S = 500.0          # datagrams a client may send per second (burst: as many)
TOTAL_RATE_PER_S = 2000.0          # for all clients together
MAX_CLIENTS = 32
OUT_QUEUE_FRAMES = 2000
DATAGRAM_BYTES = 1200              # frames are packed into datagrams up to this size
READS_PER_POLL = 256               # datagrams read from one socket per loop iteration


class TokenBucket:
    """``rate`` tokens a second, at most ``rate`` held (a second's burst)."""

    def __init__(self, rate_per_s: float, now_s: float) -> None:
        self.rate = rate_per_s
        self.tokens = rate_per_s
        self.stamp = now_s

    def take(self, now_s: float) -> bool:
        self.tokens = min(self.rate, self.tokens + (now_s - self.stamp) * self.rate)
        self.stamp = now_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


@dataclass(frozen=True)
class EndpointSpec:
    """One ``--gcs`` endpoint: ``listen`` (udpin:) or send-to (udp:), its address, and for a
    send-to one the local address it binds."""

    listen: bool
    host: str
    port: int
    bind_host: str = "127.0.0.1"
    bind_port: int = 0

    @property
    def text(self) -> str:
        return f"{'udpin' if self.listen else 'udp'}:{self.host}:{self.port}"


def parse_gcs_endpoint(text: str) -> tuple[bool, str, int]:
    """(listen, host, port) of ``udp:HOST:PORT`` or ``udpin:HOST:PORT``; ValueError says why."""
    from link.transport import parse_endpoint
    scheme, sep, rest = text.strip().partition(":")
    listen = scheme.lower() == "udpin"
    if not sep or scheme.lower() not in ("udp", "udpin"):
        raise ValueError(f"ground-station endpoint {text!r}: expected udp:HOST:PORT (send to a "
                         "ground station) or udpin:HOST:PORT (listen for one)")
    ep = parse_endpoint(f"udp:{rest}")
    return listen, ep.host, ep.port


@dataclass
class Client:
    """One ground station (or script) at one address of one endpoint."""

    endpoint: int
    address: tuple[str, int]
    configured: bool               # the remote of a udp: endpoint: kept even when silent
    last_heard_s: float
    bucket: TokenBucket
    out: collections.deque = field(default_factory=lambda: collections.deque(maxlen=OUT_QUEUE_FRAMES))
    system_id: int | None = None
    component_id: int | None = None
    is_gcs: bool = False           # it says HEARTBEAT with MAV_TYPE_GCS
    shed: int = 0
    dropped_out: int = 0
    streams: dict = field(default_factory=dict)     # message id -> interval s (None: off)
    due: dict = field(default_factory=dict)         # message id -> next wall time
    param_cursor: int | None = None                 # streaming the parameter list from here
    heard: bool = False

    @property
    def label(self) -> str:
        return f"{self.address[0]}:{self.address[1]}"

    def queue(self, frame: bytes) -> None:
        if len(self.out) == self.out.maxlen:
            self.dropped_out += 1
        self.out.append(frame)


class Endpoints:
    """The link's sockets and their clients (module docstring)."""

    def __init__(self, specs: list[EndpointSpec], signing_key: bytes | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._clock = clock
        self.specs = specs
        self.sockets: list[socket.socket] = []
        self.parsers: list[FrameParser] = []
        self.clients: dict[tuple[int, tuple[str, int]], Client] = {}
        self.shed = 0
        self.refused_clients = 0
        self.bytes_sent = 0
        self.send_failures = 0
        now = clock()
        self._total = TokenBucket(TOTAL_RATE_PER_S, now)
        self._buf = bytearray(65535)
        self._view = memoryview(self._buf)
        try:
            for i, spec in enumerate(specs):
                host, port = (spec.host, spec.port) if spec.listen else (spec.bind_host, spec.bind_port)
                family, _, _, _, addr = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)[0]
                sock = socket.socket(family, socket.SOCK_DGRAM)
                self.sockets.append(sock)
                sock.bind(addr)
                sock.setblocking(False)
                self.parsers.append(FrameParser(None, name=f"GCS link {spec.text}",
                                                signing_key=signing_key))
                if not spec.listen:
                    remote = socket.getaddrinfo(spec.host, spec.port, type=socket.SOCK_DGRAM)[0][4]
                    key = (i, (remote[0], remote[1]))
                    self.clients[key] = Client(i, key[1], True, now, TokenBucket(CLIENT_RATE_PER_S, now))
        except BaseException:
            self.close()
            raise

    def local_address(self, i: int) -> tuple[str, int]:
        name = self.sockets[i].getsockname()
        return name[0], name[1]

    def close(self) -> None:
        for sock in self.sockets:
            sock.close()
        self.sockets = []

    # --- receiving ---------------------------------------------------------------------------
    def read(self, i: int) -> list[tuple[Client, MAVLinkMessage]]:
        """The good messages of the datagrams waiting on socket ``i`` (at most READS_PER_POLL),
        with their client; a datagram beyond a bucket is dropped unparsed."""
        sock, parser = self.sockets[i], self.parsers[i]
        out: list[tuple[Client, MAVLinkMessage]] = []
        now = self._clock()
        for _ in range(READS_PER_POLL):
            try:
                n, sender = sock.recvfrom_into(self._buf)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue   # an ICMP port-unreachable of an earlier send: nothing to read
            except OSError as exc:
                log.warning("GCS link: receive failed on %s: %s", self.specs[i].text, exc)
                break
            address = (sender[0], sender[1])
            client = self.clients.get((i, address))
            if client is None:
                if len(self.clients) >= MAX_CLIENTS:
                    self.refused_clients += 1
                    self.shed += 1
                    continue
                client = Client(i, address, False, now, TokenBucket(CLIENT_RATE_PER_S, now))
            if not (client.bucket.take(now) and self._total.take(now)):
                client.shed += 1
                self.shed += 1
                continue
            msgs = parser.feed(self._view[:n])
            parser.flush_pending()
            if not msgs:
                continue
            if (i, address) not in self.clients:
                self.clients[(i, address)] = client
                log.info("GCS link: client %s on %s", client.label, self.specs[i].text)
            client.last_heard_s = now
            client.heard = True
            last = msgs[-1]
            client.system_id, client.component_id = last.get_srcSystem(), last.get_srcComponent()
            out.extend((client, m) for m in msgs)
        return out

    def expire(self) -> list[Client]:
        """Forget the clients not heard within CLIENT_TIMEOUT_S (not the configured remotes)."""
        now = self._clock()
        gone = [k for k, c in self.clients.items()
                if not c.configured and now - c.last_heard_s > CLIENT_TIMEOUT_S]
        return [self.clients.pop(k) for k in gone]

    # --- sending -----------------------------------------------------------------------------
    def flush(self) -> None:
        """Send each client's queued frames, packed into datagrams of whole frames."""
        for client in self.clients.values():
            if client.out:
                self._send_queue(client)

    def _send_queue(self, client: Client) -> None:
        sock = self.sockets[client.endpoint]
        out = client.out
        while out:
            datagram = bytearray(out.popleft())
            while out and len(datagram) + len(out[0]) <= DATAGRAM_BYTES:
                datagram += out.popleft()
            try:
                sock.sendto(datagram, client.address)
                self.bytes_sent += len(datagram)
            except BlockingIOError:
                out.appendleft(bytes(datagram))   # the kernel's buffer is full: next time
                return
            except OSError as exc:   # UDP: nobody listens there (yet)
                self.send_failures += 1
                if self.send_failures == 1 or self.send_failures % 1000 == 0:
                    log.info("GCS link: send to %s failed (%d so far): %s", client.label,
                             self.send_failures, exc)
                out.clear()
                return
