"""The wing's flight stack: paper 000's u/phi/gamma law and its two IMU-only observers.

Run time (what the flight node imports): the design read back from its artefact
(``controller.wing.design``), the observers (``observer.luenberger``: the baseline of eq. 27 and
the improved one of eq. 29, the propeller as airspeed probe) and the law (``controller.wing.law``).
Design time and analysis (``controller.wing.synthesis``, ``report``, ``claims``, ``plots``,
``sensitivity``) are imported when called.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from aircraft.propulsion import FitResult, MotorParams, SimplifiedPropeller
from aircraft.registry import AirframeDescription
from aircraft.scenario import Scenario
from aircraft.wing.linear import TRIM_AIRSPEED_MPS, LinearModel, TrimPoint
from aircraft.wing.params import WingParams
from common.errors import InputError
from controller.flight_controller import FlightController, ShadowObserver
from controller.stack import FlightStack, Telemetry
from controller.wing.design import Design, DesignOptions, PointDesign
from controller.wing.law import Reference, UPhiGammaLaw
from observer.luenberger import NAN_ESTIMATE, LuenbergerObserver, divergence
from observer.model import KINDS, ObserverPoint

_STATES = ("u", "v", "w", "p", "q", "r", "phi", "theta")

#: one row per control tick of a flight; every column SI and absolute
LOG_COLUMNS = (
    ("t_s", "u_ref", "phi_ref", "gamma_ref") + _STATES + ("gamma",)
    + tuple(f"{c}_est" for c in _STATES)
    + ("airspeed_mps", "alpha_rad", "altitude_m", "delta_left_rad", "delta_right_rad",
       "voltage_v", "omega_radps", "gamma_flown", "gamma_limit", "gamma_clipped",
       "u_est_shadow", "phi_est_shadow", "theta_est_shadow", "w_est_shadow", "gamma_est",
       "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z")
)

#: one row per answered HIL_SENSOR; estimates are those the law used at that tick (before the
#: update with its sample); NaN where nothing was computed (no command yet)
NODE_RECORD_COLUMNS = (
    ("time_usec", "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z",
     "u_ref", "phi_ref", "gamma_ref")
    + tuple(f"{c}_est" for c in _STATES) + ("gamma_est",)
    + tuple(f"{c}_est_shadow" for c in _STATES) + ("gamma_est_shadow",)
    + ("gamma_flown", "gamma_limit", "gamma_clipped", "engaged", "sample_used")
)


def acquisition_updates(design: Design) -> int:
    """IMU samples of the warm-up, when the observer uses its acquisition gain (and the
    controller holds the trim commands)."""
    return int(round(design.options.acquisition_s * design.options.imu_rate_hz))


def design_observer(design: Design, kind: str) -> LuenbergerObserver:
    """An observer of ``kind`` (baseline or improved) on the design's schedule, starting at the
    nominal trim (paper eq. 32: X^0 = trim), with the acquisition gain for the warm-up and then
    the design's cruise gain."""
    return LuenbergerObserver(design.airspeeds_mps, [p.observer for p in design.points], kind,
                              design.propeller, design.params.motor,
                              1.0 / design.options.imu_rate_hz, design.design_index,
                              acquisition_updates=acquisition_updates(design),
                              cruise_gain=design.options.observer_gain == "kalman")


def shadow_kind(kind: str) -> str:
    """The other observer kind, run in shadow to compare the two on the same samples."""
    return next(k for k in KINDS if k != kind)


class WingStack(FlightStack):
    estimators = ("improved", "baseline")
    laws = ("ours", "px4", "px4-default")
    design_sources = ("aircraft.propulsion", "aircraft.jsbsim_plant", "aircraft.jsbsim_xml",
                      "aircraft.scenario", "aircraft.wing", "observer", "controller.wing.design",
                      "controller.wing.synthesis", "common.units", "common.earth",
                      "common.artefact", "common.discrete")
    design_types = (Design, DesignOptions, PointDesign, LinearModel, TrimPoint, ObserverPoint,
                    WingParams, MotorParams, SimplifiedPropeller, FitResult)
    log_columns = LOG_COLUMNS
    log_from_plant = MappingProxyType({
        "u": "u_mps", "v": "v_mps", "w": "w_mps", "p": "p_radps", "q": "q_radps", "r": "r_radps",
        "phi": "phi_rad", "theta": "theta_rad", "gamma": "gamma_rad"})
    node_record_columns = NODE_RECORD_COLUMNS
    sweeps = MappingProxyType({"sensitivity": "the airspeed probe's error against an accelerometer "
                                              "bias and a propeller-model error (in process)"})
    # ours against the PX4-style baseline flying on the observer's airspeed, and on a pitot
    comparison = MappingProxyType({"ours": ("ours", False), "px4": ("px4", False),
                                   "px4 + pitot": ("px4", True)})
    comparison_scenarios = ("steps", "gusts", "paper")
    envelope_claims = ("completed and finite", "alpha stays below the stall", "airspeed stays above",
                       "stays above the ground")

    # --- design ---------------------------------------------------------------------------------
    def design_options(self, method: str | None = None, airspeed_mps: float | None = None,
                       min_real_part: float | None = None, position: str | None = None) -> DesignOptions:
        """The wing's observers read the IMU alone: its design does not depend on ``position``."""
        given = {"method": method, "airspeed_mps": airspeed_mps, "min_real_part": min_real_part}
        return DesignOptions(**{k: v for k, v in given.items() if v is not None})

    def build_design(self, airframe: AirframeDescription, options: DesignOptions) -> Design:
        from controller.wing.synthesis import build_design
        return build_design(airframe.params, options)

    def design_options_of(self, design: Design) -> DesignOptions:
        return design.options

    def design_label(self, design: Design) -> str:
        return design.options.method

    def design_matches(self, airframe: AirframeDescription, design: Design) -> bool:
        return design.params == airframe.params

    def design_report(self, design: Design) -> dict:
        from controller.wing.report import design_report
        return design_report(design)

    def design_text(self, report: dict) -> str:
        from controller.wing.report import design_text
        return design_text(report)

    def trim_report(self, airframe: AirframeDescription, airspeed_mps: float | None) -> dict:
        from controller.wing.report import trim_report
        return trim_report(airframe.params, TRIM_AIRSPEED_MPS if airspeed_mps is None else airspeed_mps)

    def trim_text(self, report: dict) -> str:
        from controller.wing.report import trim_text
        return trim_text(report)

    # --- run time -------------------------------------------------------------------------------
    def imu_rate_hz(self, design: Design) -> float:
        return design.options.imu_rate_hz

    def world_choices(self, design: Design) -> dict[str, Any]:
        return {"airspeed_mps": design.options.airspeed_mps}

    def start_point(self, design: Design) -> TrimPoint:
        return design.nominal.model.trim

    def controller(self, design: Design, estimator: str | None = None,
                   law: str | None = None, integral: bool = True) -> FlightController:
        """``law``: ``ours`` (paper 000's, the default) or the PX4-style baseline, ``px4`` (its
        tuned gains) or ``px4-default`` (PX4's defaults), either with ``:NAME=VALUE,...`` PX4
        parameters set on top (``controller.wing.px4_params.law_params``)."""
        name = self.law_for(None, law)
        if name == "ours":
            flown: Any = UPhiGammaLaw(design, integral=integral)
        else:
            from controller.wing.px4_law import Px4Law
            from controller.wing.px4_params import law_params
            flown = Px4Law(design, law_params(design, name))
        return FlightController(design_observer(design, estimator or self.estimators[0]), flown,
                                acquisition_updates(design), divergence)

    def law_for(self, scenario: Scenario | None, law: str | None) -> str:
        """As the core's, a px4 law's name with its ``:NAME=VALUE,...`` kept (checked when the
        law is made)."""
        base, colon, overrides = (law or "").partition(":")
        chosen = super().law_for(scenario, base or None)
        if colon and not chosen.startswith("px4"):
            raise InputError(f"law {law!r}: only the px4 laws take :NAME=VALUE,... PX4 parameters")
        return chosen + colon + overrides

    def monitor(self, design: Design) -> Any:
        from controller.wing.health import WingMonitor
        return WingMonitor(design)

    def telemetry(self, e: Any) -> Telemetry:
        """The observer's attitude and rates and its airspeed û; no heading (the observer has
        none)."""
        return Telemetry(e.phi_rad, e.theta_rad, None, e.p_radps, e.q_radps, e.r_radps, e.airspeed_mps)

    def shadow(self, design: Design, estimator: str) -> ShadowObserver:
        kind = shadow_kind(estimator)
        return ShadowObserver(design_observer(design, kind), kind, divergence, NAN_ESTIMATE)

    def schedule(self, design: Design, scenario: Scenario) -> Callable[[float], Reference]:
        """R(t) = (trim u + du, phi, gamma) of the segment in force; one Reference per segment,
        made here, so that a tick hands over the same object as long as a segment lasts."""
        trim_u = design.nominal.model.trim.u_mps
        references = [Reference(trim_u + s.du_mps, s.phi_rad, s.gamma_rad) for s in scenario.segments]
        index = scenario.segment_index
        return lambda t_s: references[index(t_s)]

    def node_record_row(self, m: Any, ref: Reference, e: Any, s: Any, cmd: Any, engaged: bool,
                        used: bool) -> tuple:
        nan = math.nan
        flown = (nan, nan, nan) if cmd is None else (cmd.gamma_ref_rad, cmd.gamma_limit_rad,
                                                     float(cmd.gamma_clipped))
        return (m.time_usec, m.xacc, m.yacc, m.zacc, m.xgyro, m.ygyro, m.zgyro,
                ref.u_mps, ref.phi_rad, ref.gamma_rad,
                e.u_mps, e.v_mps, e.w_mps, e.p_radps, e.q_radps, e.r_radps, e.phi_rad, e.theta_rad,
                e.gamma_rad,
                s.u_mps, s.v_mps, s.w_mps, s.p_radps, s.q_radps, s.r_radps, s.phi_rad, s.theta_rad,
                s.gamma_rad,
                *flown, float(engaged), float(used))

    def log_row(self, t: float, ref: Reference, truth: Any, est: Any, sh: Any, cmd: Any,
                accel: Sequence[float], gyro: Sequence[float]) -> tuple:
        return (t, ref.u_mps, ref.phi_rad, ref.gamma_rad,
                truth.u_mps, truth.v_mps, truth.w_mps, truth.p_radps, truth.q_radps,
                truth.r_radps, truth.phi_rad, truth.theta_rad, truth.gamma_rad,
                est.u_mps, est.v_mps, est.w_mps, est.p_radps, est.q_radps, est.r_radps,
                est.phi_rad, est.theta_rad,
                truth.airspeed_mps, truth.alpha_rad, truth.altitude_m,
                truth.delta_left_rad, truth.delta_right_rad, truth.voltage_v, truth.omega_radps,
                cmd.gamma_ref_rad, cmd.gamma_limit_rad, float(cmd.gamma_clipped),
                sh.u_mps, sh.phi_rad, sh.theta_rad, sh.w_mps, est.gamma_rad,
                *accel, *gyro)

    # --- analysis -------------------------------------------------------------------------------
    def evaluate(self, log: Any, design: Design) -> dict:
        from controller.wing.claims import evaluate
        return evaluate(log, design)

    def summary(self, report: dict) -> str:
        from controller.wing.claims import summary
        return summary(report)

    def plot(self, log: Any, path: str) -> None:
        from controller.wing.plots import plot
        plot(log, path)

    def run_sweep(self, name: str, design: Design, fly: Callable[..., Any], seed: int,
                  estimator: str) -> dict:
        if name not in self.sweeps:
            raise ValueError(f"sweep {name!r}: one of {', '.join(self.sweeps)}")
        from controller.wing.sensitivity import run_sensitivity
        return run_sensitivity(design, fly, seed=seed, observer=estimator)

    def sweep_summary(self, report: dict) -> str:
        from controller.wing.sensitivity import summary
        return summary(report)

    def sweep_plot(self, report: dict, path: str) -> None:
        from controller.wing.sensitivity import plot
        plot(report, path)

    # --- the PX4-style baseline's parameters, its tuning, the comparison -------------------------
    def law_report(self, design: Design, law: str) -> dict:
        from controller.wing.px4_analysis import roll_analysis
        from controller.wing.px4_params import law_params, parameter_report
        report = parameter_report(design, law)
        report["roll_analysis"] = roll_analysis(design, law_params(design, law))
        return report

    def law_text(self, report: dict) -> str:
        from controller.wing.px4_params import parameter_text
        return parameter_text(report)

    def tune(self, design: Design, law: str,
             fly: Callable[[Sequence[str], str, int], list[dict]]) -> dict:
        if law != "px4":
            raise InputError(f"law {law!r}: only px4 is tuned by flights (ours is designed)")
        from aircraft.wing.scenarios import SCENARIOS
        from controller.wing.px4_tuning import TUNING_SCENARIO, TUNING_SEED, tune
        return tune(lambda laws: fly(laws, TUNING_SCENARIO, TUNING_SEED),
                    SCENARIOS[TUNING_SCENARIO].duration_s)

    def tuning_text(self, record: dict) -> str:
        from controller.wing.px4_tuning import tuning_text
        return tuning_text(record)

    def write_tuning(self, design: Design, law: str, record: dict, command: str) -> Path:
        import json
        from controller.wing.px4_params import tuned_path
        from controller.wing.px4_tuning import tuning_record_for_file
        path = tuned_path(design)
        path.write_text(json.dumps(tuning_record_for_file(record, command), indent=1) + "\n")
        return path

    def compare(self, reports: Mapping[str, Mapping[str, Sequence[dict]]]) -> dict:
        from controller.wing.comparison import compare
        return compare(reports)

    def comparison_text(self, summary: dict, markdown: bool = False) -> str:
        from controller.wing.comparison import comparison_text
        return comparison_text(summary, markdown)

    def gcs_profile(self, law: str | None = None) -> Any:
        from controller.wing.gcs import PROFILE
        return PROFILE


STACK = WingStack()
