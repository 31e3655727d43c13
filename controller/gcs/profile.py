"""What the ground-station link needs of an airframe: its modes, parameters, sticks, failsafe.

The link (``controller.gcs``) is written once: the parameter, command, mode, mission and
signing protocols, the telemetry, the failsafe timers. What depends on the airframe comes from
its flight stack, ``FlightStack.gcs_profile()``, an object of this interface:

* which PX4 modes it has (:class:`ModeSpec`: MANUAL, STABILIZED, OFFBOARD, AUTO…) and what each
  does with the sticks (``stick_reference``, ``manual_command``) and with offboard setpoints
  (``offboard_messages``, ``offboard_reference``);
* its parameters (``parameters``): design parameters (a change re-designs the law and the
  observer in a child process: ``design_options`` turns the values into the stack's design
  options, ``design_values`` reads them back from a design, ``check_design`` checks a new one),
  live ones (``apply_live``: at once, on the flying controller), and those of its modes;
* how a new design takes over from the flying one without a jump in the actuators
  (``transfer``) and how the law restarts when a mode hands it the controls (``engage``);
* what it does in a failsafe (``hold_reference``) and disarmed (``failsafe_command``);
* what a ground station shows of it (``view``, ``battery``, ``sensors``) and the status line
  (``follow``).

A profile is stateless: each method takes the design it works on. The link process and the
flight node each hold one: the wing's in ``controller.wing.gcs``, the quadrotor's (its own
modes, OFFBOARD by SET_POSITION_TARGET_LOCAL_NED or SET_ATTITUDE_TARGET, its failsafe: hold
and descend) in ``controller.quad.gcs``; docs/gcs.md says how.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

from controller.gcs import px4
from controller.gcs.params import ParamSpec

#: what a mode does with the controls
KIND_MANUAL = "manual"          # the sticks straight to the actuators
KIND_STABILIZED = "stabilized"  # the sticks set the law's references
KIND_OFFBOARD = "offboard"      # an offboard API's setpoints set the law's references
KIND_AUTO = "auto"              # the vehicle's own references (a scenario)
KIND_HOLD = "hold"              # the airframe's hold (its failsafe's flight), asked for


class Sticks(NamedTuple):
    """MANUAL_CONTROL, normalised (common.xml: each axis -1000..1000, thrust 0..1000 for a
    vehicle with positive thrust only): pitch (stick forward, nose down, +), roll (right +),
    throttle 0..1, yaw (clockwise +). An axis a ground station marked invalid (INT16_MAX) is
    centred (throttle: held at its last value by the caller)."""

    pitch: float
    roll: float
    throttle: float
    yaw: float


CENTRED = Sticks(0.0, 0.0, 0.5, 0.0)

#: SYS_STATUS's sensors of an airframe with the plant's IMU, magnetometer, barometer and GPS
SENSORS_PRESENT = (px4.SENSOR_3D_GYRO | px4.SENSOR_3D_ACCEL | px4.SENSOR_3D_MAG
                   | px4.SENSOR_ABSOLUTE_PRESSURE | px4.SENSOR_GPS | px4.SENSOR_AHRS
                   | px4.SENSOR_ANGULAR_RATE_CONTROL | px4.SENSOR_ATTITUDE_STABILIZATION
                   | px4.SENSOR_MOTOR_OUTPUTS | px4.SENSOR_BATTERY | px4.SENSOR_PREARM_CHECK)


@dataclass(frozen=True)
class ModeSpec:
    """One PX4 mode of an airframe: its name and (main, sub) encoding, what it does with the
    controls (``kind``), whether a ground station may switch into it and, when it may not,
    why (said in a STATUSTEXT)."""

    name: str
    main: int
    sub: int
    kind: str
    description: str
    selectable: bool = True
    refusal: str = ""


@dataclass(frozen=True)
class VehicleView:
    """What the telemetry shows of the estimate and of what the law does, SI units.

    ``nav_*``: the references the law flies (NAV_CONTROLLER_OUTPUT); ``airspeed_error_mps``
    reference minus estimate; ``throttle``: 0..1. ``yaw_rad``, ``position_ned_m`` (from the home
    point) and ``velocity_ned_mps``: the estimate's, None when it has none (the telemetry then
    shows the GPS's course and fix); ``landed``: on the ground (EXTENDED_SYS_STATE)."""

    roll_rad: float
    pitch_rad: float
    rates_radps: tuple[float, float, float]
    airspeed_mps: float
    throttle: float
    nav_roll_rad: float
    nav_pitch_rad: float
    airspeed_error_mps: float
    yaw_rad: float | None = None
    position_ned_m: tuple[float, float, float] | None = None
    velocity_ned_mps: tuple[float, float, float] | None = None
    landed: bool = False


@dataclass(frozen=True)
class BatteryState:
    """What the node knows of its battery: ``measured`` False when it is the nominal pack
    (a flight node with no battery sensor), True for a sensor's reading. None: unknown."""

    voltage_v: float
    cells: int
    measured: bool
    current_a: float | None = None
    remaining_frac: float | None = None


class GcsProfile(ABC):
    """The airframe-specific side of the ground-station link (module docstring)."""

    #: the airframe's modes; the first whose kind is stabilized is what a flight without a
    #: scenario starts in, the one of kind auto what a scenario flies in
    modes: tuple[ModeSpec, ...] = ()
    #: the offboard setpoint messages the airframe's OFFBOARD mode takes (pymavlink type names)
    offboard_messages: tuple[str, ...] = ()

    # --- parameters --------------------------------------------------------------------------
    @abstractmethod
    def parameters(self) -> tuple[ParamSpec, ...]:
        """The airframe's parameters, in a fixed order, defaults those of its default design."""

    @abstractmethod
    def design_options(self, base: Any, values: Mapping[str, float]) -> Any:
        """The stack's design options of ``base`` with the design parameters' ``values``;
        InputError (the reason in one line) when they make no valid design."""

    @abstractmethod
    def design_values(self, design: Any) -> dict[str, float]:
        """The design parameters' values a design was made with."""

    @abstractmethod
    def check_design(self, design: Any, estimator: str) -> str | None:
        """Why a design must not fly (its closed loop or its observer unstable), or None."""

    @abstractmethod
    def apply_live(self, design: Any, controller: Any, values: Mapping[str, float]) -> None:
        """Apply the live parameters' values to the flying controller (at a tick boundary)."""

    def estimator(self, values: Mapping[str, float]) -> str | None:
        """The estimator kind the parameters choose (None: the stack's default)."""
        return None

    def estimator_value(self, kind: str) -> dict[str, float]:
        """The parameter values that choose estimator ``kind`` (for a node told --observer)."""
        return {}

    # --- taking over -------------------------------------------------------------------------
    @abstractmethod
    def transfer(self, old: Any, new: Any) -> None:
        """Make the controller ``new`` (another design) carry on from ``old`` at a tick boundary
        (after ``old``'s update): the estimate kept, the law's states set so that its next
        command is the one ``old`` had computed for the same estimate and reference."""

    @abstractmethod
    def engage(self, design: Any, controller: Any) -> None:
        """The law takes the controls back (from the sticks, or after the failsafe
        actuators): its states restart from the estimate."""

    # --- references and commands -------------------------------------------------------------
    @abstractmethod
    def stick_reference(self, design: Any, sticks: Sticks, values: Mapping[str, float],
                        mode: ModeSpec | None = None) -> Any:
        """The law's reference the sticks ask for in the stabilized ``mode`` (None: the
        airframe's first)."""

    @abstractmethod
    def offboard_reference(self, design: Any, msg: Any, current: Any,
                           values: Mapping[str, float]) -> Any | str:
        """The law's reference of an offboard setpoint (one of ``offboard_messages``), or why
        the setpoint is ignored."""

    @abstractmethod
    def hold_reference(self, design: Any, estimate: Any, current: Any,
                       mode: ModeSpec | None = None) -> Any:
        """The failsafe's reference (the wing: wings level, hold the airspeed; the quadrotor:
        hold the position and descend to land), or with ``mode`` that of the hold mode asked
        for (of kind hold); ``current``: the reference flown (None: none, e.g. from MANUAL),
        ``estimate`` None before any."""

    @abstractmethod
    def manual_command(self, design: Any, estimate: Any, sticks: Sticks,
                       values: Mapping[str, float]) -> Any:
        """The command (as the estimator takes it, actuators first) of the sticks in MANUAL."""

    @abstractmethod
    def failsafe_command(self, design: Any, estimate: Any) -> Any:
        """The command of the failsafe actuators (disarmed), as the estimator takes it."""

    @abstractmethod
    def actuators(self, command: Any) -> tuple[float, ...]:
        """A command's actuators in the airframe's channel order, physical units."""

    # --- what is shown -----------------------------------------------------------------------
    @abstractmethod
    def view(self, design: Any, estimate: Any, reference: Any, command: Any) -> VehicleView:
        """The telemetry's view of the estimate and of the law."""

    @abstractmethod
    def battery(self, design: Any, reading: Any, command: Any) -> BatteryState:
        """The battery as the node knows it: ``reading`` the power module's last
        (``link.hil.BatteryReading``), None when it has none (or none yet)."""

    @abstractmethod
    def estimate_finite(self, estimate: Any) -> bool:
        """Whether the estimate's states are all numbers (a pre-arm check)."""

    def sensors(self, design: Any) -> int:
        """SYS_STATUS's sensors present (MAV_SYS_STATUS_SENSOR bits) with this design."""
        return SENSORS_PRESENT

    @abstractmethod
    def describe_reference(self, reference: Any) -> str:
        """A reference in words (the failsafe's STATUSTEXT)."""

    @abstractmethod
    def follow(self, estimate: Any, reference: Any) -> str:
        """What a pilot follows in the status line: each output's estimate and reference."""

    # --- helpers the link uses ---------------------------------------------------------------
    def mode(self, main: int, sub: int) -> ModeSpec | None:
        return next((m for m in self.modes if (m.main, m.sub) == (main, sub)), None)

    def mode_of_kind(self, kind: str) -> ModeSpec | None:
        return next((m for m in self.modes if m.kind == kind), None)
