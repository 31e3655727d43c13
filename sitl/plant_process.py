"""The plant process: JSBSim flies an airframe and speaks PX4's simulator API over MAVLink.

One IMU tick (250 Hz by default) = send HIL_SENSOR (then, in one write, HIL_GPS at 10 Hz or
ATT_POS_MOCAP at 100 Hz as the world's position source is, BATTERY_STATUS at 50 Hz when the plant
models its battery, and the HIL_STATE_QUATERNION truth at its own rate), wait for the node's
HIL_ACTUATOR_CONTROLS answering that tick, apply it, run the physics steps of the tick
(1 kHz: 4 steps).  Simulated time is the tick counter; ``time_usec`` carries it.

The process listens first and says where (so that a flight node may connect while it builds its
world: the airframe's plant, its starting point, the sensors, ``sitl.world``), then waits for the
node's HEARTBEAT. Failure policy: every wait is bounded.  When the node goes silent or away the
plant logs what it waited for, applies the failsafe (each channel's failsafe value: the wing's 0 V
and neutral elevons) for one last tick, writes its record and ends with EXIT_LINK_FAILURE.  A bad
command (NaN, inf, out of range, stale) is counted, never applied: the last good command is held.
The commands cross the link in the airframe's channel map (``link.channels``).
"""

from __future__ import annotations

import dataclasses
import errno
import json
import logging
import math
import resource
import signal
import time
from dataclasses import dataclass, field
from typing import Any, Callable

from aircraft.registry import find_airframe
from common import record
from common.earth import HOME_ALT_M
from common.errors import InputError
from common.frozen import start_up_frozen
from common.stop import Stop, raise_stop_on_signals, restore_signals
from link.channels import decoder
from link.codec import pack_hil_sensor
from link.contract import (
    EXIT_FAILED, EXIT_LINK_FAILURE, EXIT_OK, EXIT_USAGE, IMU_ONLY, MAV_AUTOPILOT_INVALID,
    MAV_MODE_FLAG_SAFETY_ARMED, MAV_STATE_POWEROFF, MAV_TYPE_GENERIC, MSG_ID_HEARTBEAT,
    MSG_ID_HIL_ACTUATOR_CONTROLS, NODE_SYSTEM_ID, PLANT_COMPONENT_ID, PLANT_SYSTEM_ID,
    UPDATED_ABS_PRESSURE, UPDATED_DIFF_PRESSURE, UPDATED_MAG, UPDATED_PRESSURE_ALT,
    UPDATED_TEMPERATURE,
)
from link.hil import (
    pack_att_pos_mocap, pack_battery_status, pack_heartbeat, pack_hil_gps, pack_hil_state_quaternion,
    validate_actuator_controls,
)
from link.mav import FrameParser, new_mavlink
from link.transport import (
    DEFAULT_SPIN_S, HilConnection, HilServer, LinkTimeout, PeerClosed, SpinWait, parse_endpoint,
)
from sitl.faults import LinkFaults, check_link_faults
from sitl.world import World, WorldOptions

log = logging.getLogger(__name__)


# ------------------------------------------------------------------------------ the process


@dataclass(frozen=True)
class PlantOptions:
    """The plant process: a world, a HIL endpoint, and how the loop is paced and bounded."""

    world: WorldOptions = field(default_factory=WorldOptions)
    hil: str = "tcp:127.0.0.1:4560"
    speed: float | None = None               # None: lockstep; else free-running at speed x real time
    duration_s: float | None = None          # simulated; None: until stopped
    timeout_s: float = 3.0                   # wall-clock wait for each command
    connect_timeout_s: float = 60.0          # wall-clock wait for a node to connect and say HEARTBEAT
    record: str | None = None                # .npz or .csv of the truth, one row per tick
    node_system_id: int = NODE_SYSTEM_ID
    status_interval_s: float | None = None   # print machine-readable STATUS lines (session)
    spin_s: float = DEFAULT_SPIN_S           # lockstep: poll this long before blocking (see SpinWait)
    on_listening: Callable[[str], None] | None = None   # told "tcp:HOST:PORT" once bound
    say: Callable[[str], None] | None = None            # told what the plant is doing, in words

    def __post_init__(self) -> None:
        if self.speed is not None and not (math.isfinite(self.speed) and self.speed > 0.0):
            raise ValueError(f"speed factor must be a positive number, got {self.speed}")
        if self.duration_s is not None and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration_s}")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0.0):
            raise ValueError(f"timeout must be a positive number of seconds, got {self.timeout_s}")
        if parse_endpoint(self.hil, any_port=True).scheme != "tcp":
            raise ValueError(f"the HIL link is TCP (lockstep), got {self.hil!r}")
        check_link_faults(self.world.faults, free_running=self.speed is not None)


@dataclass
class PlantResult:
    exit_code: int
    reason: str
    ticks: int = 0
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    realtime_factor: float = 0.0
    failsafe: bool = False
    stats: dict = field(default_factory=dict)
    disarmed_ticks: int = 0
    max_lag_s: float = 0.0
    peak_rss_mb: float = 0.0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def _shutting_down() -> None:
    """The run is ending: a second SIGTERM/Ctrl-C must not interrupt the failsafe or the record
    (the shutdown is bounded by the link timeout; a session kills a child that overstays)."""
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, signal.SIG_IGN)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kB


class PlantProcess:
    """The lockstep (or free-running) loop between a :class:`World` and one flight node."""

    def __init__(self, options: PlantOptions, status: Callable[[str], None] | None = None) -> None:
        self.options = options
        self.airframe = find_airframe(options.world.airframe)
        self.world: World | None = None   # built once the HIL server listens
        self._status = status
        self.mav = new_mavlink(PLANT_SYSTEM_ID, PLANT_COMPONENT_ID)
        self.parser = FrameParser(options.node_system_id, name="plant HIL link")
        self.conn: HilConnection | None = None
        channels = self.airframe.channels
        wire = self.airframe.wire_channels
        self._checked, self._physical = decoder(wire)
        self._wire_ranges = [(w.index, w.wire_min, w.wire_max) for w in wire]
        self._failsafe = self.airframe.failsafe
        self._failsafe_text = ", ".join(f"{c.name} {c.failsafe:g}" for c in channels)
        self._record_columns: tuple[str, ...] = ()
        # The truth of every tick, kept only for a record (a session without one would grow
        # by 15,000 rows a minute).
        self._recording = options.record is not None
        self.rows: list[tuple] = []
        self.last_good: tuple[float, ...] | None = None   # None until the first good command
        self.disarmed_ticks = 0
        self.max_lag_s = 0.0
        link_faults = [f for f in options.world.faults if f.is_link]
        self._link = (LinkFaults(tuple(link_faults), options.speed, options.world.seed)
                      if link_faults else None)
        self._out: Callable[[bytes], None] = lambda data: None   # the link's send, once connected

    def _say(self, text: str) -> None:
        if self.options.say is not None:
            self.options.say(text)

    @property
    def _tick(self) -> int:
        return 0 if self.world is None else self.world.tick

    # --- top level
    def run(self) -> PlantResult:
        opts = self.options
        endpoint = parse_endpoint(opts.hil, any_port=True)
        wall0 = time.monotonic()
        previous = raise_stop_on_signals()
        failsafe = False
        loop_end: float | None = None
        listening = False
        try:
            with HilServer(endpoint.host, endpoint.port) as server:
                listening = True
                where = f"tcp:{server.address[0]}:{server.address[1]}"
                if opts.on_listening is not None:
                    opts.on_listening(where)
                self._say(f"building the world ({self.airframe.name}, seed {opts.world.seed})")
                self.world = World(opts.world, self.airframe)
                self._record_columns = (self.world.plant.RECORD_COLUMNS
                                        + tuple(f"cmd_{c.name}" for c in self.airframe.channels)
                                        + ("cmd_ok",))
                self.conn = server.accept(opts.connect_timeout_s)
                self._out = self.conn.send if self._link is None else self._faulty_send
            self.conn.wait_for(self.parser, lambda m: m.get_msgId() == MSG_ID_HEARTBEAT,
                               opts.connect_timeout_s, "HEARTBEAT from the flight node")
            self._say("flight node connected: flying " + (
                "in lockstep" if opts.speed is None else f"free-running at {opts.speed:g}x real time"))
            wall0 = time.monotonic()
            try:
                with start_up_frozen():
                    if opts.speed is None:
                        self._lockstep()
                    else:
                        self._free_running(opts.speed)
            finally:
                loop_end = time.monotonic()
            _shutting_down()
            code, reason = EXIT_OK, f"duration {opts.duration_s} s reached"
            self._send_goodbye()
        except Stop as exc:
            _shutting_down()
            code, reason = EXIT_OK, f"stopped by {exc}"
            self._send_goodbye()
        except (LinkTimeout, PeerClosed) as exc:
            _shutting_down()
            failsafe = True
            code = EXIT_LINK_FAILURE
            reason = (f"FAILSAFE at t={self._tick / self.options.world.imu_rate_hz:.3f} s "
                      f"(tick {self._tick}): {exc}; applied the failsafe ({self._failsafe_text}), "
                      "ending the run")
            self._apply_failsafe()
        except InputError as exc:  # the world cannot be built as asked (an infeasible trim)
            _shutting_down()
            code, reason = EXIT_USAGE, str(exc)
        except OSError as exc:
            _shutting_down()
            if not listening:  # HilServer could not bind
                hint = (" (another plant running? --hil tcp:127.0.0.1:0 takes a free port)"
                        if exc.errno == errno.EADDRINUSE else "")
                code, reason = EXIT_USAGE, f"cannot listen on {opts.hil}: {exc.strerror or exc}{hint}"
            else:
                code, reason = EXIT_LINK_FAILURE, f"HIL link error at tick {self._tick}: {exc}"
                self._apply_failsafe()
                failsafe = True
        except Exception as exc:  # JSBSim or a model failed: still leave a record
            _shutting_down()
            code, reason = EXIT_FAILED, f"plant error at tick {self._tick}: {exc!r}"
            log.exception("plant: %s", reason)
        finally:
            restore_signals(previous)
            if self.conn is not None:
                self.conn.close()
        wall_s = (loop_end if loop_end is not None else time.monotonic()) - wall0
        sim_s = self._tick / opts.world.imu_rate_hz
        result = PlantResult(
            exit_code=code, reason=reason, ticks=self._tick, sim_time_s=sim_s,
            wall_time_s=wall_s, realtime_factor=sim_s / wall_s if wall_s > 0 else 0.0,
            failsafe=failsafe, stats=dataclasses.asdict(self.parser.stats),
            disarmed_ticks=self.disarmed_ticks, max_lag_s=self.max_lag_s, peak_rss_mb=peak_rss_mb())
        log.info("plant: %s; HIL link %s", reason, _stats_text(result.stats))
        if opts.record and self.world is not None:
            record.write_record(opts.record, self._record_columns, self.rows, result.as_dict())
        return result

    def _faulty_send(self, data: bytes) -> None:
        self._link.send(self.conn, data, self._tick / self.options.world.imu_rate_hz, time.monotonic())

    def _send_goodbye(self) -> None:
        """Tell the node the run is over (HEARTBEAT, MAV_STATE_POWEROFF) before closing."""
        if self.conn is None:
            return
        try:
            self.conn.send(pack_heartbeat(self.mav, MAV_TYPE_GENERIC, MAV_AUTOPILOT_INVALID, 0, 0,
                                          MAV_STATE_POWEROFF))
            # let the node read it: closing with its commands unread would reset the link (RST)
            # before the goodbye arrives, so drain until it closes, for a bounded time
            deadline = time.monotonic() + self.options.timeout_s
            while time.monotonic() < deadline:
                self.conn.poll(self.parser)
                time.sleep(0.001)
            log.warning("plant: the node did not close the link within %.1f s of the end of the run",
                        self.options.timeout_s)
        except (LinkTimeout, PeerClosed):
            pass

    def _apply_failsafe(self) -> None:
        """The failsafe actuators for one recorded tick (the record shows it applied)."""
        w = self.world
        if w is None:
            return
        w.apply(self._failsafe)
        try:
            if self._recording:
                self.rows.append(w.plant.record_row(w.plant.truth()) + self._failsafe + (0.0,))
            w.advance()
        except Exception:  # the plant itself may be what failed; the failsafe is still applied
            log.exception("plant: physics step under failsafe failed")

    # --- one tick's outgoing frames
    def _send_tick(self) -> Any:
        """Send this tick's frames: HIL_SENSOR first (the node answers it at once), then GPS
        or truth, packed and sent while the node computes; the truth at this tick, or None on
        a tick that needs none (IMU only, no record)."""
        w, send, mav = self.world, self._out, self.mav
        t_usec = w.time_usec
        accel, gyro = w.imu_sample()
        imu_flags = IMU_ONLY
        if w.faults is not None and w.imu_dropped():   # an IMU dropout: no IMU data in this frame
            imu_flags, accel, gyro = 0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        baro, mag = w.imu_companions()
        if baro is None and mag is None:
            send(pack_hil_sensor(mav, t_usec, accel[0], accel[1], accel[2], gyro[0], gyro[1],
                                 gyro[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, imu_flags, 0))
        else:
            flags = imu_flags
            pressure = pressure_alt = temperature = diff_pressure = 0.0
            if baro is not None:
                pressure, pressure_alt, temperature = baro
                flags |= UPDATED_ABS_PRESSURE | UPDATED_PRESSURE_ALT | UPDATED_TEMPERATURE
                pitot = w.pitot(baro)
                if pitot is not None:
                    diff_pressure = pitot
                    flags |= UPDATED_DIFF_PRESSURE
            if mag is not None:
                flags |= UPDATED_MAG
            else:
                mag = (0.0, 0.0, 0.0)
            send(pack_hil_sensor(mav, t_usec, accel[0], accel[1], accel[2], gyro[0], gyro[1],
                                 gyro[2], mag[0], mag[1], mag[2], pressure, diff_pressure, pressure_alt,
                                 temperature, flags, 0))
        fixes_due, truth_due = w.fixes_due(), w.truth_due()
        if not (fixes_due or truth_due):
            truth = w.plant.truth() if self._recording else None  # while the node computes
            w.draw_imu_error()
            return truth
        truth = w.plant.truth()
        extra = b""
        if fixes_due:
            gps, mocap, battery = w.fixes(truth)
            if gps is not None:
                extra += pack_hil_gps(mav, gps)
            if mocap is not None:
                extra += pack_att_pos_mocap(mav, mocap)
            if battery is not None:
                extra += pack_battery_status(mav, battery)
        if truth_due:
            extra += pack_hil_state_quaternion(
                mav, t_usec, truth.quaternion, (truth.p_radps, truth.q_radps, truth.r_radps),
                truth.lat_deg, truth.lon_deg, HOME_ALT_M + truth.altitude_m,
                (truth.v_north_mps, truth.v_east_mps, truth.v_down_mps),
                truth.airspeed_mps, truth.airspeed_mps, truth.specific_force_mps2)
        if extra:
            send(extra)
        w.draw_imu_error()
        return truth

    # --- commands
    def _accept(self, msg, tick_usec: int) -> bool:
        """Handle one HIL_ACTUATOR_CONTROLS for the tick at ``tick_usec``; True if it answers it
        (a rejected command answers it too: the last good command stays applied)."""
        if msg.time_usec != tick_usec:
            self.parser.count_rejected_command(
                f"HIL_ACTUATOR_CONTROLS for time_usec {msg.time_usec}, expected {tick_usec}")
            return False
        self._take(msg)
        return True

    def _take(self, msg) -> None:
        """The command's controls become the last good command (the failsafe if disarmed),
        or it is counted as rejected and the last good command stays."""
        c = msg.controls
        physical = self._checked(c)
        if physical is None:  # link.hil's validator names what is wrong, or clamps within tolerance
            checked = validate_actuator_controls(msg, self._wire_ranges)
            if isinstance(checked, str):
                self.parser.count_rejected_command(checked + "; holding the last good command")
                return
            physical = self._physical(checked)
        if msg.mode & MAV_MODE_FLAG_SAFETY_ARMED:
            self.last_good = physical
        else:
            self.disarmed_ticks += 1
            self.last_good = self._failsafe

    def _lockstep(self) -> None:
        w = self.world
        conn, parser = self.conn, self.parser
        timeout_s = self.options.timeout_s
        wait_messages = SpinWait(self.options.spin_s)
        end_tick = self._end_tick()
        rows, recording = self.rows, self._recording
        record_row, failsafe = w.plant.record_row, self._failsafe
        status_due = self._status_clock()
        while w.tick < end_tick:
            tick_usec = w.time_usec
            truth = self._send_tick()
            row = record_row(truth) if truth is not None and recording else None  # while the node computes
            deadline = time.monotonic() + timeout_s
            answered = False
            while not answered:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0:
                    raise LinkTimeout(f"HIL_ACTUATOR_CONTROLS for time_usec {tick_usec} from {conn.peer}",
                                      timeout_s)
                try:
                    msgs = wait_messages(conn, parser, remaining)
                except LinkTimeout:
                    raise LinkTimeout(f"HIL_ACTUATOR_CONTROLS for time_usec {tick_usec} from {conn.peer}",
                                      timeout_s) from None
                for m in msgs:
                    if m.get_msgId() == MSG_ID_HIL_ACTUATOR_CONTROLS:
                        if answered:
                            parser.count_rejected_command(f"second command for time_usec {tick_usec}")
                        elif self._accept(m, tick_usec):
                            answered = True
            act = self.last_good if self.last_good is not None else failsafe
            w.apply(act)
            if row is not None:
                rows.append(row + act + (float(self.last_good is not None),))
            w.advance()
            if status_due is not None:
                status_due = self._maybe_status(status_due, truth, 0.0)

    def _free_running(self, speed: float) -> None:
        """Pace simulated time at ``speed`` x wall clock; apply the latest good command."""
        w = self.world
        conn, parser = self.conn, self.parser
        timeout_s = self.options.timeout_s
        end_tick = self._end_tick()
        tick_wall_s = 1.0 / (self.options.world.imu_rate_hz * speed)
        wall0 = time.monotonic()
        last_heard = wall0
        next_lag_report = wall0 + 1.0
        status_due = self._status_clock()
        while w.tick < end_tick:
            truth = self._send_tick()
            target = wall0 + (w.tick + 1) * tick_wall_s
            link = self._link
            while True:  # take commands until this tick's wall slot is over
                now = time.monotonic()
                msgs = conn.poll(parser)
                if link is not None:
                    msgs = link.received(msgs, w.tick / self.options.world.imu_rate_hz, now)
                    link.flush(conn, now)
                for m in msgs:
                    if m.get_msgId() == MSG_ID_HIL_ACTUATOR_CONTROLS and m.time_usec <= w.time_usec:
                        last_heard = now
                        self._take(m)
                if now - last_heard > timeout_s:
                    raise LinkTimeout(f"any HIL_ACTUATOR_CONTROLS from {conn.peer} (free-running)", timeout_s)
                if now >= target:
                    break
                time.sleep(min(target - now, 0.0005))
            lag_s = (now - target) * speed  # simulated seconds behind the pace
            self.max_lag_s = max(self.max_lag_s, lag_s)
            if now >= next_lag_report:
                next_lag_report = now + 5.0
                if lag_s > 0.05 * speed:
                    achieved = (w.tick / self.options.world.imu_rate_hz) / (now - wall0)
                    log.warning("plant: %.2f s of simulated time behind the %gx pace "
                                "(achieved %.1fx): the host cannot keep up", lag_s, speed, achieved)
            act = self.last_good if self.last_good is not None else self._failsafe
            w.apply(act)
            if self._recording:
                self.rows.append(w.plant.record_row(truth) + act + (float(self.last_good is not None),))
            w.advance()
            if status_due is not None:
                status_due = self._maybe_status(status_due, truth, lag_s)

    def _end_tick(self) -> float:
        d = self.options.duration_s
        return math.inf if d is None else round(d * self.options.world.imu_rate_hz)

    def _status_clock(self) -> float | None:
        return None if self._status is None or self.options.status_interval_s is None else time.monotonic()

    def _maybe_status(self, due: float, truth: Any, lag_s: float) -> float:
        now = time.monotonic()
        if now < due:
            return due
        truth = truth if truth is not None else self.world.plant.truth()
        self._status(json.dumps({"t_s": round(truth.time_s, 3), "airspeed_mps": round(truth.airspeed_mps, 2),
                                 "altitude_m": round(truth.altitude_m, 2), "lag_s": round(lag_s, 3),
                                 "rejected": self.parser.stats.rejected}))
        return now + self.options.status_interval_s


def _stats_text(stats: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in stats.items())
