"""What ``flightnode trim`` and ``flightnode design`` print for the quadrotor (design time).

``trim``: the hover measured on the JSBSim model (duty, rotor speed, voltage and current per
motor, the battery), the full-duty speed and thrust-to-weight, the rotor lag, paper 002's four
linear subsystems (section II-D) read off the model, and f1 … f5 beside the paper's with how
each was got (and the same in closed form from the parameters, a check).
``design``: the gains and poles of the design the node flies, and the analyses behind them:
paper 001's roll PD on the ideal and on the real actuator, the cascade's margins with the
digital attitude loop, paper 002's three velocity schemes on the slow model and digitally.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from aircraft.quad.linear import HoverModel
from aircraft.quad.params import CHANNEL_NAMES, CHANNEL_SPIN, full_duty
from aircraft.registry import AirframeDescription
from common.text import table
from controller.quad.design import QuadDesign
from controller.quad.model import (
    PAPER_002_COEFFICIENTS, Paper002Coefficients, closed_form_coefficients, model_params,
)

RPM_PER_RADPS = 60.0 / (2.0 * math.pi)

#: how each f is got from the JSBSim model (the paper's: f1 from flight tests, f4 and f5 from
#: static tests of the motor-propeller, f2 and f3 derived analytically)
HOW = {
    "f1": "-du'/du of the longitudinal subsystem: JSBSim's u' at hover with u = +-0.1 m/s (central "
          "difference); the accelerometer's -da_x/du agrees (rotor drag, a_x = -f1 u)",
    "f2": "dq'/du: the rotor drag acts at the hubs, above the CG, so forward speed pitches the nose up",
    "f3": "-dq'/dq: the same drag as a pitch-rate damping (the paper's blade terms, mu2, are not "
          "modelled: its -9.8 is an anti-damping the model does not have)",
    "f4": "dq'/d(omega_q), omega_q = (front - rear)/2: the four rotor speeds moved by +-5 rad/s, "
          "each with its steady current",
    "f5": "1 / tau_m: 63 % of a +2 % duty step of the four motors at hover in a JSBSim flight "
          "(voltage drive: back-EMF, battery and inertia together)",
}


def _matrix(a: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in np.atleast_2d(a)]


def _complex(z: Any) -> list[float]:
    return [float(np.real(z)), float(np.imag(z))]


def _coefficients(c: Paper002Coefficients) -> dict[str, float]:
    return {"f1": c.f1_per_s, "f2": c.f2_pitch_per_m_s, "f3": c.f3_pitch_per_s, "f4": c.f4_pitch_per_s,
            "f5": c.f5_per_s, "f2_roll": c.f2_roll_per_m_s, "f3_roll": c.f3_roll_per_s,
            "f4_roll": c.f4_roll_per_s, "yaw_damping": c.yaw_damping_per_s,
            "yaw_per_speed": c.yaw_per_speed_per_s, "yaw_rotor_inertia_ratio": c.yaw_rotor_inertia_ratio,
            "vertical_per_speed": c.vertical_per_speed_mps2_per_radps}


def hover_report(airframe_name: str, params: Any, hover: HoverModel) -> dict:
    """The trim report of a hover already measured."""
    t = hover.trim
    mp = model_params(params, hover)
    model, closed = _coefficients(mp.identified), _coefficients(closed_form_coefficients(mp))
    full = full_duty(params, t.rho_kgpm3, t.soc)
    motors = [{"channel": n, "position": CHANNEL_NAMES[n], "spin": CHANNEL_SPIN[n], "duty": t.duty,
               "omega_radps": t.omega_radps, "rpm": t.omega_radps * RPM_PER_RADPS,
               "voltage_v": t.motor_voltage_v, "current_a": t.motor_current_a,
               "thrust_n": t.thrust_per_motor_n} for n in range(4)]
    return {
        "airframe": airframe_name,
        "hover": {"height_m": t.height_m, "rho_kgpm3": t.rho_kgpm3, "gravity_mps2": t.gravity_mps2,
                  "soc": t.soc, "duty": t.duty, "omega_radps": t.omega_radps,
                  "motor_voltage_v": t.motor_voltage_v, "motor_current_a": t.motor_current_a,
                  "battery_voltage_v": t.battery_voltage_v, "battery_current_a": t.battery_current_a,
                  "thrust_total_n": 4.0 * t.thrust_per_motor_n,
                  "power_w": t.battery_voltage_v * t.battery_current_a, "motors": motors},
        "full_duty": {"omega_radps": full.omega_radps, "thrust_to_weight":
                      full.thrust_total_n / (params.mass_kg * t.gravity_mps2),
                      "battery_voltage_v": full.terminal_voltage_v, "battery_current_a": full.battery_current_a},
        "motor_time_constant_s": hover.motor_time_constant_s,
        "motor_time_constant_linearised_s": mp.linearised_time_constant_s(
            series_resistance_ohm=4.0 * params.battery_resistance_ohm * t.duty ** 2),
        "subsystems": {s.name: {"states": list(s.states), "inputs": list(s.inputs), "outputs": list(s.outputs),
                                "A": _matrix(s.A), "B": _matrix(s.B), "C": _matrix(s.C)}
                       for s in hover.subsystems},
        "coefficients": [{"name": f"f{i + 1}", "model": model[f"f{i + 1}"], "closed_form": closed[f"f{i + 1}"],
                          "paper": paper, "how": HOW[f"f{i + 1}"]}
                         for i, paper in enumerate(PAPER_002_COEFFICIENTS)],
        "companions": {k: {"model": model[k], "closed_form": closed[k]} for k in model
                       if k not in ("f1", "f2", "f3", "f4", "f5")},
    }


def trim_report(airframe: AirframeDescription) -> dict:
    """Hover and linear model of the airframe's JSBSim model (``flightnode trim``)."""
    from aircraft.quad.hover import hover_model
    return hover_report(airframe.name, airframe.params, hover_model(airframe.params))


def trim_text(report: dict) -> str:
    h = report["hover"]
    out = [f"Hover of {report['airframe']} on its JSBSim model, {h['height_m']:g} m above the field "
           f"(air {h['rho_kgpm3']:.4f} kg/m3, the accelerometer reads {h['gravity_mps2']:.4f} m/s2), "
           f"battery charge {h['soc']:.2f}:", ""]
    out += [table([(m["channel"], m["position"], m["spin"], f"{m['duty']:.4f}", f"{m['omega_radps']:.1f}",
                    f"{m['rpm']:.0f}", f"{m['voltage_v']:.3f}", f"{m['current_a']:.3f}", f"{m['thrust_n']:.4f}")
                   for m in h["motors"]],
                  ("channel", "motor", "spin", "duty", "omega (rad/s)", "rpm", "V (V)", "I (A)", "thrust (N)")), ""]
    f = report["full_duty"]
    out += [f"battery {h['battery_voltage_v']:.3f} V, {h['battery_current_a']:.2f} A ({h['power_w']:.2f} W); "
            f"full duty: {f['omega_radps']:.0f} rad/s, thrust/weight {f['thrust_to_weight']:.2f} "
            f"(battery {f['battery_voltage_v']:.2f} V, {f['battery_current_a']:.2f} A)",
            f"rotor lag tau_m {report['motor_time_constant_s'] * 1e3:.1f} ms (measured: 63 % of a duty step; "
            f"the linearised DC motor with the battery's share gives "
            f"{report['motor_time_constant_linearised_s'] * 1e3:.1f} ms)", ""]
    for name, s in report["subsystems"].items():
        out.append(f"{name} subsystem (paper 002 section II-D), x = ({', '.join(s['states'])}), "
                   f"u = {s['inputs'][0]}, y = ({', '.join(s['outputs'])}):")
        rows = [[s["states"][i], *(f"{v:+.5g}" for v in row), f"{s['B'][i][0]:+.5g}"]
                for i, row in enumerate(s["A"])]
        out += [table(rows, ("", *(f"A .{x}" for x in s["states"]), "B")), ""]
    rows = [(c["name"], f"{c['model']:.4g}", f"{c['closed_form']:.4g}", f"{c['paper']:g}", c["how"])
            for c in report["coefficients"]]
    out += [table(rows, ("f", "model", "closed form", "paper 002", "how (on the JSBSim model)")), ""]
    rows = [(k, f"{v['model']:.4g}", f"{v['closed_form']:.4g}") for k, v in report["companions"].items()]
    out += [table(rows, ("roll, yaw and vertical companions", "model", "closed form"))]
    return "\n".join(out)


def design_report(design: QuadDesign) -> dict:
    """Gains, poles and the analyses of the design (``flightnode design``)."""
    from controller.quad.synthesis import (
        analyse_cascade, analyse_velocity_scheme, design_summary, ideal_cascade_step,
        paper_roll_loop_ideal_poles, paper_roll_pd_on_real_axis,
    )
    p, o = design.params, design.options
    summary = design_summary(design)
    for axis in ("roll", "pitch", "yaw_axis"):
        for key in ("poles_s", "poles_z"):
            summary[axis][key] = [_complex(z) for z in summary[axis][key]]
    closed, margins, scale = paper_roll_pd_on_real_axis(p, o.dt_s, o.delay_samples)
    _, _, ideal = ideal_cascade_step(design.position, p.gravity_mps2, p.ixx_kgm2)
    cascade = {h: analyse_cascade(p, design.roll if h == "y" else design.pitch, design.position, h)
               for h in ("y", "x")}
    schemes = {}
    for name in ("traditional", "design1", "design2"):
        a = analyse_velocity_scheme(p, design.pitch, "traditional" if name == "traditional" else "revisited",
                                    design.traditional, None if name == "traditional" else getattr(design, name),
                                    duration_s=60.0)
        schemes[name] = {"slow_poles": [_complex(z) for z in a.slow_poles], "u_final_mps": a.u_final_mps,
                         "slow_t63_s": a.slow_step.t63_s, "slow_settling_s": a.slow_step.settling_s,
                         "digital_t63_s": a.digital_step.t63_s, "digital_settling_s": a.digital_step.settling_s,
                         "digital_overshoot_pct": a.digital_step.overshoot_pct}
    return {
        "airframe": design.airframe.name if design.airframe is not None else None,
        "position_source": o.position_source, "imu_rate_hz": o.imu_rate_hz,
        "motor_time_constant_s": p.motor_time_constant_s, "summary": summary,
        "paper_roll_pd": {"ideal_poles": [_complex(z) for z in paper_roll_loop_ideal_poles(p.ixx_kgm2)],
                          "real_axis_max_abs_z": float(np.max(np.abs(closed))),
                          "real_axis_phase_margin_deg": margins.phase_margin_deg,
                          "gain_scale_for_stability": scale},
        "cascade": {h: {"phase_margin_deg": c.outer_margins.phase_margin_deg,
                        "gain_margin_db": c.outer_margins.gain_margin_db,
                        "crossover_radps": c.outer_margins.crossover_radps,
                        "step_rise_s": c.step.rise_s, "step_settling_s": c.step.settling_s,
                        "step_overshoot_pct": c.step.overshoot_pct} for h, c in cascade.items()},
        "cascade_ideal_actuator": {"step_rise_s": ideal.rise_s, "step_settling_s": ideal.settling_s},
        "velocity_schemes": schemes,
    }


def design_text(report: dict) -> str:
    s = report["summary"]
    out = [f"Design of {report['airframe']} (position source {report['position_source']}, "
           f"{report['imu_rate_hz']:g} Hz, tau_m {report['motor_time_constant_s'] * 1e3:.1f} ms):", ""]
    a = s["altitude"]
    out.append(f"paper 001 altitude PD: Kp {a['kp_n_per_m']} N/m, Kd {a['kd_ns_per_m']} N s/m, poles "
               f"{', '.join(f'{x:.3f}' for x in a['poles_per_s'])} 1/s; thrust about the weight within "
               f"[{a['u_min_n']:+.3f}, {a['u_max_n']:+.3f}] N on a {a['battery_open_circuit_v']:g} V battery "
               "(the paper's [-0.62, +0.38] N assumed 1 N of thrust; at run time from the measured battery)")
    q = s["position"]
    out.append(f"paper 001 position PDs (table 4.1): Kp {q['kp_rad_per_m']} rad/m, Kd {q['kd_rads_per_m']} "
               f"rad s/m, tilt within +-{q['tilt_limit_rad']} rad")
    r = report["paper_roll_pd"]
    out.append(f"table 4.1's roll PD (Kp 50, Kd 0.7) on an ideal actuator: poles "
               f"{', '.join(f'{z[0]:.1f}' for z in r['ideal_poles'])} 1/s; on the real axis (motor lag, "
               f"{report['imu_rate_hz']:g} Hz, one sample of delay) unstable, |z| = {r['real_axis_max_abs_z']:.2f}: "
               f"stable only with its gains scaled by {r['gain_scale_for_stability']:.2g}. So the attitude "
               "loops are designed from the model:")
    rows = []
    for name in ("roll", "pitch", "yaw_axis"):
        x = s[name]
        rows.append((name.removesuffix("_axis"), ", ".join(f"{k:.4g}" for k in x["K_nominal"]),
                     f"{x['integrator_pole_per_s']:.3g}" if x["integrator_pole_per_s"] else "-",
                     f"{x['phase_margin_deg']:.1f}", f"{x['gain_margin_db']:.1f}",
                     f"{x['crossover_radps']:.1f}", f"{x['delay_margin_s'] * 1e3:.1f}"))
    out += ["", table(rows, ("axis", "K (angle, rate, rotor, delay)", "integrator pole (1/s)",
                             "phase margin (deg)", "gain margin (dB)", "crossover (rad/s)",
                             "delay margin (ms)")), ""]
    rows = [(h, f"{c['phase_margin_deg']:.1f}", f"{c['gain_margin_db']:.1f}", f"{c['crossover_radps']:.2f}",
             f"{c['step_rise_s']:.3f}", f"{c['step_settling_s']:.3f}")
            for h, c in report["cascade"].items()]
    ideal = report["cascade_ideal_actuator"]
    out += [table(rows, ("outer loop", "phase margin (deg)", "gain margin (dB)", "crossover (rad/s)",
                         "linear 1 m step: rise (s)", "settling (s)")),
            f"(table 4.1's cascade on its ideal actuator: rise {ideal['step_rise_s']:.3f} s, settling "
            f"{ideal['step_settling_s']:.3f} s)", ""]
    rows = []
    for name, v in report["velocity_schemes"].items():
        g = s.get(name, {})
        gains = (f"k {s['traditional']['k_per_s']:.3g}, l {s['traditional']['l_per_s']:.3g}" if name == "traditional"
                 else f"k1 {g['k1_radps_per_mps']:.4g}, k2 {g['k2_per_s']:.4g}, l1 {g['l1']:.4g}, "
                      f"l2 {g['l2_rad_per_m']:.4g}")
        rows.append((name, gains, f"{v['u_final_mps']:.3f}", f"{v['slow_t63_s']:.2f}", f"{v['slow_settling_s']:.1f}",
                     f"{v['digital_t63_s']:.2f}", f"{v['digital_settling_s']:.1f}"))
    out += [table(rows, ("paper 002 scheme", "gains", "u final (m/s)", "slow t63 (s)", "slow settling (s)",
                         "digital t63 (s)", "digital settling (s)"))]
    if s["notes"]:
        out += ["", *s["notes"]]
    return "\n".join(out)
