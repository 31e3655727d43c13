"""What the ``flightnode`` sub-commands share: argument types and the airframe options."""

from __future__ import annotations

import argparse
import json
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


def vector3(text: str) -> tuple[float, float, float]:
    """Three finite numbers ``X,Y,Z``, or an argparse error naming the bad text."""
    try:
        values = tuple(float(p) for p in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected X,Y,Z") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected three finite numbers X,Y,Z")
    return values  # type: ignore[return-value]


def _error(text: str) -> float:
    """A relative error > -1 (the plant's value is the model's times 1 + error)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > -1.0):
        raise argparse.ArgumentTypeError(f"{text!r}: a relative error must be a number above -1")
    return value


def _fault(text: str) -> Any:
    from sitl.faults import FaultError, parse_fault
    try:
        return parse_fault(text)
    except FaultError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


PLANT_ERROR_FLAGS = {
    "accel_bias_offset_mps2": "--accel-bias", "gyro_bias_offset_radps": "--gyro-bias",
    "thrust_scale": "--thrust-error", "mass_scale": "--mass-error", "inertia_scale": "--inertia-error",
    "actuator_lag_scale": "--lag-error",
}
"""The flag of each WorldOptions model error (a scale's flag takes the error: scale - 1)."""


def add_plant_errors(p: argparse.ArgumentParser) -> None:
    """The plant's model errors and faults: they change the simulated aircraft and its sensors,
    never the design the node flies (robustness studies)."""
    g = p.add_argument_group("the plant off its model (the design stays the nominal one)")
    g.add_argument("--accel-bias", type=vector3, default=(0.0, 0.0, 0.0), metavar="X,Y,Z",
                   help="accelerometer bias added to the seed's calibration residual, m/s^2, body axes")
    g.add_argument("--gyro-bias", type=vector3, default=(0.0, 0.0, 0.0), metavar="X,Y,Z",
                   help="gyro bias added to the seed's calibration residual, rad/s")
    g.add_argument("--thrust-error", type=_error, default=0.0, metavar="F",
                   help="the plant's propeller (wing) or rotors' (quad) thrust is the model's x (1 + F)")
    g.add_argument("--mass-error", type=_error, default=0.0, metavar="F", help="mass x (1 + F)")
    g.add_argument("--inertia-error", type=_error, default=0.0, metavar="F",
                   help="moments of inertia x (1 + F)")
    g.add_argument("--lag-error", type=_error, default=0.0, metavar="F",
                   help="actuator time constants (servo lag, rotor inertia) x (1 + F)")
    g.add_argument("--fault", type=_fault, action="append", default=[], metavar="FAULT",
                   help="a fault KIND[:TARGET][=VALUE]@START[+DURATION], e.g. imu-stuck:gyro.y@20, "
                        "motor-loss:1=0.3@30 (sitl/faults.py lists them); repeatable")


def plant_errors(args: argparse.Namespace) -> dict[str, Any]:
    """The WorldOptions fields of ``add_plant_errors``'s flags."""
    return {"accel_bias_offset_mps2": tuple(args.accel_bias), "gyro_bias_offset_radps": tuple(args.gyro_bias),
            "thrust_scale": 1.0 + args.thrust_error, "mass_scale": 1.0 + args.mass_error,
            "inertia_scale": 1.0 + args.inertia_error, "actuator_lag_scale": 1.0 + args.lag_error,
            "faults": tuple(args.fault)}


def plant_errors_json(errors: dict[str, Any]) -> str:
    """WorldOptions' model errors and faults as the JSON a child plant process is given (its
    floats exact: the child's world is the caller's to the last bit)."""
    return json.dumps({k: ([f.text() for f in v] if k == "faults" else v) for k, v in errors.items()})


def plant_errors_of_json(text: str) -> dict[str, Any]:
    from sitl.faults import parse_fault
    errors = json.loads(text)
    return {k: (tuple(parse_fault(f) for f in v) if k == "faults" else
                tuple(v) if isinstance(v, list) else v) for k, v in errors.items()}


def _design_option(text: str) -> tuple[str, Any]:
    name, sep, raw = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=VALUE (VALUE as JSON: 0.5, [1, 2], \"poles\")")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw   # a bare word: a string option (observer_gain=poles)
    return name, value


def add_design_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--design-option", type=_design_option, action="append", default=[],
                   metavar="NAME=VALUE",
                   help="a field of the airframe's design options (e.g. lqr_state_max=[3,1,1,0.5,0.5,0.5,0.2,0.2], "
                        "observer_gain=poles); repeatable")


def design_with(options: Any, overrides: dict[str, Any]) -> Any:
    """``options`` (a design-options dataclass) with ``overrides`` (field -> value; a list for a
    tuple field); InputError naming an unknown field or a value of the wrong kind."""
    import dataclasses
    if not overrides:
        return options
    fields = {f.name: f for f in dataclasses.fields(options)}
    changes = {}
    for name, value in overrides.items():
        if name not in fields:
            raise InputError(f"design option {name!r} is not one of {type(options).__name__}'s: "
                             f"{', '.join(fields)}")
        current = getattr(options, name)
        if isinstance(current, tuple) and isinstance(value, list):
            value = tuple(float(v) if isinstance(current[0], float) and isinstance(v, int) else v
                          for v in value) if current else tuple(value)
        elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if dataclasses.is_dataclass(current) or type(value) is not type(current):
            raise InputError(f"design option {name}: {value!r} is not a {type(current).__name__} "
                             "(nested options are not settable here)")
        changes[name] = value
    try:
        return dataclasses.replace(options, **changes)
    except (ValueError, TypeError) as exc:
        raise InputError(f"design options {overrides}: {exc}") from exc
