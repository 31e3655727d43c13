"""How a quadrotor flight is judged: its metrics and the claims of its scenario.

Every claim is asserted on the **true** state the plant recorded, never on the estimates (the
estimation errors are measured against the truth too). The scenario's ``claims`` names its set:

* ``altitude`` (quad-z, paper 001 section 3.6): the 1 m altitude step from hover rises in about
  1 s (10-90 %), settles (2 %) within 2 s, with the thrust at its limit during the rise (a motor
  at full duty, or paper 001's limiter at the motors' limit: on a charged battery the limiter's
  +0.90 N is more than Kp x 1 m, so it is the motors' duty that saturates, as the battery sags
  under the rotors' acceleration);
* ``yz`` (quad-yz, section 4.6): the y (east) step rises in about 1.5 s, hovering there by t ~ 4 s
  (paper 001's motion capture). On GPS the aircraft holds its estimate, which carries the GPS
  error's drift since the rest (tenths of a metre in seconds), and its height the barometer's
  (0.25 m): the horizontal step is judged on the estimate, the hover in the barometer's band, and
  the estimate against the truth within the GPS's own sigma;
* ``sine`` (quad-sine, section 3.6.1): tracks the sine, never below the ground, touches down
  gently (vertical speed at touch-down), does not bounce, ends landed with the motors off;
* ``velocity`` (quad-velocity, paper 002 Fig. 7): the traditional scheme's velocity reaches
  -g theta_r / f1 with the rotor-drag time constant ~ 1/f1; designs #1 and #2 settle as their
  double poles for 12 s and 3 s (2 %) predict; the velocity estimated from the accelerometer
  within 0.1 m/s;
* ``gusts`` (quad-gusts): stable in light turbulence and a 3 m/s wind, RMS position error.

Every flight is also claimed to complete with finite numbers and never to go below the floor.
"""

from __future__ import annotations

import math

import numpy as np

from common.metrics import claim, mean, segments, window
from common.text import table
from controller.quad.design import QuadDesign

# paper 001's "rise about 1 s, settling a bit below 2 s" and "y rise about 1.5 s, hover by about
# 4 s": the claims' bands around them
ALTITUDE_RISE_S = (0.7, 1.3)
ALTITUDE_SETTLING_S = 2.0
Y_RISE_S = (1.0, 2.0)
HOVER_BY_S = 4.5
HOVER_BAND_M, HOVER_BAND_MPS = 0.05, 0.05
# on GPS and the barometer: the barometer's 1 sigma (``observer.quad.BARO``) for the height, the
# same band for the estimated east position and velocity
GPS_HOVER_BAND_M, GPS_HOVER_BAND_MPS = 0.25, 0.25
# a landing no faster than PX4's default landing speed (MPC_LAND_SPEED, 0.7 m/s) is gentle
TOUCHDOWN_MPS = 0.7
# the feet's springs compress about 1 mm at rest; below the floor means more than this
FLOOR_MARGIN_M = 0.005
SINE_RMS_M = 0.1
# paper 002: within 30 % of its figures (the traditional's 1/f1, the designs' 12 s and 3 s).
# The velocity the laws settle at is the true one less the estimate's error, which the IMU's
# residual biases set (the gyro's after a 1 s calibration and its random walk, -g b / p^2 through
# the 48 s observer; the accelerometer's, -b_a / f1): about 5 % of the 1 m/s step, 1 sigma,
# over seeds 0-5 up to 14 %. So the final velocity is claimed within 15 %, and the designs'
# settling is judged in a 10 % band, the 2 % one (reported) being below that error.
VELOCITY_TOLERANCE = 0.3
VELOCITY_FINAL_TOLERANCE = 0.15
VELOCITY_ESTIMATE_RMS_MPS = 0.1
SETTLING_10PCT = 3.88972016986743
"""x with (1 + x) e^-x = 0.1: a double real pole p enters the 10 % band of a step at x / p (and
the 2 % band at 5.834 / p: the designs' 12 s and 3 s)."""
GUST_RMS_M = 0.5
GUST_TILT_RAD = 0.5
STEADY_WINDOW_S = 1.0
"""A response's final value: its mean over the last second of its segment (4 s long at least)."""


def _finite_or_nan(x: float) -> float:
    return float(x) if math.isfinite(x) else math.nan


def response(t: np.ndarray, y: np.ndarray, t0: float, t1: float, reference: float) -> dict:
    """A step response of ``y`` from its value before ``t0`` towards ``reference``, over
    [t0, t1): 10-90 % rise time, time to 63 %, 2 % settling time after t0 (about the response's
    own final value, the mean of its last ``STEADY_WINDOW_S``), 10 % settling time (about the
    reference), overshoot (%), the final value and its error to the reference."""
    before = y[window(t, t0 - 0.1, t0)]
    y0 = float(before.mean()) if before.size else float(y[0])
    w = window(t, t0, t1)
    tw, yw = t[w], y[w]
    final = mean(y[window(t, t1 - STEADY_WINDOW_S, t1)])
    span = final - y0
    frac = (yw - y0) / span if span != 0.0 else np.zeros_like(yw)

    def first(level: float) -> float:
        idx = np.where(frac >= level)[0]
        if not idx.size:
            return math.nan
        i = idx[0]
        if i == 0:
            return float(tw[0] - t0)
        return float(tw[i - 1] + (level - frac[i - 1]) / (frac[i] - frac[i - 1]) * (tw[i] - tw[i - 1]) - t0)

    def settling(about: float, band: float) -> float:
        outside = np.where(np.abs(yw - about) > band)[0]
        if outside.size and tw[outside[-1]] >= t1 - STEADY_WINDOW_S:
            return math.nan   # not settled before its segment's end
        return 0.0 if not outside.size else float(tw[outside[-1]] - t0 + (tw[1] - tw[0]))

    return {"start_s": t0, "from": y0, "reference": reference, "final": final,
            "final_error": final - reference, "rise_s": first(0.9) - first(0.1),
            "t63_s": first(1.0 - math.exp(-1.0)),
            "settling_s": settling(final, 0.02 * abs(span)),
            "settling_10pct_s": settling(reference, 0.1 * abs(reference - y0)),
            "overshoot_pct": max(0.0, float(np.max(frac)) - 1.0) * 100.0 if frac.size else math.nan}


def hover_by(t: np.ndarray, errors: list[np.ndarray], bands: list[float]) -> float:
    """The time from which every error stays within its band to the end (NaN: never)."""
    inside = np.ones_like(t, dtype=bool)
    for e, b in zip(errors, bands):
        inside &= np.abs(e) <= b
    outside = np.where(~inside)[0]
    if not outside.size:
        return float(t[0])
    return float(t[outside[-1] + 1]) if outside[-1] + 1 < len(t) else math.nan


def _segment_start(log, index: int) -> tuple[float, float]:
    return segments(log)[index]


def _height(log) -> np.ndarray:
    return -log["down_m"]


def safety(log, design: QuadDesign) -> dict:
    """What every flight is judged by: complete, finite, above the floor, its tilt."""
    rest = design.start.rest_height_m
    # the references are NaN where a mode has none; the estimates are checked once the rest
    # calibration is done (before it the battery has not been measured yet)
    flying = log["t_s"] >= log.scenario.segments[min(1, len(log.scenario.segments) - 1)].start_s
    # (a faulty IMU's NaN in the raw samples is the sensor's: the flight controller did not use them)
    finite = all(np.all(np.isfinite(v[flying])) for k, v in log.columns.items()
                 if not k.endswith(("_ref", "_ref_m", "shadow")) and not k.startswith(("accel_", "gyro_")))
    h = _height(log)
    return {"completed": bool(log.sim_time_s >= log.scenario.duration_s - 1e-6), "finite": bool(finite),
            "rest_height_m": rest, "height_min_m": float(np.min(h)),
            "tilt_max_rad": float(np.max(np.arccos(np.clip(np.cos(log["phi"]) * np.cos(log["theta"]), -1, 1)))),
            "battery_min_v": float(np.min(log["battery_v"])),
            "current_max_a": float(np.max([np.max(log[f"current_{n}_a"]) for n in range(1, 5)]))}


def estimation(log) -> dict:
    """RMS errors of the flying estimator (after its calibration) and its shadow's tilt."""
    t = log["t_s"]
    w = t >= log.scenario.segments[1].start_s if len(log.scenario.segments) > 1 else t >= 0.0
    rms = lambda e: math.sqrt(mean(e[w] ** 2))   # noqa: E731 - one expression, used here only
    ang = lambda a, b: np.angle(np.exp(1j * (a - b)))   # noqa: E731
    # without a position source the horizontal position is dead reckoning: not an estimate
    positioned = bool(np.any(log["position_valid"] > 0.5))
    out = {
        "position_rms_m": rms(np.sqrt((log["north_est_m"] - log["north_m"]) ** 2
                                      + (log["east_est_m"] - log["east_m"]) ** 2
                                      + (log["down_est_m"] - log["down_m"]) ** 2)) if positioned else math.nan,
        "height_rms_m": rms(log["down_est_m"] - log["down_m"]),
        "velocity_rms_mps": rms(np.sqrt((log["u_est"] - log["u"]) ** 2 + (log["v_est"] - log["v"]) ** 2)),
        "tilt_rms_rad": rms(np.hypot(ang(log["phi_est"], log["phi"]), ang(log["theta_est"], log["theta"]))),
        "heading_rms_rad": rms(ang(log["psi_est"], log["psi"])),
        "shadow_tilt_rms_rad": rms(np.hypot(ang(log["phi_est_shadow"], log["phi"]),
                                            ang(log["theta_est_shadow"], log["theta"]))),
        # the rotor drag measures the velocity relative to the air
        "drag_u_rms_mps": rms(log["u_drag_est"] - log["u_air"]),
        "drag_v_rms_mps": rms(log["v_drag_est"] - log["v_air"]),
    }
    return {k: _finite_or_nan(v) for k, v in out.items()}


def _touchdown(log, design: QuadDesign, t_land: float) -> dict:
    """The first ground contact after ``t_land``: its time and true vertical speed; the feet's
    highest height after it (a bounce); whether it ends landed, motors off."""
    t, feet = log["t_s"], log["feet_on_ground"]
    after = np.where((t >= t_land) & (feet > 0))[0]
    rest = design.start.rest_height_m
    if not after.size:
        return {"touchdown_s": math.nan, "touchdown_speed_mps": math.nan, "bounce_m": math.nan,
                "motors_off_at_end": False}
    i = after[0]
    # the speed just before the contact forces act
    speed = float(log["vd_mps"][max(i - 1, 0)])
    bounce = float(np.max(_height(log)[i:]) - rest)
    duties = max(float(log[f"duty_{n}"][-1]) for n in range(1, 5))
    return {"touchdown_s": float(t[i]), "touchdown_speed_mps": speed, "bounce_m": bounce,
            "motors_off_at_end": bool(duties == 0.0 and feet[-1] >= 3)}


def evaluate(log, design: QuadDesign) -> dict:
    """Metrics and the scenario's claims; ``passed`` when every claim held."""
    safe = safety(log, design)
    t = log["t_s"]
    claims = [
        claim("completed and finite (1 = yes)", float(safe["completed"] and safe["finite"]), 0.5, ">"),
        claim("never below the floor: lowest CG height less its rest height (m)",
              safe["height_min_m"] - safe["rest_height_m"], -FLOOR_MARGIN_M, ">"),
    ]
    responses: dict[str, dict] = {}
    extra: dict = {}
    kind = log.scenario.claims
    h = _height(log)
    if kind == "altitude":
        for name, segment in (("take-off", 1), ("step", 2)):
            a, b = _segment_start(log, segment)
            r = responses[f"height {name}"] = response(t, h, a, b, -log["down_ref_m"][t >= a][0])
            rise = window(t, a, a + (r["rise_s"] + r["t63_s"] if math.isfinite(r["rise_s"]) else 0.0))
            full = np.max([log[f"duty_{n}"] for n in range(1, 5)], axis=0) >= 1.0
            extra[f"{name}_limiter_at_max_s"] = float(np.sum(log["altitude_saturation"][rise] > 0)) / log.imu_rate_hz
            extra[f"{name}_motor_at_full_duty_s"] = float(np.sum(full[rise])) / log.imu_rate_hz
            extra[f"{name}_thrust_at_limit_s"] = float(np.sum(
                full[rise] | (log["altitude_saturation"][rise] > 0))) / log.imu_rate_hz
        r = responses["height step"]
        claims += [claim("1 m step: rise 10-90 % (s) above", r["rise_s"], ALTITUDE_RISE_S[0], ">"),
                   claim("1 m step: rise 10-90 % (s) below", r["rise_s"], ALTITUDE_RISE_S[1]),
                   claim("1 m step: settling 2 % (s)", r["settling_s"], ALTITUDE_SETTLING_S),
                   claim("1 m step: thrust at its limit during the rise (s)", extra["step_thrust_at_limit_s"],
                         0.0, ">")]
    elif kind in ("yz", "gusts"):
        a, _ = _segment_start(log, 1)
        _, end = _segment_start(log, 2)
        responses["take-off height"] = response(t, h, a, end, -log["down_ref_m"][t >= a][0])
        a, b = _segment_start(log, 2)
        on_gps = design.options.position_source == "gps"
        east, ve = (log["east_est_m"], log["ve_est_mps"]) if on_gps else (log["east_m"], log["ve_mps"])
        band_m, band_mps = ((GPS_HOVER_BAND_M, GPS_HOVER_BAND_MPS) if on_gps
                            else (HOVER_BAND_M, HOVER_BAND_MPS))
        r = responses["y (east) step"] = response(t, east, a, b, log["east_ref_m"][t >= a][0])
        hover = hover_by(t, [east - log["east_ref_m"], ve, h + log["down_ref_m"]], [band_m, band_mps, band_m])
        extra["hovering_from_s"] = hover
        extra["roll_max_rad"] = float(np.max(np.abs(log["phi"])))
        if kind == "yz" and on_gps:
            # each 10 Hz fix moves the estimate: its 10-90 % rise is no measure of the loop's speed
            gps_sigma_m = design.options.source().position_sigma_m[0]
            flown = t >= a
            drift = np.hypot(log["north_est_m"] - log["north_m"], log["east_est_m"] - log["east_m"])[flown]
            extra["gps_drift_max_m"] = float(np.max(drift))
            claims += [claim("y step as estimated: rise 10-90 % (s) below", r["rise_s"], Y_RISE_S[1]),
                       claim(f"hovering at (y, z) = (1, 1) m, y as estimated, within {band_m:g} m and "
                             f"{band_mps:g} m/s from t (s)", hover, HOVER_BY_S),
                       claim("horizontal estimate error within the GPS's sigma (m)",
                             extra["gps_drift_max_m"], gps_sigma_m)]
        elif kind == "yz":
            claims += [claim("y step: rise 10-90 % (s) above", r["rise_s"], Y_RISE_S[0], ">"),
                       claim("y step: rise 10-90 % (s) below", r["rise_s"], Y_RISE_S[1]),
                       claim("hovering at (y, z) = (1, 1) m within 5 cm and 5 cm/s from t (s)",
                             hover, HOVER_BY_S)]
        else:
            w = t >= HOVER_BY_S
            err = np.sqrt((log["north_m"] - log["north_ref_m"]) ** 2 + (log["east_m"] - log["east_ref_m"]) ** 2
                          + (log["down_m"] - log["down_ref_m"]) ** 2)
            extra["position_rms_m"] = math.sqrt(mean(err[w] ** 2))
            extra["position_max_m"] = float(np.max(err[w]))
            extra["north_offset_m"] = mean((log["north_m"] - log["north_ref_m"])[w])
            # what the turbulence was: the air's velocity about its mean, over the ground, in body axes
            gust = [(log[c] - log[f"{c}_air"])[w] for c in ("u", "v", "w")]
            extra["turbulence_sigma_mps"] = math.sqrt(sum(float(np.var(g)) for g in gust) / 3.0)
            claims += [claim("stable: tilt below (rad)", safe["tilt_max_rad"], GUST_TILT_RAD),
                       claim(f"RMS position error from t = {HOVER_BY_S:g} s (m)", extra["position_rms_m"],
                             GUST_RMS_M)]
    elif kind == "sine":
        a, b = _segment_start(log, 1)
        w = window(t, a + 1.0, b)
        extra["height_rms_m"] = math.sqrt(mean((h + log["down_ref_m"])[w] ** 2))
        extra.update(_touchdown(log, design, b))
        claims += [claim("sine: RMS height error after the first second (m)", extra["height_rms_m"], SINE_RMS_M),
                   claim("touch-down vertical speed (m/s)", extra["touchdown_speed_mps"], TOUCHDOWN_MPS),
                   claim("no bounce: highest CG after touch-down above its rest (m)", extra["bounce_m"],
                         FLOOR_MARGIN_M),
                   claim("landed, motors off at the end (1 = yes)", float(extra["motors_off_at_end"]), 0.5, ">")]
    elif kind == "velocity":
        a, b = _segment_start(log, len(log.scenario.segments) - 1)
        u_ref = log["u_ref"][t >= a][0]
        r = responses["u step"] = response(t, log["u"], a, b, u_ref)
        f1 = design.coefficients.f1_per_s
        after = t >= a
        est_err = log["u_drag_est"][after] - log["u_air"][after]
        angle_u = -design.params.gravity_mps2 * log["theta_angle_est"][after] / f1
        extra.update({"f1_per_s": f1, "u_ref_mps": u_ref, "drag_time_constant_s": 1.0 / f1,
                      "u_drag_est_rms_mps": math.sqrt(mean(est_err ** 2)),
                      "u_drag_est_bias_mps": mean(est_err),
                      "u_angle_est_rms_mps": math.sqrt(mean((angle_u - log["u"][after]) ** 2)),
                      "theta_final_rad": mean(log["theta"][window(t, b - STEADY_WINDOW_S, b)])})
        claims.append(claim("u settles at u_r = -g theta_r / f1: |final / u_r - 1|",
                            abs(r["final"] / u_ref - 1.0), VELOCITY_FINAL_TOLERANCE))
        if log.law == "traditional":
            claims.append(claim("rotor-drag time constant: |t63 f1 - 1|", abs(r["t63_s"] * f1 - 1.0),
                                VELOCITY_TOLERANCE))
        elif log.law in ("design1", "design2"):
            gains = getattr(design, log.law)
            predicted = SETTLING_10PCT / gains.controller_pole_per_s
            extra["settling_10pct_predicted_s"] = predicted
            claims.append(claim(f"10 % settling as the {gains.controller_settling_s:g} s design's double pole "
                                f"({predicted:.2f} s): |settling / predicted - 1|",
                                abs(r["settling_10pct_s"] / predicted - 1.0), VELOCITY_TOLERANCE))
        claims.append(claim("velocity from the accelerometer: RMS u^ - u after the step (m/s)",
                            extra["u_drag_est_rms_mps"], VELOCITY_ESTIMATE_RMS_MPS))
    return {"scenario": log.scenario.name, "observer": log.observer, "shadow": log.shadow,
            "law": log.law, "position_source": design.options.position_source,
            "passed": all(c.ok for c in claims), "claims": [c.as_dict() for c in claims],
            "responses": {k: {n: _finite_or_nan(v) for n, v in r.items()} for k, r in responses.items()},
            "figures": {k: (_finite_or_nan(v) if isinstance(v, float) else v) for k, v in extra.items()},
            "estimation": estimation(log), "safety": safe,
            "sim_time_s": log.sim_time_s, "wall_time_s": log.wall_time_s,
            "realtime_factor": log.sim_time_s / max(log.wall_time_s, 1e-9)}


def _fmt(x) -> str:
    if isinstance(x, bool):
        return "yes" if x else "no"
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def summary(report: dict) -> str:
    """The report as ``flightnode fly`` prints it: responses, figures, estimation, claims."""
    over = {"mavlink": ", over MAVLink", "in-process": ", in-process"}.get(report.get("transport"), "")
    out = [f"Scenario {report['scenario']} ({report['law']} law, {report['observer']} estimator, "
           f"position source {report['position_source']}{over}): {report['sim_time_s']:.1f} s simulated "
           f"in {report['wall_time_s']:.1f} s ({report['realtime_factor']:.1f}x real time)", ""]
    rows = [(name, _fmt(r["from"]), _fmt(r["reference"]), _fmt(r["final"]), _fmt(r["rise_s"]),
             _fmt(r["t63_s"]), _fmt(r["settling_s"]), _fmt(r["settling_10pct_s"]), _fmt(r["overshoot_pct"]))
            for name, r in report["responses"].items()]
    if rows:
        out += [table(rows, ("response", "from", "reference", "final", "rise 10-90 % (s)", "t63 (s)",
                             "settling 2 % (s)", "10 % of ref (s)", "overshoot (%)")), ""]
    figures = {**report["figures"], **{k: v for k, v in report["safety"].items()}}
    out += [table([(k, _fmt(v)) for k, v in figures.items()], ("figure", "value")), ""]
    out += [table([(k, _fmt(v)) for k, v in report["estimation"].items()],
                  (f"estimation ({report['observer']}, shadow {report['shadow']})", "value")), ""]
    rows = [(c["name"], _fmt(c["value"]), f"{c['relation']} {c['limit']:.4g}" if c["limit"] is not None else "-",
             "ok" if c["ok"] else "FAILED") for c in report["claims"]]
    out += [table(rows, ("claim", "value", "limit", "held")), "", "PASSED" if report["passed"] else "FAILED"]
    return "\n".join(out)
