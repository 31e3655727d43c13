"""The wing's laws side by side: one table of many seeds' flights (``flightnode compare``).

Each flight's report is ``controller.wing.claims.evaluate``'s, on the true state. Per law and
scenario, every metric is summarised over the seeds by its median and its 90th percentile (the
worse tail: every metric here is better smaller), over the flights that completed; the flights
that failed a claim of their scenario, and those that did not complete (the estimate or the
plant diverged), are counted apart, with the claims that failed.

Not every claim applies to every law (:func:`applies`): the PX4-style cascade cannot bank this
wing (the roll channel's right-half-plane zero, docs/px4-baseline.md), so no claim on phi is
one it could meet; the flights that failed a claim that does apply are counted too.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from common.text import markdown_table, table

_OUTPUT_UNITS = {"u": ("m/s", 1.0), "phi": ("deg", math.degrees(1.0)), "gamma": ("deg", math.degrees(1.0))}


def _steps_metric(output: str, key: str) -> Callable[[dict], float]:
    def f(r: dict) -> float:
        values = [s[key] for s in r["steps"] if s["output"] == output]
        if not values:
            return math.nan
        return float(np.mean(values)) if key == "settling_time_s" else float(np.max(values))
    return f


def _steady(output: str) -> Callable[[dict], float]:
    scale = _OUTPUT_UNITS[output][1]
    return lambda r: scale * max(abs(e[output]) for e in r["steady_errors"])


def _rms(output: str) -> Callable[[dict], float]:
    scale = _OUTPUT_UNITS[output][1]
    return lambda r: scale * r["tracking_rms"][output]


def _final(output: str) -> Callable[[dict], float]:
    scale = _OUTPUT_UNITS[output][1]
    return lambda r: scale * abs(r["steady_errors"][-1][output])


def _claim(prefix: str) -> Callable[[dict], float]:
    def f(r: dict) -> float:
        for c in r["claims"]:
            if c["name"].startswith(prefix):
                return math.nan if c["value"] is None else float(c["value"])
        return math.nan
    return f


_DEG = math.degrees(1.0)
_EFFORT = (
    ("bank excursion, max |phi|", "deg", lambda r: _DEG * r["safety"]["bank_max_rad"]),
    ("alpha excursion, max alpha", "deg", lambda r: _DEG * r["safety"]["alpha_max_rad"]),
    ("RMS elevon rate", "deg/s", lambda r: _DEG * r["effort"]["elevon_rate_rms_radps"]),
    ("battery energy", "Wh", lambda r: r["effort"]["energy_wh"]),
)

METRICS: dict[str, tuple[tuple[str, str, Callable[[dict], float]], ...]] = {
    "steps": tuple(
        [(f"settling time of {o} (mean of its steps)", "s", _steps_metric(o, "settling_time_s"))
         for o in ("u", "phi", "gamma")]
        + [(f"overshoot of {o} (max of its steps)", "%", _steps_metric(o, "overshoot_pct"))
           for o in ("u", "phi", "gamma")]
        + [(f"steady |e_{o}| (max over segments)", _OUTPUT_UNITS[o][0], _steady(o))
           for o in ("u", "phi", "gamma")]
        + [(f"RMS e_{o}", _OUTPUT_UNITS[o][0], _rms(o)) for o in ("u", "phi", "gamma")]
        + list(_EFFORT)),
    "gusts": tuple(
        [(f"RMS e_{o} in turbulence", _OUTPUT_UNITS[o][0], _rms(o)) for o in ("u", "phi", "gamma")]
        + list(_EFFORT)
        + [("min airspeed", "m/s", lambda r: r["safety"]["airspeed_min_mps"]),
           ("max |altitude change|", "m", lambda r: r["safety"]["altitude_change_max_m"])]),
    "paper": (
        ("final |e_u|", "m/s", _final("u")),
        ("final |e_phi|", "deg", _final("phi")),
        ("|gamma - its limit| at the end", "deg", lambda r: _DEG * _claim("gamma held at its limit")(r)),
        ("alpha excursion, max alpha", "deg", lambda r: _DEG * r["safety"]["alpha_max_rad"]),
        ("min airspeed", "m/s", lambda r: r["safety"]["airspeed_min_mps"]),
        ("RMS elevon rate", "deg/s", lambda r: _DEG * r["effort"]["elevon_rate_rms_radps"]),
    ),
}
"""Per scenario: (metric, unit, its value in a report)."""


NOT_APPLYING = {"px4": re.compile(r"\bphi\b|e_phi")}
"""Per law (its name before any ``:``, ``px4-default`` as ``px4``): the claims it cannot meet
by its structure, whatever its tuning."""


def applies(law: str | None, claim: str) -> bool:
    """Whether the claim named ``claim`` is one the law ``law`` could meet (module docstring)."""
    base = (law or "").partition(":")[0].removesuffix("-default")
    pattern = NOT_APPLYING.get(base)
    return pattern is None or pattern.search(claim) is None


def _claim_family(name: str) -> str:
    """A claim's name without its segment number (``segment 2 phi settles`` -> ``phi settles``)."""
    return re.sub(r"^segment \d+ ", "", name)


def _stats(values: Sequence[float]) -> dict:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return {"median": math.nan, "p90": math.nan, "n": 0}
    return {"median": float(np.median(finite)), "p90": float(np.percentile(finite, 90)), "n": len(finite)}


def compare(reports: Mapping[str, Mapping[str, Sequence[dict]]]) -> dict:
    """The summary of ``reports[label][scenario]``, one report per seed (module docstring)."""
    labels = list(reports)
    scenarios = list(next(iter(reports.values()))) if labels else []
    rows = []
    failures: dict[str, dict[str, dict]] = {}
    for label in labels:
        failures[label] = {}
        for s in scenarios:
            flown = reports[label][s]
            done = [r for r in flown if r["safety"]["completed"] and r["safety"]["finite"]]
            failed = [r for r in flown if not r["passed"]]
            failed_applying = [r for r in failed
                               if any(not c["ok"] and applies(r.get("law"), c["name"]) for c in r["claims"])]
            claims = Counter(family for r in failed
                             for family in {_claim_family(c["name"]) for c in r["claims"] if not c["ok"]})
            failures[label][s] = {"flights": len(flown), "failed": len(failed),
                                  "failed_applying": len(failed_applying),
                                  "diverged": len(flown) - len(done),
                                  "claims_failed": dict(sorted(claims.items(), key=lambda kv: (-kv[1], kv[0])))}
    for s in scenarios:
        for name, unit, value in METRICS.get(s, ()):
            cells = {}
            for label in labels:
                done = [r for r in reports[label][s] if r["safety"]["completed"] and r["safety"]["finite"]]
                cells[label] = _stats([value(r) for r in done])
            rows.append({"scenario": s, "metric": name, "unit": unit, "values": cells})
    laws = {label: next((r.get("law") for fl in reports[label].values() for r in fl), None)
            for label in labels}
    return {"labels": labels, "laws": laws, "scenarios": scenarios, "metrics": rows, "failures": failures,
            "statistic": "median (90th percentile) over the seeds, of the flights that completed"}


def _cell(stats: dict, unit: str) -> str:
    if stats["n"] == 0:
        return "-"
    digits = 0 if unit == "%" or stats["median"] >= 100 else 1 if stats["median"] >= 10 else 2
    if unit == "Wh" or (unit == "m/s" and stats["median"] < 1.0):
        digits = 3 if stats["median"] < 1.0 else 2
    return f"{stats['median']:.{digits}f} ({stats['p90']:.{digits}f})"


def comparison_text(summary: dict, markdown: bool = False) -> str:
    """One table: a row per scenario and metric, a column per law; then the failures."""
    labels = summary["labels"]
    render = markdown_table if markdown else table
    rows = []
    for s in summary["scenarios"]:
        f = summary["failures"]
        rows.append((s, "flights failing a claim (one that applies) / diverged", "",
                     *(f"{f[label][s]['failed']} ({f[label][s]['failed_applying']}) / "
                       f"{f[label][s]['diverged']} of {f[label][s]['flights']}" for label in labels)))
        for m in (m for m in summary["metrics"] if m["scenario"] == s):
            rows.append((s, m["metric"], m["unit"],
                         *(_cell(m["values"][label], m["unit"]) for label in labels)))
    seeds = summary.get("seeds")
    head = [f"{summary['statistic']}" + (f"; seeds {seeds[0]}-{seeds[1]}" if seeds else "")]
    if summary.get("command"):
        head.append(f"made by: {summary['command']}")
    out = head + ["", render(rows, ("scenario", "metric", "unit", *labels)), ""]
    out.append("Claims failed (flights; * one the law cannot meet by its structure):")
    for label in labels:
        law = summary.get("laws", {}).get(label)
        for s in summary["scenarios"]:
            claims = summary["failures"][label][s]["claims_failed"]
            if claims:
                out.append(f"- {label}, {s}: " + ", ".join(
                    f"{k}{'' if applies(law, k) else '*'} ({v})" for k, v in claims.items()))
    return "\n".join(out)
