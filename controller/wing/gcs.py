"""The wing's side of the ground-station link (``controller.gcs.profile``).

Modes (PX4's names and encoding): MANUAL, the sticks straight to the elevons and the motor
(centred sticks give the trim surfaces, as PX4's TRIM_PITCH does; throttle 0..1 is the motor
voltage over the battery's); STABILIZED, the sticks set the law's references (throttle: the
airspeed around the trim one, roll stick: the bank angle, pitch stick: the climb slope);
OFFBOARD, the references from SET_ATTITUDE_TARGET (roll of the quaternion: the bank, its pitch:
the climb slope, thrust: the airspeed as the throttle stick sets it); AUTO.LOITER (PX4's Hold, as
the wing can: the failsafe's flight, asked for); AUTO.MISSION while a scenario flies its own
references. The failsafe (sticks, ground station or offboard setpoints
lost) levels the wings and holds the airspeed it was asked for, in level flight.

Parameters: the design's (``DesignOptions``: LQR weights, the pole rule's poles, the observer's
acquisition poles and its gain phase, the design airspeed, the climb margin), a change of which
re-designs the law and the observer; the law's live ones (reference rate limits, stall
margins, approach); the estimator (SENS_OBSERVER, a rebuild with the state carried over); and
the stick scalings of the modes.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from aircraft.propulsion import omega_for_voltage, simplified_thrust_n
from aircraft.wing.mixer import elevator_aileron, elevons
from common.errors import InputError
from controller.flight_controller import FlightController
from controller.gcs import px4
from controller.gcs.params import DESIGN, LIVE, MODE, ParamSpec, index_of
from controller.gcs.profile import (
    KIND_AUTO, KIND_HOLD, KIND_MANUAL, KIND_OFFBOARD, KIND_STABILIZED, BatteryState, GcsProfile,
    ModeSpec, Sticks, VehicleView,
)
from controller.wing.design import Design, DesignOptions
from controller.wing.law import Command, Reference, ReferenceRates, UPhiGammaLaw
from observer.luenberger import LuenbergerObserver, StateEstimate
from observer.model import KINDS

_D = DesignOptions()
_RATES = ReferenceRates()
_STATES = ("U", "V", "W", "P", "Q", "R", "PHI", "THETA")
_METHODS = {0: "lqr", 1: "poles"}
_GAINS = {0: "kalman", 1: "poles"}
_TURBULENCE = {0: "light", 1: "moderate", 2: "severe"}
_ESTIMATORS = {0: "improved", 1: "baseline"}
#: the wing's 3S pack: what the flight node knows of it (it has no battery sensor)
_CELLS = 3


def _design_specs() -> list[ParamSpec]:
    s = [ParamSpec("DSGN_METHOD", "int", index_of(_METHODS, _D.method), 0, 1, "",
                   "design method: 0 LQR, 1 the paper's pole rule", DESIGN, _METHODS),
         ParamSpec("DSGN_AIRSPD", "float", _D.airspeed_mps, 12.0, 22.0, "m/s",
                   "design (trim) airspeed, the centre of the airspeed schedule", DESIGN),
         ParamSpec("DSGN_MIN_RE", "float", _D.min_real_part, 0.1, 10.0, "1/s",
                   "pole rule: slowest allowed closed-loop real part", DESIGN),
         ParamSpec("DSGN_CLIMB_MRG", "float", _D.climb_thrust_margin, 0.1, 1.0, "",
                   "fraction of the excess thrust a climb may use", DESIGN)]
    for name, value in zip(("U", "PHI", "GAM"), _D.integrator_poles):
        s.append(ParamSpec(f"DSGN_IPOLE_{name}", "float", value, -20.0, -0.01, "1/s",
                           f"pole rule: the {name.lower()} integrator's pole", DESIGN))
    for name, value in zip(_STATES, _D.lqr_state_max):
        s.append(ParamSpec(f"LQR_XMAX_{name}", "float", value, 0.01, 100.0, "SI",
                           f"LQR (Bryson): largest acceptable {name.lower()} deviation", DESIGN))
    for name, value in zip(("U", "PHI", "GAMMA"), _D.lqr_integral_max):
        s.append(ParamSpec(f"LQR_ZMAX_{name}", "float", value, 0.01, 100.0, "SI s",
                           f"LQR (Bryson): largest acceptable {name.lower()} error integral", DESIGN))
    for name, value in zip(("ELEV", "AIL", "THRUST"), _D.lqr_input_max):
        s.append(ParamSpec(f"LQR_UMAX_{name}", "float", value, 0.01, 100.0, "SI",
                           f"LQR (Bryson): largest acceptable {name.lower()} deviation", DESIGN))
    for i, value in enumerate(_D.observer_poles):
        s.append(ParamSpec(f"OBS_POLE_{i + 1}", "float", value, -150.0, -0.1, "1/s",
                           f"observer acquisition pole {i + 1} (paper eq. 48)", DESIGN))
    s += [ParamSpec("OBS_GAIN", "int", index_of(_GAINS, _D.observer_gain), 0, 1, "",
                    "observer gain after the acquisition: 0 the cruise (Kalman) gain, 1 the "
                    "acquisition poles throughout", DESIGN, _GAINS),
          ParamSpec("OBS_ACQ_T", "float", _D.acquisition_s, 0.0, 30.0, "s",
                    "acquisition: the warm-up at trim commands and acquisition gain", DESIGN),
          ParamSpec("OBS_TURB", "int", index_of(_TURBULENCE, _D.design_turbulence), 0, 2, "",
                    "turbulence the cruise gain is designed for", DESIGN, _TURBULENCE),
          ParamSpec("SENS_OBSERVER", "int", 0, 0, 1, "",
                    "the estimator that flies: 0 improved (the propeller as airspeed probe), "
                    "1 baseline; changed with its state carried over", DESIGN, _ESTIMATORS)]
    return s


def _live_specs() -> list[ParamSpec]:
    return [
        ParamSpec("REF_RATE_U", "float", _RATES.u_mps2, 0.05, 10.0, "m/s^2",
                  "how fast the flown airspeed reference moves", LIVE),
        ParamSpec("REF_RATE_PHI", "float", _RATES.phi_radps, 0.01, 2.0, "rad/s",
                  "how fast the flown bank reference moves (the roll's RHP zero: slow)", LIVE),
        ParamSpec("REF_RATE_GAM", "float", _RATES.gamma_radps, 0.01, 2.0, "rad/s",
                  "how fast the flown climb-slope reference moves", LIVE),
        ParamSpec("FW_STALL_MRG", "float", 1.14, 1.0, 2.0, "",
                  "stall protection: the protected lift coefficient is Cl_max / this", LIVE),
        ParamSpec("FW_STALL_MRG_AP", "float", 1.05, 1.0, 2.0, "",
                  "stall protection on approach: Cl_max / this", LIVE),
        ParamSpec("FW_APPROACH", "int", 0, 0, 1, "", "approach (the approach stall margin)", LIVE,
                  {0: "off", 1: "on"}),
    ]


def _mode_specs() -> list[ParamSpec]:
    return [
        ParamSpec("STAB_PHI_MAX", "float", 0.6, 0.05, 1.0, "rad",
                  "STABILIZED and OFFBOARD: bank at full roll stick, and the bank limit", MODE),
        ParamSpec("STAB_GAM_MAX", "float", 0.1, 0.01, 0.3, "rad",
                  "STABILIZED and OFFBOARD: climb slope at full pitch stick, and its limit", MODE),
        ParamSpec("STAB_U_SPAN", "float", 5.0, 0.0, 10.0, "m/s",
                  "STABILIZED and OFFBOARD: airspeed above (below) the trim one at full "
                  "(zero) throttle", MODE),
    ]


class WingGcsProfile(GcsProfile):
    modes = (
        ModeSpec("MANUAL", px4.MAIN_MANUAL, 0, KIND_MANUAL,
                 "the sticks straight to the elevons and the motor"),
        ModeSpec("STABILIZED", px4.MAIN_STABILIZED, 0, KIND_STABILIZED,
                 "the sticks set the airspeed, bank and climb-slope references"),
        ModeSpec("OFFBOARD", px4.MAIN_OFFBOARD, 0, KIND_OFFBOARD,
                 "SET_ATTITUDE_TARGET sets the references"),
        ModeSpec("AUTO.LOITER", px4.MAIN_AUTO, px4.SUB_AUTO_LOITER, KIND_HOLD,
                 "PX4's Hold as the wing can: wings level, the airspeed held, level flight (no "
                 "loiter circle: the law has no position)"),
        ModeSpec("AUTO.MISSION", px4.MAIN_AUTO, px4.SUB_AUTO_MISSION, KIND_AUTO,
                 "a scenario flies its references", selectable=False,
                 refusal="flying a mission is the next step: a mission is stored, not flown yet"),
    )
    offboard_messages = ("SET_ATTITUDE_TARGET",)

    # --- parameters --------------------------------------------------------------------------
    def parameters(self) -> tuple[ParamSpec, ...]:
        return tuple(_design_specs() + _live_specs() + _mode_specs())

    def design_options(self, base: DesignOptions, values: Mapping[str, float]) -> DesignOptions:
        v = values
        try:
            return dataclasses.replace(
                base,
                method=_METHODS[int(v["DSGN_METHOD"])],
                airspeed_mps=float(v["DSGN_AIRSPD"]),
                min_real_part=float(v["DSGN_MIN_RE"]),
                climb_thrust_margin=float(v["DSGN_CLIMB_MRG"]),
                integrator_poles=tuple(float(v[f"DSGN_IPOLE_{n}"]) for n in ("U", "PHI", "GAM")),
                lqr_state_max=tuple(float(v[f"LQR_XMAX_{n}"]) for n in _STATES),
                lqr_integral_max=tuple(float(v[f"LQR_ZMAX_{n}"]) for n in ("U", "PHI", "GAMMA")),
                lqr_input_max=tuple(float(v[f"LQR_UMAX_{n}"]) for n in ("ELEV", "AIL", "THRUST")),
                observer_poles=tuple(float(v[f"OBS_POLE_{i + 1}"]) for i in range(8)),
                observer_gain=_GAINS[int(v["OBS_GAIN"])],
                acquisition_s=float(v["OBS_ACQ_T"]),
                design_turbulence=_TURBULENCE[int(v["OBS_TURB"])])
        except KeyError as exc:
            raise InputError(f"no design parameter {exc}") from None

    def design_values(self, design: Design) -> dict[str, float]:
        o = design.options
        out = {"DSGN_METHOD": index_of(_METHODS, o.method), "DSGN_AIRSPD": o.airspeed_mps,
               "DSGN_MIN_RE": o.min_real_part, "DSGN_CLIMB_MRG": o.climb_thrust_margin,
               "OBS_GAIN": index_of(_GAINS, o.observer_gain), "OBS_ACQ_T": o.acquisition_s,
               "OBS_TURB": index_of(_TURBULENCE, o.design_turbulence)}
        out.update({f"DSGN_IPOLE_{n}": p for n, p in zip(("U", "PHI", "GAM"), o.integrator_poles)})
        out.update({f"LQR_XMAX_{n}": x for n, x in zip(_STATES, o.lqr_state_max)})
        out.update({f"LQR_ZMAX_{n}": x for n, x in zip(("U", "PHI", "GAMMA"), o.lqr_integral_max)})
        out.update({f"LQR_UMAX_{n}": x for n, x in zip(("ELEV", "AIL", "THRUST"), o.lqr_input_max)})
        out.update({f"OBS_POLE_{i + 1}": p for i, p in enumerate(o.observer_poles)})
        return out

    def estimator(self, values: Mapping[str, float]) -> str:
        return _ESTIMATORS[int(values.get("SENS_OBSERVER", 0))]

    def estimator_value(self, kind: str) -> dict[str, float]:
        return {"SENS_OBSERVER": index_of(_ESTIMATORS, kind)}

    def check_design(self, design: Design, estimator: str) -> str | None:
        """Each schedule point's closed loop (the augmented A - B [K K_i] of its own linear
        model) and each observer kind's error dynamics in both gain phases, computed here from
        the design's matrices rather than read from what the design says of itself."""
        for p in design.points:
            m = p.model
            a_aug = np.block([[m.A, np.zeros((8, 3))], [p.C_c, np.zeros((3, 3))]])
            b_aug = np.vstack([m.B, np.zeros((3, 3))])
            closed = np.linalg.eigvals(a_aug - b_aug @ np.hstack([p.K, p.K_i]))
            if not np.all(np.isfinite(closed)) or closed.real.max() >= 0.0:
                return (f"the closed loop at {m.trim.airspeed_mps:.1f} m/s is unstable (pole "
                        f"{closed[np.argmax(closed.real)]:.3f} 1/s)")
            for kind in KINDS:
                for cruise in (False, True):
                    if cruise and design.options.observer_gain != "kalman":
                        continue
                    z = np.linalg.eigvals(p.observer.error_dynamics(kind, cruise))
                    if not np.all(np.isfinite(z)) or np.abs(z).max() >= 1.0:
                        phase = "cruise" if cruise else "acquisition"
                        return (f"the {kind} observer's {phase} gain at {m.trim.airspeed_mps:.1f} "
                                f"m/s is unstable (|z| {np.abs(z).max():.4f})")
        return None

    def apply_live(self, design: Design, controller: FlightController,
                   values: Mapping[str, float]) -> None:
        law = controller.law
        if not isinstance(law, UPhiGammaLaw):   # another law of the wing has its own parameters
            return
        law.rates = ReferenceRates(float(values["REF_RATE_U"]), float(values["REF_RATE_PHI"]),
                                   float(values["REF_RATE_GAM"]))
        law.set_stall_margins(float(values["FW_STALL_MRG"]), float(values["FW_STALL_MRG_AP"]))
        law.approach = bool(int(values["FW_APPROACH"]))

    # --- taking over -------------------------------------------------------------------------
    def transfer(self, old: FlightController, new: FlightController) -> None:
        if isinstance(new.observer, LuenbergerObserver) and isinstance(old.observer, LuenbergerObserver):
            new.observer.carry_on_from(old.observer)
        ref = old.reference
        target = old.command_ahead or old.last_command
        if isinstance(new.law, UPhiGammaLaw) and isinstance(old.law, UPhiGammaLaw) and target is not None:
            ahead = new.law.take_over(old.law, old.estimate, ref, target)
        else:
            ahead = new.law.command(old.estimate, ref)
        new.carry_on_from(old, ahead if old.engaged else None)
        if not old.engaged:
            new.discard_ahead()

    def engage(self, design: Design, controller: FlightController) -> None:
        if isinstance(controller.law, UPhiGammaLaw):
            controller.law.reset(controller.estimate)
        controller.discard_ahead()

    # --- references and commands -------------------------------------------------------------
    @staticmethod
    def _airspeed(design: Design, throttle: float, values: Mapping[str, float]) -> float:
        speeds = design.airspeeds_mps
        u = design.nominal.model.trim.u_mps + (throttle - 0.5) * 2.0 * float(values["STAB_U_SPAN"])
        return min(max(u, float(speeds[0])), float(speeds[-1]))

    def stick_reference(self, design: Design, sticks: Sticks, values: Mapping[str, float],
                        mode: ModeSpec | None = None) -> Reference:
        if sticks == (0.0, 0.0, 0.5, 0.0):
            # centred sticks: exactly the law's level-flight reference at the trim airspeed
            return Reference(design.nominal.model.trim.u_mps, 0.0, 0.0)
        return Reference(self._airspeed(design, sticks.throttle, values),
                         sticks.roll * float(values["STAB_PHI_MAX"]),
                         -sticks.pitch * float(values["STAB_GAM_MAX"]))

    def offboard_reference(self, design: Design, msg: Any, current: Any,
                           values: Mapping[str, float]) -> Reference | str:
        if msg.get_type() != "SET_ATTITUDE_TARGET":
            return f"{msg.get_type()} is not a setpoint of the wing"
        if not isinstance(current, Reference):
            current = Reference(design.nominal.model.trim.u_mps, 0.0, 0.0)
        u, phi, gamma = current.u_mps, current.phi_rad, current.gamma_rad
        mask = msg.type_mask
        if not mask & px4.ATTITUDE_TARGET_IGNORE_ATTITUDE:
            w, x, y, z = (float(c) for c in msg.q)
            norm = math.sqrt(w * w + x * x + y * y + z * z)
            if not math.isfinite(norm) or norm < 1e-6:
                return "the attitude quaternion is zero or not finite"   # PX4 ignores it too
            w, x, y, z = w / norm, x / norm, y / norm, z / norm
            roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
            pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
            lim_phi, lim_gamma = float(values["STAB_PHI_MAX"]), float(values["STAB_GAM_MAX"])
            phi = min(max(roll, -lim_phi), lim_phi)
            gamma = min(max(pitch, -lim_gamma), lim_gamma)
        if not mask & px4.ATTITUDE_TARGET_IGNORE_THROTTLE:
            thrust = float(msg.thrust)
            if not (math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
                return f"thrust {thrust} is not in 0..1"
            u = self._airspeed(design, thrust, values)
        return Reference(u, phi, gamma)

    def hold_reference(self, design: Design, estimate: StateEstimate, current: Any,
                       mode: ModeSpec | None = None) -> Reference:
        if isinstance(current, Reference):
            u = current.u_mps
        elif estimate is None:   # nothing flown yet: the trim airspeed
            u = design.nominal.model.trim.u_mps
        else:   # from MANUAL: the airspeed flown, within the schedule
            speeds = design.airspeeds_mps
            u = min(max(estimate.u_mps, float(speeds[0])), float(speeds[-1]))
        return Reference(u, 0.0, 0.0)

    def manual_command(self, design: Design, estimate: StateEstimate, sticks: Sticks,
                       values: Mapping[str, float]) -> Command:
        af = design.params
        trim = design.nominal.model.trim
        emax = af.elevon_max_rad
        # stick forward: nose down, trailing edges down (+); stick right: roll right, which is a
        # negative aileron (a positive one lowers the right trailing edge, rolling left)
        left, right = elevons(trim.elevator_rad + sticks.pitch * emax,
                              trim.aileron_rad - sticks.roll * emax)
        left, right = min(max(left, -emax), emax), min(max(right, -emax), emax)
        voltage = min(max(sticks.throttle, 0.0), 1.0) * af.battery_voltage_v
        return self._command(design, estimate, left, right, voltage)

    def failsafe_command(self, design: Design, estimate: StateEstimate) -> Command:
        return self._command(design, estimate, 0.0, 0.0, 0.0)

    @staticmethod
    def _command(design: Design, estimate: StateEstimate, left: float, right: float,
                 voltage: float) -> Command:
        """A command of given actuators, with the thrust the baseline observer takes: the
        propeller model's steady thrust at this voltage and the estimated airspeed."""
        af, obs = design.params, design.nominal.observer
        u_air = max(estimate.u_mps, 1.0)
        thrust = 0.0
        if voltage > 0.0:
            omega = omega_for_voltage(
                voltage - af.motor.resistance_ohm * af.motor.kv_radps_per_v * obs.torque_offset_nm,
                u_air, design.propeller, af.motor)
            thrust = max(simplified_thrust_n(omega, u_air, design.propeller) + obs.thrust_offset_n, 0.0)
        elevator, aileron = elevator_aileron(left, right)
        return Command(left, right, voltage, elevator, aileron, thrust, math.nan, math.inf,
                       False, False)

    def actuators(self, command: Command) -> tuple[float, float, float]:
        return command.actuators

    # --- what is shown -----------------------------------------------------------------------
    def view(self, design: Design, estimate: StateEstimate, reference: Any, command: Any) -> VehicleView:
        nav_roll = nav_gamma = math.nan
        error = 0.0
        if isinstance(reference, Reference):
            nav_roll, nav_gamma = reference.phi_rad, reference.gamma_rad
            error = reference.u_mps - estimate.u_mps
        throttle = 0.0 if command is None else command.voltage_v / design.params.battery_voltage_v
        # the climb slope the law holds, shown as a pitch target: theta = gamma + alpha
        alpha = math.atan2(estimate.w_mps, max(estimate.u_mps, 1e-3))
        return VehicleView(estimate.phi_rad, estimate.theta_rad,
                           (estimate.p_radps, estimate.q_radps, estimate.r_radps),
                           estimate.airspeed_mps, min(max(throttle, 0.0), 1.0),
                           nav_roll, nav_gamma + alpha, error)

    def battery(self, design: Design, reading: Any, command: Any) -> BatteryState:
        # an ideal source in the plant, and no battery sensor in the node: the nominal pack
        return BatteryState(voltage_v=design.params.battery_voltage_v, cells=_CELLS, measured=False)

    def estimate_finite(self, estimate: StateEstimate) -> bool:
        return all(math.isfinite(v) for v in estimate[:8])

    def describe_reference(self, reference: Any) -> str:
        if not isinstance(reference, Reference):
            return "no reference"
        if reference.phi_rad == 0.0 and reference.gamma_rad == 0.0:
            return f"wings level, holding {reference.u_mps:.1f} m/s in level flight"
        return (f"u {reference.u_mps:.1f} m/s, bank {math.degrees(reference.phi_rad):+.1f} deg, "
                f"climb slope {math.degrees(reference.gamma_rad):+.1f} deg")

    def follow(self, estimate: StateEstimate, reference: Any) -> str:
        def ref(value: float, scale: float, fmt: str) -> str:
            return "-" if not math.isfinite(value) else format(value * scale, fmt)
        r = reference if isinstance(reference, Reference) else Reference(math.nan, math.nan, math.nan)
        return (f"u {estimate.u_mps:5.2f} ({ref(r.u_mps, 1.0, '.2f')}) m/s  "
                f"phi {math.degrees(estimate.phi_rad):+6.1f} ({ref(r.phi_rad, 180 / math.pi, '+.1f')}) deg  "
                f"gamma {math.degrees(estimate.gamma_rad):+5.1f} ({ref(r.gamma_rad, 180 / math.pi, '+.1f')}) deg")


PROFILE = WingGcsProfile()
