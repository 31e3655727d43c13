"""The quadrotor's flight stack: papers 001 and 002's laws on its own estimator.

Run time (what the flight node imports): the design read back from its artefact
(``controller.quad.design``), the estimator (``controller.quad.estimator``: the rest calibration,
Mahony's attitude filter and a Kalman position filter on the position source, paper 002's angle
and rotor-drag observers) and the laws (``controller.quad.law``: paper 001's cascade, paper 002's
traditional scheme and designs #1 and #2). Design time and analysis (``controller.quad.synthesis``,
``report``, ``claims``, ``plots``) are imported when called.

The estimators: ``aided`` (the default: the attitude filter's tilt corrected with the position
source's accelerations) and ``unaided`` (the hover assumption), each run in shadow beside the
other. The laws: ``cascade`` flies position references (every scenario but ``quad-velocity``),
the velocity schemes velocity references (``quad-velocity``, ``traditional`` by default).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from types import MappingProxyType
from typing import Any

from aircraft.quad.linear import QuadStart
from aircraft.registry import AirframeDescription
from aircraft.scenario import Scenario
from common.errors import InputError
from controller.flight_controller import AIDING_SENSORS, FlightController, ShadowObserver
from controller.quad.design import DESIGN_TYPES, QuadDesign, QuadDesignOptions
from controller.quad.estimator import ESTIMATORS, NAN_STATE, QuadState, QuadStateEstimator, divergence
from controller.quad.law import (
    LAWS, MotorCommand, PositionReference, QuadFlightLaw, QuadReference, VelocityReference,
)
from controller.stack import FlightStack, Telemetry

_MOTORS = range(1, 5)
_MODE_CODES = {"idle": 0.0, "position": 1.0, "velocity": 2.0, "land": 3.0, "attitude": 4.0}

#: one row per control tick of a flight, every column SI and absolute, NED; motors in channel
#: order. ``u, v, w`` the body velocity over the ground, ``u_air…`` relative to the air;
#: ``u_est, v_est`` the flight's body velocity estimate: the position filter's when a position
#: source has initialised it, else the rotor-drag observer's (paper 002 section IV-D).
LOG_COLUMNS = (
    "t_s", "north_m", "east_m", "down_m", "vn_mps", "ve_mps", "vd_mps", "u", "v", "w", "u_est", "v_est",
    "phi", "theta", "psi", "p", "q", "r", "north_ref_m", "east_ref_m", "down_ref_m", "u_ref", "v_ref",
    *(f"voltage_{n}_v" for n in _MOTORS), *(f"omega_{n}_radps" for n in _MOTORS),
    "mode", "north_est_m", "east_est_m", "down_est_m", "vn_est_mps", "ve_est_mps", "vd_est_mps",
    "phi_est", "theta_est", "psi_est", "p_est", "q_est", "r_est",
    "u_drag_est", "v_drag_est", "theta_drag_est", "phi_drag_est", "theta_angle_est", "phi_angle_est",
    "phi_est_shadow", "theta_est_shadow", "u_air", "v_air", "w_air",
    *(f"duty_{n}" for n in _MOTORS), *(f"current_{n}_a" for n in _MOTORS),
    *(f"thrust_{n}_n" for n in _MOTORS), "battery_v", "battery_v_est", "position_valid", "soc",
    "feet_on_ground",
    "collective_n", "altitude_force_n", "altitude_saturation", "saturated", "phi_ref", "theta_ref",
    "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z",
)

_REFERENCE_COLUMNS = ("north_ref_m", "east_ref_m", "down_ref_m", "u_ref", "v_ref", "mode")
_ESTIMATE_COLUMNS = ("u_est", "v_est", "north_est_m", "east_est_m", "down_est_m", "vn_est_mps",
                     "ve_est_mps", "vd_est_mps", "phi_est", "theta_est", "psi_est", "p_est", "q_est",
                     "r_est", "u_drag_est", "v_drag_est", "theta_drag_est", "phi_drag_est",
                     "theta_angle_est", "phi_angle_est", "battery_v_est", "position_valid")
_COMMAND_COLUMNS = ("collective_n", "altitude_force_n", "altitude_saturation", "saturated", "phi_ref",
                    "theta_ref")

#: one row per answered HIL_SENSOR; estimates are those the law used at that tick (before the
#: update with its sample); NaN where nothing was computed (no command yet)
NODE_RECORD_COLUMNS = (
    ("time_usec", "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
    + _REFERENCE_COLUMNS + _ESTIMATE_COLUMNS + ("phi_est_shadow", "theta_est_shadow")
    + _COMMAND_COLUMNS + ("engaged", "sample_used")
)

_NAN6 = (math.nan,) * 6


def reference_values(ref: QuadReference) -> tuple[float, ...]:
    """The log's reference columns: north, east, down of a position or landing target (NaN
    else), u, v of a velocity target (NaN else), the mode's code (0 idle, 1 position,
    2 velocity, 3 land, 4 attitude)."""
    nan = math.nan
    t = ref.target
    if isinstance(t, PositionReference):
        return (t.north_m, t.east_m, t.down_m, nan, nan, _MODE_CODES[ref.mode])
    if isinstance(t, VelocityReference):
        return (nan, nan, t.down_m, t.u_mps, t.v_mps, _MODE_CODES[ref.mode])
    return (nan, nan, nan, nan, nan, _MODE_CODES[ref.mode])


def estimate_values(e: QuadState) -> tuple[float, ...]:
    """The log's estimate columns (``_ESTIMATE_COLUMNS``)."""
    n = e.nav
    u, v = (n.u_mps, n.v_mps) if n.position_valid else (e.drag.u_mps, e.drag.v_mps)
    return (u, v, *n[:6], *n[9:15], *e.drag, *e.tilt, e.battery_v, float(n.position_valid))


def command_values(cmd: MotorCommand | None) -> tuple[float, ...]:
    if cmd is None:
        return _NAN6
    return (cmd.collective_n, cmd.altitude_force_n, float(cmd.altitude_saturation), float(cmd.saturated),
            cmd.phi_ref_rad, cmd.theta_ref_rad)


class QuadStack(FlightStack):
    estimators = ESTIMATORS
    laws = LAWS
    design_sources = ("aircraft.jsbsim_plant", "aircraft.jsbsim_xml", "aircraft.scenario", "aircraft.quad",
                      "observer.quad", "observer.quad_synthesis", "controller.quad.design",
                      "controller.quad.model", "controller.quad.synthesis", "common.units", "common.earth",
                      "common.artefact", "common.discrete")
    design_types = DESIGN_TYPES
    log_columns = LOG_COLUMNS
    log_from_plant = MappingProxyType({
        "vn_mps": "v_north_mps", "ve_mps": "v_east_mps", "vd_mps": "v_down_mps", "u": "u_mps",
        "v": "v_mps", "w": "w_mps", "u_air": "u_air_mps", "v_air": "v_air_mps", "w_air": "w_air_mps",
        "phi": "phi_rad", "theta": "theta_rad", "psi": "psi_rad", "p": "p_radps", "q": "q_radps",
        "r": "r_radps"})
    node_record_columns = NODE_RECORD_COLUMNS
    sensors = AIDING_SENSORS
    envelope_claims = ("completed and finite", "never below the floor")

    # --- design ---------------------------------------------------------------------------------
    def design_options(self, method: str | None = None, airspeed_mps: float | None = None,
                       min_real_part: float | None = None, position: str | None = None) -> QuadDesignOptions:
        """The quadrotor's design is one (digital pole placement on its JSBSim model): no method,
        airspeed or slowest pole to choose; ``position`` is its position source."""
        for flag, value in (("--design", method), ("--airspeed", airspeed_mps),
                            ("--min-real-part", min_real_part)):
            if value is not None:
                raise InputError(f"the quadrotor's design has no {flag} to choose (a fixed wing's)")
        return QuadDesignOptions() if position is None else QuadDesignOptions(position_source=position)

    def build_design(self, airframe: AirframeDescription, options: QuadDesignOptions) -> QuadDesign:
        from controller.quad.synthesis import design_airframe
        return design_airframe(airframe.params, options)

    def design_options_of(self, design: QuadDesign) -> QuadDesignOptions:
        return design.options

    def design_label(self, design: QuadDesign) -> str:
        return f"poles ({design.options.position_source})"

    def design_matches(self, airframe: AirframeDescription, design: QuadDesign) -> bool:
        return design.airframe == airframe.params

    def design_report(self, design: QuadDesign) -> dict:
        from controller.quad.report import design_report
        return design_report(design)

    def design_text(self, report: dict) -> str:
        from controller.quad.report import design_text
        return design_text(report)

    def trim_report(self, airframe: AirframeDescription, airspeed_mps: float | None) -> dict:
        if airspeed_mps is not None:
            raise InputError(f"the {airframe.name} trims in hover: it has no trim airspeed "
                             f"(--airspeed {airspeed_mps:g} is a fixed wing's)")
        from controller.quad.report import trim_report
        return trim_report(airframe)

    def trim_text(self, report: dict) -> str:
        from controller.quad.report import trim_text
        return trim_text(report)

    # --- run time -------------------------------------------------------------------------------
    def imu_rate_hz(self, design: QuadDesign) -> float:
        return design.options.imu_rate_hz

    def world_choices(self, design: QuadDesign) -> dict[str, Any]:
        return {"position_source": design.options.position_source}

    def start_point(self, design: QuadDesign) -> QuadStart:
        return design.start

    def law_for(self, scenario: Scenario | None, law: str | None) -> str:
        """Paper 001's cascade for position references, paper 002's schemes for velocity ones."""
        chosen = super().law_for(scenario, law)
        if scenario is not None:
            kinds = {s.kind for s in scenario.segments}
            wants = "velocity" if "velocity" in kinds else "position" if "position" in kinds else None
            flies = "position" if chosen == "cascade" else "velocity"
            if wants is not None and wants != flies:
                fit = ["cascade"] if wants == "position" else [x for x in self.laws if x != "cascade"]
                raise InputError(f"scenario {scenario.name!r} asks for {wants} references: law "
                                 f"{' or '.join(fit)}, not {chosen!r}")
        return chosen

    def controller(self, design: QuadDesign, estimator: str | None = None,
                   law: str | None = None) -> FlightController:
        law = law or self.laws[0]
        return FlightController(QuadStateEstimator(design, estimator or self.estimators[0], law),
                                QuadFlightLaw(design, law), design.options.calibration_samples,
                                divergence)

    def monitor(self, design: QuadDesign) -> Any:
        from controller.quad.health import QuadMonitor
        return QuadMonitor(design)

    def telemetry(self, e: QuadState) -> Telemetry:
        """Attitude, heading and rates; for the airspeed the estimated speed (over the ground:
        the estimator has no wind)."""
        n = e.nav
        speed = math.sqrt(n.u_mps * n.u_mps + n.v_mps * n.v_mps + n.w_mps * n.w_mps)
        return Telemetry(n.phi_rad, n.theta_rad, n.psi_rad, n.p_radps, n.q_radps, n.r_radps, speed)

    def gcs_profile(self, law: str | None = None) -> Any:
        """Its ground-station modes give position references: a flight of the cascade's (the
        velocity laws fly without a ground-station link)."""
        if (law or self.laws[0]) != "cascade":
            return None
        from controller.quad.gcs import PROFILE
        return PROFILE

    def shadow(self, design: QuadDesign, estimator: str) -> ShadowObserver:
        other = next(k for k in self.estimators if k != estimator)
        return ShadowObserver(QuadStateEstimator(design, other), other, divergence, NAN_STATE)

    def schedule(self, design: QuadDesign, scenario: Scenario) -> Callable[[float], QuadReference]:
        """The reference at a simulated time: one :class:`QuadReference` per constant segment,
        made here, so that a tick hands over the same object as long as a segment lasts (a sine
        one per call, with its derivative as the reference's vertical speed)."""
        f1, g = design.coefficients.f1_per_s, design.params.gravity_mps2
        fixed: list[QuadReference | None] = []
        for s in scenario.segments:
            if s.kind == "idle":
                fixed.append(QuadReference("idle"))
            elif s.kind == "land":
                fixed.append(QuadReference("land", PositionReference(s.north_m, s.east_m, 0.0, s.yaw_rad)))
            elif s.kind == "velocity":
                u, v = (s.u_mps, s.v_mps) if s.tilt_rad is None else (-g * s.tilt_rad[0] / f1,
                                                                      g * s.tilt_rad[1] / f1)
                fixed.append(QuadReference("velocity", VelocityReference(u, v, -s.height_m, s.yaw_rad)))
            elif s.sine_amplitude_m == 0.0:
                fixed.append(QuadReference("position", PositionReference(s.north_m, s.east_m, -s.height_m,
                                                                         s.yaw_rad)))
            else:
                fixed.append(None)
        segments, index = scenario.segments, scenario.segment_index

        def reference(t_s: float) -> QuadReference:
            i = index(t_s)
            ref = fixed[i]
            if ref is not None:
                return ref
            s = segments[i]
            a, w = s.sine_amplitude_m, s.sine_omega_radps
            return QuadReference("position", PositionReference(
                s.north_m, s.east_m, -(s.height_m + a * math.sin(w * t_s)), s.yaw_rad,
                vd_mps=-a * w * math.cos(w * t_s)))

        return reference

    def node_record_row(self, m: Any, ref: QuadReference, e: QuadState, s: QuadState, cmd: Any,
                        engaged: bool, used: bool) -> tuple:
        return (m.time_usec, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro,
                *reference_values(ref), *estimate_values(e), s.nav.phi_rad, s.nav.theta_rad,
                *command_values(cmd), float(engaged), float(used))

    def log_row(self, t: float, ref: QuadReference, tr: Any, e: QuadState, sh: QuadState,
                cmd: MotorCommand, accel: Sequence[float], gyro: Sequence[float]) -> tuple:
        r = reference_values(ref)
        est = estimate_values(e)
        return (t, tr.north_m, tr.east_m, tr.down_m, tr.v_north_mps, tr.v_east_mps, tr.v_down_mps,
                tr.u_mps, tr.v_mps, tr.w_mps, est[0], est[1], tr.phi_rad, tr.theta_rad, tr.psi_rad,
                tr.p_radps, tr.q_radps, tr.r_radps, *r[:5], *tr.voltage_v, *tr.omega_radps,
                r[5], *est[2:20], sh.nav.phi_rad, sh.nav.theta_rad, tr.u_air_mps, tr.v_air_mps, tr.w_air_mps,
                *tr.duty, *tr.current_a, *tr.thrust_n, tr.battery_v, est[20], est[21], tr.soc,
                float(tr.feet_on_ground), *command_values(cmd), *accel, *gyro)

    # --- analysis -------------------------------------------------------------------------------
    def evaluate(self, log: Any, design: QuadDesign) -> dict:
        from controller.quad.claims import evaluate
        return evaluate(log, design)

    def summary(self, report: dict) -> str:
        from controller.quad.claims import summary
        return summary(report)

    def plot(self, log: Any, path: str) -> None:
        from controller.quad.plots import plot
        plot(log, path)

    def run_sweep(self, name: str, design: QuadDesign, fly: Callable[..., Any], seed: int,
                  estimator: str) -> dict:
        raise ValueError(f"the quadrotor has no sweep {name!r}")

    def sweep_summary(self, report: dict) -> str:
        raise ValueError("the quadrotor has no sweep")

    def sweep_plot(self, report: dict, path: str) -> None:
        raise ValueError("the quadrotor has no sweep")


STACK = QuadStack()
