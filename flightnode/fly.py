"""``flightnode fly``: fly a scenario, print its summary table, save JSON / CSV / plots.

By default the flight is flown over MAVLink by two processes in lockstep (the plant and the
flight node, :mod:`flightnode.mavlink_fly`); ``--in-process`` flies the same world and
controller in this process (:func:`flightnode.harness.fly_inprocess`). Both give the same
:class:`~flightnode.harness.FlightLog`, hence the same metrics, JSON, CSV and plots (equal
within the noise). What the report holds, the claims and the figures are the airframe's flight
stack's; a sweep (a series of in-process flights, the wing's ``sensitivity``) has its own.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from common.errors import InputError
from flightnode.args import design_with, plant_errors, position_of
from link.contract import EXIT_FAILED, EXIT_LINK_FAILURE, EXIT_OK, EXIT_USAGE


def cmd_fly(args: argparse.Namespace) -> int:
    if args.log and args.in_process:
        print("flightnode fly: error: --log records the MAVLink link; it needs the MAVLink path "
              "(drop --in-process)", file=sys.stderr)
        return EXIT_USAGE
    from aircraft.registry import find_airframe
    from controller.design_store import obtain_design
    airframe = find_airframe(args.airframe)
    stack = airframe.load_stack()
    scenarios = airframe.load_scenarios()
    if args.scenario not in scenarios and args.scenario not in stack.sweeps:
        raise InputError(f"scenario {args.scenario!r} is not one of the {airframe.name}'s: "
                         f"{', '.join([*scenarios, *stack.sweeps])}")
    if args.observer is not None and args.observer not in stack.estimators:
        raise InputError(f"observer {args.observer!r}: one of {', '.join(stack.estimators)}")
    scenario = scenarios.get(args.scenario)
    law = stack.law_for(scenario, args.law)
    position = position_of(airframe, scenario, args.position)
    options = design_with(stack.design_options(method=args.design, airspeed_mps=args.airspeed,
                                               position=position), dict(args.design_option))
    design = obtain_design(airframe, stack, options, compute_here=True)
    stack.controller(design, args.observer, law)   # an unknown law is refused here, in one line
    if args.scenario in stack.sweeps:
        return _cmd_sweep(args, airframe, stack, design)

    def progress(t: float, total: float) -> None:
        if not args.json:
            print(f"\r  flying {scenario.name}: {t:5.1f} / {total:.0f} s", end="", file=sys.stderr, flush=True)

    from flightnode.harness import RunOptions, flight_report, fly_inprocess
    from sitl.faults import FaultError, check_link_faults
    options = RunOptions(observer=args.observer, seed=args.seed, law=law, position_source=position,
                         wind_ned_mps=args.wind, turbulence=args.turbulence, pitot=args.pitot,
                         **plant_errors(args))
    try:
        check_link_faults(options.faults, free_running=args.speed is not None and not args.in_process)
    except FaultError as exc:
        raise InputError(str(exc)) from None
    if args.in_process:
        log = fly_inprocess(airframe, design, scenario, options, progress=progress)
    else:
        from flightnode.mavlink_fly import FlyError, MavlinkOptions, fly_mavlink
        try:
            log = fly_mavlink(airframe, design, scenario, options,
                              MavlinkOptions(tlog=args.log, speed=args.speed), progress=progress)
        except FlyError as exc:
            if not args.json:
                print(file=sys.stderr)
            print(f"flightnode fly: {exc}", file=sys.stderr)
            return EXIT_LINK_FAILURE
    if not args.json:
        print(file=sys.stderr)
    report = flight_report(stack, design, log, "in-process" if args.in_process else "mavlink", args.pitot)
    if args.csv:
        log.write_csv(args.csv)
    if args.plot:
        stack.plot(log, args.plot)
    if args.json:
        print(json.dumps(report, default=float))
    else:
        print(stack.summary(report))
        for what, path in (("CSV", args.csv), ("plot", args.plot), ("MAVLink log", args.log)):
            if path:
                print(f"{what} saved to {path}")
    return EXIT_OK if report["passed"] else EXIT_FAILED


def _cmd_sweep(args: argparse.Namespace, airframe: Any, stack: Any, design: Any) -> int:
    """A sweep: many short flights, in one process (their plants are deliberately off their
    models, which a plant process cannot be told)."""
    from flightnode.harness import RunOptions, fly_inprocess

    def fly(scenario: Any, **run_options: Any) -> Any:
        run_options = {"law": args.law, "pitot": args.pitot, **run_options}
        return fly_inprocess(airframe, design, scenario, RunOptions(**run_options))

    report = stack.run_sweep(args.scenario, design, fly, args.seed,
                             args.observer or stack.estimators[0])
    if args.plot:
        stack.sweep_plot(report, args.plot)
    if args.json:
        print(json.dumps(report))
    else:
        print(stack.sweep_summary(report))
        if args.plot:
            print(f"plot saved to {args.plot}")
    return EXIT_OK


def add_fly(sub: argparse._SubParsersAction) -> None:
    from aircraft.scenario import TURBULENCE_LEVELS
    from flightnode.args import add_airframe, add_design_options, add_plant_errors, add_position, vector3
    p = sub.add_parser("fly", help="fly a scenario in closed loop and check its claims")
    add_airframe(p)
    add_position(p)
    p.add_argument("--scenario", required=True,
                   help="a scenario of the airframe (a name it does not have lists them)")
    p.add_argument("--in-process", action="store_true",
                   help="plant and controller in this process (fast) instead of two processes "
                        "over MAVLink (the default)")
    p.add_argument("--observer", default=None,
                   help="the estimator that flies (default: the airframe's first; a name it does "
                        "not have lists them)")
    p.add_argument("--law", default=None,
                   help="the control law that flies (default: the scenario's, else the airframe's; a "
                        "name it does not have lists them; the wing's px4 laws take :NAME=VALUE,... "
                        "PX4 parameters on top)")
    p.add_argument("--design", default=None, metavar="METHOD",
                   help="design method (default: the airframe's)")
    p.add_argument("--pitot", action="store_true",
                   help="fit a pitot-static probe (HIL_SENSOR diff_pressure); the px4 laws fly on it")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE.png")
    p.add_argument("--csv", metavar="FILE.csv")
    p.add_argument("--log", metavar="FILE.tlog",
                   help="record every MAVLink message both ways (MAVLink path only)")
    p.add_argument("--speed", type=float, default=None, metavar="FACTOR",
                   help="MAVLink path: the plant free-running at FACTOR x real time instead of lockstep "
                        "(what link faults need)")
    p.add_argument("--wind", type=vector3, default=None, metavar="N,E,D",
                   help="steady wind, m/s NED, instead of the scenario's")
    p.add_argument("--turbulence", choices=TURBULENCE_LEVELS, default=None,
                   help="Dryden turbulence instead of the scenario's")
    add_design_options(p)
    add_plant_errors(p)
    p.set_defaults(func=cmd_fly)
