"""The ``flightnode`` command line: trim, design, fly, tune, compare, campaign, plant, node, sitl,
bench.

Every user error (unknown airframe or scenario, malformed parameter, infeasible flight condition,
bad option, a design file that does not match) ends in one line naming the cause and exit code
2, without a traceback. The numerical libraries, the simulator and the plotting are imported by
the commands that use them, so that ``--help`` and a mistyped option answer at once.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from common.errors import InputError
from flightnode.args import add_airframe, add_position
from flightnode.compare import add_compare
from flightnode.campaign.cli import add_campaign
from flightnode.fly import add_fly
from flightnode.mavlink_cli import add_subcommands
from flightnode.tune import add_tune
from link.contract import EXIT_USAGE


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad option in one line (no usage dump), exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def cmd_trim(args: argparse.Namespace) -> int:
    from aircraft.registry import find_airframe
    airframe = find_airframe(args.airframe)
    stack = airframe.load_stack()
    report = stack.trim_report(airframe, args.airspeed)
    print(json.dumps(report) if args.json else stack.trim_text(report))
    return 0


def cmd_design(args: argparse.Namespace) -> int:
    from aircraft.registry import find_airframe
    from common.artefact import options_from_json
    from controller.design_store import obtain_design, write_design
    airframe = find_airframe(args.airframe)
    stack = airframe.load_stack()
    if args.options_json is not None:
        options = options_from_json(args.options_json, stack.design_types)
    else:
        options = stack.design_options(method=args.design, airspeed_mps=args.airspeed,
                                       min_real_part=args.min_real_part,
                                       position=args.position or airframe.position_source)
    design = obtain_design(airframe, stack, options, compute_here=True)
    if args.out:
        write_design(Path(args.out), airframe, stack, design)
    if args.law is not None and args.law != stack.laws[0]:
        stack.controller(design, None, args.law)   # an unknown law refused in one line
        report = stack.law_report(design, args.law)
        print(json.dumps(report) if args.json else stack.law_text(report))
        return 0
    report = stack.design_report(design)
    if args.json:
        print(json.dumps(report))
    else:
        print(stack.design_text(report))
        if args.out:
            print(f"design written to {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flightnode", description="A software-in-the-loop flight node that speaks "
                     "MAVLink: a JSBSim plant and a flight computer, in one process or two.")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("trim", help="trim point, open-loop modes and ranks of an airframe")
    add_airframe(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_trim)
    p = sub.add_parser("design", help="the design (gains and poles) a flight node flies, written "
                                      "as a file and cached")
    add_airframe(p)
    add_position(p)
    p.add_argument("--design", default=None, metavar="METHOD",
                   help="design method (default: the airframe's)")
    p.add_argument("--min-real-part", type=float, default=None, metavar="PER_S",
                   help="slowest allowed closed-loop real part, 1/s (default: the airframe's)")
    p.add_argument("--out", metavar="FILE.npz", default=None,
                   help="also write the design to FILE, for `flightnode node --design FILE`")
    p.add_argument("--law", default=None,
                   help="print the parameters of this law instead of the design's gains (the wing: "
                        "px4 prints the tuned PX4 parameter set, px4-default PX4's defaults with the "
                        "airframe's set-up)")
    p.add_argument("--options-json", default=None, help=argparse.SUPPRESS)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_design)
    add_fly(sub)
    add_tune(sub)
    add_compare(sub)
    add_campaign(sub)
    add_subcommands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed one line of usage error
        return int(exc.code or 0)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except (InputError, FileNotFoundError) as exc:
        print(f"flightnode {args.command}: error: {exc}", file=sys.stderr)
        return getattr(exc, "exit_code", EXIT_USAGE)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # output piped into a pager that closed (``| head``)
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
