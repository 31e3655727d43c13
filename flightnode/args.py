"""Argument types shared by the ``flightnode`` sub-commands."""

from __future__ import annotations

import argparse
import math

EXIT_USAGE = 2
"""Exit code of every user error: a bad option, airframe or flight condition."""


def positive_float(text: str) -> float:
    """A finite number > 0, or an argparse error naming the bad text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value
