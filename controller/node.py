"""The flight node process: IMU in over MAVLink, actuator commands out.

It connects to the plant's HIL server (retrying, so either process may start first), says
HEARTBEAT, then answers every HIL_SENSOR with one HIL_ACTUATOR_CONTROLS computed by the
airframe's :class:`~controller.flight_controller.FlightController` from its sensors alone, in
the airframe's channel map (``link.channels``).  For a stack that reads aiding sensors
(``FlightStack.sensors``) the node hands its estimator, with each sample, that sample's barometer
and magnetometer and the fixes that arrived since the last one (HIL_GPS, ATT_POS_MOCAP,
BATTERY_STATUS, in SI: ``controller.flight_controller.Aiding``); otherwise HIL_GPS is kept for the
ground-station position display only.  HIL_STATE_QUATERNION (truth) is ignored.  References follow a scenario's schedule on
simulated time, read from ``time_usec``.  The design comes from a file or the cache
(``controller.design_store``): the node imports no simulator.

With ``record`` the node also runs another estimator in shadow on the same samples and commands
(as the in-process harness does) and writes, per answered HIL_SENSOR and keyed by its
``time_usec``, the stack's ``node_record_columns`` (the IMU sample it received, both estimates,
those the law used at that tick, and what the law flew), read back by ``common.record``.

The plant ends a normal run with a HEARTBEAT in MAV_STATE_POWEROFF; a link that closes or
goes silent without it is a plant failure and the node exits with EXIT_LINK_FAILURE.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import resource
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from aircraft.registry import find_airframe
from common import record
from common.earth import HOME_ALT_M
from common.errors import InputError
from common.stop import Stop, raise_stop_on_signals, restore_signals
from controller.design_store import obtain_design, read_design
from controller.flight_controller import Aiding
from link.channels import encoder
from link.codec import pack_hil_actuator_controls
from link.contract import (
    ARMED_MODE, EXIT_FAILED, EXIT_LINK_FAILURE, EXIT_OK, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
    MAV_AUTOPILOT_GENERIC, MAV_STATE_ACTIVE, MAV_STATE_POWEROFF, MSG_ID_ATT_POS_MOCAP,
    MSG_ID_BATTERY_STATUS, MSG_ID_HEARTBEAT, MSG_ID_HIL_GPS, MSG_ID_HIL_SENSOR, N_CONTROLS,
    NODE_COMPONENT_ID, NODE_SYSTEM_ID, PLANT_SYSTEM_ID, UPDATED_ACCEL, UPDATED_GYRO, UPDATED_MAG,
    UPDATED_PRESSURE_ALT,
)
from link.hil import battery_of, gps_of, mocap_of, pack_heartbeat
from link.mav import FrameParser, new_mavlink, pack_message
from link.tlog import TlogWriter
from link.transport import (
    DEFAULT_SPIN_S, LinkTimeout, PeerClosed, SpinWait, UdpEndpoint, connect_with_retry,
    parse_endpoint,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class NodeOptions:
    """The flight node: its airframe, design, estimator and law, scenario, links and records.

    ``method``, ``airspeed_mps`` and ``position`` choose the design (None: the stack's defaults
    and the airframe's position source, or, with a ``design`` file, whatever the file holds,
    which they must then agree with)."""

    airframe: str = "wing"
    airspeed_mps: float | None = None
    method: str | None = None
    position: str | None = None              # the flight's position source (POSITION_SOURCES)
    observer: str | None = None              # the estimator kind (None: the stack's default)
    law: str | None = None                   # None: the stack's default
    design: str | None = None                # design artefact file; None: the cache
    scenario: str | None = None              # None: hold the design references
    hil: str = "tcp:127.0.0.1:4560"
    gcs: str | None = "udp:127.0.0.1:14550"
    timeout_s: float = 3.0                   # wall-clock wait for each HIL_SENSOR
    connect_timeout_s: float = 60.0
    telemetry_rate_hz: float = 4.0           # GCS messages, wall clock
    tlog: str | None = None
    plant_system_id: int = PLANT_SYSTEM_ID
    status_interval_s: float | None = None
    spin_s: float = DEFAULT_SPIN_S           # poll this long before blocking (see SpinWait)
    record: str | None = None                # .npz of the estimates per tick (runs the shadow)

    def __post_init__(self) -> None:
        if parse_endpoint(self.hil).scheme != "tcp":
            raise ValueError(f"the HIL link is TCP (lockstep), got {self.hil!r}")
        if self.gcs is not None and parse_endpoint(self.gcs).scheme != "udp":
            raise ValueError(f"the ground-station link is UDP, got {self.gcs!r}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0.0):
            raise ValueError(f"timeout must be a positive number of seconds, got {self.timeout_s}")
        if self.record is not None and Path(self.record).suffix != ".npz":
            raise ValueError(f"the node's record is a .npz file, got {self.record!r}")


@dataclass
class NodeResult:
    exit_code: int
    reason: str
    samples: int = 0
    sim_time_s: float = 0.0
    rejected_samples: int = 0
    stats: dict = dataclasses.field(default_factory=dict)
    peak_rss_mb: float = 0.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


class FlightNode:
    def __init__(self, options: NodeOptions, status: Callable[[str], None] | None = None,
                 say: Callable[[str], None] | None = None) -> None:
        """Everything the flight needs, before any link: raises InputError for a scenario or
        an estimator the airframe does not have, or a design that cannot be had."""
        self.options = options
        self._status = status
        self.airframe = airframe = find_airframe(options.airframe)
        self.stack = stack = airframe.load_stack()
        scenarios = airframe.load_scenarios()
        if options.scenario is not None and options.scenario not in scenarios:
            raise InputError(f"scenario {options.scenario!r} is not one of the {airframe.name}'s: "
                             f"{', '.join(scenarios)}")
        if options.observer is not None and options.observer not in stack.estimators:
            raise InputError(f"observer {options.observer!r}: one of {', '.join(stack.estimators)}")
        self.scenario = scenarios[options.scenario] if options.scenario else None
        law = stack.law_for(self.scenario, options.law)
        if options.design is not None:
            design = read_design(Path(options.design), airframe, stack,
                                 {"method": options.method, "airspeed_mps": options.airspeed_mps})
            if say is not None:
                say(f"design from {options.design}")
        else:
            design = obtain_design(airframe, stack, stack.design_options(
                method=options.method, airspeed_mps=options.airspeed_mps,
                position=options.position or airframe.position_source), compute_here=False, say=say)
        self.design = design
        observer = options.observer or stack.estimators[0]
        self.observer_kind = observer
        self.law = law
        self.controller = stack.supervised(stack.controller(design, observer, law), design)
        self.shadow = None
        self.rows: list[tuple] | None = None
        self._pending: tuple | None = None
        if options.record:
            self.rows = []
            self.shadow = stack.shadow(design, observer)
        self._period_usec = round(1e6 / stack.imu_rate_hz(design))
        self._next_ref: tuple[int, Any] | None = None   # (time_usec, reference) computed ahead
        self._sensors = stack.sensors
        self._fixes: list[Any] = [None, None, None]     # GPS, mocap, battery since the last sample
        self._sensor_usec = 0                           # the last HIL_SENSOR's time
        self._answered_usec = -1                        # the last HIL_SENSOR answered
        self._schedule = stack.schedule(design, self.scenario) if self.scenario is not None else None
        self._to_wire = encoder(airframe.wire_channels)
        self._failsafe = airframe.failsafe
        self._throttle_indices = [c.index for c in airframe.channels if c.throttle]
        self._mav_type = airframe.mav_type
        self.mav = new_mavlink(NODE_SYSTEM_ID, NODE_COMPONENT_ID)
        self.parser = FrameParser(options.plant_system_id, name="node HIL link")
        self.gcs_parser = FrameParser(None, name="node GCS link")
        self.samples = 0
        self.sim_time_s = 0.0
        self.gps = None          # last HIL_GPS: navigation display only
        self._controls = [0.0] * N_CONTROLS

    def run(self) -> NodeResult:
        opts = self.options
        hil = parse_endpoint(opts.hil)
        previous = raise_stop_on_signals()
        tlog = TlogWriter(opts.tlog) if opts.tlog else None
        gcs = None
        conn = None
        try:
            if opts.gcs:
                g = parse_endpoint(opts.gcs)
                gcs = UdpEndpoint(g.host, g.port)
            conn = connect_with_retry(hil.host, hil.port, timeout_s=opts.connect_timeout_s)
            hb = pack_heartbeat(self.mav, self._mav_type, MAV_AUTOPILOT_GENERIC, ARMED_MODE, 0,
                                MAV_STATE_ACTIVE)
            conn.send(hb)
            if tlog:
                tlog.write(hb, _now_usec())
            code, reason = self._loop(conn, gcs, tlog)
        except Stop as exc:
            code, reason = EXIT_OK, f"stopped by {exc}"
        except LinkTimeout as exc:
            if conn is None:
                code, reason = EXIT_LINK_FAILURE, f"no plant to connect to: {exc}"
            else:
                code, reason = EXIT_LINK_FAILURE, f"plant went silent at t={self.sim_time_s:.3f} s: {exc}"
        except PeerClosed as exc:
            code, reason = EXIT_LINK_FAILURE, f"plant died at t={self.sim_time_s:.3f} s: {exc}"
        except OSError as exc:  # e.g. an unreachable or malformed HIL address
            code, reason = EXIT_LINK_FAILURE, f"HIL link to {opts.hil} failed: {exc}"
        except FloatingPointError as exc:
            code, reason = EXIT_FAILED, f"controller failed at t={self.sim_time_s:.3f} s: {exc}"
            self._send_disarmed(conn, tlog)
        finally:
            restore_signals(previous)
            for closable in (conn, gcs, tlog):
                if closable is not None:
                    closable.close()
        if opts.record:
            self._write_record(code, reason)
        log.info("node: %s", reason)
        return NodeResult(code, reason, self.samples, self.sim_time_s, self.controller.rejected_samples,
                          dataclasses.asdict(self.parser.stats),
                          resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)

    def _write_record(self, code: int, reason: str) -> None:
        meta = {"exit_code": code, "reason": reason, "observer": self.observer_kind, "law": self.law,
                "shadow": self.shadow.kind if self.shadow else None, "scenario": self.options.scenario,
                "samples": self.samples, "rejected_samples": self.controller.rejected_samples,
                "events": [e.as_dict() for e in self.controller.events],
                "failsafe": self.controller.failsafe}
        try:
            record.write_record(self.options.record, self.stack.node_record_columns,
                                self.rows or [], meta)
        except OSError as exc:
            log.error("node: cannot write the record %s: %s", self.options.record, exc)

    def _send_disarmed(self, conn, tlog) -> None:
        if conn is None or conn.closed:
            return
        frame = pack_hil_actuator_controls(self.mav, int(self.sim_time_s * 1e6), [0.0] * N_CONTROLS,
                                           0, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
        try:
            conn.send(frame)
        except (LinkTimeout, PeerClosed):
            pass

    def _loop(self, conn, gcs: UdpEndpoint | None, tlog: TlogWriter | None) -> tuple[int, str]:
        opts = self.options
        parser = self.parser
        timeout_s = opts.connect_timeout_s  # the first sample may take the plant's start-up
        telemetry_every_s = 1.0 / opts.telemetry_rate_hz
        next_telemetry = time.monotonic()
        next_heartbeat = next_telemetry
        next_status = next_telemetry if self._status and opts.status_interval_s else math.inf
        respond = self._respond
        update = self.controller.update
        wait_messages = SpinWait(opts.spin_s)
        while True:
            msgs = wait_messages(conn, parser, timeout_s)
            timeout_s = opts.timeout_s
            for m in msgs:
                mid = m.get_msgId()
                if tlog:
                    tlog.write(m, _now_usec())
                if mid == MSG_ID_HIL_SENSOR:
                    frame = respond(m)
                    conn.send(frame)
                    # observer and next command, while the plant integrates
                    update(self._next_reference(m.time_usec), self._aiding(m) if self._sensors else None)
                    if self._pending is not None:
                        self._record_pending()
                    if tlog:
                        tlog.write(frame, _now_usec())
                elif mid == MSG_ID_HIL_GPS:
                    self.gps = m
                    if "gps" in self._sensors:
                        self._fixes[0] = gps_of(m)
                elif mid == MSG_ID_ATT_POS_MOCAP and "mocap" in self._sensors:
                    self._fixes[1] = mocap_of(m)
                elif mid == MSG_ID_BATTERY_STATUS and "battery" in self._sensors:
                    self._fixes[2] = battery_of(m, self._sensor_usec)
                elif mid == MSG_ID_HEARTBEAT and m.system_status == MAV_STATE_POWEROFF:
                    return EXIT_OK, f"the plant ended the run at t={self.sim_time_s:.3f} s"
            now = time.monotonic()
            if gcs is not None and now >= next_telemetry:
                next_telemetry = now + telemetry_every_s
                frames = self._telemetry(now >= next_heartbeat)
                if now >= next_heartbeat:
                    next_heartbeat = now + 1.0
                gcs.send(frames)
                if tlog:
                    for f in _split_frames(frames):
                        tlog.write(f, _now_usec())
                for m in gcs.poll(self.gcs_parser):  # logged; the node answers no ground-station request yet
                    if tlog:
                        tlog.write(m, _now_usec())
            if now >= next_status:
                next_status = now + opts.status_interval_s
                e = self.stack.telemetry(self.controller.estimate)
                self._status(json.dumps({"t_s": round(self.sim_time_s, 3),
                                         "airspeed_est_mps": round(e.airspeed_mps, 2),
                                         "mode": "armed", "samples": self.samples}))

    def _aiding(self, m) -> Aiding:
        """What comes with the HIL_SENSOR ``m``: its barometer and magnetometer, when it carries
        them, and the fixes received since the last sample (then forgotten)."""
        self._sensor_usec = m.time_usec
        flags, sensors = m.fields_updated, self._sensors
        gps, mocap, battery = self._fixes
        self._fixes = [None, None, None]
        return Aiding(m.time_usec,
                      m.pressure_alt if flags & UPDATED_PRESSURE_ALT and "baro" in sensors else None,
                      (m.xmag, m.ymag, m.zmag) if flags & UPDATED_MAG and "mag" in sensors else None,
                      gps, mocap, battery)

    def _next_reference(self, t_usec: int) -> Any:
        """The scenario's reference one IMU period after the sample at ``t_usec`` (None:
        unchanged), kept for the answer to the next sample."""
        if self._schedule is None:
            return None
        t_next = t_usec + self._period_usec
        ref = self._schedule(t_next * 1e-6)
        self._next_ref = (t_next, ref)
        return ref

    def _respond(self, m) -> bytes:
        """HIL_ACTUATOR_CONTROLS answering one HIL_SENSOR."""
        t_usec = m.time_usec
        self.sim_time_s = t_s = t_usec * 1e-6
        ctl = self.controller
        if self._schedule is not None:  # computed ahead for this sample's time, or now
            ahead = self._next_ref
            ctl.set_reference(ahead[1] if ahead is not None and ahead[0] == t_usec
                              else self._schedule(t_s))
        recording = self.rows is not None
        if recording:  # what the law uses at this tick
            est, engaged = ctl.estimate, ctl.engaged
        used = False
        if m.fields_updated & (UPDATED_ACCEL | UPDATED_GYRO) == UPDATED_ACCEL | UPDATED_GYRO:
            rejected = ctl.rejected_samples
            try:
                cmd = ctl.command((m.xacc, m.yacc, m.zacc), (m.xgyro, m.ygyro, m.zgyro), t_s)
                used = ctl.rejected_samples == rejected
            except ValueError:  # a non-finite first sample: nothing to hold yet
                cmd = None
        else:  # no new IMU data in this frame (a dropout): hold the last command
            cmd = ctl.missed_sample(t_s)
        # a repeated (or late) sample is answered, not recorded again: the record is one row a tick
        if recording and t_usec > self._answered_usec:  # recorded once the command is on its way
            self._pending = (m, est, engaged, cmd, used)
        self._answered_usec = max(self._answered_usec, t_usec)
        self.samples += 1
        c = self._controls
        if cmd is None:
            mode = 0  # nothing computed yet: disarmed (the plant applies its failsafe)
            self._to_wire(self._failsafe, c)
        else:
            mode = ARMED_MODE
            self._to_wire(cmd, c)
        return pack_hil_actuator_controls(self.mav, t_usec, c, mode, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)

    def _record_pending(self) -> None:
        """The record row of the tick just answered; then the shadow estimator's update with
        the same sample and command as the flying one (the row holds its estimate before it)."""
        m, est, engaged, cmd, used = self._pending
        self._pending = None
        shadow_est = self.shadow.estimate()
        if used:
            self.shadow.update((m.xacc, m.yacc, m.zacc), (m.xgyro, m.ygyro, m.zgyro), cmd,
                               self.sim_time_s)
        self.rows.append(self.stack.node_record_row(m, self.controller.reference, est, shadow_est,
                                                    cmd, engaged, used))

    def _telemetry(self, heartbeat: bool) -> bytes:
        """HEARTBEAT (1 Hz), ATTITUDE, GLOBAL_POSITION_INT, VFR_HUD for the ground station."""
        mav = self.mav
        e = self.stack.telemetry(self.controller.estimate)
        boot_ms = int(self.sim_time_s * 1000) & 0xFFFFFFFF
        out = b""
        if heartbeat:
            out += pack_heartbeat(mav, self._mav_type, MAV_AUTOPILOT_GENERIC, ARMED_MODE, 0,
                                  MAV_STATE_ACTIVE)
        g = self.gps
        heading_deg = 0.0
        if e.psi_rad is not None and math.isfinite(e.psi_rad):
            heading_deg = math.degrees(e.psi_rad) % 360.0
        elif g is not None and g.vel > 100:  # course is meaningless below 1 m/s
            heading_deg = g.cog * 0.01
        yaw = math.radians(heading_deg)
        yaw = yaw - 2 * math.pi if yaw > math.pi else yaw
        out += pack_message(mav, mav.attitude_encode(boot_ms, e.phi_rad, e.theta_rad, yaw,
                                                     e.p_radps, e.q_radps, e.r_radps))
        if g is not None:
            alt_mm = g.alt
            home_mm = int(HOME_ALT_M * 1000)
            out += pack_message(mav, mav.global_position_int_encode(
                boot_ms, g.lat, g.lon, alt_mm, alt_mm - home_mm, g.vn, g.ve, g.vd,
                int(heading_deg * 100) % 36000))
            groundspeed, alt_m, climb = g.vel * 0.01, alt_mm * 1e-3, -g.vd * 0.01
        else:
            groundspeed, alt_m, climb = 0.0, 0.0, 0.0
        c = self._controls
        throttle = int(round(100.0 * sum(c[i] for i in self._throttle_indices)
                             / max(len(self._throttle_indices), 1)))
        out += pack_message(mav, mav.vfr_hud_encode(e.airspeed_mps, groundspeed, int(heading_deg) % 360,
                                                    min(max(throttle, 0), 100), alt_m, climb))
        return out


def _now_usec() -> int:
    return int(time.time() * 1e6)


def _split_frames(data: bytes) -> list[bytes]:
    """Frames of a concatenation we packed ourselves (MAVLink 2, unsigned)."""
    out = []
    i = 0
    while i < len(data):
        n = 12 + data[i + 1]
        out.append(data[i:i + n])
        i += n
    return out
