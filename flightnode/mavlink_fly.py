"""Fly a scenario over MAVLink: the plant and the flight node as two processes in lockstep.

``fly_mavlink`` starts ``flightnode plant`` (JSBSim, the scenario's initial state and
atmosphere, ``--record`` of the truth per tick) and ``flightnode node`` (the airframe's
estimator and law on the design this process made, handed over as a design file; ``--record``
of what it received and estimated per tick, another estimator in shadow), lets them fly the
scenario over TCP loopback, then merges the two records tick by tick into the
:class:`~flightnode.harness.FlightLog` the in-process harness gives, so that the stack's
evaluation, the CSV and the plots are the same code for both paths.

What comes from where: the columns the node records (references, estimates, the law's terms,
the IMU samples as received) from the node, the others (truth, applied actuators) from the plant
(``FlightStack.log_from_plant`` maps their names).  Neither side sees the other's record during
the flight.  Every wait is bounded, and both children are stopped on any error.
"""

from __future__ import annotations

import io
import logging
import signal
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from aircraft.registry import AirframeDescription, find_airframe
from aircraft.scenario import Scenario
from common.record import read_record
from controller.design_store import write_design
from flightnode.args import plant_errors_json
from flightnode.harness import FlightLog, RunOptions, world_choices
from sitl.faults import check_link_faults
from sitl.session import Child

log = logging.getLogger(__name__)


class FlyError(RuntimeError):
    """The MAVLink flight could not be flown to its end (a child failed, timed out, or left no
    usable record)."""


@dataclass(frozen=True)
class MavlinkOptions:
    """How the two processes are started and bounded (wall-clock seconds)."""

    tlog: str | None = None            # the node's .tlog: every MAVLink message both ways
    timeout_s: float = 3.0             # each side's wait for each message of the other
    start_timeout_s: float = 60.0      # plant start-up (design, JSBSim) until it listens
    stop_grace_s: float = 5.0
    min_realtime_factor: float = 0.5   # the whole run is abandoned below this pace
    record_dir: str | None = None      # keep the two records there (default: a temporary dir)
    speed: float | None = None         # None: lockstep; else free-running at this x real time


WORLD_FLAGS = {"airspeed_mps": "--airspeed", "position_source": "--position"}
"""The plant's command-line flag of each ``WorldOptions`` field a stack's ``world_choices`` names."""


def _argv(command: str, *args: str) -> list[str]:
    return [sys.executable, "-m", "flightnode.cli", command, *map(str, args)]


def world_flags(choices: dict[str, Any]) -> list[str]:
    """The plant's flags of a design's world choices (None: left to the plant's default)."""
    out = []
    for name, value in choices.items():
        if value is not None:
            out += [WORLD_FLAGS[name], repr(value) if isinstance(value, float) else str(value)]
    return out


def _check_supported(airframe: AirframeDescription, scenario: Scenario, options: RunOptions) -> None:
    """The children find the airframe and the scenario by their names, and the plant draws its
    IMU from the seed: refuse what a command line cannot carry, rather than fly something else."""
    if find_airframe(airframe.name).folder != airframe.folder:
        raise ValueError(f"airframe {airframe.name!r} of {airframe.folder} is not the one its "
                         "name finds: the plant and node processes would fly another")
    if airframe.load_scenarios().get(scenario.name) != scenario:
        raise ValueError(f"scenario {scenario.name!r} is not one of the {airframe.name}'s named scenarios")
    default = RunOptions()
    for name in ("imu", "accel_bias_mps2"):
        if getattr(options, name) != getattr(default, name):
            raise ValueError(f"RunOptions.{name} is not supported over MAVLink (in-process only)")


def fly_mavlink(airframe: AirframeDescription, design: Any, scenario: Scenario,
                options: RunOptions = RunOptions(), mav: MavlinkOptions = MavlinkOptions(),
                progress: Callable[[float, float], None] | None = None) -> FlightLog:
    """Fly ``scenario`` with a plant and a flight node process; the merged log of every tick."""
    _check_supported(airframe, scenario, options)
    check_link_faults(options.faults, free_running=mav.speed is not None)
    with tempfile.TemporaryDirectory(prefix="flightnode-fly-") as tmp:
        where = Path(mav.record_dir) if mav.record_dir else Path(tmp)
        where.mkdir(parents=True, exist_ok=True)
        plant_record = where / f"{scenario.name}-plant.npz"
        node_record = where / f"{scenario.name}-node.npz"
        design_file = where / f"{scenario.name}-design.npz"
        write_design(design_file, airframe, airframe.load_stack(), design)
        _run_children(airframe, design, design_file, scenario, options, mav, plant_record,
                      node_record, progress)
        return merge_records(str(plant_record), str(node_record), airframe, design, scenario,
                             free_running=mav.speed is not None)


def _run_children(airframe: AirframeDescription, design: Any, design_file: Path, scenario: Scenario,
                  options: RunOptions, mav: MavlinkOptions, plant_record: Path, node_record: Path,
                  progress: Callable[[float, float], None] | None) -> None:
    stack = airframe.load_stack()
    errors = options.plant_errors()
    changed = {k: v for k, v in errors.items() if v != getattr(RunOptions(), k)}
    world = [*(("--wind", ",".join(map(repr, options.wind_ned_mps))) if options.wind_ned_mps is not None else ()),
             *(("--turbulence", options.turbulence) if options.turbulence is not None else ()),
             *(("--plant-errors-json", plant_errors_json(changed)) if changed else ())]
    pace = ["--lockstep"] if mav.speed is None else ["--speed", repr(mav.speed)]
    plant_argv = _argv("plant", "--airframe", airframe.name,
                       *world_flags(world_choices(stack, design, scenario, options)), *world,
                       "--hil", "tcp:127.0.0.1:0", *pace, "--scenario", scenario.name,
                       "--duration", repr(scenario.duration_s), "--seed", options.seed,
                       "--imu-rate", repr(stack.imu_rate_hz(design)),
                       "--physics-rate", repr(options.physics_rate_hz),
                       "--record", plant_record, "--timeout", repr(mav.timeout_s),
                       "--connect-timeout", repr(mav.start_timeout_s), "--status", "0.5",
                       *(("--pitot",) if options.pitot else ()))
    out = io.StringIO()  # the children's stdout, shown only when something fails
    plant = node = None
    previous = None
    if threading.current_thread() is threading.main_thread():  # SIGTERM: stop both, then end
        previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        plant = Child("plant", plant_argv, out)
        if not plant.listening_event.wait(mav.start_timeout_s) or plant.listening is None:
            raise FlyError(f"the plant did not start its HIL server within {mav.start_timeout_s:g} s")
        node_argv = _argv("node", "--airframe", airframe.name, "--design", design_file,
                          *(("--observer", options.observer) if options.observer else ()),
                          "--law", stack.law_for(scenario, options.law),
                          "--scenario", scenario.name, "--hil", plant.listening, "--gcs", "none",
                          "--record", node_record, "--timeout", repr(mav.timeout_s),
                          "--connect-timeout", repr(mav.start_timeout_s),
                          *(("--log", mav.tlog) if mav.tlog else ()))
        node = Child("node", node_argv, out)
        pace_s = scenario.duration_s / (mav.min_realtime_factor if mav.speed is None
                                        else min(mav.speed, 1.0) * mav.min_realtime_factor)
        deadline = time.monotonic() + mav.start_timeout_s + pace_s + 2 * mav.timeout_s
        shown = None
        while plant.alive() or node.alive():
            if time.monotonic() > deadline:
                raise FlyError(f"the flight did not end in time (slower than "
                               f"{mav.min_realtime_factor:g}x real time)")
            time.sleep(0.05)
            t_s = plant.status.get("t_s")
            if progress is not None and t_s is not None and t_s != shown:
                shown = t_s
                progress(t_s, scenario.duration_s)
        codes = {c.name: c.proc.returncode for c in (plant, node)}
        if any(codes.values()):
            raise FlyError("the MAVLink flight failed (exit codes "
                           + ", ".join(f"{k} {v}" for k, v in codes.items()) + ")")
    except FlyError as exc:
        text = out.getvalue().strip()
        raise FlyError(f"{exc}" + (f"\n{text}" if text else "")) from None
    finally:
        if previous is not None:  # a second SIGTERM must not cut the (bounded) stop short
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
        for child in (plant, node):  # plant first: it tells the node the run is over
            if child is not None:
                child.stop(mav.stop_grace_s)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    log.info("MAVLink flight of %s done:\n%s", scenario.name, out.getvalue().strip())


def _raise_terminated(signum: int, _frame: object) -> None:
    raise FlyError(f"stopped by {signal.Signals(signum).name}")


def merge_records(plant_path: str, node_path: str, airframe: AirframeDescription, design: Any,
                  scenario: Scenario, free_running: bool = False) -> FlightLog:
    """One FlightLog row per tick both records hold, from the plant's truth and the node's
    estimates (matched on the tick of ``time_usec``). Free-running, the node may not have
    answered every tick (a lost message, a late one): such a tick takes the node's row of the
    last tick it answered before it, as the plant applied that tick's command."""
    stack = airframe.load_stack()
    truth, plant_meta = read_record(plant_path)
    est, node_meta = read_record(node_path)
    rate = stack.imu_rate_hz(design)
    ticks = np.rint(truth["time_s"] * rate).astype(np.int64)
    node_ticks = np.rint(est["time_usec"] * 1e-6 * rate).astype(np.int64)
    if len(ticks) == 0:
        raise FlyError(f"the plant recorded no tick ({plant_path})")
    if np.any(np.diff(node_ticks) <= 0) or np.any(np.diff(ticks) != 1):
        raise FlyError("the records are not one row per consecutive tick")
    idx = np.searchsorted(node_ticks, ticks)
    missing = (idx >= len(node_ticks)) | (node_ticks[np.minimum(idx, len(node_ticks) - 1)] != ticks)
    if free_running and missing.any() and len(node_ticks):
        idx = np.maximum(np.searchsorted(node_ticks, ticks, side="right") - 1, 0)
        missing = ticks < node_ticks[0]
        log.info("free-running: the node answered %d of the plant's %d ticks",
                 len(ticks) - int((node_ticks[idx] != ticks).sum()), len(ticks))
    if missing.any():
        raise FlyError(f"the node's record lacks {int(missing.sum())} of the plant's {len(ticks)} "
                       f"ticks (first at t = {ticks[missing][0] / rate:.3f} s)")
    node = {c: v[idx] for c, v in est.items()}
    columns: dict[str, np.ndarray] = {}
    for c in stack.log_columns:
        if c == "t_s":
            columns[c] = ticks / rate
        elif c in node:
            columns[c] = node[c]
        else:
            columns[c] = truth[stack.log_from_plant.get(c, c)]
    return FlightLog(columns=columns, scenario=scenario, observer=node_meta["observer"],
                     shadow=node_meta["shadow"], sim_time_s=len(ticks) / rate,
                     wall_time_s=float(plant_meta["wall_time_s"]), imu_rate_hz=rate,
                     law=node_meta.get("law"), events=list(node_meta.get("events") or []),
                     failsafe=node_meta.get("failsafe"))
