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

With a ground-station link (``gcs``, the airframe's ``FlightStack.gcs_profile()``) the node
starts the link's own process (``controller.gcs.bridge``) and, every ``POLL_S`` of wall time,
tells it its state and takes what it says: what to fly (a :class:`~controller.gcs.messages.
Directive`: the law on a reference, the sticks on the actuators, the scenario, or the failsafe
actuators when disarmed), live parameters, and a new design, which a thread reads and builds
while the loop flies and which takes over at the next tick boundary without a jump in the
actuators (``GcsProfile.transfer``). The parameters persist in the state directory and are read
back at start (only with a ground-station link: a node without one, as ``flightnode fly`` runs
it, flies its command line's options). Without a ground-station link none of this runs and
the loop is the one it always was.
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
from common.errors import InputError
from common.stop import Stop, ignore_stop_signals, raise_stop_on_signals, restore_signals
from controller.design_store import obtain_design, read_design
from controller.flight_controller import AirData, Aiding
from controller.gcs.bridge import POLL_S
from controller.gcs.profile import KIND_STABILIZED
from link.channels import encoder
from link.codec import pack_hil_actuator_controls
from link.contract import (
    ARMED_MODE, EXIT_FAILED, EXIT_LINK_FAILURE, EXIT_OK, HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP,
    MAV_AUTOPILOT_GENERIC, MAV_STATE_ACTIVE, MAV_STATE_POWEROFF, MSG_ID_ATT_POS_MOCAP,
    MSG_ID_BATTERY_STATUS, MSG_ID_HEARTBEAT, MSG_ID_HIL_GPS, MSG_ID_HIL_SENSOR, N_CONTROLS,
    NODE_COMPONENT_ID, NODE_SYSTEM_ID, PLANT_SYSTEM_ID, UPDATED_ACCEL, UPDATED_DIFF_PRESSURE,
    UPDATED_GYRO, UPDATED_MAG, UPDATED_PRESSURE_ALT,
)
from link.hil import battery_of, gps_of, mocap_of, pack_heartbeat
from link.mav import FrameParser, new_mavlink
from link.tlog import TlogWriter
from link.transport import (
    DEFAULT_SPIN_S, LinkTimeout, PeerClosed, SpinWait, connect_with_retry, parse_endpoint,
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
    # the ground-station link's endpoints (controller.gcs.link): udp:HOST:PORT sends to a
    # ground station, udpin:HOST:PORT listens for one; () none; None: PX4 SITL's for the instance
    gcs: tuple[str, ...] | None = None
    gcs_bind: str = "127.0.0.1"              # the local address of the udp: endpoints
    instance: int = 0                        # PX4's multi-instance SITL: system id 1 + N, ports + N
    signing_key: str | None = None           # a key file: writes from unsigned senders refused
    state_dir: str | None = None             # parameters and mission; None: bridge.state_dir()
    timeout_s: float = 3.0                   # wall-clock wait for each HIL_SENSOR
    connect_timeout_s: float = 60.0
    tlog: str | None = None
    plant_system_id: int = PLANT_SYSTEM_ID
    status_interval_s: float | None = None
    spin_s: float = DEFAULT_SPIN_S           # poll this long before blocking (see SpinWait)
    record: str | None = None                # .npz of the estimates per tick (runs the shadow)

    def __post_init__(self) -> None:
        if parse_endpoint(self.hil).scheme != "tcp":
            raise ValueError(f"the HIL link is TCP (lockstep), got {self.hil!r}")
        from controller.gcs.bridge import default_endpoints
        from controller.gcs.link import parse_gcs_endpoint
        if not 0 <= self.instance <= 200:
            raise ValueError(f"instance {self.instance}: 0..200 (system id 1 + N)")
        gcs = self.gcs
        if isinstance(gcs, str):
            gcs = (gcs,)
        gcs = default_endpoints(self.instance) if gcs is None else tuple(g for g in gcs if g != "none")
        for g in gcs:
            parse_gcs_endpoint(g)   # ValueError naming what is wrong
        object.__setattr__(self, "gcs", gcs)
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
        self.law = law = stack.law_for(self.scenario, options.law)
        self.profile = profile = stack.gcs_profile(law) if options.gcs else None
        if options.gcs and profile is None:
            log.warning("node: the %s flying the %s law has no ground-station profile: no "
                        "ground-station link", airframe.name, law)
        if profile is not None:
            from controller.gcs.onboard import design_with_parameters
            design, observer, params, mission_path = design_with_parameters(
                airframe, stack, profile, options, lambda: self._design_of_options(options, say), say)
        else:
            design, observer = self._design_of_options(options, say), options.observer
        if observer is not None and observer not in stack.estimators:
            raise InputError(f"observer {observer!r}: one of {', '.join(stack.estimators)}")
        self.design = design
        observer = observer or stack.estimators[0]
        self.observer_kind = observer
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
        self.samples = 0
        self.sim_time_s = 0.0
        self.gps = None          # last HIL_GPS: navigation display only
        self.battery = None      # the power module's last reading (a stack that reads it)
        self._controls = [0.0] * N_CONTROLS
        # what the ground station has the node fly (controller.gcs.onboard sets them); without
        # one, always armed on the scenario's references or the law's level-flight reference
        self.system_id = NODE_SYSTEM_ID + options.instance   # to the ground station
        self.mode = "AUTO.MISSION" if self.scenario is not None else (
            profile.mode_of_kind(KIND_STABILIZED).name if profile is not None else "STABILIZED")
        self.armed = True
        self.failsafe: str | None = None
        self._override: Callable[[Any], Any] | None = None   # the command instead of the law's
        self._disarmed = False                               # the failsafe actuators on the wire
        self.scenario_left_s: float | None = None
        self.gcs = None
        if profile is not None:
            from controller.gcs.onboard import Onboard
            self.gcs = Onboard(self, params, mission_path)

    def _design_of_options(self, options: NodeOptions, say) -> Any:
        """The design of the command line's options (a file, or the cache, or a child)."""
        airframe, stack = self.airframe, self.stack
        if options.design is not None:
            design = read_design(Path(options.design), airframe, stack,
                                 {"method": options.method, "airspeed_mps": options.airspeed_mps})
            if say is not None:
                say(f"design from {options.design}")
            return design
        return obtain_design(airframe, stack, stack.design_options(
            method=options.method, airspeed_mps=options.airspeed_mps,
            position=options.position or airframe.position_source), compute_here=False, say=say)

    def run(self) -> NodeResult:
        opts = self.options
        hil = parse_endpoint(opts.hil)
        previous = raise_stop_on_signals()
        tlog = TlogWriter(opts.tlog) if opts.tlog else None
        conn = None
        try:
            if self.gcs is not None:
                self.gcs.start()
            conn = connect_with_retry(hil.host, hil.port, timeout_s=opts.connect_timeout_s)
            hb = pack_heartbeat(self.mav, self._mav_type, MAV_AUTOPILOT_GENERIC, ARMED_MODE, 0,
                                MAV_STATE_ACTIVE)
            conn.send(hb)
            if tlog:
                tlog.write(hb, _now_usec())
            code, reason = self._loop(conn, tlog)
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
            # the run is ending: a SIGTERM now (a session stopping its children) must not kill
            # the node while it closes its links and writes its record
            ignore_stop_signals()
            try:
                for closable in (conn, tlog, self.gcs):
                    if closable is not None:
                        closable.close()
                if opts.record:
                    self._write_record(code, reason)
            finally:
                restore_signals(previous)
        log.info("node: %s", reason)
        return NodeResult(code, reason, self.samples, self.sim_time_s, self.controller.rejected_samples,
                          dataclasses.asdict(self.parser.stats),
                          resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)

    def _write_record(self, code: int, reason: str) -> None:
        meta = {"exit_code": code, "reason": reason, "observer": self.observer_kind, "law": self.law,
                "shadow": self.shadow.kind if self.shadow else None, "scenario": self.options.scenario,
                "samples": self.samples, "rejected_samples": self.controller.rejected_samples,
                "events": [e.as_dict() for e in self.controller.events],
                "failsafe": self.controller.failsafe, "scenario_left_s": self.scenario_left_s}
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

    def _loop(self, conn, tlog: TlogWriter | None) -> tuple[int, str]:
        opts = self.options
        parser = self.parser
        timeout_s = opts.connect_timeout_s  # the first sample may take the plant's start-up
        gcs = self.gcs
        next_gcs = time.monotonic()
        next_status = next_gcs if self._status and opts.status_interval_s else math.inf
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
                    try:
                        # observer and next command, while the plant integrates
                        update(self._next_reference(m.time_usec),
                               self._aiding(m) if self._sensors else None)
                    except FloatingPointError:
                        # the estimate left the airframe's envelope: fatal while the law flies;
                        # disarmed or on the sticks a ground station may let the estimator start over
                        if gcs is None or not gcs.restart_estimator():
                            raise
                        update = self.controller.update
                    if gcs is not None and gcs.ready is not None:   # a new design, at this tick boundary
                        gcs.switch()
                        update = self.controller.update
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
                    self._fixes[2] = self.battery = battery_of(m, self._sensor_usec)
                elif mid == MSG_ID_HEARTBEAT and m.system_status == MAV_STATE_POWEROFF:
                    return EXIT_OK, f"the plant ended the run at t={self.sim_time_s:.3f} s"
            now = time.monotonic()
            if gcs is not None and now >= next_gcs:
                next_gcs = now + POLL_S
                gcs.poll(now)
            if now >= next_status:
                next_status = now + opts.status_interval_s
                self._status(json.dumps(self._status_fields()))

    def _status_fields(self) -> dict:
        e = self.controller.estimate
        out = {"t_s": round(self.sim_time_s, 3),
               "airspeed_est_mps": round(self.stack.telemetry(e).airspeed_mps, 2),
               "mode": self.mode, "armed": self.armed, "samples": self.samples}
        if self.failsafe:
            out["failsafe"] = self.failsafe
        if self.profile is not None:
            out["follow"] = self.profile.follow(e, self.controller.reference)
        if self.scenario is not None:
            out["scenario_s"] = self.scenario.duration_s
            if self.scenario_left_s is not None:
                out["scenario_left_s"] = self.scenario_left_s
        return out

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
        if m.fields_updated & UPDATED_DIFF_PRESSURE:  # a pitot: for the update after this answer
            ctl.air_data(AirData(m.diff_pressure, m.abs_pressure, m.temperature))
        override = self._override
        if override is not None and cmd is not None:
            # a ground station's mode: the sticks, or disarmed the failsafe actuators; the
            # estimator is told what was applied
            cmd = override(ctl)
            ctl.applied(cmd)
        # a repeated (or late) sample is answered, not recorded again: the record is one row a tick
        if recording and t_usec > self._answered_usec:  # recorded once the command is on its way
            self._pending = (m, est, engaged, cmd, used)
        self._answered_usec = max(self._answered_usec, t_usec)
        self.samples += 1
        c = self._controls
        if cmd is None or self._disarmed:
            mode = 0  # nothing computed yet, or disarmed: the failsafe actuators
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


def _now_usec() -> int:
    return int(time.time() * 1e6)
