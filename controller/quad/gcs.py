"""The quadrotor's side of the ground-station link (``controller.gcs.profile``).

Modes (PX4's multicopter names and encoding), on the cascade's position references or its
attitude entry:

* POSCTL (Position, the stick mode it starts in: the sticks move the hover point, pitch stick
  north, roll stick east, throttle the height, yaw stick the heading, each within its span;
  centred sticks hover at the take-off point, exactly what a node without a ground station
  flies);
* STABILIZED (PX4's MC Stabilized: roll and pitch sticks the roll and pitch angles within
  STAB_TILT_MAX, yaw stick the heading rate within STAB_YAWR_MAX, throttle the collective
  thrust, its centre the hover thrust, 0 none, 1 the full thrust); MANUAL the same, as PX4
  flies a multicopter's Manual;
* ALTCTL (Altitude: the sticks set the tilt and the heading rate as in Stabilized, the throttle
  the climb rate within ALT_STICK_VZ, the height held with the throttle within 0.1 of its centre);
* OFFBOARD: SET_POSITION_TARGET_LOCAL_NED (a position in MAV_FRAME_LOCAL_NED, its yaw when not
  ignored) or SET_ATTITUDE_TARGET (the quaternion's roll, pitch and heading, roll and pitch
  within STAB_TILT_MAX; thrust 0..1 of the full thrust, or with bit 6 the last thrust kept (the
  hover thrust when none); body rates are not flown: a setpoint giving non-zero ones, no
  attitude, or thrust_body (bit 5) is refused, said in a STATUSTEXT);
* AUTO.LOITER (Hold: the position and heading where it is); AUTO.LAND (Land: hold the position
  and descend, the motors cut on the floor: the failsafe's flight); AUTO.MISSION while a
  scenario flies.

The sticks lost, the offboard setpoints lost or every ground station lost: it holds its
(estimated) position and descends to land, from any of these modes. Disarmed, the motors stop;
landed (on the floor, motors off) it disarms without the force code, and arming there takes off
to the mode's reference. A mode switch changes the law's reference only: its states carry on.

The thrust's unit (1: ``full_thrust_n``) is the four rotors' full thrust on the design's
battery, as PX4 normalises it with its battery compensation: the thrust asked does not fall
with the battery's voltage, until the motors saturate.

The velocity laws of paper 002 take velocity references that no ground-station mode gives, so
a node flying one has no ground-station modes but the scenario's and the failsafe's. ACRO
(body rates) is not a mode of the quadrotor.

Parameters: the design's (``QuadDesignOptions``: the attitude loops' poles, the altitude and
position PDs, the velocity laws' gains, the attitude filter's gains, the barometer, the hover
height and the landing detector), a change of which re-designs the laws and the estimator, the
estimator kind (EST_KIND, a rebuild with its state carried over) and the stick spans of
Position, Stabilized and Altitude.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from common.errors import InputError
from controller.flight_controller import FlightController
from controller.gcs import px4
from controller.gcs.params import DESIGN, MODE, ParamSpec, index_of
from controller.gcs.profile import (
    KIND_AUTO, KIND_HOLD, KIND_OFFBOARD, KIND_STABILIZED, SENSORS_PRESENT, BatteryState, GcsProfile,
    ModeSpec, Sticks, VehicleView,
)
from controller.quad.design import AxisDesign, QuadDesign, QuadDesignOptions
from controller.quad.estimator import ESTIMATORS, QuadState, QuadStateEstimator
from controller.quad.law import (
    MOTORS_OFF, AttitudeReference, MotorCommand, PositionReference, QuadFlightLaw, QuadReference,
)
from observer.quad import wrap_pi

_O = QuadDesignOptions()
_KINDS = dict(enumerate(ESTIMATORS))
#: SET_POSITION_TARGET_LOCAL_NED type_mask bits (common.xml POSITION_TARGET_TYPEMASK): 1 = ignore
_IGNORE_POSITION = 1 | 2 | 4
_IGNORE_YAW = 1024
_FRAME_LOCAL_NED = 1
#: Altitude's throttle band about the centre that holds the height (PX4's MPC_HOLD_DZ default)
_ALT_HOLD_BAND = 0.1
#: how far an offboard position may be from the home point (a flying room's size, m)
_OFFBOARD_REACH_M = 50.0


def _specs() -> list[ParamSpec]:
    rp, yw, alt, pos, mah = _O.roll_pitch_poles, _O.yaw_poles, _O.altitude, _O.position, _O.mahony
    return [
        ParamSpec("ATT_RP_WN", "float", rp.natural_frequency_radps, 5.0, 60.0, "rad/s",
                  "roll and pitch loops: natural frequency of the placed pair", DESIGN),
        ParamSpec("ATT_RP_ZETA", "float", rp.damping, 0.3, 2.0, "",
                  "roll and pitch loops: damping of the placed pair", DESIGN),
        ParamSpec("ATT_RP_IPOLE", "float", rp.integral_pole_per_s, 0.1, 20.0, "1/s",
                  "roll and pitch loops: the integrator's pole", DESIGN),
        ParamSpec("ATT_Y_WN", "float", yw.natural_frequency_radps, 0.5, 20.0, "rad/s",
                  "heading loop: natural frequency of the placed pair", DESIGN),
        ParamSpec("ATT_Y_IPOLE", "float", yw.integral_pole_per_s, 0.1, 10.0, "1/s",
                  "heading loop: the integrator's pole", DESIGN),
        ParamSpec("ALT_KP", "float", alt.kp_n_per_m, 0.0, 5.0, "N/m",
                  "altitude PD (paper 001 eq. 3.6): thrust per metre of height error", DESIGN),
        ParamSpec("ALT_KD", "float", alt.kd_ns_per_m, 0.0, 5.0, "N s/m",
                  "altitude PD: thrust per m/s of climb-rate error", DESIGN),
        ParamSpec("POS_KP", "float", pos.kp_rad_per_m, 0.0, 3.0, "rad/m",
                  "position PD (paper 001 table 4.1): tilt per metre of position error", DESIGN),
        ParamSpec("POS_KD", "float", pos.kd_rads_per_m, 0.0, 3.0, "rad s/m",
                  "position PD: tilt per m/s of velocity error", DESIGN),
        ParamSpec("POS_TILT_MAX", "float", pos.tilt_limit_rad, 0.05, 0.8, "rad",
                  "position PD: the tilt it may ask", DESIGN),
        ParamSpec("VEL_TRAD_K", "float", _O.traditional.k_per_s, 0.1, 20.0, "1/s",
                  "velocity law, traditional scheme: the angle loop's gain k (paper 002 eq. 32)", DESIGN),
        ParamSpec("VEL_TRAD_L", "float", _O.traditional.l_per_s, 0.01, 5.0, "1/s",
                  "velocity law, traditional scheme: the angle observer's gain l (eq. 33)", DESIGN),
        ParamSpec("VEL_D1_TS", "float", _O.design1_settling_s[0], 1.0, 60.0, "s",
                  "velocity law, design #1: the controller's 2 % settling time", DESIGN),
        ParamSpec("VEL_D2_TS", "float", _O.design2_settling_s[0], 1.0, 60.0, "s",
                  "velocity law, design #2: the controller's 2 % settling time", DESIGN),
        ParamSpec("EST_MAH_KP", "float", mah.kp_per_s, 0.01, 5.0, "1/s",
                  "attitude filter (Mahony): proportional gain", DESIGN),
        ParamSpec("EST_MAH_KI", "float", mah.ki_per_s2, 0.0, 1.0, "1/s^2",
                  "attitude filter: gyro-bias integral gain", DESIGN),
        ParamSpec("EST_BARO", "int", int(_O.barometer), 0, 1, "",
                  "the barometer corrects the height (without motion capture)", DESIGN,
                  {0: "off", 1: "on"}),
        ParamSpec("EST_KIND", "int", 0, 0, 1, "",
                  "the estimator that flies: 0 aided (the position source's accelerations "
                  "correct the tilt), 1 unaided (the hover assumption); changed with its state "
                  "carried over", DESIGN, _KINDS),
        ParamSpec("MIS_TAKEOFF_ALT", "float", _O.hover_height_m, 0.3, 3.0, "m",
                  "the take-off's hover height above the home point (Position's centre)", DESIGN),
        ParamSpec("LNDMC_Z_VEL_MAX", "float", _O.land_speed_mps, 0.02, 1.0, "m/s",
                  "land detector: the vertical speed below which it may be landed", DESIGN),
        ParamSpec("LNDMC_TRIG_TIME", "float", _O.land_time_s, 0.1, 5.0, "s",
                  "land detector: how long near the floor and still before the motors stop", DESIGN),
        ParamSpec("POS_STICK_XY", "float", 1.0, 0.0, 10.0, "m",
                  "Position: how far north (east) of the take-off point full pitch (roll) stick "
                  "moves the hover point", MODE),
        ParamSpec("POS_STICK_Z", "float", 0.5, 0.0, 2.0, "m",
                  "Position: the height above (below) the take-off height at full (zero) throttle",
                  MODE),
        ParamSpec("POS_STICK_YAW", "float", math.pi / 2, 0.0, math.pi, "rad",
                  "Position: the heading at full yaw stick (clockwise from north)", MODE),
        ParamSpec("STAB_TILT_MAX", "float", 0.35, 0.05, 0.5, "rad",
                  "Stabilized, Altitude and offboard attitudes: the roll (pitch) angle of full "
                  "roll (pitch) stick, the largest an attitude setpoint is flown with", MODE),
        ParamSpec("STAB_YAWR_MAX", "float", 1.0, 0.0, 3.0, "rad/s",
                  "Stabilized and Altitude: the heading rate at full yaw stick", MODE),
        ParamSpec("ALT_STICK_VZ", "float", 0.5, 0.0, 2.0, "m/s",
                  "Altitude: the climb (sink) rate at full (zero) throttle", MODE),
    ]


def full_thrust_n(design: QuadDesign) -> float:
    """Thrust 1 of the sticks and of SET_ATTITUDE_TARGET: the four rotors' full thrust on the
    design's battery (the altitude limiter's top)."""
    return design.params.weight_n + design.altitude.u_max_n


def _stick_thrust_n(design: QuadDesign, throttle: float) -> float:
    """Stabilized's throttle: 0 no thrust, the centre the weight (hover), 1 the full thrust,
    linear between (PX4's MPC_THR_CURVE 0, its centre the hover thrust)."""
    weight = design.params.weight_n
    if throttle <= 0.5:
        return 2.0 * throttle * weight
    return weight + (2.0 * throttle - 1.0) * (full_thrust_n(design) - weight)


class QuadGcsProfile(GcsProfile):
    modes = (
        ModeSpec("POSCTL", px4.MAIN_POSCTL, 0, KIND_STABILIZED,
                 "the sticks move the hover point (centred: the take-off point)"),
        ModeSpec("STABILIZED", px4.MAIN_STABILIZED, 0, KIND_STABILIZED,
                 "the sticks set the roll and pitch angles, the heading rate and the thrust"),
        ModeSpec("MANUAL", px4.MAIN_MANUAL, 0, KIND_STABILIZED,
                 "PX4's multicopter Manual: Stabilized"),
        ModeSpec("ALTCTL", px4.MAIN_ALTCTL, 0, KIND_STABILIZED,
                 "the sticks set the roll and pitch angles and the heading rate, the throttle the "
                 "climb rate; the height held"),
        ModeSpec("OFFBOARD", px4.MAIN_OFFBOARD, 0, KIND_OFFBOARD,
                 "SET_POSITION_TARGET_LOCAL_NED sets the position (and heading) to hold, "
                 "SET_ATTITUDE_TARGET the attitude and the thrust"),
        ModeSpec("AUTO.LOITER", px4.MAIN_AUTO, px4.SUB_AUTO_LOITER, KIND_HOLD,
                 "PX4's Hold: the position and heading where it is"),
        ModeSpec("AUTO.LAND", px4.MAIN_AUTO, px4.SUB_AUTO_LAND, KIND_HOLD,
                 "PX4's Land: hold the position, descend, the motors cut on the floor (the "
                 "failsafe's flight)"),
        ModeSpec("AUTO.MISSION", px4.MAIN_AUTO, px4.SUB_AUTO_MISSION, KIND_AUTO,
                 "a scenario flies its references", selectable=False,
                 refusal="flying a mission is the next step: a mission is stored, not flown yet"),
    )
    offboard_messages = ("SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET")

    # --- parameters --------------------------------------------------------------------------
    def parameters(self) -> tuple[ParamSpec, ...]:
        return tuple(_specs())

    def design_options(self, base: QuadDesignOptions, values: Mapping[str, float]) -> QuadDesignOptions:
        v = values
        try:
            return dataclasses.replace(
                base,
                roll_pitch_poles=dataclasses.replace(
                    base.roll_pitch_poles, natural_frequency_radps=float(v["ATT_RP_WN"]),
                    damping=float(v["ATT_RP_ZETA"]), integral_pole_per_s=float(v["ATT_RP_IPOLE"])),
                yaw_poles=dataclasses.replace(base.yaw_poles, natural_frequency_radps=float(v["ATT_Y_WN"]),
                                              integral_pole_per_s=float(v["ATT_Y_IPOLE"])),
                altitude=dataclasses.replace(base.altitude, kp_n_per_m=float(v["ALT_KP"]),
                                             kd_ns_per_m=float(v["ALT_KD"])),
                position=dataclasses.replace(base.position, kp_rad_per_m=float(v["POS_KP"]),
                                             kd_rads_per_m=float(v["POS_KD"]),
                                             tilt_limit_rad=float(v["POS_TILT_MAX"])),
                traditional=dataclasses.replace(base.traditional, k_per_s=float(v["VEL_TRAD_K"]),
                                                l_per_s=float(v["VEL_TRAD_L"])),
                design1_settling_s=(float(v["VEL_D1_TS"]), base.design1_settling_s[1]),
                design2_settling_s=(float(v["VEL_D2_TS"]), base.design2_settling_s[1]),
                mahony=dataclasses.replace(base.mahony, kp_per_s=float(v["EST_MAH_KP"]),
                                           ki_per_s2=float(v["EST_MAH_KI"])),
                barometer=bool(int(v["EST_BARO"])),
                hover_height_m=float(v["MIS_TAKEOFF_ALT"]),
                land_speed_mps=float(v["LNDMC_Z_VEL_MAX"]),
                land_time_s=float(v["LNDMC_TRIG_TIME"]))
        except KeyError as exc:
            raise InputError(f"no design parameter {exc}") from None
        except ValueError as exc:   # an option the design's own checks refuse
            raise InputError(str(exc)) from None

    def design_values(self, design: QuadDesign) -> dict[str, float]:
        o = design.options
        return {"ATT_RP_WN": o.roll_pitch_poles.natural_frequency_radps,
                "ATT_RP_ZETA": o.roll_pitch_poles.damping,
                "ATT_RP_IPOLE": o.roll_pitch_poles.integral_pole_per_s,
                "ATT_Y_WN": o.yaw_poles.natural_frequency_radps,
                "ATT_Y_IPOLE": o.yaw_poles.integral_pole_per_s,
                "ALT_KP": o.altitude.kp_n_per_m, "ALT_KD": o.altitude.kd_ns_per_m,
                "POS_KP": o.position.kp_rad_per_m, "POS_KD": o.position.kd_rads_per_m,
                "POS_TILT_MAX": o.position.tilt_limit_rad,
                "VEL_TRAD_K": o.traditional.k_per_s, "VEL_TRAD_L": o.traditional.l_per_s,
                "VEL_D1_TS": o.design1_settling_s[0], "VEL_D2_TS": o.design2_settling_s[0],
                "EST_MAH_KP": o.mahony.kp_per_s, "EST_MAH_KI": o.mahony.ki_per_s2,
                "EST_BARO": int(o.barometer), "MIS_TAKEOFF_ALT": o.hover_height_m,
                "LNDMC_Z_VEL_MAX": o.land_speed_mps, "LNDMC_TRIG_TIME": o.land_time_s}

    def estimator(self, values: Mapping[str, float]) -> str:
        return _KINDS[int(values.get("EST_KIND", 0))]

    def estimator_value(self, kind: str) -> dict[str, float]:
        return {"EST_KIND": index_of(_KINDS, kind)}

    def check_design(self, design: QuadDesign, estimator: str) -> str | None:
        """Each loop's closed loop and each estimator's error dynamics, computed here from the
        design's gains and matrices: the three attitude loops (digital, with the delay: the
        nominal loop and the error loop with its integrator), the altitude PD on the mass, the
        position PD around an ideal attitude loop, the velocity laws' slow loops, and the
        attitude filter, the position filter (one fix period), the angle and rotor-drag
        observers."""
        for axis in (design.roll, design.pitch, design.yaw):
            why = _axis_unstable(axis)
            if why is not None:
                return why
        p = design.params
        a, pd = design.altitude, design.position
        checks = (
            ("the altitude loop", [p.mass_kg, a.kd_ns_per_m, a.kp_n_per_m]),
            ("the position loop", [1.0, p.gravity_mps2 * pd.kd_rads_per_m, p.gravity_mps2 * pd.kp_rad_per_m]),
            ("the attitude filter", [1.0, design.estimator.mahony.kp_per_s, design.estimator.mahony.ki_per_s2]),
        )
        for name, poly in checks:
            roots = np.roots(poly) if poly[0] != 0.0 else np.array([math.nan])
            if len(roots) < 2 or not np.all(np.isfinite(roots)) or roots.real.max() >= 0.0:
                worst = roots[np.argmax(roots.real)] if np.all(np.isfinite(roots)) and len(roots) else math.nan
                return f"{name} is not stable (pole {worst:.3f} 1/s)"
        f1, g = design.coefficients.f1_per_s, p.gravity_mps2
        k = design.traditional.k_per_s
        # the traditional scheme's slow loop u' = -f1 u - g theta, theta' = k (theta_r - theta)
        if not (k > 0.0 and f1 > 0.0):
            return f"the traditional velocity loop is not stable (k {k:g} 1/s)"
        for gains in (design.design1, design.design2):
            slow = np.array([[-f1, -g], [-gains.k1_radps_per_mps, -gains.k2_per_s]])
            z = np.linalg.eigvals(slow)
            if z.real.max() >= 0.0:
                return f"a revisited velocity loop is not stable (pole {z[np.argmax(z.real)]:.3f} 1/s)"
            obs = np.abs(np.linalg.eigvals(gains.observer.Ad))
            if obs.max() >= 1.0:
                return f"a rotor-drag observer is not stable (|z| {obs.max():.4f})"
        for name, filt, axes in (("position", design.estimator.position, range(3)),
                                 ("barometer", design.estimator.altitude, (2,))):
            if filt is None:
                continue
            n = max(int(round(1.0 / (filt.imu_dt_s * filt.source.rate_hz))), 1)
            dt = filt.imu_dt_s
            step = np.array([[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
            period = np.linalg.matrix_power(step, n)
            for i in axes:
                K = np.asarray(filt.gains[i], dtype=float)
                H = np.eye(3)[:K.shape[1]]
                z = np.abs(np.linalg.eigvals((np.eye(3) - K @ H) @ period))
                if not np.all(np.isfinite(z)) or z.max() >= 1.0:
                    return f"the {name} filter's axis {i} is not stable (|z| {z.max():.4f})"
        lt = design.angle_observer.l_per_s * design.dt_s
        if not (math.isfinite(lt) and lt > 0.0):
            return "the angle observer is not stable"
        return None

    def apply_live(self, design: QuadDesign, controller: FlightController,
                   values: Mapping[str, float]) -> None:
        """The quadrotor has no live parameters: its gains are its design's."""

    # --- taking over -------------------------------------------------------------------------
    def transfer(self, old: FlightController, new: FlightController) -> None:
        if isinstance(new.observer, QuadStateEstimator) and isinstance(old.observer, QuadStateEstimator):
            new.observer.carry_on_from(old.observer)
        if isinstance(new.law, QuadFlightLaw) and isinstance(old.law, QuadFlightLaw) \
                and new.law.law == old.law.law and old.engaged:
            ahead = new.law.take_over(old.law, old.estimate, old.reference)
        else:
            ahead = new.law.command(old.estimate, old.reference) if old.engaged else None
        new.carry_on_from(old, ahead if old.engaged else None)
        if not old.engaged:
            new.discard_ahead()

    def engage(self, design: QuadDesign, controller: FlightController) -> None:
        law = controller.law
        if isinstance(law, QuadFlightLaw):   # from the motors stopped: a fresh take-off
            law.inner.reset()
        controller.discard_ahead()

    # --- references and commands -------------------------------------------------------------
    def stick_reference(self, design: QuadDesign, sticks: Sticks, values: Mapping[str, float],
                        mode: ModeSpec | None = None) -> QuadReference:
        if mode is not None and mode.main in (px4.MAIN_STABILIZED, px4.MAIN_MANUAL, px4.MAIN_ALTCTL):
            tilt = float(values["STAB_TILT_MAX"])
            # stick forward: nose down (theta < 0); stick right: roll right
            phi, theta = sticks.roll * tilt, -sticks.pitch * tilt
            yaw_rate = sticks.yaw * float(values["STAB_YAWR_MAX"])
            if mode.main != px4.MAIN_ALTCTL:
                return QuadReference("attitude", AttitudeReference(
                    phi, theta, _stick_thrust_n(design, sticks.throttle), None, yaw_rate))
            lever = sticks.throttle - 0.5
            band = math.copysign(max(abs(lever) - _ALT_HOLD_BAND, 0.0), lever) / (0.5 - _ALT_HOLD_BAND)
            return QuadReference("attitude", AttitudeReference(
                phi, theta, None, None, yaw_rate, -band * float(values["ALT_STICK_VZ"])))
        h = design.options.hover_height_m
        if sticks == (0.0, 0.0, 0.5, 0.0):   # centred: exactly the take-off to the hover point
            return QuadReference("position", PositionReference(0.0, 0.0, -h))
        span = float(values["POS_STICK_XY"])
        height = h + (sticks.throttle - 0.5) * 2.0 * float(values["POS_STICK_Z"])
        return QuadReference("position", PositionReference(
            sticks.pitch * span, sticks.roll * span, -max(height, 0.1),
            sticks.yaw * float(values["POS_STICK_YAW"])))

    def offboard_reference(self, design: QuadDesign, msg: Any, current: Any,
                           values: Mapping[str, float]) -> QuadReference | str:
        if msg.get_type() == "SET_ATTITUDE_TARGET":
            return self._attitude_setpoint(design, msg, current, values)
        if msg.get_type() != "SET_POSITION_TARGET_LOCAL_NED":
            return f"{msg.get_type()} is not a setpoint of the quadrotor"
        if msg.coordinate_frame != _FRAME_LOCAL_NED:
            return f"frame {msg.coordinate_frame}: the quadrotor takes MAV_FRAME_LOCAL_NED (1)"
        if msg.type_mask & _IGNORE_POSITION:
            return "the quadrotor's law takes positions: x, y and z must be given"
        x, y, z = float(msg.x), float(msg.y), float(msg.z)
        if not all(math.isfinite(v) and abs(v) <= _OFFBOARD_REACH_M for v in (x, y, z)):
            return f"position ({x}, {y}, {z}) m: finite and within {_OFFBOARD_REACH_M:g} m of home"
        if z > 0.0:
            return f"z {z} m is below the floor (NED: up is negative)"
        yaw = 0.0
        if isinstance(current, QuadReference) and isinstance(current.target, PositionReference):
            yaw = current.target.yaw_rad
        if not msg.type_mask & _IGNORE_YAW:
            if not math.isfinite(msg.yaw):
                return "yaw is not finite"
            yaw = wrap_pi(float(msg.yaw))
        return QuadReference("position", PositionReference(x, y, z, yaw))

    def _attitude_setpoint(self, design: QuadDesign, msg: Any, current: Any,
                           values: Mapping[str, float]) -> QuadReference | str:
        mask = msg.type_mask
        if mask & px4.ATTITUDE_TARGET_IGNORE_ATTITUDE:
            return ("no attitude (type_mask bit 7): body rates alone (ACRO) are not flown by the "
                    "quadrotor")
        rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        if any(not mask & bit and rate != 0.0 for bit, rate in zip(px4.ATTITUDE_TARGET_IGNORE_RATES, rates)):
            return ("body rates are not flown, the attitude is: ignore them (type_mask bits 0-2) "
                    "or send zeros")
        w, x, y, z = (float(c) for c in msg.q)
        norm = math.sqrt(w * w + x * x + y * y + z * z)
        if not math.isfinite(norm) or norm < 1e-6:
            return "the attitude quaternion is zero or not finite"
        w, x, y, z = w / norm, x / norm, y / norm, z / norm
        # the ZYX Euler angles of the body's attitude in the local NED frame
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        lim = float(values["STAB_TILT_MAX"])
        if mask & px4.ATTITUDE_TARGET_IGNORE_THROTTLE:
            kept = current.target if isinstance(current, QuadReference) else None
            thrust_n = (kept.thrust_n if isinstance(kept, AttitudeReference) and kept.thrust_n is not None
                        else design.params.weight_n)
        elif mask & px4.ATTITUDE_TARGET_THRUST_BODY_SET:   # no field of the common dialect pymavlink parses
            return "thrust_body (type_mask bit 5) is not taken: send thrust"
        else:
            thrust = float(msg.thrust)
            if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
                return f"thrust {thrust} is not in 0..1"
            thrust_n = thrust * full_thrust_n(design)
        return QuadReference("attitude", AttitudeReference(
            min(max(roll, -lim), lim), min(max(pitch, -lim), lim), thrust_n, wrap_pi(yaw)))

    def hold_reference(self, design: QuadDesign, estimate: QuadState | None, current: Any,
                       mode: ModeSpec | None = None) -> QuadReference:
        if estimate is not None and estimate.calibrated and all(math.isfinite(v) for v in estimate.nav[:3]):
            n = estimate.nav
            north, east, down, yaw = n.north_m, n.east_m, n.down_m, n.psi_rad
        elif isinstance(current, QuadReference) and isinstance(current.target, PositionReference):
            t = current.target
            north, east, down, yaw = t.north_m, t.east_m, t.down_m, t.yaw_rad
        else:
            north, east, down, yaw = 0.0, 0.0, -design.options.hover_height_m, 0.0
        if mode is not None and mode.sub == px4.SUB_AUTO_LOITER:
            return QuadReference("position", PositionReference(north, east, min(down, 0.0), yaw))
        return QuadReference("land", PositionReference(north, east, 0.0, yaw))

    def manual_command(self, design: QuadDesign, estimate: Any, sticks: Sticks,
                       values: Mapping[str, float]) -> MotorCommand:
        return MOTORS_OFF   # it has no MANUAL mode: never asked

    def failsafe_command(self, design: QuadDesign, estimate: Any) -> MotorCommand:
        return MOTORS_OFF

    def actuators(self, command: MotorCommand) -> tuple[float, ...]:
        return command.actuators

    # --- what is shown -----------------------------------------------------------------------
    def landed(self, design: QuadDesign, estimate: QuadState, command: Any) -> bool:
        """Near the floor with the motors stopped (or not yet calibrated, on the floor)."""
        if not estimate.calibrated:
            return True
        rest = design.start.rest_height_m if design.start is not None else 0.0
        motors_off = command is None or max(command.actuators) == 0.0
        return motors_off and -estimate.nav.down_m < rest + 2.0 * design.options.land_height_m

    def view(self, design: QuadDesign, estimate: QuadState, reference: Any, command: Any) -> VehicleView:
        n = estimate.nav
        speed = math.sqrt(n.u_mps * n.u_mps + n.v_mps * n.v_mps + n.w_mps * n.w_mps)
        duties = command.actuators if command is not None else (0.0,) * 4
        phi_ref = command.phi_ref_rad if command is not None else math.nan
        theta_ref = command.theta_ref_rad if command is not None else math.nan
        valid = n.position_valid
        return VehicleView(n.phi_rad, n.theta_rad, (n.p_radps, n.q_radps, n.r_radps), speed,
                           min(max(sum(duties) / 4.0, 0.0), 1.0), phi_ref, theta_ref, 0.0,
                           yaw_rad=n.psi_rad,
                           position_ned_m=(n.north_m, n.east_m, n.down_m) if valid else None,
                           velocity_ned_mps=(n.vn_mps, n.ve_mps, n.vd_mps) if valid else None,
                           landed=self.landed(design, estimate, command))

    def battery(self, design: QuadDesign, reading: Any, command: Any) -> BatteryState:
        """The power module's last reading, as the node received it (BATTERY_STATUS from the
        plant): voltage, current, the charge left of the pack's capacity."""
        capacity_ah = design.airframe.battery_capacity_ah if design.airframe is not None else math.nan
        if reading is None:
            return BatteryState(voltage_v=math.nan, cells=1, measured=True)
        left = math.nan
        if math.isfinite(reading.consumed_mah) and capacity_ah > 0.0:
            start = design.start.soc if design.start is not None else 1.0
            left = min(max(start - reading.consumed_mah * 1e-3 / capacity_ah, 0.0), 1.0)
        return BatteryState(reading.voltage_v, 1, True,
                            reading.current_a if math.isfinite(reading.current_a) else None,
                            left if math.isfinite(left) else None)

    def estimate_finite(self, estimate: QuadState) -> bool:
        return all(math.isfinite(v) for v in estimate.nav[:15])

    def sensors(self, design: QuadDesign) -> int:
        present = SENSORS_PRESENT & ~px4.SENSOR_GPS
        source = design.options.position_source
        if source == "gps":
            present |= px4.SENSOR_GPS
        elif source == "mocap":
            present |= px4.SENSOR_VISION_POSITION
        return present | px4.SENSOR_Z_ALTITUDE_CONTROL | px4.SENSOR_XY_POSITION_CONTROL

    def describe_reference(self, reference: Any) -> str:
        if not isinstance(reference, QuadReference) or reference.target is None:
            return "motors off"
        t = reference.target
        if reference.mode == "land":
            return f"holding north {t.north_m:+.2f} m, east {t.east_m:+.2f} m and descending to land"
        if isinstance(t, PositionReference):
            return (f"holding north {t.north_m:+.2f} m, east {t.east_m:+.2f} m, height "
                    f"{-t.down_m:.2f} m, heading {math.degrees(t.yaw_rad):+.0f} deg")
        if isinstance(t, AttitudeReference):
            heading = (f"heading rate {math.degrees(t.yaw_rate_radps):+.0f} deg/s" if t.yaw_rad is None
                       else f"heading {math.degrees(t.yaw_rad):+.0f} deg")
            lift = (f"climb rate {-t.vd_mps:+.2f} m/s" if t.thrust_n is None
                    else f"thrust {t.thrust_n:.2f} N")
            return (f"roll {math.degrees(t.phi_rad):+.1f} deg, pitch {math.degrees(t.theta_rad):+.1f} "
                    f"deg, {heading}, {lift}")
        return f"{reference.mode} {t}"

    def follow(self, estimate: QuadState, reference: Any) -> str:
        n = estimate.nav
        t = reference.target if isinstance(reference, QuadReference) else None
        def r(v: float) -> str:
            return "-" if not math.isfinite(v) else f"{v:+.2f}"
        if isinstance(t, AttitudeReference):
            return (f"phi {math.degrees(n.phi_rad):+5.1f} ({math.degrees(t.phi_rad):+.1f}) deg  "
                    f"theta {math.degrees(n.theta_rad):+5.1f} ({math.degrees(t.theta_rad):+.1f}) deg  "
                    f"h {-n.down_m:5.2f} m  psi {math.degrees(n.psi_rad):+4.0f} deg")
        if isinstance(t, PositionReference):
            ref = (t.north_m, t.east_m, 0.0 if reference.mode == "land" else -t.down_m)
        else:
            ref = (math.nan,) * 3
        return (f"N {n.north_m:+6.2f} ({r(ref[0])}) m  E {n.east_m:+6.2f} ({r(ref[1])}) m  "
                f"h {-n.down_m:5.2f} ({r(ref[2])}) m  psi {math.degrees(n.psi_rad):+4.0f} deg")


def _axis_unstable(axis: AxisDesign) -> str | None:
    """Why an attitude loop is not stable: the nominal closed loop Aa - Ba K, and the error loop
    with the integrator (its state the angle error's sum), from the design's matrices."""
    Aa, Ba = axis.augmented()
    z = np.abs(np.linalg.eigvals(Aa - Ba @ axis.K[None, :]))
    if not np.all(np.isfinite(z)) or z.max() >= 1.0:
        return f"the {axis.name} loop is unstable (|z| {z.max():.4f})"
    if axis.integral:
        n = Aa.shape[0]
        Ai = np.zeros((n + 1, n + 1))
        Ai[:n, :n], Ai[n, 0], Ai[n, n] = Aa, axis.dt_s, 1.0
        Bi = np.vstack([Ba, [[0.0]]])
        z = np.abs(np.linalg.eigvals(Ai - Bi @ axis.K_e[None, :]))
        if not np.all(np.isfinite(z)) or z.max() >= 1.0:
            return f"the {axis.name} loop's error loop is unstable (|z| {z.max():.4f})"
    return None


PROFILE = QuadGcsProfile()
