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


def _read_reports(path: str) -> tuple[str, list[dict]]:
    """The command and the flights' reports that ``--reports FILE`` kept; InputError naming the
    file when it is missing or not such a record."""
    try:
        with open(path) as f:
            lines = [json.loads(line) for line in f if line.strip()]
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read the reports {path}: {exc}") from None
    if not lines or "command" not in lines[0] or any(
            not {"label", "scenario", "seed", "report"} <= line.keys() for line in lines[1:]):
        raise InputError(f"{path} is not a record of flightnode compare --reports")
    return lines[0]["command"], lines[1:]


def _complete_seeds(flown: list[dict], labels: list[str], chosen: list[str], first: int) -> range:
    """The seeds from ``first`` on, as long as every law flew every scenario on them."""
    have = {(f["label"], f["scenario"], f["seed"]) for f in flown}
    last = first
    while all((label, s, last) in have for label in labels for s in chosen):
        last += 1
    return range(first, last)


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
    entries = list(stack.comparison.items())
    labels = [label for label, _ in entries]
    command = (f"flightnode compare --airframe {airframe.name} --seeds {args.seeds} "
               f"--first-seed {args.first_seed} --scenarios {','.join(chosen)}")
    if args.from_reports:
        # a run that --reports kept (whole or cut short): the seeds every law flew in full
        made_by, flown = _read_reports(args.from_reports)
        seeds = _complete_seeds(flown, labels, chosen, args.first_seed)
        if not seeds:
            raise InputError(f"{args.from_reports} holds no seed from {args.first_seed} that every "
                             "law flew in every scenario")
        seeds = range(seeds.start, min(seeds.stop, seeds.start + args.seeds))
        got = {(f["label"], f["scenario"], f["seed"]): f["report"] for f in flown}
        by = {label: {s: [got[(label, s, seed)] for seed in seeds] for s in chosen} for label in labels}
        command = f"{made_by}; read back by flightnode compare --from {args.from_reports}"
    else:
        design = obtain_design(airframe, stack, stack.design_options(airspeed_mps=args.airspeed),
                               compute_here=True)
        seeds = range(args.first_seed, args.first_seed + args.seeds)
        # seed by seed, so that a run cut short has every law's flights of its first seeds
        plan = [(label, Flight(s, law, seed, pitot)) for seed in seeds
                for label, (law, pitot) in entries for s in chosen]
        for law, _ in stack.comparison.values():
            stack.controller(design, None, law)   # every law flies before any flight starts
        keep = _keeper(args.reports, command, {id(f): label for label, f in plan})
        with FlightPool(airframe, design, min(args.jobs, len(plan))) as pool:
            reports = pool.fly([f for _, f in plan], _progress(args), each=keep)
        if _progress(args) is not None:
            print(file=sys.stderr)
        by = {label: {s: [] for s in chosen} for label in labels}
        for (label, flight), report in zip(plan, reports):
            by[label][flight.scenario].append(report)
    summary = stack.compare(by)
    summary["seeds"] = [seeds.start, seeds.stop - 1]
    summary["command"] = command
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


def _keeper(path: str | None, command: str, labels: dict[int, str]) -> Callable[[Flight, dict], None] | None:
    """``--reports FILE``: the command, then each flight's report as a line as it comes."""
    if path is None:
        return None
    try:
        with open(path, "w") as f:
            f.write(json.dumps({"command": command}) + "\n")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc}") from None

    def keep(flight: Flight, report: dict) -> None:
        with open(path, "a") as f:
            f.write(json.dumps({"label": labels[id(flight)], "scenario": flight.scenario,
                                "seed": flight.seed, "report": report}, default=float) + "\n")
    return keep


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
    p.add_argument("--reports", default=None, metavar="FILE.jsonl",
                   help="keep every flight's report in FILE as it comes (a run cut short can be read back)")
    p.add_argument("--from", dest="from_reports", default=None, metavar="FILE.jsonl",
                   help="fly nothing: the table of the reports --reports kept, over the seeds from "
                        "--first-seed on that every law flew in every scenario (at most --seeds)")
    p.set_defaults(func=cmd_compare)
