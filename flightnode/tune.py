"""``flightnode tune --law LAW``: a law's documented tuning procedure, flown in process.

The stack's ``tune`` runs the procedure; its flights (in process, on the scenario and seed the
procedure names) are flown by a :class:`flightnode.flights.FlightPool` of ``--jobs`` processes.
The record is printed, and with ``--write`` kept where the law reads its tuned parameters (for
the wing's PX4 baseline, ``px4_tuned.json`` in the airframe's folder), so that the tuned gains
are reproduced by this one command.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
from collections.abc import Sequence


def cmd_tune(args: argparse.Namespace) -> int:
    from aircraft.registry import find_airframe
    from controller.design_store import obtain_design
    from flightnode.flights import Flight, FlightPool
    airframe = find_airframe(args.airframe)
    stack = airframe.load_stack()
    design = obtain_design(airframe, stack, stack.design_options(airspeed_mps=args.airspeed),
                           compute_here=True)
    quiet = args.json or not sys.stderr.isatty()

    with FlightPool(airframe, design, args.jobs) as pool:
        def fly(laws: Sequence[str], scenario: str, seed: int) -> list[dict]:
            if not quiet:
                print(f"  flying {len(laws)} flights of {scenario}", file=sys.stderr, flush=True)
            return pool.fly([Flight(scenario, law, seed) for law in laws])

        record = stack.tune(design, args.law, fly)
    if args.write:
        command = f"flightnode tune --airframe {airframe.name} --law {args.law} --write"
        path = stack.write_tuning(design, args.law, record, command)
    if args.json:
        print(json.dumps(record, default=float))
    else:
        print(stack.tuning_text(record))
        if args.write:
            print(f"tuned parameters written to {path}")
    return 0


def add_tune(sub: argparse._SubParsersAction) -> None:
    from flightnode.args import add_airframe, positive_int
    p = sub.add_parser("tune", help="a law's documented tuning procedure, flown in process; "
                                    "--write keeps the tuned parameters")
    add_airframe(p)
    p.add_argument("--law", required=True, help="the law to tune (the wing: px4)")
    p.add_argument("--jobs", type=positive_int, default=max(1, multiprocessing.cpu_count()),
                   help="processes to fly in (default: one per core)")
    p.add_argument("--write", action="store_true",
                   help="keep the tuned parameters where the law reads them")
    p.add_argument("--json", action="store_true", help="print the record as one JSON object")
    p.set_defaults(func=cmd_tune)
