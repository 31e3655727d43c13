"""``flightnode plant | node | sitl | bench``: the MAVLink SITL commands.

``add_subcommands(subparsers)`` registers them on the main parser of ``flightnode.cli``. What
each command needs is imported when it runs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from aircraft.scenario import TURBULENCE_LEVELS
from common.errors import InputError
from flightnode.args import (
    add_airframe, add_plant_errors, add_position, plant_errors, plant_errors_of_json, position_of,
    positive_float, positive_int,
)
from link.contract import EXIT_USAGE


def _vector3(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected N,E,D in m/s") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected three finite numbers N,E,D in m/s")
    return values  # type: ignore[return-value]


def _endpoint(scheme: str):
    def parse(text: str) -> str:
        from link.transport import parse_endpoint
        try:
            ep = parse_endpoint(text, any_port=scheme == "tcp")
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        if ep.scheme != scheme:
            raise argparse.ArgumentTypeError(f"{text!r}: expected {scheme}:HOST:PORT")
        return text
    return parse


def _gcs_endpoint(text: str) -> str:
    if text == "none":
        return text
    from controller.gcs.link import parse_gcs_endpoint
    try:
        parse_gcs_endpoint(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _instance(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"instance {text!r} is not a number") from None
    if not 0 <= n <= 200:
        raise argparse.ArgumentTypeError(f"instance {n}: 0..200 (system id 1 + N)")
    return n


def _add_gcs(p: argparse.ArgumentParser) -> None:
    """The ground-station link's options (node and sitl)."""
    p.add_argument("--gcs", type=_gcs_endpoint, action="append", default=None, metavar="ENDPOINT",
                   help="ground-station endpoint, repeatable: udp:HOST:PORT sends to a ground station "
                        "listening there, udpin:HOST:PORT listens for clients; 'none' disables the link "
                        "(default: PX4 SITL's, udp:127.0.0.1:14550 for QGroundControl and "
                        "udp:127.0.0.1:14540+N for an offboard API)")
    p.add_argument("--gcs-bind", default="127.0.0.1", metavar="HOST",
                   help="local address of the udp: endpoints (default 127.0.0.1)")
    p.add_argument("--instance", type=_instance, default=0, metavar="N",
                   help="PX4 multi-instance SITL: HIL port 4560+N, system id 1+N, GCS ports moved (default 0)")
    p.add_argument("--signing-key", default=None, metavar="FILE",
                   help="MAVLink 2 signing: a file with 64 hex digits or a passphrase (MAVProxy's "
                        "'signing setup PASSPHRASE'); commands, PARAM_SET and mission writes from "
                        "unsigned or wrongly signed senders are refused")
    p.add_argument("--state-dir", default=None, metavar="DIR",
                   help="where the parameters and the mission persist ('none': not kept; default "
                        "$FLIGHTNODE_STATE, else $XDG_STATE_HOME/flightnode, else ~/.local/state/flightnode)")


def _gcs_of(args: argparse.Namespace) -> tuple[str, ...] | None:
    """The endpoints of --gcs (None: the instance's defaults; (): none)."""
    if args.gcs is None:
        return None
    return () if "none" in args.gcs else tuple(args.gcs)


def _hil_of(args: argparse.Namespace) -> str:
    """--hil as given, else PX4's port for the instance (4560 + N)."""
    return args.hil if args.hil is not None else f"tcp:127.0.0.1:{4560 + args.instance}"


def _turbulence(text: str) -> str:
    if text not in TURBULENCE_LEVELS:
        raise argparse.ArgumentTypeError(f"turbulence {text!r}: one of {', '.join(TURBULENCE_LEVELS)}")
    return text


def _spin(args: argparse.Namespace) -> dict:
    """``spin_s`` for the options if --spin was given (else the library's default)."""
    return {} if args.spin is None else {"spin_s": max(args.spin, 0.0)}


def _scenario_of(airframe_name: str, scenario: str | None) -> Any:
    """The airframe's scenario of that name (None for None); InputError naming the known ones."""
    from aircraft.registry import find_airframe
    scenarios = find_airframe(airframe_name).load_scenarios()
    if scenario is None:
        return None
    if scenario not in scenarios:
        raise InputError(f"scenario {scenario!r} is not one of the {airframe_name}'s: "
                         f"{', '.join(scenarios)}")
    return scenarios[scenario]


def _add_common(p: argparse.ArgumentParser) -> None:
    add_airframe(p)
    add_position(p)
    p.add_argument("--hil", type=_endpoint("tcp"), default=None,
                   help="HIL link endpoint (default tcp:127.0.0.1:4560, + --instance for a node; "
                        "port 0 = any free port)")
    p.add_argument("--timeout", type=positive_float, default=3.0, metavar="S",
                   help="wall-clock seconds to wait for each message of the peer (default 3)")
    p.add_argument("--connect-timeout", type=positive_float, default=60.0, metavar="S",
                   help="wall-clock seconds to wait for the peer at start-up (default 60)")
    p.add_argument("--status", type=positive_float, default=None, metavar="S",
                   help="print a STATUS {json} line every S wall seconds (for the session)")
    p.add_argument("--spin", type=float, default=None, metavar="S",
                   help="lockstep: poll the link this long before a blocking wait, backing off while "
                        "spins expire (default link.transport.DEFAULT_SPIN_S, 0.5 ms; 0 saves CPU, "
                        "costs latency)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON line")


def _add_world(p: argparse.ArgumentParser) -> None:
    p.add_argument("--imu-rate", type=positive_float, default=250.0, metavar="HZ", help="IMU rate (default 250)")
    p.add_argument("--physics-rate", type=positive_float, default=1000.0, metavar="HZ",
                   help="physics rate, a multiple of the IMU rate (default 1000)")
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--lockstep", action="store_true", help="step only on each command (default)")
    pace.add_argument("--speed", type=positive_float, default=None, metavar="FACTOR",
                      help="free-running at FACTOR x real time instead of lockstep")
    p.add_argument("--wind", type=_vector3, default=None, metavar="N,E,D", help="steady wind, m/s NED")
    p.add_argument("--turbulence", type=_turbulence, default=None,
                   help=f"{', '.join(TURBULENCE_LEVELS)} (Dryden)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sensor and turbulence models")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S",
                   help="simulated seconds, then end the run (default: until stopped)")
    p.add_argument("--scenario", default=None,
                   help="scenario whose initial state and atmosphere the plant applies")
    p.add_argument("--record", default=None, metavar="FILE", help="truth per tick to FILE (.npz or .csv)")
    p.add_argument("--pitot", action="store_true",
                   help="fit a pitot-static probe: HIL_SENSOR carries its differential pressure "
                        "(1 Pa noise, with the barometer at 50 Hz)")
    add_plant_errors(p)
    # what a parent process (``fly``) hands over exactly: WorldOptions' errors and faults as JSON
    p.add_argument("--plant-errors-json", default=None, help=argparse.SUPPRESS)


def _world_options(args: argparse.Namespace):
    from aircraft.registry import find_airframe
    from sitl.world import WorldOptions
    sc = _scenario_of(args.airframe, args.scenario)
    world = sc.world if sc is not None else None
    wind = args.wind if args.wind is not None else (world.wind_ned_mps if world else (0.0, 0.0, 0.0))
    turb = args.turbulence if args.turbulence is not None else (world.turbulence if world else "none")
    return WorldOptions(airframe=args.airframe, airspeed_mps=args.airspeed, imu_rate_hz=args.imu_rate,
                        physics_rate_hz=args.physics_rate, wind_ned_mps=wind, turbulence=turb,
                        seed=args.seed, initial_deviation=world.initial_deviation if world else (),
                        altitude_m=world.altitude_m if world else None,
                        position_source=position_of(find_airframe(args.airframe), sc, args.position),
                        pitot=args.pitot,
                        **(plant_errors(args) if args.plant_errors_json is None
                           else plant_errors_of_json(args.plant_errors_json)))


def _say(text: str, stream=sys.stdout) -> None:
    print(text, file=stream, flush=True)


def cmd_plant(args: argparse.Namespace) -> int:
    from sitl.plant_process import PlantOptions, PlantProcess
    try:
        opts = PlantOptions(world=_world_options(args), hil=args.hil or "tcp:127.0.0.1:4560", speed=args.speed,
                            duration_s=args.duration, timeout_s=args.timeout,
                            connect_timeout_s=args.connect_timeout, record=args.record,
                            status_interval_s=args.status, **_spin(args),
                            on_listening=lambda where: _say(f"plant: HIL server listening on {where}"),
                            say=lambda text: _say(f"plant: {text}"))
    except ValueError as exc:
        if isinstance(exc, InputError):
            raise
        _say(f"flightnode plant: error: {exc}", sys.stderr)
        return EXIT_USAGE
    result = PlantProcess(opts, status=lambda s: _say("STATUS " + s)).run()
    stats = ", ".join(f"{k} {v}" for k, v in result.stats.items())
    if result.exit_code == EXIT_USAGE:
        _say(f"flightnode plant: error: {result.reason}", sys.stderr)
        return result.exit_code
    _say(f"plant: {result.reason}", sys.stderr if result.exit_code else sys.stdout)
    _say(f"plant: {result.sim_time_s:.2f} s simulated in {result.wall_time_s:.2f} s "
         f"({result.realtime_factor:.1f}x real time); HIL link: {stats}")
    if args.speed is not None and result.max_lag_s > 0.05 * args.speed:
        # A pace held on the whole with a moment behind (a slow tick) is not a host too slow.
        if result.realtime_factor < 0.95 * args.speed:
            _say(f"plant: could not keep up with {args.speed:g}x real time: up to {result.max_lag_s:.2f} s "
                 f"of simulated time behind (achieved {result.realtime_factor:.1f}x)", sys.stderr)
        else:
            _say(f"plant: kept the {args.speed:g}x pace, at worst {result.max_lag_s:.2f} s of simulated "
                 "time behind for a moment")
    if args.json:
        _say("RESULT " + json.dumps(result.as_dict()))
    return result.exit_code


def cmd_node(args: argparse.Namespace) -> int:
    from controller.node import FlightNode, NodeOptions
    try:
        opts = NodeOptions(airframe=args.airframe, airspeed_mps=args.airspeed, method=args.method,
                           position=args.position, observer=args.observer, law=args.law,
                           design=args.design, scenario=args.scenario, hil=_hil_of(args),
                           gcs=_gcs_of(args), gcs_bind=args.gcs_bind, instance=args.instance,
                           signing_key=args.signing_key, state_dir=args.state_dir,
                           timeout_s=args.timeout, connect_timeout_s=args.connect_timeout,
                           tlog=args.log, status_interval_s=args.status, **_spin(args),
                           record=args.record)
    except ValueError as exc:
        _say(f"flightnode node: error: {exc}", sys.stderr)
        return EXIT_USAGE
    node = FlightNode(opts, status=lambda s: _say("STATUS " + s), say=lambda s: _say(f"node: {s}"))
    _say(f"node: ready; connecting to {opts.hil}" + (
        f"; ground-station link {', '.join(opts.gcs)} (system {1 + opts.instance})" if opts.gcs else ""))
    from common.frozen import start_up_frozen
    with start_up_frozen():
        result = node.run()
    _say(f"node: {result.reason}", sys.stderr if result.exit_code else sys.stdout)
    _say(f"node: answered {result.samples} HIL_SENSOR, {result.rejected_samples} non-finite samples held; "
         "HIL link: " + ", ".join(f"{k} {v}" for k, v in result.stats.items()))
    if args.json:
        _say("RESULT " + json.dumps(result.as_dict()))
    return result.exit_code


def cmd_sitl(args: argparse.Namespace) -> int:
    from aircraft.registry import find_airframe
    from sitl.session import SessionOptions, check, run_session
    # the airframe, its scenario, the position source and the design's choices, before any child
    airframe = find_airframe(args.airframe)
    scenario = _scenario_of(args.airframe, args.scenario)
    position = position_of(airframe, scenario, args.position)
    stack = airframe.load_stack()
    stack.design_options(airspeed_mps=args.airspeed, position=position)
    law = stack.law_for(scenario, args.law)
    duration = args.duration
    if scenario is not None and duration is None:
        duration = scenario.duration_s   # a scenario flies to its end, then is judged
    cut = scenario is not None and duration < scenario.duration_s - 1e-9
    if cut:
        _say(f"sitl: --duration {duration:g} s cuts the scenario {scenario.name} ({scenario.duration_s:g} s) "
             "short: its claims will not be judged")
    import tempfile
    with tempfile.TemporaryDirectory(prefix="flightnode-sitl-") as tmp:
        judged = scenario is not None and not cut
        plant_record = args.record or (str(Path(tmp) / "plant.npz") if judged else None)
        node_record = str(Path(tmp) / "node.npz") if judged else None
        opts = SessionOptions(airframe=args.airframe, airspeed_mps=args.airspeed, position=position,
                              law=law, hil=_hil_of(args),
                              gcs=_gcs_of(args), gcs_bind=args.gcs_bind, instance=args.instance,
                              signing_key=args.signing_key, state_dir=args.state_dir,
                              node_record=node_record, scenario=args.scenario, duration_s=duration,
                              speed=None if args.lockstep else args.speed, wind=args.wind,
                              turbulence=args.turbulence, seed=args.seed, tlog=args.log,
                              record=plant_record, pitot=args.pitot, timeout_s=args.timeout)
        try:
            check(opts)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        code = run_session(opts)
        if code != 0 or not judged:
            return code
        return _judge(args, scenario, position, plant_record, node_record)


def _judge(args: argparse.Namespace, scenario: Any, position: str, plant_record: str,
           node_record: str) -> int:
    """The scenario's claims on the session's flight, printed as ``fly`` prints them (exit 1
    when one failed), or why they are not judged (the flight was cut short)."""
    from aircraft.registry import find_airframe
    from common.record import read_record
    from controller.design_store import obtain_design
    from flightnode.mavlink_fly import FlyError, merge_records
    airframe = find_airframe(args.airframe)
    stack = airframe.load_stack()
    try:
        truth, _ = read_record(plant_record)
        _, node_meta = read_record(node_record)
    except (OSError, ValueError, KeyError) as exc:
        _say(f"sitl: the scenario's claims cannot be judged: no record of the flight ({exc})")
        return 0
    flown_s = float(truth["time_s"][-1]) if len(truth["time_s"]) else 0.0
    if flown_s < scenario.duration_s - 0.05:
        _say(f"sitl: the scenario {scenario.name} was cut short at t = {flown_s:.2f} s (of "
             f"{scenario.duration_s:g} s): its claims are not judged")
        return 0
    design = obtain_design(airframe, stack, stack.design_options(airspeed_mps=args.airspeed,
                                                                 position=position),
                           compute_here=True)
    try:
        log = merge_records(plant_record, node_record, airframe, design, scenario)
    except FlyError as exc:
        _say(f"sitl: the scenario's claims cannot be judged: {exc}")
        return 0
    report = stack.evaluate(log, design)
    _say(stack.summary(report))
    left = node_meta.get("scenario_left_s")
    if left is not None:
        _say(f"sitl: the ground station took the controls from the scenario at t = {left:.2f} s: "
             "the claims judge a flight the scenario did not fly alone")
    return 0 if report.get("passed") else 1


def cmd_bench(args: argparse.Namespace) -> int:
    from flightnode.bench import main as bench_main
    argv = ["--airframe", args.airframe, "--duration", str(args.duration), "--repeat", str(args.repeat)]
    if args.campaign:
        argv += ["--campaign", args.campaign]
    return bench_main(argv + (["--json"] if args.json else []))


def add_subcommands(sub: argparse._SubParsersAction) -> None:
    """Register plant, node, sitl and bench on the ``flightnode`` sub-parsers."""
    p = sub.add_parser("plant", help="the JSBSim plant process (HIL server, lockstep)")
    _add_common(p)
    _add_world(p)
    p.set_defaults(func=cmd_plant)

    p = sub.add_parser("node", help="the flight node process (estimator + control law over MAVLink)")
    _add_common(p)
    p.add_argument("--design", default=None, metavar="FILE.npz",
                   help="the design to fly (written by `flightnode design --out`); default: the "
                        "cached design of --method and --airspeed, computed once by a child process")
    p.add_argument("--scenario", default=None, help="follow this scenario's references")
    p.add_argument("--method", default=None, help="design method (default: the airframe's)")
    p.add_argument("--observer", default=None, help="the estimator that flies (default: the airframe's)")
    p.add_argument("--law", default=None, help="the control law (default: the airframe's)")
    _add_gcs(p)
    p.add_argument("--log", default=None, metavar="FILE.tlog",
                   help="record every MAVLink message of the HIL link both ways (the ground-station "
                        "link's in FILE-gcs.tlog)")
    p.add_argument("--record", default=None, metavar="FILE.npz",
                   help="IMU samples received and estimates (flying and shadow estimator) per tick")
    p.set_defaults(func=cmd_node)

    p = sub.add_parser("sitl", help="plant + flight node, a ground station can connect")
    add_airframe(p)
    add_position(p)
    p.add_argument("--law", default=None, help="the control law (default: the scenario's, else the "
                                              "airframe's; the wing's px4 laws take :NAME=VALUE,...)")
    p.add_argument("--hil", type=_endpoint("tcp"), default=None,
                   help="HIL link endpoint (default tcp:127.0.0.1:4560 + --instance)")
    _add_gcs(p)
    p.add_argument("--scenario", default=None,
                   help="fly this scenario (AUTO.MISSION), for its duration unless --duration; its "
                        "claims are judged at the end")
    p.add_argument("--duration", type=positive_float, default=None, metavar="S", help="simulated seconds")
    p.add_argument("--speed", type=positive_float, default=1.0, metavar="FACTOR",
                   help="free-running speed factor (default 1 = real time)")
    p.add_argument("--lockstep", action="store_true", help="run lockstep as fast as possible instead")
    p.add_argument("--wind", type=_vector3, default=None, metavar="N,E,D")
    p.add_argument("--turbulence", type=_turbulence, default=None)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log", default=None, metavar="FILE.tlog")
    p.add_argument("--record", default=None, metavar="FILE")
    p.add_argument("--timeout", type=positive_float, default=3.0, metavar="S")
    p.add_argument("--pitot", action="store_true", help="fit the plant with a pitot-static probe")
    p.set_defaults(func=cmd_sitl)

    p = sub.add_parser("bench", help="real-time factors of the lockstep loop, its floor, in-process; "
                                     "start-up times; a campaign's runs per minute on 1 and 2 workers")
    p.add_argument("--airframe", default="wing", help="the airframe flown (default wing)")
    p.add_argument("--duration", type=positive_float, default=60.0, metavar="S", help="simulated seconds (60)")
    p.add_argument("--repeat", type=positive_int, default=5,
                   help="lockstep-and-floor pairs, and in-process runs; medians reported (5)")
    p.add_argument("--campaign", default=None, metavar="FILE",
                   help="instead: the campaign's runs per minute on a local cluster of 1 worker and of "
                        "one per core, in turns, --repeat rounds")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_bench)
