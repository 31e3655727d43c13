"""The wing's parameter set, read from its JSBSim aircraft file.

The JSBSim XML is the single source of every number (mass, inertia, geometry, surface travel,
propulsion constants): this module parses it so that the Python side (channel map, trim,
design, observer, plant propulsion) uses the very values JSBSim flies with.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from aircraft.jsbsim_xml import declared_properties, read_root, si_value
from aircraft.propulsion import MotorParams
from aircraft.registry import AirframeError

PROPELLER_TABLE_CSV = "apc_8x6e_per3.csv"


@dataclass(frozen=True)
class WingParams:
    """Physical parameters of a flying wing, SI units, as its JSBSim file ``<name>.xml``
    defines them (``name`` is the folder's and the JSBSim model's)."""

    name: str
    folder: Path
    mass_kg: float
    ixx_kgm2: float
    iyy_kgm2: float
    izz_kgm2: float
    ixz_kgm2: float
    wing_area_m2: float
    wing_span_m: float
    chord_m: float
    elevon_max_rad: float
    elevon_rate_max_radps: float
    motor: MotorParams
    propeller_diameter_m: float
    battery_voltage_v: float
    propeller_table_csv: Path


def _si(element: ET.Element | None, what: str) -> float:
    if element is None:
        raise AirframeError(f"missing {what}")
    return si_value(element.text, element.get("unit", ""), what)


def _number(element: ET.Element | None, what: str) -> float:
    if element is None or element.text is None:
        raise AirframeError(f"missing {what}")
    try:
        return float(element.text)
    except ValueError as exc:
        raise AirframeError(f"{what}: {element.text.strip()!r} is not a number") from exc


def _positive(values: dict[str, float], name: str) -> float:
    if name not in values:
        raise AirframeError(f"missing property {name}")
    if not values[name] > 0.0:
        raise AirframeError(f"property {name} must be positive, got {values[name]}")
    return values[name]


def load_wing_params(folder: Path) -> WingParams:
    """Read the parameter set of the wing in ``folder`` from ``folder/<folder name>.xml``.

    Raises:
        AirframeError: no such file, or a missing, non-numeric or non-physical parameter.
    """
    name = folder.name
    xml_path = folder / f"{name}.xml"
    tree = read_root(xml_path)

    metrics = tree.find("metrics")
    mass = tree.find("mass_balance")
    if metrics is None or mass is None:
        raise AirframeError(f"{xml_path}: missing <metrics> or <mass_balance>")
    actuator = tree.find(".//actuator")
    if actuator is None:
        raise AirframeError(f"{xml_path}: no elevon <actuator>")
    props = declared_properties(tree)
    table = folder / PROPELLER_TABLE_CSV
    if not table.is_file():
        raise AirframeError(f"missing propeller table {table}")

    frame = WingParams(
        name=name,
        folder=folder,
        mass_kg=_si(mass.find("emptywt"), "mass_balance/emptywt"),
        ixx_kgm2=_si(mass.find("ixx"), "mass_balance/ixx"),
        iyy_kgm2=_si(mass.find("iyy"), "mass_balance/iyy"),
        izz_kgm2=_si(mass.find("izz"), "mass_balance/izz"),
        ixz_kgm2=_si(mass.find("ixz"), "mass_balance/ixz"),
        wing_area_m2=_si(metrics.find("wingarea"), "metrics/wingarea"),
        wing_span_m=_si(metrics.find("wingspan"), "metrics/wingspan"),
        chord_m=_si(metrics.find("chord"), "metrics/chord"),
        elevon_max_rad=_number(actuator.find("clipto/max"), "actuator clipto/max"),
        elevon_rate_max_radps=_number(actuator.find("rate_limit"), "actuator rate_limit"),
        motor=MotorParams(
            kv_rpm_per_v=_positive(props, "propulsion/motor-kv-rpm_per_v"),
            resistance_ohm=_positive(props, "propulsion/motor-resistance-ohm"),
            no_load_current_a=_positive(props, "propulsion/motor-no-load-current-a"),
            rotor_inertia_kgm2=_positive(props, "propulsion/rotor-inertia-kgm2"),
        ),
        propeller_diameter_m=_positive(props, "propulsion/propeller-diameter-m"),
        battery_voltage_v=_positive(props, "propulsion/battery-voltage-v"),
        propeller_table_csv=table,
    )
    for field_name in ("mass_kg", "ixx_kgm2", "iyy_kgm2", "izz_kgm2", "wing_area_m2",
                       "wing_span_m", "chord_m", "elevon_max_rad", "elevon_rate_max_radps"):
        if not getattr(frame, field_name) > 0.0:
            raise AirframeError(f"{xml_path}: {field_name} must be positive")
    return frame
