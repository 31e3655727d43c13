"""What a campaign found: pass rates overall and per axis value, error distributions, the worst
runs with the command that replays each alone, and two figures.

Read from the campaign's table (``store``), so it can be made again at any time
(``flightnode campaign FILE --summary``) from rows on disk, complete or not.
"""

from __future__ import annotations

import json
import math
import re
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from common.text import table as text_table
from flightnode.campaign.spec import Campaign

WORST = 5
QUANTILE_BINS = 4
SCALAR_COLUMN = {f"accel_bias_{a}_mps2": f"accel_bias_{a}_mps2" for a in "xyz"} | {
    f"gyro_bias_{a}_radps": f"gyro_bias_{a}_radps" for a in "xyz"} | {
    k: k for k in ("thrust_error", "mass_error", "inertia_error", "lag_error", "wind_north_mps",
                   "wind_east_mps", "wind_down_mps")}


def _columns(t: Any) -> dict[str, list]:
    return {name: t[name].to_pylist() for name in t.column_names}


def axis_values(rows: dict[str, list], axis: str) -> list[Any]:
    """The value of ``axis`` in each row, as shown (a fault as its text, "none" for none)."""
    n = len(rows["key"])
    if axis == "scenario":
        return rows["scenario"]
    if axis == "fault":
        return [f or "none" for f in rows["fault"]]
    if axis == "turbulence":
        return [t or "scenario's" for t in rows["turbulence"]]
    if axis == "wind_ned_mps":
        return [("scenario's" if a is None else f"{a:g},{b:g},{c:g}") for a, b, c in
                zip(rows["wind_north_mps"], rows["wind_east_mps"], rows["wind_down_mps"])]
    if axis.startswith("design."):
        name = axis[len("design."):]
        return [json.dumps(json.loads(d).get(name)) if d else "null" for d in rows["design"]]
    if axis in SCALAR_COLUMN:
        return rows[SCALAR_COLUMN[axis]]
    return [None] * n


def _binned(values: list[Any]) -> list[str]:
    """Sampled (continuous) values in quantile bins, as ``[lo, hi)`` labels."""
    x = np.array([np.nan if v is None else v for v in values], float)
    edges = np.unique(np.nanquantile(x, np.linspace(0.0, 1.0, QUANTILE_BINS + 1)))
    if len(edges) < 2:
        return [f"{v:.3g}" for v in x]
    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, len(edges) - 2)
    return [f"[{edges[i]:.3g}, {edges[i + 1]:.3g}{']' if i == len(edges) - 2 else ')'}" for i in idx]


def _quantiles(x: np.ndarray) -> tuple[float, float, float]:
    x = x[np.isfinite(x)]
    if not len(x):
        return (math.nan,) * 3
    return float(np.median(x)), float(np.quantile(x, 0.9)), float(np.max(x))


def error_metrics(rows: dict[str, list]) -> list[str]:
    """The tracking and estimation errors (RMS figures) the rows report, at most a dozen."""
    names = [k for k in rows if k.startswith("m.") and "rms" in k and not k.endswith(".ok")
             and not k.startswith("m.claim.")]
    return sorted(names)[:12]


def _worst_event(events_json: str | None) -> str | None:
    """A run's most severe event's text (MAV_SEVERITY order; the first of equals), or None."""
    from controller.health import SEVERITY_NAMES
    events = json.loads(events_json) if events_json else []
    if not events:
        return None
    return min(events, key=lambda e: SEVERITY_NAMES.index(e["severity"]))["text"]


def _shape(text: str) -> str:
    """An event's text with its numbers as #: the same finding in every run reads the same."""
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", text)


def _by_point(campaign: Campaign, rows: dict[str, list], passed: np.ndarray, sampled: set[str]) -> list[dict]:
    """The campaign's own ``metrics`` per scenario and grid point (every swept value, the sampled
    axes' bins): the runs, their pass rate, the metric's median and 10th and 90th percentiles."""
    if not campaign.metrics:
        return []
    columns = []
    for axis in campaign.axes:
        v = axis_values(rows, axis)
        columns.append((axis, _binned(v) if axis in sampled and axis in SCALAR_COLUMN else v))
    points = [" ".join(f"{a}={vals[i]}" for a, vals in columns) or "-" for i in range(len(rows["key"]))]
    out = []
    for scenario in dict.fromkeys(rows["scenario"]):
        for point in dict.fromkeys(points):
            sel = np.array([s == scenario and p == point for s, p in zip(rows["scenario"], points)])
            if not sel.any():
                continue
            entry = {"scenario": scenario, "point": point, "runs": int(sel.sum()), "passed": int(passed[sel].sum())}
            for m in campaign.metrics:
                x = np.array([np.nan if v is None else v for v in rows.get("m." + m, [None] * len(sel))], float)[sel]
                x = x[np.isfinite(x)]
                entry[m] = ([float(np.median(x)), float(np.quantile(x, 0.1)), float(np.quantile(x, 0.9))]
                            if len(x) else None)
            out.append(entry)
    return out


def summarize(campaign: Campaign, t: Any) -> dict[str, Any]:
    """The summary of the rows ``t`` (a pyarrow Table) of ``campaign``, as data."""
    rows = _columns(t)
    n = len(rows["key"])
    passed = np.array([bool(p) for p in rows["passed"]])
    survived = np.array([bool(s) for s in rows["survived"]])
    errors = np.array([e is not None for e in rows["error"]])
    out: dict[str, Any] = {
        "campaign": campaign.name, "rows": n,
        "passed": int(passed.sum()), "survived": int(survived.sum()), "errors": int(errors.sum()),
        "pass_rate": float(passed.mean()) if n else math.nan,
        "survival_rate": float(survived.mean()) if n else math.nan,
        "wall_s_median": _quantiles(np.array(rows["wall_s"], float))[0] if n else math.nan,
    }
    failsafe = np.array([bool(f) for f in rows["failsafe"]])
    said = [_worst_event(e) for e in rows["events"]]
    sampled = {name for name, _ in campaign.sample}
    per_axis = []
    for axis in ("scenario", *campaign.axes):
        values = axis_values(rows, axis)
        if axis in sampled and axis in SCALAR_COLUMN:
            values = _binned(values)
        for value in dict.fromkeys(values):
            sel = np.array([v == value for v in values])
            worst = Counter(_shape(said[i]) for i in np.flatnonzero(sel) if said[i])
            per_axis.append({"axis": axis, "value": value, "runs": int(sel.sum()),
                             "passed": int(passed[sel].sum()), "survived": int(survived[sel].sum()),
                             "failsafe": int(failsafe[sel].sum()), "errors": int(errors[sel].sum()),
                             "worst_event": (f"{worst.most_common(1)[0][0]} ({worst.most_common(1)[0][1]})"
                                             if worst else "")})
    out["per_axis"] = per_axis
    metrics = error_metrics(rows)
    dist = []
    for scenario in dict.fromkeys(rows["scenario"]):
        sel = np.array([s == scenario for s in rows["scenario"]])
        for m in metrics:
            x = np.array([np.nan if v is None else v for v in rows[m]], float)[sel]
            if np.isfinite(x).any():
                q = _quantiles(x)
                dist.append({"scenario": scenario, "metric": m[2:], "median": q[0], "p90": q[1], "max": q[2]})
    out["distributions"] = dist
    out["by_point"] = _by_point(campaign, rows, passed, sampled)
    failed = rows.get("m.claims_failed", [None] * n)
    order = sorted(range(n), key=lambda i: (not errors[i], survived[i], passed[i],
                                            -(failed[i] or 0.0), rows["key"][i]))
    worst = []
    for i in order[:WORST]:
        if passed[i] and not errors[i]:
            break
        report = json.loads(rows["report_json"][i]) if rows["report_json"][i] else {}
        bad = [c["name"] for c in report.get("claims", []) if not c["ok"]]
        worst.append({"scenario": rows["scenario"][i], "seed": rows["seed"][i], "fault": rows["fault"][i] or "",
                      "error": rows["error"][i], "failsafe": rows["failsafe"][i],
                      "failed_claims": bad[:4], "n_failed_claims": len(bad),
                      "replay": rows["replay"][i], "artifacts": rows["artifacts"][i]})
    out["worst"] = worst
    return out


def _head(s: dict[str, Any], total: int | None) -> str:
    return (f"campaign {s['campaign']}: {s['rows']} run(s) with a row" + (f" of {total}" if total else "")
            + f"; passed {s['passed']} ({100 * s['pass_rate']:.1f} %), survived {s['survived']} "
              f"({100 * s['survival_rate']:.1f} %), errors {s['errors']}")


AXIS_HEADER = ["axis", "value", "runs", "passed", "pass rate", "survived", "failsafe", "errors",
               "the node said (runs)"]
DIST_HEADER = ["scenario", "metric", "median", "p90", "max"]


def _axis_rows(s: dict[str, Any]) -> list[list[object]]:
    return [[a["axis"], str(a["value"]), a["runs"], a["passed"],
             f"{100 * a['passed'] / a['runs']:.1f} %" if a["runs"] else "-", a["survived"],
             a["failsafe"], a["errors"], a["worst_event"]] for a in s["per_axis"]]


def _dist_rows(s: dict[str, Any]) -> list[list[object]]:
    return [[d["scenario"], d["metric"], f"{d['median']:.4g}", f"{d['p90']:.4g}", f"{d['max']:.4g}"]
            for d in s["distributions"]]


def _point_table(s: dict[str, Any]) -> tuple[list[list[object]], list[str]]:
    metrics = [k for k in s["by_point"][0] if k not in ("scenario", "point", "runs", "passed")]
    header = ["scenario", "grid point", "runs", "pass rate"] + [f"{m}: median [p10, p90]" for m in metrics]
    rows = [[p["scenario"], p["point"], p["runs"], f"{100 * p['passed'] / p['runs']:.1f} %"]
            + [(f"{p[m][0]:.4g} [{p[m][1]:.4g}, {p[m][2]:.4g}]" if p[m] else "not reported") for m in metrics]
            for p in s["by_point"]]
    return rows, header


def text(summary: dict[str, Any], total: int | None = None) -> str:
    """The summary as the terminal shows it."""
    s = summary
    lines = [_head(s, total), ""]
    lines.append(text_table(_axis_rows(s), AXIS_HEADER))
    if s["by_point"]:
        lines += ["", "per grid point:", text_table(*_point_table(s))]
    if s["distributions"]:
        lines += ["", "errors (median, 90th percentile, max):"]
        lines.append(text_table(_dist_rows(s), DIST_HEADER))
    if s["worst"]:
        lines += ["", "worst runs (each replayed alone by its command):"]
        for w in s["worst"]:
            why = w["error"] or (f"failsafe ({w['failsafe']}); " if w["failsafe"] else "") + (
                f"{w['n_failed_claims']} claim(s) failed: " + "; ".join(w["failed_claims"]))
            lines.append(f"  {w['scenario']} seed {w['seed']}{' ' + w['fault'] if w['fault'] else ''}: {why}")
            lines.append(f"    {w['replay']}")
            if w["artifacts"]:
                lines.append(f"    kept: {w['artifacts']}")
    return "\n".join(lines)


def _md_table(rows: list[list[object]], header: list[str]) -> str:
    def cell(c: object) -> str:
        return str(c).replace("|", "\\|")
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def markdown(summary: dict[str, Any], total: int | None = None) -> str:
    """The summary's tables in Markdown (``summary.md``: what a README quotes)."""
    s = summary
    lines = [_head(s, total) + ".", "", _md_table(_axis_rows(s), AXIS_HEADER)]
    if s["by_point"]:
        lines += ["", "Per grid point:", "", _md_table(*_point_table(s))]
    if s["distributions"]:
        lines += ["", "Errors (median, 90th percentile, max):", "", _md_table(_dist_rows(s), DIST_HEADER)]
    if s["worst"]:
        lines += ["", "Worst runs, each replayed alone by its command:", ""]
        for w in s["worst"]:
            why = w["error"] or (f"failsafe ({w['failsafe']}); " if w["failsafe"] else "") + (
                f"{w['n_failed_claims']} claim(s) failed: " + "; ".join(w["failed_claims"]))
            lines.append(f"- {w['scenario']} seed {w['seed']}{' ' + w['fault'] if w['fault'] else ''}: "
                         f"{why}: `{w['replay']}`")
    return "\n".join(lines) + "\n"


def plots(campaign: Campaign, t: Any, out: Path) -> list[Path]:
    """``pass_rate.png`` (pass rate over two axes) and ``errors.png`` (the error distributions)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = _columns(t)
    passed = np.array([bool(p) for p in rows["passed"]])
    sampled = {name for name, _ in campaign.sample}
    axes = [a for a, values in campaign.sweep] + [a for a in sampled if a in SCALAR_COLUMN]
    swept = sorted(axes, key=lambda a: -len(set(map(str, axis_values(rows, a)))))
    pair = (swept + ["scenario"])[:2] if swept else ["scenario", "seed"]
    if pair[0] == pair[1]:
        pair = ["scenario", "seed"]

    def labels(axis: str) -> list[str]:
        if axis == "seed":
            seeds = np.array(rows["seed"])
            edges = np.linspace(seeds.min(), seeds.max() + 1, min(10, len(set(seeds))) + 1)
            return [f"seeds {int(edges[i])}-{int(edges[i + 1]) - 1}" for i in
                    np.clip(np.searchsorted(edges, seeds, side="right") - 1, 0, len(edges) - 2)]
        v = axis_values(rows, axis)
        return _binned(v) if axis in sampled and axis in SCALAR_COLUMN else [str(x) for x in v]

    ya, xa = labels(pair[0]), labels(pair[1])
    yv, xv = list(dict.fromkeys(ya)), list(dict.fromkeys(xa))
    rate = np.full((len(yv), len(xv)), np.nan)
    count = np.zeros_like(rate)
    for i, y in enumerate(yv):
        for j, x in enumerate(xv):
            sel = np.array([a == y and b == x for a, b in zip(ya, xa)])
            if sel.any():
                rate[i, j], count[i, j] = passed[sel].mean(), sel.sum()
    fig, ax = plt.subplots(figsize=(max(5.0, 1.3 * len(xv) + 2.5), max(3.0, 0.5 * len(yv) + 1.8)))
    im = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
    for i in range(len(yv)):
        for j in range(len(xv)):
            if count[i, j]:
                ax.text(j, i, f"{rate[i, j] * 100:.0f} %\n{int(count[i, j])} runs", ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(xv)), xv, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(range(len(yv)), yv, fontsize=8)
    ax.set_xlabel(pair[1])
    ax.set_ylabel(pair[0])
    ax.set_title(f"{campaign.name}: pass rate")
    fig.colorbar(im, ax=ax, label="pass rate")
    fig.tight_layout()
    paths = [out / "pass_rate.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    metrics = error_metrics(rows)[:6]
    if metrics:
        fig, axs = plt.subplots(len(metrics), 1, figsize=(7.0, 1.9 * len(metrics) + 0.6), squeeze=False)
        for ax, m in zip(axs[:, 0], metrics):
            for scenario in dict.fromkeys(rows["scenario"]):
                x = np.array([np.nan if v is None or s != scenario else v
                              for v, s in zip(rows[m], rows["scenario"])], float)
                x = x[np.isfinite(x)]
                if len(x):
                    ax.hist(x, bins=30, alpha=0.6, label=f"{scenario} ({len(x)})")
            ax.set_title(m[2:], fontsize=9)
            ax.legend(fontsize=7)
        fig.suptitle(f"{campaign.name}: tracking and estimation errors")
        fig.tight_layout()
        paths.append(out / "errors.png")
        fig.savefig(paths[1], dpi=110)
        plt.close(fig)
    return paths
