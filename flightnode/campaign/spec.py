"""A campaign file: what to fly, over which seeds, uncertainties and faults; and its runs.

A campaign file is TOML (docs/campaigns.md has every key)::

    name = "wing-robustness"
    airframe = "wing"
    scenarios = ["steps", "gusts"]
    driver = "in-process"            # or "mavlink" (two processes, lockstep; speed = F: free-running)
    seeds = { count = 200 }          # or a list [0, 1, 2]; { first = 100, count = 50 }
    artifacts = "failed"             # the CSV (and tlog) of "failed" runs, "all" or "none"
    metrics = ["estimation.improved.u_bias_steady_mps"]   # the summary: their distribution and the
                                     # pass rate per scenario and grid point (a ``fly --json`` path)

    [sweep]                          # every combination of these (a grid)
    accel_bias_x_mps2 = [0.0, 0.05, 0.1]
    fault = ["", "imu-stuck:gyro.y@30"]

    [sample]                         # drawn per seed (the same draw for every scenario and grid point)
    seed = 1
    mass_error = { uniform = [-0.1, 0.1] }

Axes (each in ``[sweep]`` as a list of values or in ``[sample]`` as a distribution): ``turbulence``
(a level), ``wind_ned_mps`` ([n, e, d]), ``wind_north_mps`` / ``wind_east_mps`` / ``wind_down_mps``,
``accel_bias_{x,y,z}_mps2``, ``gyro_bias_{x,y,z}_radps`` (added to the seed's calibration
residual), ``thrust_error``, ``mass_error``, ``inertia_error``, ``lag_error`` (the plant's value
is the model's times 1 + error), ``fault`` (a ``sitl.faults`` text, several joined by ``;``, "" for
none), and ``design.NAME`` (a field of the airframe's design options: the one axis that changes
the design; the others change the plant only). Distributions: ``{ uniform = [lo, hi] }``,
``{ normal = [mean, sigma] }``, ``{ choice = [values] }``.

Every error is one line naming the bad key (:class:`CampaignError`, exit code 2). A run is a
frozen :class:`Run`: its parameters (JSON-able, canonical) and its key, the hash of them and of
the code version, so that a campaign started again runs only what has no row yet.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from common.errors import InputError

DRIVERS = ("in-process", "mavlink")
ARTIFACTS = ("failed", "all", "none")
TOP_KEYS = {"name", "description", "airframe", "scenarios", "driver", "speed", "seeds", "observer",
            "law", "artifacts", "metrics", "sweep", "sample"}
SCALAR_AXES = {
    "wind_north_mps", "wind_east_mps", "wind_down_mps",
    *(f"accel_bias_{a}_mps2" for a in "xyz"), *(f"gyro_bias_{a}_radps" for a in "xyz"),
    "thrust_error", "mass_error", "inertia_error", "lag_error",
}
AXES = SCALAR_AXES | {"turbulence", "wind_ned_mps", "fault"}
DISTRIBUTIONS = ("uniform", "normal", "choice")


class CampaignError(InputError):
    """A campaign file that cannot be flown: its message names the key."""


@dataclass(frozen=True)
class Run:
    """One flight of a campaign: ``params`` (canonical: sorted JSON of plain values) and its key."""

    params: dict[str, Any] = field(hash=False)
    key: str

    @property
    def label(self) -> str:
        p = self.params
        return f"{p['scenario']} seed {p['seed']}"


@dataclass(frozen=True)
class Campaign:
    """A campaign file read and checked (the module docstring)."""

    path: str
    name: str
    airframe: str
    scenarios: tuple[str, ...]
    driver: str
    speed: float | None
    seeds: tuple[int, ...]
    observer: str | None
    law: str | None
    artifacts: str
    sweep: tuple[tuple[str, tuple[Any, ...]], ...]
    sample: tuple[tuple[str, tuple[str, tuple[Any, ...]]], ...]
    sample_seed: int
    description: str = ""
    metrics: tuple[str, ...] = ()

    @property
    def axes(self) -> tuple[str, ...]:
        """The names of the swept and sampled axes, in the file's order."""
        return tuple(n for n, _ in self.sweep) + tuple(n for n, _ in self.sample)

    def runs(self, code_version: str) -> list[Run]:
        """Every run, scenario by scenario, then grid point, then seed."""
        names = [n for n, _ in self.sweep]
        grid = list(itertools.product(*(values for _, values in self.sweep))) or [()]
        out = []
        for scenario in self.scenarios:
            for point in grid:
                for seed in self.seeds:
                    axes = dict(zip(names, point))
                    axes.update(self._draw(seed))
                    params = run_params(self, scenario, seed, axes)
                    out.append(Run(params, run_key(params, code_version)))
        return out

    def _draw(self, seed: int) -> dict[str, Any]:
        """The sampled axes of ``seed``: one generator per seed, so a seed's draw does not
        depend on how many seeds the campaign has."""
        if not self.sample:
            return {}
        rng = np.random.default_rng([self.sample_seed, seed])
        drawn: dict[str, Any] = {}
        for name, (kind, args) in self.sample:
            if kind == "uniform":
                drawn[name] = float(rng.uniform(args[0], args[1]))
            elif kind == "normal":
                drawn[name] = float(rng.normal(args[0], args[1]))
            else:
                drawn[name] = args[int(rng.integers(len(args)))]
        return drawn


def run_key(params: dict[str, Any], code_version: str) -> str:
    text = json.dumps(params, sort_keys=True, separators=(",", ":")) + "|" + code_version
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def run_params(c: Campaign, scenario: str, seed: int, axes: dict[str, Any]) -> dict[str, Any]:
    """The canonical parameters of one run: every axis given its value or its default, so that
    two campaigns asking for the same flight share its key."""
    wind = axes.get("wind_ned_mps")
    if wind is not None or any(k in axes for k in ("wind_north_mps", "wind_east_mps", "wind_down_mps")):
        base = list(wind) if wind is not None else [None, None, None]
        wind = [float(axes.get(f"wind_{d}_mps", base[i] if base[i] is not None else 0.0))
                for i, d in enumerate(("north", "east", "down"))]
    faults = [f.strip() for f in str(axes.get("fault", "")).split(";") if f.strip()]
    design = {k[len("design."):]: v for k, v in sorted(axes.items()) if k.startswith("design.")}
    return {
        "airframe": c.airframe, "scenario": scenario, "seed": int(seed), "driver": c.driver,
        "speed": c.speed, "observer": c.observer, "law": c.law,
        "turbulence": axes.get("turbulence"), "wind_ned_mps": wind,
        "accel_bias_mps2": [float(axes.get(f"accel_bias_{a}_mps2", 0.0)) for a in "xyz"],
        "gyro_bias_radps": [float(axes.get(f"gyro_bias_{a}_radps", 0.0)) for a in "xyz"],
        **{k: float(axes.get(k, 0.0)) for k in ("thrust_error", "mass_error", "inertia_error", "lag_error")},
        "faults": faults, "design": design,
    }


# --- reading and checking ----------------------------------------------------------------------
def _fail(path: str, key: str, why: str) -> CampaignError:
    return CampaignError(f"{path}: {key}: {why}")


def _number(path: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _fail(path, key, f"{value!r} is not a number")
    return float(value)


def _check_axis_value(path: str, key: str, name: str, value: Any, airframe: Any, stack: Any,
                      design_fields: dict[str, Any]) -> Any:
    """One value of axis ``name``, checked (and made canonical)."""
    from aircraft.scenario import TURBULENCE_LEVELS
    from sitl.faults import FaultError, check_link_faults, parse_fault
    if name == "turbulence":
        if value not in TURBULENCE_LEVELS:
            raise _fail(path, key, f"{value!r}: one of {', '.join(TURBULENCE_LEVELS)}")
        return value
    if name == "wind_ned_mps":
        if not isinstance(value, list) or len(value) != 3:
            raise _fail(path, key, f"{value!r}: a wind is [north, east, down] in m/s")
        return [_number(path, key, v) for v in value]
    if name == "fault":
        if not isinstance(value, str):
            raise _fail(path, key, f"{value!r}: a fault is a text, e.g. \"imu-stuck:gyro.y@20\"")
        try:
            faults = tuple(parse_fault(f) for f in value.split(";") if f.strip())
        except FaultError as exc:
            raise _fail(path, key, str(exc)) from None
        return ";".join(f.text() for f in faults), faults
    if name.startswith("design."):
        from flightnode.args import design_with
        field_name = name[len("design."):]
        if field_name not in design_fields:
            raise _fail(path, key, f"{field_name!r} is not one of the {airframe.name}'s design options: "
                        f"{', '.join(design_fields)}")
        try:
            design_with(stack.design_options(), {field_name: value})
        except InputError as exc:
            raise _fail(path, key, str(exc)) from None
        return value
    value = _number(path, key, value)
    if name.endswith("_error") and value <= -1.0:
        raise _fail(path, key, f"{value:g}: an error is above -1 (the plant's value is the model's x (1 + error))")
    return value


def load_campaign(path: str | Path) -> Campaign:
    """The campaign of a TOML file; CampaignError (one line naming the key) if it is wrong."""
    path = str(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except tomllib.TOMLDecodeError as exc:
        raise CampaignError(f"{path}: not TOML: {exc}") from None
    return parse_campaign(data, path)


def parse_campaign(data: dict[str, Any], path: str = "<campaign>") -> Campaign:
    from aircraft.registry import AirframeError, find_airframe
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise _fail(path, unknown[0], f"unknown key (known: {', '.join(sorted(TOP_KEYS))})")
    for key in ("airframe", "scenarios", "seeds"):
        if key not in data:
            raise _fail(path, key, "missing")
    try:
        airframe = find_airframe(str(data["airframe"]))
    except AirframeError as exc:
        raise _fail(path, "airframe", str(exc)) from None
    stack = airframe.load_stack()
    known = airframe.load_scenarios()
    scenarios = data["scenarios"]
    if not isinstance(scenarios, list) or not scenarios or not all(isinstance(s, str) for s in scenarios):
        raise _fail(path, "scenarios", "a non-empty list of scenario names")
    for s in scenarios:
        if s not in known:
            raise _fail(path, "scenarios", f"{s!r} is not one of the {airframe.name}'s: {', '.join(known)}")
    driver = data.get("driver", "in-process")
    if driver not in DRIVERS:
        raise _fail(path, "driver", f"{driver!r}: one of {', '.join(DRIVERS)}")
    speed = data.get("speed")
    if speed is not None:
        speed = _number(path, "speed", speed)
        if driver != "mavlink" or speed <= 0.0:
            raise _fail(path, "speed", "a free-running speed factor > 0, for the mavlink driver only")
    seeds = _seeds(path, data["seeds"])
    for key, options in (("observer", stack.estimators), ("law", stack.laws)):
        value = data.get(key)
        if value is not None and value not in options:
            raise _fail(path, key, f"{value!r}: one of {', '.join(options)}")
    for s in scenarios:
        try:
            stack.law_for(known[s], data.get("law"))
        except InputError as exc:
            raise _fail(path, "law", str(exc)) from None
    artifacts = data.get("artifacts", "failed")
    if artifacts not in ARTIFACTS:
        raise _fail(path, "artifacts", f"{artifacts!r}: one of {', '.join(ARTIFACTS)}")
    import dataclasses
    design_fields = {f.name: f for f in dataclasses.fields(stack.design_options())}
    sweep, sample, sample_seed = [], [], 0
    faulty: list[Any] = []
    table = data.get("sweep", {})
    if not isinstance(table, dict):
        raise _fail(path, "sweep", "a table of axis = [values]")
    for name, values in _axes(table):
        key = f"sweep.{name}"
        if name not in AXES and not name.startswith("design."):
            raise _fail(path, key, f"unknown axis (known: {', '.join(sorted(AXES))}, design.NAME)")
        if not isinstance(values, list) or not values:
            raise _fail(path, key, "a non-empty list of values")
        checked = []
        for v in values:
            c = _check_axis_value(path, key, name, v, airframe, stack, design_fields)
            if name == "fault":
                faulty += c[1]
                c = c[0]
            checked.append(c)
        sweep.append((name, tuple(checked)))
    table = data.get("sample", {})
    if not isinstance(table, dict):
        raise _fail(path, "sample", "a table of axis = { distribution = [...] }")
    for name, spec in _axes(table):
        key = f"sample.{name}"
        if name == "seed":
            if isinstance(spec, bool) or not isinstance(spec, int):
                raise _fail(path, key, f"{spec!r} is not a whole number")
            sample_seed = spec
            continue
        if name not in AXES and not name.startswith("design."):
            raise _fail(path, key, f"unknown axis (known: {', '.join(sorted(AXES))}, design.NAME)")
        if any(name == n for n, _ in sweep):
            raise _fail(path, key, "swept and sampled both")
        if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
            raise _fail(path, key, f"one of {{ uniform = [lo, hi] }}, {{ normal = [mean, sigma] }}, "
                                   "{ choice = [values] }")
        kind, args = next(iter(spec.items()))
        if not isinstance(args, list) or not args:
            raise _fail(path, key, f"{kind} takes a list")
        if kind == "choice":
            args = [_check_axis_value(path, key, name, v, airframe, stack, design_fields) for v in args]
            if name == "fault":
                faulty += [f for _, fs in args for f in fs]
                args = [text for text, _ in args]
        else:
            if name not in SCALAR_AXES or len(args) != 2:
                raise _fail(path, key, f"{kind} takes [two numbers] on a numeric axis")
            lo, hi = (_number(path, key, v) for v in args)
            if kind == "uniform" and not lo < hi or kind == "normal" and hi < 0.0:
                raise _fail(path, key, f"{kind} {args}: " + ("lo < hi" if kind == "uniform" else "sigma >= 0"))
            args = [lo, hi]
        sample.append((name, (kind, tuple(args))))
    from sitl.faults import FaultError, WorldFaults, check_link_faults
    try:
        check_link_faults(tuple(faulty), free_running=speed is not None)
        WorldFaults(tuple(faulty), 250.0, airframe.channels)   # targets the airframe has
    except FaultError as exc:
        raise _fail(path, "fault", str(exc)) from None
    metrics = data.get("metrics", [])
    if not isinstance(metrics, list) or not all(isinstance(m, str) and m for m in metrics):
        raise _fail(path, "metrics", "a list of report paths, e.g. \"estimation.improved.u_rms_mps\"")
    name = data.get("name", Path(path).stem)
    return Campaign(path=path, name=str(name), airframe=airframe.name, scenarios=tuple(scenarios),
                    driver=driver, speed=speed, seeds=seeds, observer=data.get("observer"),
                    law=data.get("law"), artifacts=artifacts, sweep=tuple(sweep), sample=tuple(sample),
                    sample_seed=sample_seed, description=str(data.get("description", "")),
                    metrics=tuple(metrics))


def _axes(table: dict[str, Any]):
    """(name, value) of a sweep or sample table; a nested ``design`` table gives ``design.NAME``."""
    for name, value in table.items():
        if name == "design" and isinstance(value, dict):
            for k, v in value.items():
                yield f"design.{k}", v
        else:
            yield name, value


def _seeds(path: str, value: Any) -> tuple[int, ...]:
    if isinstance(value, list):
        if not value or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value):
            raise _fail(path, "seeds", "a non-empty list of whole numbers >= 0")
        if len(set(value)) != len(value):
            raise _fail(path, "seeds", "a seed is listed twice")
        return tuple(value)
    if isinstance(value, dict):
        extra = sorted(set(value) - {"count", "first"})
        if extra:
            raise _fail(path, f"seeds.{extra[0]}", "unknown key (known: count, first)")
        count, first = value.get("count"), value.get("first", 0)
        for k, v in (("count", count), ("first", first)):
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if k == "count" else 0):
                raise _fail(path, f"seeds.{k}", f"{v!r}: a whole number" + (" >= 1" if k == "count" else " >= 0"))
        return tuple(range(first, first + count))
    raise _fail(path, "seeds", "a list of seeds or { count = N, first = S }")
