"""Metrics and claims of a flight, from its log (truth, references, estimates), on simulated time.

Every claim is asserted on the **true** outputs the plant recorded, never on the estimates.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from controller.design import Design

STEADY_WINDOW_S = 3.0     # steady state: the mean over the last seconds of a segment
SETTLE_BAND = 0.02        # 2 % of the step…
# …but not tighter than the jitter the MEMS noise leaves on the true output (measured over the
# steps scenario: 1 s means of gamma wander by about ±0.17 deg, 2 % of a 0.06 rad climb is 0.07 deg).
SETTLE_FLOOR = {"u": 0.05, "phi": math.radians(0.2), "gamma": math.radians(0.2)}
LIMITS = {"u": 0.2, "phi": math.radians(1.0), "gamma": math.radians(0.5)}   # steady-state errors
OUTPUTS = ("u", "phi", "gamma")   # log columns; their references: see _reference_of


@dataclass(frozen=True)
class Claim:
    name: str
    value: float
    limit: float
    ok: bool
    relation: str = "<"

    def as_dict(self) -> dict:
        d = asdict(self)
        d["value"] = _finite(self.value)
        d["limit"] = _finite(self.limit)
        return d


def _mean(values: np.ndarray) -> float:
    """Mean of ``values``; NaN (no warning) for a window the flight did not reach."""
    return float(np.mean(values)) if values.size else math.nan


def _finite(x: float):
    return float(x) if math.isfinite(x) else None


def _claim(name: str, value: float, limit: float, relation: str = "<") -> Claim:
    ok = math.isfinite(value) and (value < limit if relation == "<" else value > limit)
    return Claim(name, float(value), float(limit), bool(ok), relation)


def segments(log) -> list[tuple[float, float]]:
    """(start, end) of each reference segment of the scenario."""
    starts = [s.start_s for s in log.scenario.segments]
    ends = starts[1:] + [log.sim_time_s]
    return list(zip(starts, ends))


def _window(t: np.ndarray, a: float, b: float) -> np.ndarray:
    return (t >= a) & (t < b)


def _reference_of(log, name: str) -> np.ndarray:
    """The reference the output should reach: gamma's is the flown one (after its limits)."""
    return log["gamma_flown"] if name == "gamma" else log[f"{name}_ref"]


def step_metrics(log) -> list[dict]:
    """Per segment and output that stepped: size, settling time (2 %), overshoot, steady error."""
    t = log["t_s"]
    out = []
    for i, (a, b) in enumerate(segments(log)):
        if i == 0:
            continue
        for name in OUTPUTS:
            ref = _reference_of(log, name)
            y = log[name]
            before, after = ref[_window(t, a - 0.1, a)], ref[_window(t, b - 0.1, b)]
            if len(before) == 0 or len(after) == 0:
                continue
            size = float(after.mean() - before.mean())
            if abs(size) < 1e-6:
                continue
            w = _window(t, a, b)
            # Settling is judged against the response's own final value (the classical 2 %
            # settling time); how far that value is from the reference is the steady error.
            target = _mean(y[_window(t, b - STEADY_WINDOW_S, b)])
            band = max(SETTLE_BAND * abs(size), SETTLE_FLOOR[name])
            outside = np.where(np.abs(_smooth(y[w]) - target) > band)[0]
            tw = t[w]
            settle = (tw[outside[-1]] - a + 1.0 / 250) if len(outside) else 0.0
            settled = len(outside) == 0 or tw[outside[-1]] < b - STEADY_WINDOW_S
            excursion = (y[w] - before.mean()) / size
            overshoot = max(0.0, float(np.max(excursion)) - 1.0) * 100.0
            out.append({"segment": i, "output": name, "start_s": a, "step": size,
                        "settling_time_s": float(settle), "settled": bool(settled),
                        "overshoot_pct": overshoot})
    return out


def _smooth(y: np.ndarray, window: int = 250) -> np.ndarray:
    """1 s moving average (at 250 Hz): settling is judged on the motion, not its jitter."""
    if len(y) < window:
        return y
    c = np.cumsum(np.concatenate([[0.0], y]))
    out = y.copy()
    out[window - 1:] = (c[window:] - c[:-window]) / window
    return out


def steady_errors(log) -> list[dict]:
    """Mean true error over the last STEADY_WINDOW_S of each segment, per output."""
    t = log["t_s"]
    out = []
    for i, (a, b) in enumerate(segments(log)):
        w = _window(t, b - STEADY_WINDOW_S, b)
        row = {"segment": i, "end_s": b}
        for name in OUTPUTS:
            row[name] = _mean(log[name][w] - _reference_of(log, name)[w])
        out.append(row)
    return out


def convergence_time_s(log, shadow: bool, horizon_s: float = 2.0) -> float:
    """Time after which the estimation error stays below 10 % of its initial size, over the
    observer's warm-up (the trim commands are held, so the error is the observer's alone).

    The error is the vector (u, w in m/s; phi, theta per 0.5 rad): paper eq. 31 starts it at
    (1, -1, 0.5, 0) of those units. Paper: under 1 s.
    """
    t = log["t_s"]
    w = t < horizon_s
    suffix = "_est_shadow" if shadow else "_est"
    scale = {"u": 1.0, "w": 1.0, "phi": 0.5, "theta": 0.5}
    err = np.sqrt(sum(((log[n + suffix][w] - log[n][w]) / s) ** 2 for n, s in scale.items()))
    if len(err) == 0 or err[0] < 1e-9:
        return 0.0
    bad = np.where(err > 0.1 * err[0])[0]
    return float(t[w][bad[-1]] + 1.0 / 250) if len(bad) else 0.0


def estimation_metrics(log) -> dict[str, dict]:
    """Per observer: convergence time, steady bias of u^ (level, steady windows), RMS of u^ - u."""
    t = log["t_s"]
    out = {}
    for kind, shadow in ((log.observer, False), (log.shadow, True)):
        col = "u_est_shadow" if shadow else "u_est"
        err = log[col] - log["u"]
        steady = np.zeros_like(t, dtype=bool)
        for a, b in segments(log):
            steady |= _window(t, b - STEADY_WINDOW_S, b)
        out[kind] = {"convergence_time_s": convergence_time_s(log, shadow),
                     "u_bias_steady_mps": _mean(err[steady]),
                     "u_rms_mps": math.sqrt(_mean(err[t > 1.0] ** 2)),
                     "flying": not shadow}
    return out


def safety(log, design: Design) -> dict:
    trim = design.nominal.model.trim
    # gamma_limit is +inf where no limit applies (lift and thrust to spare): not a fault.
    # A shadow observer that diverged is logged as NaN: its fault, not the flight's.
    finite = all(np.all(np.isfinite(v)) for k, v in log.columns.items()
                 if k != "gamma_limit" and "shadow" not in k)
    return {"alpha_max_rad": float(np.max(log["alpha_rad"])),
            "alpha_stall_rad": trim.alpha_stall_rad,
            "airspeed_min_mps": float(np.min(log["airspeed_mps"])),
            "stall_speed_mps": trim.stall_speed_mps,
            "altitude_change_max_m": float(np.max(np.abs(log["altitude_m"] - log["altitude_m"][0]))),
            "bank_max_rad": float(np.max(np.abs(log["phi"]))),
            "altitude_min_m": float(np.min(log["altitude_m"])),
            "finite": bool(finite),
            "completed": bool(log.sim_time_s >= log.scenario.duration_s - 1e-6)}


def tracking_rms(log) -> dict[str, float]:
    t = log["t_s"]
    w = t > 1.0
    return {name: math.sqrt(_mean((log[name][w] - _reference_of(log, name)[w]) ** 2))
            for name in OUTPUTS}


def evaluate(log, design: Design) -> dict:
    """Metrics and the scenario's claims; ``passed`` when every claim held."""
    safe = safety(log, design)
    claims = [
        _claim("completed and finite (1 = yes)", float(safe["completed"] and safe["finite"]), 0.5, ">"),
        _claim("alpha stays below the stall (rad)", safe["alpha_max_rad"], safe["alpha_stall_rad"]),
        _claim("airspeed stays above 1.1 V_s (m/s)", safe["airspeed_min_mps"],
               1.1 * safe["stall_speed_mps"], ">"),
        # JSBSim flies on below the terrain (the wing has no landing gear): that is a crash.
        _claim("stays above the ground (m)", safe["altitude_min_m"], 0.0, ">"),
    ]
    steps = step_metrics(log)
    errors = steady_errors(log)
    name = log.scenario.name
    if name in ("steps", "level"):
        for row in errors:
            for out, limit in LIMITS.items():
                claims.append(_claim(f"segment {row['segment']} steady |e_{out}|", abs(row[out]), limit))
        for s in steps:
            claims.append(_claim(f"segment {s['segment']} {s['output']} settles in the 2 % band "
                                 "(1 = yes)", float(s["settled"]), 0.5, ">"))
    elif name == "paper":
        final = errors[-1]
        claims.append(_claim("final steady |e_u| (m/s)", abs(final["u"]), LIMITS["u"]))
        claims.append(_claim("final steady |e_phi| (rad)", abs(final["phi"]), LIMITS["phi"]))
        t = log["t_s"]
        w = t > t[-1] - STEADY_WINDOW_S
        held = _mean(np.abs(log["gamma"][w] - log["gamma_limit"][w]))
        claims.append(_claim("gamma held at its limit: |gamma - limit| (rad)", held, LIMITS["gamma"]))
        claims.append(_claim("gamma reference clipped (fraction of ticks)",
                             _mean(log["gamma_clipped"]), 0.5, ">"))
    elif name == "gusts":
        # Stable: no roll-over, and tracking errors bounded well below what a divergence gives.
        # For scale, the law fed with the true state flies the same turbulence with RMS errors
        # of 1.03 m/s and 0.20 rad (README); the gust's own sigma_u is 1.5 m/s at 300 m. The altitude is
        # reported, not claimed: the law holds a climb slope, not a height.
        rms = tracking_rms(log)
        claims.append(_claim("bank stays below 60 deg (rad)", safe["bank_max_rad"], math.radians(60)))
        claims.append(_claim("RMS e_u in turbulence (m/s)", rms["u"], 2.0))
        claims.append(_claim("RMS e_phi in turbulence (rad)", rms["phi"], math.radians(15)))
    return {"scenario": name, "observer": log.observer,
            "passed": all(c.ok for c in claims), "claims": [c.as_dict() for c in claims],
            "steps": steps, "steady_errors": errors, "estimation": estimation_metrics(log),
            "tracking_rms": tracking_rms(log), "safety": safe,
            "sim_time_s": log.sim_time_s, "wall_time_s": log.wall_time_s,
            "realtime_factor": log.sim_time_s / max(log.wall_time_s, 1e-9)}
