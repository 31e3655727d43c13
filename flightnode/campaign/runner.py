"""One run of a campaign, as a Dask task executes it on a worker: a flight, judged, as a row.

:func:`run_one` takes a run's parameters (``flightnode.campaign.spec.run_params``) and returns
its row: the parameters, every claim and metric ``flightnode fly --json`` gives (flattened),
pass / survived, the events and the failsafe of the node, the error if it raised (it never
raises itself: a run that fails is a row), its wall time, the code version the worker runs, and,
for a failed run (or all, on request), its CSV and tlog as gzip bytes (the client writes them:
a cluster's workers need not see the client's disk). Its output (fds 1 and 2: JSBSim's C++
prints too) goes to a log of its own, whose tail an error row keeps.

:func:`replay_argv` is the ``flightnode fly`` command that flies the same run alone.
"""

from __future__ import annotations

import contextlib
import functools
import gzip
import json
import math
import os
import platform
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from common.artefact import source_files

SOURCE_PACKAGES = ("aircraft", "common", "controller", "observer", "sitl", "link", "flightnode")


@functools.lru_cache(maxsize=1)   # the sources do not change under a running process
def code_version() -> str:
    """The package version and a hash of every source and data file a flight depends on: the
    packages' sources (the campaign machinery's own aside: it does not change a flight) and the
    airframes' data files."""
    import hashlib
    from importlib.metadata import PackageNotFoundError, version
    import aircraft
    campaign = Path(__file__).resolve().parent
    files = [p for p in source_files(SOURCE_PACKAGES) if campaign not in p.parents]
    files += sorted(p for p in Path(aircraft.__file__).resolve().parent.rglob("*")
                    if p.suffix in (".xml", ".csv") and "__pycache__" not in p.parts)
    digest = hashlib.sha256()
    root = Path(aircraft.__file__).resolve().parent.parent
    for path in files:
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    try:
        v = version("flightnode")
    except PackageNotFoundError:
        v = "0"
    return f"{v}+{digest.hexdigest()[:12]}"


def probe() -> dict[str, str]:
    """What a worker says before a campaign starts: its code version and host."""
    return {"code_version": code_version(), "host": platform.node()}


# --- the flight ---------------------------------------------------------------------------------
def run_options(params: dict[str, Any], law: str | None, position: str | None) -> Any:
    from flightnode.harness import RunOptions
    from sitl.faults import parse_fault
    wind = params.get("wind_ned_mps")
    return RunOptions(
        observer=params.get("observer"), seed=params["seed"], law=law, position_source=position,
        wind_ned_mps=None if wind is None else tuple(wind), turbulence=params.get("turbulence"),
        accel_bias_offset_mps2=tuple(params["accel_bias_mps2"]),
        gyro_bias_offset_radps=tuple(params["gyro_bias_radps"]),
        thrust_scale=1.0 + params["thrust_error"], mass_scale=1.0 + params["mass_error"],
        inertia_scale=1.0 + params["inertia_error"], actuator_lag_scale=1.0 + params["lag_error"],
        faults=tuple(parse_fault(f) for f in params["faults"]))


@functools.lru_cache(maxsize=8)   # a worker flies many runs of few designs: load each once
def _design(airframe_name: str, design_json: str, position: str | None) -> Any:
    from aircraft.registry import find_airframe
    from controller.design_store import obtain_design
    from flightnode.args import design_with
    airframe = find_airframe(airframe_name)
    stack = airframe.load_stack()
    options = design_with(stack.design_options(position=position), json.loads(design_json))
    return obtain_design(airframe, stack, options, compute_here=True)


def fly_run(params: dict[str, Any], workdir: Path, keep: bool) -> tuple[dict, Any, Path | None]:
    """Fly one run: (report, log, tlog path or None)."""
    from aircraft.registry import find_airframe
    from flightnode.args import position_of
    from flightnode.harness import flight_report, fly_inprocess
    airframe = find_airframe(params["airframe"])
    stack = airframe.load_stack()
    scenario = airframe.load_scenarios()[params["scenario"]]
    law = stack.law_for(scenario, params.get("law"))
    position = position_of(airframe, scenario, None)
    design = _design(airframe.name, json.dumps(params["design"], sort_keys=True), position)
    options = run_options(params, law, position)
    tlog = None
    if params["driver"] == "in-process":
        log = fly_inprocess(airframe, design, scenario, options)
    else:
        from flightnode.mavlink_fly import MavlinkOptions, fly_mavlink
        tlog = workdir / "run.tlog" if keep else None
        log = fly_mavlink(airframe, design, scenario, options,
                          MavlinkOptions(tlog=None if tlog is None else str(tlog), speed=params.get("speed")))
    transport = "in-process" if params["driver"] == "in-process" else "mavlink"
    return flight_report(stack, design, log, transport, options.pitot), log, tlog


def survived(report: dict, envelope: tuple[str, ...]) -> bool:
    """Its log complete (the flight flown to its end, finite), and the aircraft stayed in its
    envelope (every envelope claim held) or ended in the documented failsafe."""
    claims = report.get("claims", [])
    complete = [c["ok"] for c in claims if c["name"].startswith("completed and finite")]
    if not (complete and all(complete)):
        return False
    held = [c["ok"] for c in claims if c["name"].startswith(envelope)]
    return bool(report.get("failsafe")) or (bool(held) and all(held))


@contextlib.contextmanager
def _output_to(path: Path):
    """fds 1 and 2 into ``path`` for the block (C++ output bypasses sys.stdout)."""
    import sys
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(path, "ab") as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def run_one(params: dict[str, Any], key: str, campaign_version: str, artifacts: str = "failed") -> dict:
    """The row of one run (module docstring). Never raises: an exception is the row's error."""
    from aircraft.registry import find_airframe
    row: dict[str, Any] = {"key": key, "code_version": code_version(), "host": platform.node(),
                           "pid": os.getpid(), "started_unix_s": time.time()}
    wall0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="flightnode-run-") as tmp:
        workdir = Path(tmp)
        out_log = workdir / "output.log"
        cwd = os.getcwd()
        try:
            if row["code_version"] != campaign_version:
                raise RuntimeError(f"this worker runs code version {row['code_version']}, the campaign "
                                   f"{campaign_version}: install the same flightnode on every worker")
            with _output_to(out_log):
                os.chdir(workdir)   # whatever a library writes to its cwd stays out of the worker's
                try:
                    report, log, tlog = fly_run(params, workdir, keep=artifacts != "none")
                finally:
                    os.chdir(cwd)
            envelope = find_airframe(params["airframe"]).load_stack().envelope_claims
            row.update(passed=bool(report["passed"]), survived=survived(report, envelope),
                       failsafe=report.get("failsafe"), events=json.dumps(report.get("events", [])),
                       report_json=json.dumps(report, default=float), error=None,
                       sim_time_s=float(log.sim_time_s))
            row.update(flatten(report))
            if artifacts == "all" or (artifacts == "failed" and not report["passed"]):
                csv = workdir / "run.csv"
                log.write_csv(str(csv))
                row["artifact_csv_gz"] = gzip.compress(csv.read_bytes(), 6)
                if tlog is not None and tlog.exists():
                    row["artifact_tlog_gz"] = gzip.compress(tlog.read_bytes(), 6)
        except Exception as exc:   # a run that raises is a row with its error, never a lost campaign
            tail = out_log.read_text(errors="replace")[-2000:] if out_log.exists() else ""
            row.update(passed=False, survived=False, error=f"{type(exc).__name__}: {exc}",
                       traceback=traceback.format_exc()[-4000:] + ("\n--- output ---\n" + tail if tail else ""))
    row["wall_s"] = time.perf_counter() - wall0
    return row


# --- the row ------------------------------------------------------------------------------------
def _slug(text: str) -> str:
    out = "".join(c if c.isalnum() else "_" for c in text.lower())
    while "__" in out:
        out = out.replace("__", "_")
    return out.strip("_")


def flatten(report: dict) -> dict[str, float]:
    """Every number of a ``fly --json`` report as ``m.<path>`` (booleans as 0/1): claims as
    ``m.claim.<slug of its name>`` (its value) and ``….ok``; list items by index."""
    out: dict[str, float] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, bool):
            out[prefix] = float(value)
        elif isinstance(value, (int, float)):
            out[prefix] = float(value)
        elif isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}", v)
        elif isinstance(value, list):
            for i, v in enumerate(value):
                walk(f"{prefix}.{i}", v)

    for k, v in report.items():
        if k == "claims":
            for c in v:
                slug = _slug(c["name"])
                walk(f"m.claim.{slug}", c["value"])
                out[f"m.claim.{slug}.ok"] = float(c["ok"])
        elif k not in ("events",):
            walk(f"m.{k}", v)
    out["m.claims_failed"] = float(sum(not c["ok"] for c in report.get("claims", [])))
    return {k: (v if math.isfinite(v) else math.nan) for k, v in out.items()}


def replay_argv(params: dict[str, Any]) -> list[str]:
    """The ``flightnode fly`` command that flies this run alone (its ``--json`` is the row's
    report, the wall time aside)."""
    p = params
    argv = ["flightnode", "fly", "--airframe", p["airframe"], "--scenario", p["scenario"],
            "--seed", str(p["seed"])]
    if p["driver"] == "in-process":
        argv.append("--in-process")
    elif p.get("speed") is not None:
        argv += ["--speed", repr(p["speed"])]
    for flag in ("observer", "law", "turbulence"):
        if p.get(flag) is not None:
            argv += [f"--{flag}", str(p[flag])]
    if p.get("wind_ned_mps") is not None:
        argv += ["--wind", ",".join(repr(float(v)) for v in p["wind_ned_mps"])]
    for flag, name in (("--accel-bias", "accel_bias_mps2"), ("--gyro-bias", "gyro_bias_radps")):
        if any(p[name]):
            argv += [flag, ",".join(repr(float(v)) for v in p[name])]
    for flag, name in (("--thrust-error", "thrust_error"), ("--mass-error", "mass_error"),
                       ("--inertia-error", "inertia_error"), ("--lag-error", "lag_error")):
        if p[name] != 0.0:
            argv += [flag, repr(p[name])]
    for f in p["faults"]:
        argv += ["--fault", f]
    for name, value in p["design"].items():
        argv += ["--design-option", f"{name}={json.dumps(value)}"]
    return argv
