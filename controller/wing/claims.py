"""How a wing flight is judged: its metrics and the claims of its scenario.

Every claim is asserted on the **true** outputs the plant recorded, never on the estimates.
The scenario's ``claims`` names its set: ``tracking`` (every step settles, small steady errors),
``saturated`` (paper 000 section 5: the climb asked is beyond the airframe, gamma is held at its
limit) and ``turbulence`` (stable, with bounded tracking errors).
"""

from __future__ import annotations

import math

import numpy as np

from controller.wing.design import Design
from common.text import table
from common.metrics import (
    STEADY_WINDOW_S, Output, claim, convergence_time_s, mean, step_metrics, steady_errors,
    steady_mask, tracking_rms,
)

# The outputs u, phi, gamma (paper eq. 13-14) and their references: gamma's is the one flown,
# after its limits. Their settling bands are not tighter than the jitter the MEMS noise leaves
# on the true output (measured over the steps scenario: 1 s means of gamma wander by about
# ±0.17 deg, 2 % of a 0.06 rad climb is 0.07 deg).
OUTPUTS = {"u": Output("u_ref", 0.05), "phi": Output("phi_ref", math.radians(0.2)),
           "gamma": Output("gamma_flown", math.radians(0.2))}
LIMITS = {"u": 0.2, "phi": math.radians(1.0), "gamma": math.radians(0.5)}   # steady-state errors
# The estimation error over the warm-up: (u, w in m/s; phi, theta per 0.5 rad), so that paper
# eq. 31 starts it at (1, -1, 0.5, 0) of those units. Paper: under 1 s.
CONVERGENCE_SCALES = {"u": 1.0, "w": 1.0, "phi": 0.5, "theta": 0.5}
CONVERGENCE_HORIZON_S = 2.0


def estimation_metrics(log) -> dict[str, dict]:
    """Per observer: convergence time (over the warm-up, when the trim commands are held, so
    the error is the observer's alone), steady bias of u^ (steady windows), RMS of u^ - u."""
    t = log["t_s"]
    out = {}
    steady = steady_mask(log)
    for kind, shadow in ((log.observer, False), (log.shadow, True)):
        suffix = "_est_shadow" if shadow else "_est"
        err = log["u" + suffix] - log["u"]
        out[kind] = {"convergence_time_s": convergence_time_s(log, suffix, CONVERGENCE_SCALES,
                                                              CONVERGENCE_HORIZON_S),
                     "u_bias_steady_mps": mean(err[steady]),
                     "u_rms_mps": math.sqrt(mean(err[t > 1.0] ** 2)),
                     "flying": not shadow}
    return out


def safety(log, design: Design) -> dict:
    trim = design.nominal.model.trim
    # gamma_limit is +inf where no limit applies (lift and thrust to spare): not a fault.
    # A shadow observer that diverged is logged as NaN: its fault, not the flight's; so is a
    # faulty IMU's NaN in the raw samples (the flight controller did not use them).
    finite = all(np.all(np.isfinite(v)) for k, v in log.columns.items()
                 if k != "gamma_limit" and "shadow" not in k and not k.startswith(("accel_", "gyro_")))
    return {"alpha_max_rad": float(np.max(log["alpha_rad"])),
            "alpha_stall_rad": trim.alpha_stall_rad,
            "airspeed_min_mps": float(np.min(log["airspeed_mps"])),
            "stall_speed_mps": trim.stall_speed_mps,
            "altitude_change_max_m": float(np.max(np.abs(log["altitude_m"] - log["altitude_m"][0]))),
            "bank_max_rad": float(np.max(np.abs(log["phi"]))),
            "altitude_min_m": float(np.min(log["altitude_m"])),
            "finite": bool(finite),
            "completed": bool(log.sim_time_s >= log.scenario.duration_s - 1e-6)}


def effort(log, design: Design) -> dict:
    """What the flight cost: the RMS rate of the two elevons (true surface positions, after
    the first second) and the battery energy, the integral of V I with the motor current of
    eq. 10, I = (V - omega / Kv) / R, from the true voltage and rotor speed."""
    t = log["t_s"]
    if len(t) < 2:
        return {"elevon_rate_rms_radps": math.nan, "energy_wh": math.nan}
    dt = float(t[1] - t[0])
    w = t[1:] > 1.0
    rates = np.concatenate([np.diff(log["delta_left_rad"])[w], np.diff(log["delta_right_rad"])[w]]) / dt
    motor = design.params.motor
    volts = log["voltage_v"]
    current = (volts - log["omega_radps"] / motor.kv_radps_per_v) / motor.resistance_ohm
    return {"elevon_rate_rms_radps": math.sqrt(mean(rates ** 2)),
            "energy_wh": float(np.sum(volts * current) * dt / 3600.0)}


def evaluate(log, design: Design) -> dict:
    """Metrics and the scenario's claims; ``passed`` when every claim held."""
    safe = safety(log, design)
    claims = [
        claim("completed and finite (1 = yes)", float(safe["completed"] and safe["finite"]), 0.5, ">"),
        claim("alpha stays below the stall (rad)", safe["alpha_max_rad"], safe["alpha_stall_rad"]),
        claim("airspeed stays above 1.1 V_s (m/s)", safe["airspeed_min_mps"],
              1.1 * safe["stall_speed_mps"], ">"),
        # JSBSim flies on below the terrain (the wing has no landing gear): that is a crash.
        claim("stays above the ground (m)", safe["altitude_min_m"], 0.0, ">"),
    ]
    steps = step_metrics(log, OUTPUTS)
    errors = steady_errors(log, OUTPUTS)
    kind = log.scenario.claims
    if kind == "tracking":
        for row in errors:
            for out, limit in LIMITS.items():
                claims.append(claim(f"segment {row['segment']} steady |e_{out}|", abs(row[out]), limit))
        for s in steps:
            claims.append(claim(f"segment {s['segment']} {s['output']} settles in the 2 % band "
                                "(1 = yes)", float(s["settled"]), 0.5, ">"))
    elif kind == "saturated":
        final = errors[-1]
        claims.append(claim("final steady |e_u| (m/s)", abs(final["u"]), LIMITS["u"]))
        claims.append(claim("final steady |e_phi| (rad)", abs(final["phi"]), LIMITS["phi"]))
        t = log["t_s"]
        w = t > t[-1] - STEADY_WINDOW_S
        held = mean(np.abs(log["gamma"][w] - log["gamma_limit"][w]))
        claims.append(claim("gamma held at its limit: |gamma - limit| (rad)", held, LIMITS["gamma"]))
        claims.append(claim("gamma reference clipped (fraction of ticks)",
                            mean(log["gamma_clipped"]), 0.5, ">"))
    elif kind == "turbulence":
        # Stable: no roll-over, and tracking errors bounded well below what a divergence gives.
        # For scale, the law fed with the true state flies the same turbulence with RMS errors
        # of 1.03 m/s and 0.20 rad (docs/design.md); the gust's own sigma_u is 1.5 m/s at 300 m.
        # The altitude is reported, not claimed: the law holds a climb slope, not a height.
        rms = tracking_rms(log, OUTPUTS)
        claims.append(claim("bank stays below 60 deg (rad)", safe["bank_max_rad"], math.radians(60)))
        claims.append(claim("RMS e_u in turbulence (m/s)", rms["u"], 2.0))
        claims.append(claim("RMS e_phi in turbulence (rad)", rms["phi"], math.radians(15)))
    return {"scenario": log.scenario.name, "observer": log.observer,
            "passed": all(c.ok for c in claims), "claims": [c.as_dict() for c in claims],
            "steps": steps, "steady_errors": errors, "estimation": estimation_metrics(log),
            "tracking_rms": tracking_rms(log, OUTPUTS), "safety": safe, "effort": effort(log, design),
            "sim_time_s": log.sim_time_s, "wall_time_s": log.wall_time_s,
            "realtime_factor": log.sim_time_s / max(log.wall_time_s, 1e-9)}


def summary(report: dict) -> str:
    """The report as ``flightnode fly`` prints it: steps, steady errors, tracking, estimation,
    claims."""
    deg = math.degrees
    over = {"mavlink": ", over MAVLink", "in-process": ", in-process"}.get(report.get("transport"), "")
    law = f"law {report['law']}, " if "law" in report else ""
    pitot = ", pitot fitted" if report.get("pitot") else ""
    out = [f"Scenario {report['scenario']} ({law}{report['observer']} observer flying{pitot}{over}): "
           f"{report['sim_time_s']:.1f} s simulated in {report['wall_time_s']:.1f} s "
           f"({report['realtime_factor']:.1f}x real time)", ""]
    rows = [(s["segment"], s["output"], f"{s['step']:+.3f}", f"{s['settling_time_s']:.2f}",
             f"{s['overshoot_pct']:.1f}") for s in report["steps"]]
    if rows:
        out += [table(rows, ("segment", "output", "step", "settling (s, 2 %)", "overshoot (%)")), ""]
    rows = [(e["segment"], f"{e['u']:+.3f}", f"{deg(e['phi']):+.2f}", f"{deg(e['gamma']):+.2f}")
            for e in report["steady_errors"]]
    out += [table(rows, ("segment", "steady e_u (m/s)", "e_phi (deg)", "e_gamma (deg)")), ""]
    rms, safe = report["tracking_rms"], report["safety"]
    cost = report["effort"]
    out += [table([(f"{rms['u']:.3f}", f"{deg(rms['phi']):.2f}", f"{deg(rms['gamma']):.2f}",
                    f"{safe['altitude_change_max_m']:.1f}", f"{deg(safe['bank_max_rad']):.1f}",
                    f"{deg(safe['alpha_max_rad']):.1f}", f"{deg(cost['elevon_rate_rms_radps']):.1f}",
                    f"{cost['energy_wh']:.3f}")],
                  ("RMS e_u (m/s)", "RMS e_phi (deg)", "RMS e_gamma (deg)",
                   "max |altitude change| (m)", "max |phi| (deg)", "max alpha (deg)",
                   "RMS elevon rate (deg/s)", "energy (Wh)")), ""]
    rows = [(k, f"{v['convergence_time_s']:.2f}", f"{v['u_bias_steady_mps']:+.3f}",
             f"{v['u_rms_mps']:.3f}", "flying" if v["flying"] else "shadow")
            for k, v in report["estimation"].items()]
    out += [table(rows, ("observer", "convergence (s)", "steady u^ bias (m/s)", "RMS u^-u (m/s)",
                          "role")), ""]
    rows = [(c["name"], "-" if c["value"] is None else f"{c['value']:.4g}",
             f"{c['relation']} {c['limit']:.4g}" if c["limit"] is not None else "-",
             "ok" if c["ok"] else "FAILED") for c in report["claims"]]
    out += [table(rows, ("claim", "value", "limit", "held")), "",
            "PASSED" if report["passed"] else "FAILED"]
    return "\n".join(out)
