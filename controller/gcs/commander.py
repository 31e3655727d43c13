"""The commander: armed or not, the mode, the pilot's inputs and the failsafes.

It runs in the ground-station link's process and tells the flight node what to fly with a
:class:`~controller.gcs.messages.Directive`: the law on a reference (STABILIZED, OFFBOARD, a
failsafe), the sticks on the actuators (MANUAL), the scenario's own references (AUTO), or the
failsafe actuators (disarmed).

Rules (PX4's where they fit, PX4 ``src/modules/commander/Commander.cpp``):

* The aircraft starts armed, flying what a node without a ground station flies: in
  AUTO.MISSION when a scenario flies, else in the airframe's first stick mode with centred
  sticks (the wing: STABILIZED, the law's level-flight reference at the trim airspeed, where the
  plant launches it; the quadrotor: Position, its take-off to the hover point).
* Arming runs the pre-arm checks (the observer converged, the plant link alive, the design
  valid) and is refused with TEMPORARILY_REJECTED and a STATUSTEXT naming the failed check;
  disarming in the air needs the force code (param2 = 21196), as PX4's "not landed" check; on
  the ground (a quadrotor landed) it needs none.
* A mode the airframe has not is DENIED; AUTO is refused (flying a mission is the next step)
  unless the scenario is flying in it; MANUAL needs sticks (MANUAL_CONTROL) heard within
  COM_RC_LOSS_T and OFFBOARD a setpoint within COM_OF_LOSS_T (TEMPORARILY_REJECTED). STABILIZED
  needs no sticks to start: a ground station without a joystick flies it with centred sticks
  (sticks silent when it is asked for are forgotten, not taken as lost).
* The airframe's hold (its failsafe's flight) may also be asked for, as PX4's Hold
  (AUTO.LOITER: MAVSDK's ``Offboard.stop()`` asks for it); it needs no input.
* Failsafes, on wall-clock time (the ground station and its pilot live in real time; a
  timeout on simulated time would fire between two stick messages of a lockstep run faster
  than real time): sticks heard once then silent for COM_RC_LOSS_T in MANUAL or STABILIZED;
  offboard setpoints silent for COM_OF_LOSS_T in OFFBOARD; with NAV_DLL_ACT 1, every ground
  station's HEARTBEAT (MAV_TYPE_GCS) silent for COM_DL_LOSS_T in a mode the ground station
  drives. The airframe's failsafe flight then flies (the wing: wings level, the airspeed held;
  the quadrotor: hold the position and descend to land) until the input comes back; AUTO
  flies on.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable, Mapping
from typing import Any

from controller.gcs import px4
from controller.gcs.messages import Directive, Snapshot
from controller.gcs.params import MODE, SYSTEM, ParamSpec
from controller.gcs.profile import (
    CENTRED, KIND_AUTO, KIND_HOLD, KIND_MANUAL, KIND_OFFBOARD, KIND_STABILIZED, GcsProfile,
    ModeSpec, Sticks,
)

log = logging.getLogger(__name__)

SNAPSHOT_MAX_AGE_S = 1.0   # the plant link counts as alive while the node reports this recently

#: the commander's parameters (PX4's names, meanings and defaults: commander_params.c)
COMMANDER_PARAMS = (
    ParamSpec("COM_RC_LOSS_T", "float", 0.5, 0.1, 35.0, "s",
              "sticks (MANUAL_CONTROL) loss timeout", MODE),
    ParamSpec("COM_DL_LOSS_T", "int", 10, 5, 300, "s",
              "ground-station (HEARTBEAT) loss timeout", MODE),
    ParamSpec("COM_OF_LOSS_T", "float", 1.0, 0.1, 60.0, "s",
              "offboard setpoint loss timeout", MODE),
    ParamSpec("NAV_DLL_ACT", "int", 1, 0, 1, "",
              "ground-station loss action: 0 none, 1 the airframe's hold", MODE,
              {0: "disabled", 1: "hold"}),
)
SYSTEM_PARAMS = (
    ParamSpec("MAV_SYS_ID", "int", 1, 1, 255, "", "this vehicle's system id (1 + --instance)",
              SYSTEM, read_only=True),
    ParamSpec("MAV_TYPE", "int", 1, 0, 255, "", "MAV_TYPE of the airframe", SYSTEM, read_only=True),
)


def vehicle_parameters(profile: GcsProfile) -> tuple[ParamSpec, ...]:
    """Every parameter of the vehicle, in their fixed order: the commander's, the system's,
    then the airframe's."""
    return COMMANDER_PARAMS + SYSTEM_PARAMS + tuple(profile.parameters())


class Commander:
    """Armed, mode, inputs, failsafes (module docstring); ``say(severity, text)`` reports."""

    def __init__(self, profile: GcsProfile, design: Any, values: Mapping[str, float],
                 scenario: str | None, say: Callable[[int, str], None],
                 clock: Callable[[], float]) -> None:
        self.profile = profile
        self.design = design
        self.values = values
        self._say = say
        self._clock = clock
        self.scenario = scenario
        auto = profile.mode_of_kind(KIND_AUTO)
        stabilized = profile.mode_of_kind(KIND_STABILIZED)
        self.mode: ModeSpec = auto if scenario is not None and auto is not None else stabilized
        self.armed = True
        self.sticks: Sticks | None = None
        self.sticks_heard_s: float | None = None
        self.offboard_reference: Any = None
        self.offboard_heard_s: float | None = None
        self.gcs_heard_s: float | None = None
        self.failsafe: str | None = None
        self.design_ok: str | None = None         # why the flying design is not valid
        self.snapshot: Snapshot | None = None
        self.snapshot_s: float | None = None
        self._hold_reference: Any = None
        self._seq = 0
        self._last: Directive | None = None

    # --- what the node flies -----------------------------------------------------------------
    def directive(self) -> Directive:
        """What the node flies now (a new ``seq`` whenever it changes)."""
        kind, reference, sticks = self._flight()
        d = Directive(0, self.armed, self.mode.name, kind, reference, sticks, self.failsafe)
        last = self._last
        if last is None or (d.armed, d.mode, d.kind, d.reference, d.sticks, d.failsafe) != (
                last.armed, last.mode, last.kind, last.reference, last.sticks, last.failsafe):
            self._seq += 1
            self._last = dataclasses.replace(d, seq=self._seq)
        return self._last

    def _flight(self) -> tuple[str, Any, Sticks | None]:
        if self.failsafe is not None:
            return "law", self._hold(), None
        kind = self.mode.kind
        if kind == KIND_AUTO:
            return "auto", None, None
        if kind == KIND_MANUAL:
            return "manual", None, self.sticks or CENTRED
        if kind == KIND_OFFBOARD:
            return "law", self.offboard_reference, None
        if kind == KIND_HOLD:
            return "law", self._hold(), None
        return "law", self.profile.stick_reference(self.design, self.sticks or CENTRED, self.values,
                                                   self.mode), None

    def _hold(self) -> Any:
        """The failsafe's reference, made once when it starts: from the reference the law was
        asked to fly (the last directive's; in AUTO the node's), none from MANUAL."""
        if self._hold_reference is None:
            current = None
            if self.mode.kind != KIND_MANUAL:
                last = self._last
                current = last.reference if last is not None and last.kind == "law" and last.reference is not None \
                    else (self.snapshot.reference if self.snapshot is not None else None)
            estimate = self.snapshot.estimate if self.snapshot is not None else None
            asked = self.mode if self.failsafe is None and self.mode.kind == KIND_HOLD else None
            self._hold_reference = self.profile.hold_reference(self.design, estimate, current, asked)
        return self._hold_reference

    # --- HEARTBEAT ---------------------------------------------------------------------------
    def base_mode(self) -> int:
        m = px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        kind = self.mode.kind
        if kind in (KIND_MANUAL, KIND_STABILIZED):
            m |= px4.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if kind != KIND_MANUAL:
            m |= px4.MAV_MODE_FLAG_STABILIZE_ENABLED
        if kind in (KIND_AUTO, KIND_OFFBOARD, KIND_HOLD):
            m |= px4.MAV_MODE_FLAG_AUTO_ENABLED | px4.MAV_MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            m |= px4.MAV_MODE_FLAG_SAFETY_ARMED
        return m | px4.MAV_MODE_FLAG_HIL_ENABLED

    def custom_mode(self) -> int:
        return px4.custom_mode(self.mode.main, self.mode.sub)

    def system_status(self) -> int:
        if self.snapshot is None:
            return px4.MAV_STATE_BOOT
        if self.failsafe is not None:
            return px4.MAV_STATE_CRITICAL
        return px4.MAV_STATE_ACTIVE if self.armed else px4.MAV_STATE_STANDBY

    # --- checks ------------------------------------------------------------------------------
    def plant_alive(self) -> bool:
        """The node reported within SNAPSHOT_MAX_AGE_S (it reports from its loop, which runs on
        the plant's samples: a silent plant stops its reports)."""
        return self.snapshot_s is not None and self._clock() - self.snapshot_s <= SNAPSHOT_MAX_AGE_S

    def prearm_failure(self) -> str | None:
        """The first pre-arm check that fails, or None."""
        s = self.snapshot
        if s is None or not self.plant_alive():
            return "plant link lost (no IMU sample answered for a second)"
        if not s.engaged:
            return "observer not converged (still in its acquisition)"
        if not self.profile.estimate_finite(s.estimate):
            return "observer estimate not finite"
        if self.design_ok is not None:
            return f"design not valid: {self.design_ok}"
        return None

    # --- commands ----------------------------------------------------------------------------
    def arm(self, arm: bool, force: bool) -> tuple[int, str]:
        """(MAV_RESULT, text) of COMPONENT_ARM_DISARM."""
        if arm:
            if self.armed:
                return px4.RESULT_ACCEPTED, ""
            why = self.prearm_failure()   # PX4 runs them for a forced arm from MAVLink too
            if why is not None:
                return px4.RESULT_TEMPORARILY_REJECTED, f"Arming denied: {why}"
            self.armed = True
            return px4.RESULT_ACCEPTED, "Armed by external command"
        if not self.armed:
            return px4.RESULT_ACCEPTED, ""
        if not force and not self.landed():
            return (px4.RESULT_TEMPORARILY_REJECTED,
                    "Disarming denied: in the air (param2 21196 forces it: the failsafe actuators)")
        self.armed = False
        return px4.RESULT_ACCEPTED, "Disarmed by external command: failsafe actuators"

    def landed(self) -> bool:
        """On the ground, as the node's last report shows it (the airframe's view of it)."""
        s = self.snapshot
        return s is not None and self.profile.view(self.design, s.estimate, s.reference, s.command).landed

    def set_mode(self, base_mode: int, main: int, sub: int) -> tuple[int, str]:
        """(MAV_RESULT, text) of a mode change (DO_SET_MODE, or SET_MODE, which has no ACK)."""
        if not base_mode & px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            # PX4 decodes the standard flags (Commander.cpp, VEHICLE_CMD_DO_SET_MODE)
            if base_mode & px4.MAV_MODE_FLAG_AUTO_ENABLED:
                main, sub = px4.MAIN_AUTO, px4.SUB_AUTO_MISSION
            elif base_mode & px4.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED:
                main = px4.MAIN_STABILIZED if base_mode & px4.MAV_MODE_FLAG_STABILIZE_ENABLED else px4.MAIN_MANUAL
                sub = 0
            else:
                return px4.RESULT_DENIED, f"mode: base mode {base_mode} names no mode"
        if main == px4.MAIN_AUTO and sub == 0:
            sub = px4.SUB_AUTO_MISSION   # as PX4
        want = self.profile.mode(main, sub)
        name = px4.mode_name(main, sub)
        if want is None:
            return (px4.RESULT_DENIED, f"{name} is not a mode of this airframe (it has "
                    + ", ".join(m.name for m in self.profile.modes if m.selectable) + ")")
        if want == self.mode:
            return px4.RESULT_ACCEPTED, ""
        if not want.selectable:
            return px4.RESULT_DENIED, f"{want.name} refused: {want.refusal}"
        now = self._clock()
        if want.kind == KIND_MANUAL and not self._fresh(self.sticks_heard_s, "COM_RC_LOSS_T", now):
            return (px4.RESULT_TEMPORARILY_REJECTED,
                    f"{want.name} refused: no manual control input (MANUAL_CONTROL)")
        if want.kind == KIND_OFFBOARD and (self.offboard_reference is None or not self._fresh(
                self.offboard_heard_s, "COM_OF_LOSS_T", now)):
            return (px4.RESULT_TEMPORARILY_REJECTED, f"{want.name} refused: no offboard setpoint "
                    f"({', '.join(self.profile.offboard_messages) or 'none taken'}) streaming")
        if want.kind == KIND_STABILIZED and self.sticks_heard_s is not None and not self._fresh(
                self.sticks_heard_s, "COM_RC_LOSS_T", now):
            # asked for with no sticks coming: flown with centred sticks, not as sticks lost
            self.sticks, self.sticks_heard_s = None, None
        left = self.mode
        self.mode = want
        self.failsafe = None
        self._hold_reference = None
        text = f"mode {want.name}"
        if left.kind == KIND_AUTO and self.scenario is not None:
            text += f" (the scenario {self.scenario} is left: it cannot be resumed)"
        return px4.RESULT_ACCEPTED, text

    def _fresh(self, heard_s: float | None, timeout_param: str, now: float) -> bool:
        return heard_s is not None and now - heard_s <= float(self.values[timeout_param])

    # --- inputs ------------------------------------------------------------------------------
    def on_sticks(self, sticks: Sticks) -> None:
        self.sticks = sticks
        self.sticks_heard_s = self._clock()

    def on_offboard(self, reference: Any) -> None:
        self.offboard_reference = reference
        self.offboard_heard_s = self._clock()

    def on_gcs_heartbeat(self) -> None:
        self.gcs_heard_s = self._clock()

    def on_snapshot(self, snapshot: Snapshot) -> None:
        self.snapshot = snapshot
        self.snapshot_s = self._clock()

    # --- failsafes ---------------------------------------------------------------------------
    def tick(self) -> None:
        """Start or end the failsafe (module docstring), said once each."""
        now = self._clock()
        why = self._failsafe_cause(now)
        if why == self.failsafe:
            return
        if why is not None:
            self._hold_reference = None
            ref = self._hold()
            self.failsafe = why
            self._say(px4.SEVERITY_CRITICAL,
                      f"Failsafe: {why}: {self.profile.describe_reference(ref)}")
        else:
            self._say(px4.SEVERITY_NOTICE, f"Failsafe over ({self.failsafe} no longer): {self.mode.name}")
            self.failsafe = None
            self._hold_reference = None

    def _failsafe_cause(self, now: float) -> str | None:
        kind = self.mode.kind
        if kind in (KIND_AUTO, KIND_HOLD) or not self.armed:
            return None
        if kind in (KIND_MANUAL, KIND_STABILIZED) and self.sticks_heard_s is not None and \
                not self._fresh(self.sticks_heard_s, "COM_RC_LOSS_T", now):
            return "sticks lost"
        if kind == KIND_OFFBOARD and not self._fresh(self.offboard_heard_s, "COM_OF_LOSS_T", now):
            return "offboard setpoints lost"
        if int(self.values["NAV_DLL_ACT"]) == 1 and self.gcs_heard_s is not None and \
                not self._fresh(self.gcs_heard_s, "COM_DL_LOSS_T", now):
            return "ground station lost"
        return None
