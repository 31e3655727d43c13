"""What the ``flightnode`` sub-commands share: argument types and the airframe options."""

from __future__ import annotations

import argparse
import math
from typing import Any

from aircraft.scenario import POSITION_SOURCES
from common.errors import InputError


def positive_float(text: str) -> float:
    """A finite number > 0, or an argparse error naming the bad text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def positive_int(text: str) -> int:
    """A whole number >= 1, or an argparse error naming the bad text."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return value


def add_airframe(p: argparse.ArgumentParser) -> None:
    """--airframe (a registered airframe, the wing by default) and --airspeed (the design and
    trim airspeed of a fixed wing)."""
    p.add_argument("--airframe", default="wing",
                   help="a registered airframe: a folder under aircraft/ or on $FLIGHTNODE_AIRFRAME_PATH "
                        "(default wing)")
    p.add_argument("--airspeed", type=positive_float, default=None, metavar="M_S",
                   help="design (trim) airspeed of a fixed wing, m/s (default: the airframe's, the "
                        "wing's 15)")


def add_position(p: argparse.ArgumentParser) -> None:
    """--position: the position source of the flight's world (and of the design that reads it)."""
    p.add_argument("--position", type=_position, default=None,
                   help=f"position source: {', '.join(POSITION_SOURCES)} (default: the scenario's, else "
                        "the airframe's: the wing's gps, the quad's mocap)")


def _position(text: str) -> str:
    if text not in POSITION_SOURCES:
        raise argparse.ArgumentTypeError(f"position source {text!r}: one of {', '.join(POSITION_SOURCES)}")
    return text


def position_of(airframe: Any, scenario: Any, asked: str | None) -> str:
    """The position source of a flight: the one asked, else the scenario's, else the airframe's;
    InputError when the asked one is not the one the scenario is about."""
    fixed = scenario.world.position_source if scenario is not None else None
    if asked is not None and fixed is not None and asked != fixed:
        raise InputError(f"scenario {scenario.name!r} flies with position source {fixed!r}, "
                         f"not {asked!r}")
    return asked or fixed or airframe.position_source
