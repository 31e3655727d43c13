"""``flightnode compare``: laws side by side, each over the same seeds of the same scenarios.

Every flight is an in-process flight of the harness (the same world and flight controller as
over MAVLink), judged by the airframe's stack, flown by a :class:`flightnode.flights.FlightPool`
of ``--jobs`` processes.
The stack says what is compared (``FlightStack.comparison``: label -> law and whether a pitot is
fitted) over which scenarios, and makes the table. Seeds are ``--first-seed`` onwards, the same
for every law; nothing is chosen after the fact.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys
from collections.abc import Callable

from common.errors import InputError
from flightnode.flights import Flight, FlightPool


def _progress(args: argparse.Namespace) -> Callable[[int, int], None] | None:
    if args.json or not sys.stderr.isatty():
        return None
    return lambda done, total: print(f"\r  {done} / {total} flights", end="", file=sys.stderr, flush=True)


def cmd_compare(args: argparse.Namespace) -> int:
    from aircraft.registry import find_airframe
    from controller.design_store import obtain_design
    airframe = find_airframe(args.airframe)
    stack = airframe.load_stack()
    if not stack.comparison:
        raise InputError(f"the {airframe.name} stack has no comparison of laws")
    scenarios = airframe.load_scenarios()
    chosen = args.scenarios.split(",") if args.scenarios else list(stack.comparison_scenarios)
    for name in chosen:
        if name not in scenarios:
            raise InputError(f"scenario {name!r} is not one of the {airframe.name}'s: {', '.join(scenarios)}")
    design = obtain_design(airframe, stack, stack.design_options(airspeed_mps=args.airspeed),
                           compute_here=True)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    entries = list(stack.comparison.items())
    flights = [Flight(s, law, seed, pitot) for _, (law, pitot) in entries for s in chosen for seed in seeds]
    for law, _ in stack.comparison.values():
        stack.controller(design, None, law)   # every law flies before any flight starts
    with FlightPool(airframe, design, min(args.jobs, len(flights))) as pool:
        reports = pool.fly(flights, _progress(args))
    if _progress(args) is not None:
        print(file=sys.stderr)
    by: dict[str, dict[str, list[dict]]] = {label: {s: [] for s in chosen} for label, _ in entries}
    k = 0
    for label, _ in entries:
        for s in chosen:
            for _ in seeds:
                by[label][s].append(reports[k])
                k += 1
    summary = stack.compare(by)
    summary["seeds"] = [seeds.start, seeds.stop - 1]
    summary["command"] = (f"flightnode compare --airframe {airframe.name} --seeds {args.seeds} "
                          f"--first-seed {args.first_seed} --scenarios {','.join(chosen)}")
    if args.save:
        try:
            with open(args.save, "w") as f:
                json.dump(summary, f, default=float, indent=1)
        except OSError as exc:
            raise InputError(f"cannot write {args.save}: {exc}") from None
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        print(stack.comparison_text(summary, markdown=args.markdown))
    return 0


def add_compare(sub: argparse._SubParsersAction) -> None:
    from flightnode.args import add_airframe, positive_int
    p = sub.add_parser("compare", help="the laws side by side over many seeds of the same scenarios "
                                       "(in process), as one table")
    add_airframe(p)
    p.add_argument("--seeds", type=positive_int, default=50, help="seeds per law and scenario (50)")
    p.add_argument("--first-seed", type=int, default=1,
                   help="the first seed (1: the tuning flew seed 0)")
    p.add_argument("--scenarios", default=None, metavar="A,B",
                   help="the scenarios (default: the airframe's comparison scenarios)")
    p.add_argument("--jobs", type=positive_int, default=max(1, multiprocessing.cpu_count()),
                   help="processes to fly in (default: one per core)")
    p.add_argument("--markdown", action="store_true", help="the table as Markdown (for the README)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--save", default=None, metavar="FILE.json", help="also write that JSON object to FILE")
    p.set_defaults(func=cmd_compare)
