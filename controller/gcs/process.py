"""The ground-station link process: ``python -m controller.gcs.process FD``.

The flight node starts it (``controller.gcs.bridge``) and talks to it over the socket ``FD``
(``controller.gcs.messages``); everything a ground station asks is done here, off the lockstep
loop: the sockets and their clients (``link``), the telemetry (``telemetry``), the parameter
protocol with its re-designs (a child ``flightnode design`` process, then the check, then the
node's bumpless switch), the commands, the modes and failsafes (``commander``), the missions
(``missions``) and the signing policy. One loop, no threads: each pass reads what is waiting
(bounded), does what is due, sends what is queued, then waits at most ``LOOP_S``.

It ends when the node closes the socket (the node ended) or on SIGTERM/SIGINT.
"""

from __future__ import annotations

import logging
import math
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from aircraft.registry import find_airframe
from common import artefact
from common.errors import InputError
from controller.design_store import child_failure, design_child, read_design
from controller.gcs import messages, px4
from controller.gcs.commander import Commander, vehicle_parameters
from controller.gcs.link import Client, Endpoints, EndpointSpec
from controller.gcs.messages import (
    DesignRefused, DesignSwitched, LinkConfig, LiveParams, Snapshot, SwitchDesign,
)
from controller.gcs.missions import Missions
from controller.gcs.params import DESIGN, LIVE, ParamTable, decode_value, encode_value, name_of
from controller.gcs.profile import Sticks
from controller.gcs.telemetry import DEFAULT_INTERVALS_S, ON_REQUEST, Telemetry
from link.mav import new_mavlink
from link.tlog import TlogWriter

log = logging.getLogger(__name__)

LOOP_S = 0.005
# A command the sender marks as a retry (COMMAND_LONG confirmation > 0, as QGC and the command
# protocol do) of one accepted within this is answered as the first time, not done again. The
# commands are idempotent (arming an armed vehicle, a mode it is in: accepted, nothing done), so
# a retry that does not say so (MAVSDK keeps confirmation 0; COMMAND_INT has no such field)
# changes nothing twice either.
RETRY_WINDOW_S = 3.0
PARAMS_PER_PASS = 20          # the parameter list streamed to a client, per loop pass
DESIGN_TIMEOUT_S = 180.0
MIN_INTERVAL_S = 0.005        # SET_MESSAGE_INTERVAL: at most 200 Hz
SAY_EVERY_S = 5.0             # a refusal's STATUSTEXT at most this often per client and kind
INT16_MAX = 32767

# PARAM_ERROR codes (common.xml MAV_PARAM_ERROR)
PARAM_ERROR_DOES_NOT_EXIST = 1
PARAM_ERROR_VALUE_OUT_OF_RANGE = 2
PARAM_ERROR_PERMISSION_DENIED = 3
PARAM_ERROR_READ_ONLY = 5

#: messages that change the vehicle: refused from an unsigned or wrongly signed sender when
#: signing is on (telemetry and reads still flow)
WRITES = {"COMMAND_LONG", "COMMAND_INT", "PARAM_SET", "MISSION_COUNT", "MISSION_ITEM",
          "MISSION_ITEM_INT", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "SET_MODE",
          "MANUAL_CONTROL", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED",
          "SETUP_SIGNING"}
MISSION_MESSAGES = {"MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST",
                    "MISSION_REQUEST_INT", "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL",
                    "MISSION_ACK", "MISSION_SET_CURRENT"}


@dataclass
class _Redesign:
    """A design being computed (``proc``), or waiting for the node's switch (``seq``)."""

    values: dict[str, float]        # the design parameters it is for
    estimator: str
    changed: dict[str, float]       # name -> the value flying before, to revert to
    proc: subprocess.Popen | None = None
    path: Path | None = None
    started_s: float = 0.0
    seq: int | None = None
    new_design: Any = None
    stderr: Any = None              # the child's stderr (a temporary file)


class Link:
    def __init__(self, config: LinkConfig, node: socket.socket,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.node = node
        self._clock = clock
        self.airframe = airframe = find_airframe(config.airframe)
        self.stack = stack = airframe.load_stack()
        self.profile = profile = stack.gcs_profile()
        self.design = read_design(Path(config.design_path), airframe, stack)
        self.design_path = Path(config.design_path)
        self.estimator = config.estimator
        self.params = ParamTable(vehicle_parameters(profile), Path(config.param_path) if config.param_path else None)
        self.params.load_values(config.values)
        self.params.force("MAV_SYS_ID", config.system_id)
        self.params.force("MAV_TYPE", airframe.mav_type)
        self._design_names = [s.name for s in self.params.specs if s.group == DESIGN]
        self._flying_design_values = {n: self.params.value(n) for n in self._design_names}
        self.mav = mav = new_mavlink(config.system_id, 1)
        if config.signing_key is not None:
            mav.signing.secret_key = config.signing_key
            mav.signing.sign_outgoing = True
            mav.signing.link_id = 0
            mav.signing.timestamp = _signing_timestamp()
        specs_ep = [EndpointSpec(*e) for e in config.endpoints]
        self.endpoints = Endpoints(specs_ep, config.signing_key, clock)
        self.telemetry = Telemetry(mav, airframe.mav_type, profile, self.design)
        self.commander = Commander(profile, self.design, self.params.values, config.scenario,
                                   self.say, clock)
        self.commander.design_ok = profile.check_design(self.design, self.estimator)
        self.missions = Missions(mav, Path(config.mission_path) if config.mission_path else None,
                                 self._queue, self.say, clock)
        self.telemetry.mission_count = len(self.missions.items)
        self.tlog = TlogWriter(config.tlog) if config.tlog else None
        self._to_node: deque = deque(maxlen=64)
        self._sent_directive = -1
        self._redesign: _Redesign | None = None
        self._design_seq = 0
        self._recent: dict[tuple, tuple[float, bytes]] = {}
        self._said_refusal: dict[tuple, float] = {}
        self._text_id = 0
        self.counts = {"received": 0, "bad": 0, "refused_unsigned": 0, "refused_bad_signature": 0,
                       "not_for_us": 0, "ignored_setpoints": 0, "commands": 0, "retries": 0}
        self.running = True
        if self.commander.design_ok is not None:
            log.warning("gcs: the flying design fails its check: %s", self.commander.design_ok)

    # --- output ------------------------------------------------------------------------------
    def _queue(self, client: Client, frame: bytes) -> None:
        client.queue(frame)
        if self.tlog is not None:
            self.tlog.write(frame, int(time.time() * 1e6))

    def _broadcast(self, frame: bytes) -> None:
        for client in self.endpoints.clients.values():
            self._queue(client, frame)

    def say(self, severity: int, text: str) -> None:
        """A STATUSTEXT to every client (chunked beyond 50 characters), and the log."""
        log.info("gcs: %s", text)
        self._text_id = (self._text_id + 1) & 0xFFFF
        for frame in self.telemetry.statustext(severity, text, self._text_id):
            self._broadcast(frame)

    def _to(self, client: Client, severity: int, text: str) -> None:
        self._text_id = (self._text_id + 1) & 0xFFFF
        for frame in self.telemetry.statustext(severity, text, self._text_id):
            self._queue(client, frame)

    def _send_node(self, message: Any) -> None:
        self._to_node.append(message)

    def _flush_node(self) -> None:
        while self._to_node:
            if not messages.send(self.node, self._to_node[0]):
                return
            self._to_node.popleft()

    # --- the loop ----------------------------------------------------------------------------
    def run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self.node, selectors.EVENT_READ, None)
        for i, sock in enumerate(self.endpoints.sockets):
            sel.register(sock, selectors.EVENT_READ, i)
        self.say(px4.SEVERITY_INFO, f"flightnode {self.airframe.name} ready (system {self.config.system_id})")
        next_expire = self._clock()
        try:
            while self.running:
                for key, _ in sel.select(LOOP_S):
                    if key.data is None:
                        self._from_node()
                    else:
                        for client, msg in self.endpoints.read(key.data):
                            self._handle(client, msg)
                now = self._clock()
                self.commander.tick()
                d = self.commander.directive()
                if d.seq != self._sent_directive:
                    self._sent_directive = d.seq
                    self._send_node(d)
                self.missions.tick()
                self._redesign_tick()
                self._streams(now)
                if now >= next_expire:
                    next_expire = now + 1.0
                    for gone in self.endpoints.expire():
                        self.missions.forget(gone)
                self.endpoints.flush()
                self._flush_node()
                if self.tlog is not None:
                    self.tlog.flush_if_due()
        finally:
            sel.close()
            self._stop_redesign()
            self.endpoints.close()
            if self.tlog is not None:
                self.tlog.close()

    def _from_node(self) -> None:
        try:
            for m in messages.receive(self.node):
                if isinstance(m, Snapshot):
                    self.commander.on_snapshot(m)
                elif isinstance(m, DesignSwitched):
                    self._switched(m)
                elif isinstance(m, DesignRefused):
                    self._refused_by_node(m)
        except ConnectionError:
            self.running = False   # the node ended

    # --- streams -----------------------------------------------------------------------------
    def _streams(self, now: float) -> None:
        s = self.commander.snapshot
        stats = {"received": self.counts["received"], "shed": self.endpoints.shed,
                 "bad": self.counts["bad"]}
        packed: dict[int, bytes | None] = {}
        for client in self.endpoints.clients.values():
            for msg_id, default in DEFAULT_INTERVALS_S.items():
                interval = client.streams.get(msg_id, default)
                if interval is None or now < client.due.get(msg_id, 0.0):
                    continue
                client.due[msg_id] = now + interval
                if msg_id not in packed:
                    packed[msg_id] = self.telemetry.frame(msg_id, s, self.commander, stats)
                if packed[msg_id] is not None:
                    self._queue(client, packed[msg_id])
            if client.param_cursor is not None:
                self._stream_params(client)

    def _stream_params(self, client: Client) -> None:
        start = client.param_cursor
        end = min(start + PARAMS_PER_PASS, len(self.params))
        for i in range(start, end):
            self._queue(client, self._param_value(i))
        client.param_cursor = None if end >= len(self.params) else end

    def _param_value(self, i: int) -> bytes:
        spec = self.params.specs[i]
        return self.telemetry.pack(self.mav.param_value_encode(
            spec.name.encode("ascii"), encode_value(spec, self.params.value(spec.name)),
            spec.mav_type, len(self.params), i))

    # --- incoming messages -------------------------------------------------------------------
    def _handle(self, client: Client, msg: Any) -> None:
        self.counts["received"] += 1
        kind = msg.get_type()
        if self.tlog is not None and kind != "SETUP_SIGNING":   # a key is never logged
            self.tlog.write(msg, int(time.time() * 1e6))
        if kind == "BAD_DATA":
            self.counts["bad"] += 1
            return
        if kind == "HEARTBEAT":
            if msg.type == px4.MAV_TYPE_GCS and msg.get_srcSystem() != self.config.system_id:
                client.is_gcs = True
                self.commander.on_gcs_heartbeat()
            return
        if self.config.signing_key is not None and kind in WRITES and not msg.get_signed():
            self._refuse_unsigned(client, msg)
            return
        if kind == "SETUP_SIGNING":
            # a key must not come over the link it protects (devguide message_signing.md)
            self._to(client, px4.SEVERITY_WARNING, "SETUP_SIGNING refused: the key is set with --signing-key")
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(client, msg)
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            if self._for_us(msg):
                getattr(self, "_" + kind.lower())(client, msg)
        elif kind in MISSION_MESSAGES:
            if self._for_us(msg):
                self.missions.handle(client, msg, True)
                self.telemetry.mission_count = len(self.missions.items)
        elif kind == "SET_MODE":
            if msg.target_system == self.config.system_id:
                main, sub = px4.main_sub(msg.custom_mode)
                result, text = self.commander.set_mode(msg.base_mode, main, sub)
                if text:   # SET_MODE has no ACK: the STATUSTEXT and the HEARTBEAT say
                    self.say(px4.SEVERITY_INFO if result == px4.RESULT_ACCEPTED else px4.SEVERITY_WARNING, text)
        elif kind == "MANUAL_CONTROL":
            if msg.target == self.config.system_id:
                self.commander.on_sticks(_sticks(msg, self.commander.sticks))
        elif kind in self.profile.offboard_messages:
            if self._for_us(msg):
                ref = self.profile.offboard_reference(self.design, msg, self.commander.offboard_reference,
                                                      self.params.values)
                if isinstance(ref, str):
                    self.counts["ignored_setpoints"] += 1
                    log.debug("gcs: %s ignored: %s", kind, ref)
                    self._say_at_most_every(client, (client.endpoint, client.address, kind),
                                            f"{kind} ignored: {ref}")
                else:
                    self.commander.on_offboard(ref)

    def _for_us(self, msg: Any) -> bool:
        """Addressed to this system (or to all) and to its autopilot component (or to all);
        others are another vehicle's or component's, and counted."""
        ok = msg.target_system in (0, self.config.system_id) and msg.target_component in (0, 1)
        if not ok:
            self.counts["not_for_us"] += 1
        return ok

    def _refuse_unsigned(self, client: Client, msg: Any) -> None:
        signed = bool(msg._header.incompat_flags & 1)
        self.counts["refused_bad_signature" if signed else "refused_unsigned"] += 1
        kind = msg.get_type()
        why = "a wrong signature" if signed else "no signature"
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_system in (0, self.config.system_id):
                self._queue(client, self.telemetry.command_ack(msg.command, px4.RESULT_DENIED,
                                                               msg.get_srcSystem(), msg.get_srcComponent()))
        elif kind == "PARAM_SET":
            i = self.params.index(name_of(msg.param_id))
            if i is not None:
                self._queue(client, self._param_value(i))
            self._param_error(client, msg.param_id, -1, PARAM_ERROR_PERMISSION_DENIED)
        elif kind in MISSION_MESSAGES:
            self.missions.handle(client, msg, False)
        self._say_at_most_every(client, (client.endpoint, client.address, signed),
                                f"signing is on: {kind} with {why} refused (writes need the key)")

    def _say_at_most_every(self, client: Client, key: tuple, text: str) -> None:
        """A warning to the client, at most once each SAY_EVERY_S per ``key`` (a stream of the
        same refused message is said, not echoed at its rate)."""
        now = self._clock()
        if now - self._said_refusal.get(key, -math.inf) >= SAY_EVERY_S:
            self._said_refusal[key] = now
            self._to(client, px4.SEVERITY_WARNING, text)

    # --- parameters --------------------------------------------------------------------------
    def _param_request_list(self, client: Client, msg: Any) -> None:
        client.param_cursor = 0   # a repeated request restarts the list: never two at once

    def _param_request_read(self, client: Client, msg: Any) -> None:
        if msg.param_index >= 0:
            if msg.param_index < len(self.params):
                self._queue(client, self._param_value(msg.param_index))
            else:
                self._param_error(client, msg.param_id, msg.param_index, PARAM_ERROR_DOES_NOT_EXIST)
            return
        i = self.params.index(name_of(msg.param_id))
        if i is None:
            self._param_error(client, msg.param_id, -1, PARAM_ERROR_DOES_NOT_EXIST)
        else:
            self._queue(client, self._param_value(i))

    def _param_error(self, client: Client, param_id: Any, index: int, error: int) -> None:
        pid = param_id if isinstance(param_id, bytes) else str(param_id).encode("ascii", errors="replace")
        self._queue(client, self.telemetry.pack(self.mav.param_error_encode(
            client.system_id or 0, client.component_id or 0, pid[:16], index, error)))

    def _param_set(self, client: Client, msg: Any) -> None:
        name = name_of(msg.param_id)
        i = self.params.index(name)
        if i is None:
            self._param_error(client, msg.param_id, -1, PARAM_ERROR_DOES_NOT_EXIST)
            self._to(client, px4.SEVERITY_WARNING, f"PARAM_SET: no parameter {name!r}")
            return
        spec = self.params.specs[i]
        value = decode_value(spec, msg.param_value, msg.param_type)
        why = spec.check(value)
        if why is None and spec.same(value, self.params.value(name)):
            self._broadcast(self._param_value(i))    # a retry, or nothing to change: the echo
            return
        value = spec.from_wire(value) if why is None else value
        if why is None and spec.group == DESIGN:
            try:
                values = dict(self.params.values)
                values[name] = value
                self.profile.design_options(self._base_options(), values)
            except InputError as exc:
                why = str(exc)
        if why is not None:
            self._queue(client, self._param_value(i))   # the value kept, echoed
            self._param_error(client, msg.param_id, i, PARAM_ERROR_READ_ONLY if spec.read_only
                              else PARAM_ERROR_VALUE_OUT_OF_RANGE)
            self.say(px4.SEVERITY_WARNING, f"{name} not set: {why}")
            return
        old = self.params.value(name)
        self.params.set(name, value)
        self._broadcast(self._param_value(i))
        if spec.group == DESIGN:
            self._start_redesign(name, old)
            return
        self._save_params()
        if spec.group == LIVE:
            self._send_node(LiveParams(dict(self.params.values)))
        self.say(px4.SEVERITY_INFO, f"{name} = {self.params.value(name):g}")

    def _save_params(self) -> None:
        """The file holds the flying design's design values, and the others as set."""
        pending = {n: self.params.value(n) for n in self._design_names}
        try:
            for n, v in self._flying_design_values.items():
                self.params.set(n, v)
            self.params.save()
        except OSError as exc:
            log.warning("gcs: cannot save the parameters to %s: %s", self.params.path, exc)
        finally:
            for n, v in pending.items():
                self.params.set(n, v)

    def _base_options(self) -> Any:
        return artefact.options_from_json(self.config.design_options_json, self.stack.design_types)

    # --- re-design ---------------------------------------------------------------------------
    def _start_redesign(self, name: str, old: float) -> None:
        r = self._redesign
        if r is not None:   # one at a time: this value is designed next, with the others
            r.changed.setdefault(name, old)
            self.say(px4.SEVERITY_INFO, f"{name} = {self.params.value(name):g}: designed after "
                     "the design on its way")
            return
        values = {n: self.params.value(n) for n in self._design_names}
        self._redesign = r = _Redesign(values, self.profile.estimator(values), {name: old})
        self._launch(r)

    def _launch(self, r: _Redesign) -> None:
        options = self.profile.design_options(self._base_options(), r.values)
        argv, path = design_child(self.airframe, self.stack, options)
        r.path, r.started_s = path, self._clock()
        if path.is_file() or options == self.design.options:
            if options == self.design.options:
                r.path = self.design_path
            self._designed(r)   # cached (or only the estimator changes): no child needed
            return
        self.say(px4.SEVERITY_INFO, "re-designing the law and the observer ("
                 + ", ".join(f"{n} {self.params.value(n):g}" for n in r.changed) + ") in a child process")
        # its stderr to a file, read at its end: a pipe nobody reads would stall a talkative child
        r.stderr = tempfile.TemporaryFile(mode="w+")
        try:
            r.proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=r.stderr, text=True)
        except OSError as exc:
            r.stderr.close()
            self._revert(r, f"the design process did not start: {exc}")

    def _redesign_tick(self) -> None:
        r = self._redesign
        if r is None or r.proc is None:
            return
        code = r.proc.poll()
        if code is None:
            if self._clock() - r.started_s > DESIGN_TIMEOUT_S:
                r.proc.kill()
                r.proc.wait()
                self._revert(r, f"the design took longer than {DESIGN_TIMEOUT_S:g} s")
            return
        r.stderr.seek(0)
        stderr = r.stderr.read()
        r.stderr.close()
        r.proc = None
        if code != 0:
            self._revert(r, child_failure(stderr, code))
            return
        self._designed(r)

    def _designed(self, r: _Redesign) -> None:
        """The design is there: checked here, then the node switches to it."""
        try:
            design = read_design(r.path, self.airframe, self.stack)
        except InputError as exc:
            self._revert(r, f"the new design is unreadable: {exc}")
            return
        why = self.profile.check_design(design, r.estimator)
        if why is not None:
            self._revert(r, why)
            return
        self._design_seq += 1
        r.seq = self._design_seq
        r.new_design = design
        self._send_node(SwitchDesign(r.seq, str(r.path), r.estimator, dict(self.params.values)))

    def _switched(self, m: DesignSwitched) -> None:
        r = self._redesign
        if r is None or r.seq != m.seq:
            return
        self.design = r.new_design
        self.design_path = r.path
        self.estimator = r.estimator
        self.telemetry.design = self.commander.design = self.design
        self.commander.design_ok = None
        self._flying_design_values = dict(r.values)
        self._save_params()
        step = ", ".join(f"{v:+.3g}" for v in m.step)
        self.say(px4.SEVERITY_NOTICE, f"design switched at t={m.sim_s:.2f} s ("
                 + ", ".join(f"{n} {r.values.get(n, self.params.value(n)):g}" for n in r.changed)
                 + f"); actuator step {step}")
        self._redesign = None
        self._next_if_changed()

    def _refused_by_node(self, m: DesignRefused) -> None:
        r = self._redesign
        if r is not None and r.seq == m.seq:
            self._revert(r, m.why)

    def _next_if_changed(self) -> None:
        """Values set while a design was on its way: their own design now."""
        now = {n: self.params.value(n) for n in self._design_names}
        if now != self._flying_design_values:
            changed = {n: self._flying_design_values[n] for n in now if now[n] != self._flying_design_values[n]}
            self._redesign = r = _Redesign(now, self.profile.estimator(now), changed)
            self._launch(r)

    def _revert(self, r: _Redesign, why: str) -> None:
        """The design refused: its parameters back to the flying design's, echoed, said why."""
        self._redesign = None
        for name in list(r.changed) + [n for n in r.values if r.values[n] != self._flying_design_values[n]]:
            if self.params.value(name) != self._flying_design_values[name]:
                self.params.set(name, self._flying_design_values[name])
                self._broadcast(self._param_value(self.params.index(name)))
        self.say(px4.SEVERITY_WARNING, f"design refused, the flying one kept: {why}")

    def _stop_redesign(self) -> None:
        r = self._redesign
        if r is not None and r.proc is not None and r.proc.poll() is None:
            r.proc.kill()
            r.proc.wait()

    # --- commands ----------------------------------------------------------------------------
    def _command(self, client: Client, msg: Any) -> None:
        if msg.target_system not in (0, self.config.system_id):
            self.counts["not_for_us"] += 1   # another vehicle's: its own to answer
            return
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        command = msg.command
        if msg.target_component not in (0, 1):
            self._queue(client, self.telemetry.command_ack(command, px4.RESULT_FAILED, *sender))
            return
        self.counts["commands"] += 1
        if msg.get_type() == "COMMAND_INT":
            params = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        else:
            params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        now = self._clock()
        confirmation = getattr(msg, "confirmation", 0)
        key = (client.endpoint, client.address, sender, command,
               tuple("nan" if math.isnan(p) else p for p in params))
        repeat = self._recent.get(key)
        if repeat is not None and confirmation > 0 and now - repeat[0] < RETRY_WINDOW_S:
            self.counts["retries"] += 1
            self._queue(client, repeat[1])   # a retry: the first answer again, not done twice
            return
        result, text = self._execute(client, command, params)
        ack = self.telemetry.command_ack(command, result, *sender)
        self._queue(client, ack)
        if len(self._recent) > 256:
            self._recent = {k: v for k, v in self._recent.items() if now - v[0] < RETRY_WINDOW_S}
        if result == px4.RESULT_ACCEPTED:   # a refused one may be asked again, and is judged again
            self._recent[key] = (now, ack)
        if text:
            severity = px4.SEVERITY_INFO if result == px4.RESULT_ACCEPTED else px4.SEVERITY_WARNING
            if result in (px4.RESULT_TEMPORARILY_REJECTED, px4.RESULT_DENIED) and command == px4.CMD_COMPONENT_ARM_DISARM:
                severity = px4.SEVERITY_CRITICAL
            self.say(severity, text)

    def _execute(self, client: Client, command: int, p: tuple) -> tuple[int, str]:
        """(MAV_RESULT, STATUSTEXT or "") of one command; NaN is fine where a param is unused."""
        if command == px4.CMD_COMPONENT_ARM_DISARM:
            if p[0] not in (0.0, 1.0):
                return px4.RESULT_DENIED, f"Unsupported ARM_DISARM param1 {p[0]} (1 arm, 0 disarm)"
            return self.commander.arm(p[0] == 1.0, p[1] == px4.ARM_FORCE_MAGIC)
        if command == px4.CMD_DO_SET_MODE:
            if not all(math.isfinite(v) for v in p[:2]):
                return px4.RESULT_DENIED, "DO_SET_MODE: base mode and main mode must be numbers"
            sub = 0 if not math.isfinite(p[2]) else int(p[2])
            if not (0 <= p[0] <= 255 and 0 <= p[1] <= 255 and 0 <= sub <= 255):
                return px4.RESULT_DENIED, "DO_SET_MODE: modes are 0..255"
            return self.commander.set_mode(int(p[0]), int(p[1]), sub)
        if command == px4.CMD_REQUEST_MESSAGE:
            return self._request_message(client, p)
        if command == px4.CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return self._request_message(client, (px4.MSG_AUTOPILOT_VERSION,) + p[1:])
        if command == px4.CMD_REQUEST_PROTOCOL_VERSION:
            return self._request_message(client, (px4.MSG_PROTOCOL_VERSION,) + p[1:])
        if command == px4.CMD_GET_HOME_POSITION:
            return self._request_message(client, (px4.MSG_HOME_POSITION,) + p[1:])
        if command == px4.CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(client, p)
        if command == px4.CMD_GET_MESSAGE_INTERVAL:
            if not math.isfinite(p[0]):
                return px4.RESULT_DENIED, ""
            self._message_interval(client, int(p[0]))
            return px4.RESULT_ACCEPTED, ""
        if command == px4.CMD_RUN_PREARM_CHECKS:
            why = self.commander.prearm_failure()
            return px4.RESULT_ACCEPTED, "Preflight checks pass" if why is None else f"Preflight Fail: {why}"
        if command == px4.CMD_MISSION_START:
            return px4.RESULT_DENIED, "Mission start denied: flying a mission is the next step"
        return px4.RESULT_UNSUPPORTED, ""

    def _request_message(self, client: Client, p: tuple) -> tuple[int, str]:
        if not math.isfinite(p[0]) or p[0] != int(p[0]):
            return px4.RESULT_DENIED, ""
        msg_id = int(p[0])
        if msg_id == px4.MSG_MESSAGE_INTERVAL:
            if not math.isfinite(p[1]):
                return px4.RESULT_DENIED, ""
            self._message_interval(client, int(p[1]))
            return px4.RESULT_ACCEPTED, ""
        if msg_id not in DEFAULT_INTERVALS_S and msg_id not in ON_REQUEST:
            return px4.RESULT_UNSUPPORTED, ""
        frame = self.telemetry.frame(msg_id, self.commander.snapshot, self.commander,
                                     {"received": self.counts["received"], "shed": self.endpoints.shed,
                                      "bad": self.counts["bad"]})
        if frame is None:
            return px4.RESULT_TEMPORARILY_REJECTED, ""   # e.g. no GPS fix yet
        self._queue(client, frame)
        return px4.RESULT_ACCEPTED, ""

    def _set_interval(self, client: Client, p: tuple) -> tuple[int, str]:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return px4.RESULT_DENIED, ""
        msg_id, interval_us = int(p[0]), p[1]
        if msg_id == px4.MSG_HEARTBEAT or msg_id not in DEFAULT_INTERVALS_S:
            return px4.RESULT_FAILED, ""   # as PX4: the heartbeat's rate is its own, unknown streams fail
        if interval_us == -1:
            client.streams[msg_id] = None
        elif interval_us == 0:
            client.streams.pop(msg_id, None)
        elif interval_us > 0:
            client.streams[msg_id] = max(interval_us * 1e-6, MIN_INTERVAL_S)
            client.due[msg_id] = 0.0
        else:
            return px4.RESULT_DENIED, ""
        return px4.RESULT_ACCEPTED, ""

    def _message_interval(self, client: Client, msg_id: int) -> None:
        interval = client.streams.get(msg_id, DEFAULT_INTERVALS_S.get(msg_id, 0))
        us = -1 if interval is None else (0 if interval == 0 else int(round(interval * 1e6)))
        self._queue(client, self.telemetry.pack(self.mav.message_interval_encode(msg_id & 0xFFFF, us)))


def _sticks(msg: Any, last: Sticks | None) -> Sticks:
    """MANUAL_CONTROL normalised; an invalid axis (INT16_MAX) centred, an invalid throttle
    held at its last value."""
    def axis(v: int) -> float:
        return 0.0 if v == INT16_MAX else min(max(v / 1000.0, -1.0), 1.0)
    throttle = (last.throttle if last else 0.5) if msg.z == INT16_MAX else min(max(msg.z / 1000.0, 0.0), 1.0)
    return Sticks(axis(msg.x), axis(msg.y), throttle, axis(msg.r))


def _signing_timestamp() -> int:
    """MAVLink signing time: 10 us units since 2015-01-01 (devguide en/guide/message_signing.md)."""
    return int((time.time() - 1420070400) * 100000)


def main(argv: list[str]) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    fd = int(argv[0])
    node = socket.socket(fileno=fd)
    node.settimeout(30.0)
    try:
        config = messages.receive_one(node)
    except (OSError, ValueError) as exc:
        log.error("gcs: no configuration from the node: %s", exc)
        return 1
    node.setblocking(False)
    try:
        link = Link(config, node)
    except (OSError, InputError) as exc:
        messages.send(node, DesignRefused(-1, f"the ground-station link did not start: {exc}"))
        log.error("gcs: the link did not start: %s", exc)
        return 2
    for sig in (signal.SIGTERM, signal.SIGINT):   # the loop ends within LOOP_S
        signal.signal(sig, lambda *_: setattr(link, "running", False))
    link.run()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
