"""Reading a JSBSim aircraft file: its numbers in SI and the properties its systems declare.

The parameter readers of the airframes (``aircraft.wing.params``, ``aircraft.quad.params``) take
every number from their JSBSim file; this is what they share: JSBSim's units into SI, and the
``<property value="...">name</property>`` declarations of its ``<system>`` blocks. A value that
cannot be read raises the reader's own error class (an ``AirframeError``), in one line.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

from aircraft.registry import AirframeError
from common.units import M_PER_FT

LBS_PER_KG = 0.45359237
SLUG_FT2_PER_KG_M2 = 1.3558179483314004
N_PER_M_PER_LBS_PER_FT = 14.593902937206364

UNIT_TO_SI = {
    "M": 1.0, "FT": M_PER_FT, "IN": 0.0254,
    "M2": 1.0, "FT2": M_PER_FT**2,
    "KG": 1.0, "LBS": LBS_PER_KG,
    "KG*M2": 1.0, "SLUG*FT2": SLUG_FT2_PER_KG_M2,
    "N/M": 1.0, "LBS/FT": N_PER_M_PER_LBS_PER_FT,
    "N/M/SEC": 1.0, "LBS/FT/SEC": N_PER_M_PER_LBS_PER_FT,
}
"""The factor of each JSBSim unit to SI (feet and pounds of mass; spring and damper rates)."""


def read_root(xml_path: Path, error: type[AirframeError] = AirframeError) -> ET.Element:
    """The root element of the aircraft file ``xml_path``; ``error`` when there is no such file
    or it is not XML."""
    if not xml_path.is_file():
        raise error(f"no JSBSim aircraft {xml_path}")
    try:
        return ET.parse(xml_path).getroot()
    except ET.ParseError as exc:
        raise error(f"{xml_path}: malformed XML ({exc})") from exc


def si_value(text: str | None, unit: str, what: str, error: type[AirframeError] = AirframeError,
             where: str = "") -> float:
    """The number ``text`` in ``unit`` as SI; ``error`` (its message after ``where``) when it is
    missing, not a number, in a unit not understood, or not finite."""
    if text is None:
        raise error(f"{where}missing {what}")
    if unit not in UNIT_TO_SI:
        raise error(f"{where}{what}: unit {unit!r} not understood")
    try:
        value = float(text) * UNIT_TO_SI[unit]
    except ValueError as exc:
        raise error(f"{where}{what}: {text.strip()!r} is not a number") from exc
    if not math.isfinite(value):
        raise error(f"{where}{what} is not finite")
    return value


def declared_properties(root: ET.Element, error: type[AirframeError] = AirframeError,
                        where: str = "") -> dict[str, float]:
    """``<property value="...">name</property>`` declarations of every ``<system>``."""
    values: dict[str, float] = {}
    for prop in root.iter("property"):
        value = prop.get("value")
        if value is not None and prop.text:
            try:
                values[prop.text.strip()] = float(value)
            except ValueError as exc:
                raise error(f"{where}property {prop.text.strip()}: {value!r} is not a number") from exc
    return values
