"""PX4's documented tuning procedure for the baseline, as a search within a stated budget.

PX4's order (docs.px4.io: config_fw/trimming_guide_fixedwing, config_fw/pid_tuning_guide_fixedwing,
config_fw/position_tuning_guide_fixedwing): trims first (``px4_params.airframe_setup``), then the
rate and attitude loops, roll before pitch, each axis feed-forward first (with P and I at their
minimum, 0.005), then P, then I, then the attitude time constants, then TECS (whose limits the
set-up already holds; its gains "left at their defaults unless ...", the integrators "increased
to trim out speed and height offsets faster").

The guide's human judgement ("double until it rolls satisfactorily", "until it starts to
wobble", "until there is no steady offset") is replaced by one cost measured on the ``steps``
scenario in still air (seed 0; the comparison flies other seeds): for each stage, a ladder of
values around the guide's starting value (its doublings, and halvings, which this wing needs)
is flown with everything else as it stands, and the cheapest value is kept; when the cheapest
is the ladder's last doubling, doubling goes on while it gets cheaper (the guide's "double
until", at most :data:`MAX_EXTENSIONS` more). One pass of :data:`STAGES`; its flights are the
budget: :func:`budget` of the ladders, plus the extensions the record counts.

The cost of a flight: the RMS tracking errors of u, phi and gamma, each over the size of its
step in the scenario (5 m/s, 0.5 rad, 0.06 rad), plus 0.1 per claim of the scenario that fails,
plus the RMS elevon rate over 100 deg/s (the guide's "wobble / twitch": without it a pitch P
of 10, which makes the elevons chatter, came out cheapest); a flight that does not complete
(the estimate or the plant diverged) costs 100 plus 100 times the fraction of the flight it
missed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from controller.wing.px4_params import field_of

FlyMany = Callable[[Sequence[str]], list[dict]]
"""``fly_many(laws) -> reports``: the tuning flight (the ``steps`` scenario, seed 0, in process)
of each law name, in order (the caller's, in parallel if it likes), each report as
``controller.wing.claims.evaluate`` gives it."""

STEP_SIZES = {"u": 5.0, "phi": 0.5, "gamma": 0.06}
"""The steps scenario's steps (m/s, rad, rad): each RMS error is counted per its step."""
CLAIM_COST = 0.1
DIVERGED_COST = 100.0
WOBBLE_RADPS = math.radians(100.0)
"""The RMS elevon rate that costs as much as a tracking error of a whole step."""


@dataclass(frozen=True)
class Stage:
    """One step of the procedure: a PX4 parameter and the values flown for it; ``doubling``:
    the ladder ends in doublings, which go on while they get cheaper."""

    name: str
    parameter: str
    values: tuple[float, ...]
    minimum_while: tuple[str, ...] = ()   # parameters held at the guide's minimum meanwhile
    doubling: bool = True
    maximum: float = math.inf             # the parameter's range in PX4's reference


MAX_EXTENSIONS = 6
"""Doublings past a ladder's end, at most (the last ladder values are 2-8 times PX4's)."""


def _ladder(start: float, down: int, up: int) -> tuple[float, ...]:
    """The guide's start value and its doublings (``up``) and halvings (``down``)."""
    return tuple(start * 2.0 ** k for k in range(-down, up + 1))


GUIDE_MINIMUM = 0.005
"""The guide's "minimum" of P and I while the feed-forward is tuned."""

RATE_GAIN_MAX = 10.0
"""FW_RR_P/I/FF and FW_PR_P/I/FF range 0-10 in PX4's parameter reference."""

STAGES: tuple[Stage, ...] = (
    Stage("roll feed-forward", "FW_RR_FF", (0.0,) + _ladder(0.4, 6, 2), ("FW_RR_P", "FW_RR_I"),
          maximum=RATE_GAIN_MAX),
    Stage("roll P", "FW_RR_P", (0.0,) + _ladder(0.06, 4, 3), maximum=RATE_GAIN_MAX),
    Stage("roll I", "FW_RR_I", (0.0,) + _ladder(0.01, 1, 5), maximum=RATE_GAIN_MAX),
    Stage("pitch feed-forward", "FW_PR_FF", _ladder(0.4, 3, 2), ("FW_PR_P", "FW_PR_I"),
          maximum=RATE_GAIN_MAX),
    Stage("pitch P", "FW_PR_P", _ladder(0.04, 3, 3), maximum=RATE_GAIN_MAX),
    Stage("pitch I", "FW_PR_I", (0.0,) + _ladder(0.01, 1, 5), maximum=RATE_GAIN_MAX),
    # the time constants over PX4's whole range (0.2-1 s; FW_T_TAS_TC from its minimum, 2 s)
    Stage("roll time constant", "FW_R_TC", (0.2, 0.3, 0.4, 0.5, 0.7, 1.0), doubling=False),
    Stage("pitch time constant", "FW_P_TC", (0.2, 0.3, 0.4, 0.5, 0.7, 1.0), doubling=False),
    Stage("TECS airspeed time constant", "FW_T_TAS_TC", (2.0, 3.0, 5.0, 8.0), doubling=False),
    Stage("TECS throttle integrator", "FW_T_THR_INTEG", _ladder(0.02, 0, 4)),
    Stage("TECS pitch integrator", "FW_T_I_GAIN_PIT", _ladder(0.1, 0, 4)),
    Stage("TECS throttle damping", "FW_T_THR_DAMPING", _ladder(0.05, 0, 4)),
)


def budget(stages: Sequence[Stage] = STAGES) -> int:
    """Flights of one pass (the first flies the set-up as it is, for reference)."""
    return 1 + sum(len(s.values) for s in stages)


def flight_cost(report: dict, duration_s: float) -> float:
    """The cost of one flight of ``duration_s`` (module docstring)."""
    safe = report["safety"]
    if not (safe["completed"] and safe["finite"]):
        missed = 1.0 - report["sim_time_s"] / duration_s
        return DIVERGED_COST * (1.0 + min(max(missed, 0.0), 1.0))
    rms = report["tracking_rms"]
    failed = sum(not c["ok"] for c in report["claims"])
    return (sum(rms[k] / size for k, size in STEP_SIZES.items()) + CLAIM_COST * failed
            + report["effort"]["elevon_rate_rms_radps"] / WOBBLE_RADPS)


def law_name(changes: dict[str, float]) -> str:
    """The law that flies PX4's defaults with the set-up and ``changes`` (PX4 names)."""
    items = ",".join(f"{k}={v!r}" for k, v in changes.items())
    return "px4-default" + (f":{items}" if items else "")


def _summary(report: dict, cost: float) -> dict:
    rms = report["tracking_rms"]
    return {"cost": cost, "completed": bool(report["safety"]["completed"]),
            "rms_u_mps": rms["u"], "rms_phi_deg": math.degrees(rms["phi"]),
            "rms_gamma_deg": math.degrees(rms["gamma"]),
            "failed_claims": sum(not c["ok"] for c in report["claims"]),
            "bank_max_deg": math.degrees(report["safety"]["bank_max_rad"]),
            "elevon_rate_rms_degps": math.degrees(report["effort"]["elevon_rate_rms_radps"])}


TUNING_SCENARIO = "steps"
TUNING_SEED = 0


def tune(fly_many: FlyMany, duration_s: float, stages: Sequence[Stage] = STAGES) -> dict:
    """One pass of the procedure from PX4's defaults with the airframe's set-up, each flight
    ``duration_s`` long; the record of every flight, and ``params``, the PX4 parameters it
    changed (with their values)."""
    changes: dict[str, float] = {}
    start = fly_many([law_name(changes)])[0]
    record_stages = []
    flights = 1
    extensions = 0
    start_cost = best_cost = flight_cost(start, duration_s)
    for stage in stages:
        field_of(stage.parameter)   # a parameter the baseline has
        held = {p: GUIDE_MINIMUM for p in stage.minimum_while}
        values = list(stage.values)
        reports = fly_many([law_name({**changes, **held, stage.parameter: v}) for v in values])
        costs = [flight_cost(r, duration_s) for r in reports]
        extended = 0
        while (stage.doubling and extended < MAX_EXTENSIONS and 0.0 < 2.0 * values[-1] <= stage.maximum
               and min(range(len(costs)), key=costs.__getitem__) == len(costs) - 1):
            values.append(2.0 * values[-1])
            report = fly_many([law_name({**changes, **held, stage.parameter: values[-1]})])[0]
            reports.append(report)
            costs.append(flight_cost(report, duration_s))
            extended += 1
        flights += len(values)
        extensions += extended
        i = min(range(len(costs)), key=costs.__getitem__)
        changes = {**changes, **held, stage.parameter: values[i]}
        best_cost = costs[i]
        record_stages.append({
            "stage": stage.name, "parameter": stage.parameter,
            "held_at_minimum": list(stage.minimum_while), "chosen": values[i], "extended": extended,
            "candidates": [{"value": v, **_summary(r, c)} for v, r, c in zip(values, reports, costs)]})
    return {"law": "px4", "procedure": "PX4's documented order, one pass, the cheapest value of "
            "each stage's ladder (controller/wing/px4_tuning.py)",
            "scenario": TUNING_SCENARIO, "seed": TUNING_SEED, "flights": flights,
            "budget_flights": budget(stages), "extensions": extensions, "cost_of_the_set_up": start_cost,
            "cost_tuned": best_cost, "set_up": _summary(start, start_cost), "stages": record_stages,
            "params": changes}


def tuning_text(record: dict) -> str:
    """The record as ``flightnode tune`` prints it."""
    out = [f"PX4 baseline tuning on {record['scenario']} (seed {record['seed']}, still air): "
           f"{record['flights']} flights, the ladders' {record['budget_flights']} and "
           f"{record['extensions']} doublings past their ends",
           f"cost with PX4's defaults and the airframe's set-up: {record['cost_of_the_set_up']:.3f}; "
           f"tuned: {record['cost_tuned']:.3f}", ""]
    for s in record["stages"]:
        held = f" ({', '.join(s['held_at_minimum'])} at {GUIDE_MINIMUM:g})" if s["held_at_minimum"] else ""
        out.append(f"{s['stage']}: {s['parameter']}{held}")
        for c in s["candidates"]:
            mark = "  <- chosen" if c["value"] == s["chosen"] else ""
            out.append(f"  {c['value']:<10.5g} cost {c['cost']:8.3f}  "
                       + (f"RMS e_u {c['rms_u_mps']:.2f} m/s, e_phi {c['rms_phi_deg']:.1f} deg, "
                          f"e_gamma {c['rms_gamma_deg']:.2f} deg, {c['failed_claims']} claims failed, "
                          f"bank up to {c['bank_max_deg']:.0f} deg, "
                          f"elevons {c['elevon_rate_rms_degps']:.0f} deg/s"
                          if c["completed"] else "diverged") + mark)
    out.append("")
    out.append("tuned: " + ", ".join(f"{k} = {v:g}" for k, v in record["params"].items()))
    return "\n".join(out)


def tuning_record_for_file(record: dict, command: str) -> dict[str, Any]:
    """What ``px4_tuned.json`` holds: the parameters, and how they were found."""
    return {"params": record["params"], "command": command,
            "found_by": {k: v for k, v in record.items() if k != "params"}}
