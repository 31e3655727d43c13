"""The quadrotor's parameter set, read from its JSBSim file ``aircraft/quad/quad.xml``.

The XML is the single source of every number: mass, inertia, rotor hubs (the locations of the
thrust forces in ``<external_reactions>``), spin directions, rotor, motor and battery constants,
the battery's open-circuit voltage table and the ground contacts. :func:`load_quad_params`
parses it, checks each value, and checks that the airframe can hover (typed errors, one-line
messages). The steady states of the propulsion model (hover, full duty) are computed here in
closed form from the same equations the time step integrates (``aircraft.quad.propulsion``).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from aircraft.jsbsim_xml import declared_properties, read_root, si_value
from aircraft.registry import AirframeError
from common.units import G_MPS2

QUAD_FOLDER = Path(__file__).resolve().parent
QUAD_XML = QUAD_FOLDER / "quad.xml"

RPM_PER_RADPS = 60.0 / (2.0 * math.pi)  # 9.549296585513721, as written in propulsion.xml
N_MOTORS = 4
# PX4 quad-X channel order (HIL_ACTUATOR_CONTROLS controls[0..3]); motorN is channel N-1.
CHANNEL_NAMES = ("front-right", "rear-left", "front-left", "rear-right")
CHANNEL_SPIN = ("CCW", "CCW", "CW", "CW")
STRUCTURAL_TO_BODY = (-1.0, 1.0, -1.0)  # JSBSim structural frame (x aft, z up) to body axes

# Parameter properties of quad.xml (<system name="quad-propulsion-parameters">).
P_ROTOR_RADIUS = "propulsion/rotor-radius-m"
P_CT = "propulsion/rotor-thrust-coeff"
P_PROP_INERTIA = "propulsion/propeller-inertia-kgm2"
P_RHO_REF = "propulsion/reference-air-density-kgpm3"
P_DRAG = "propulsion/rotor-drag-coeff-kg_per_rad"
P_KV = "propulsion/motor-kv-rpm_per_v"
P_R = "propulsion/motor-resistance-ohm"
P_L = "propulsion/motor-inductance-h"
P_I0 = "propulsion/motor-no-load-current-a"
P_ARMATURE = "propulsion/motor-armature-inertia-kgm2"
P_CAPACITY = "propulsion/battery-capacity-ah"
P_RB = "propulsion/battery-resistance-ohm"
P_SOC = "propulsion/battery/soc-norm"
P_OCV = "propulsion/battery/open-circuit-voltage-v"


def spin_property(n: int) -> str:
    """Spin sign of motor ``n`` (1..4): +1 CW, -1 CCW seen from above."""
    return f"propulsion/motor{n}/spin-sign"


class QuadModelError(AirframeError):
    """The quadrotor's parameters are unusable: its file, or a model made from them that is not a
    physical quadrotor or cannot reach its operating point (base of the errors below)."""


class QuadParameterError(QuadModelError):
    """A parameter is missing, not a number, out of its physical range, or inconsistent."""


class MotorCannotHoverError(QuadModelError):
    """Even on an ideal, fully charged battery at full duty the motors cannot lift the airframe."""


class BatteryCannotLiftError(QuadModelError):
    """The motors could hover, but not through this battery's voltage and internal resistance."""


@dataclass(frozen=True)
class Contact:
    """A ground contact point: body-axis position (m, from the CG), spring and damper."""

    name: str
    position_m: tuple[float, float, float]
    spring_npm: float
    damping_nspm: float          # while compressing
    damping_rebound_nspm: float  # while extending


@dataclass(frozen=True)
class QuadParams:
    """Physical parameters of the quadrotor, SI units, as ``quad.xml`` defines them.

    Rotors are in channel order (PX4 quad-X): index 0..3 is motor1..motor4.
    """

    folder: Path
    mass_kg: float
    ixx_kgm2: float
    iyy_kgm2: float
    izz_kgm2: float
    rotor_positions_m: tuple[tuple[float, float, float], ...]  # body axes, from the CG
    spin_signs: tuple[float, float, float, float]  # +1 CW, -1 CCW seen from above
    rotor_radius_m: float
    thrust_coeff: float  # Ct
    propeller_inertia_kgm2: float
    reference_rho_kgpm3: float
    rotor_drag_coeff: float  # lambda1, kg/rad
    kv_rpm_per_v: float
    resistance_ohm: float
    inductance_h: float
    no_load_current_a: float
    armature_inertia_kgm2: float
    battery_capacity_ah: float
    battery_resistance_ohm: float
    initial_soc: float
    ocv_soc: tuple[float, ...]
    ocv_v: tuple[float, ...]
    contacts: tuple[Contact, ...]

    # --- derived constants, the same expressions as propulsion.xml ----------------------------
    @property
    def torque_coeff(self) -> float:
        """Cq = Ct sqrt(Ct/2) [MW] (momentum theory, figure of merit 1)."""
        return self.thrust_coeff * math.sqrt(self.thrust_coeff * 0.5)

    @property
    def disc_area_m2(self) -> float:
        return math.pi * self.rotor_radius_m * self.rotor_radius_m

    def thrust_factor(self, rho_kgpm3: float) -> float:
        """b = Ct rho A r^2: thrust = b omega^2 (N per (rad/s)^2)."""
        r = self.rotor_radius_m
        return self.thrust_coeff * rho_kgpm3 * self.disc_area_m2 * r * r

    def torque_factor(self, rho_kgpm3: float) -> float:
        """k = Cq rho A r^3: aerodynamic torque = k omega^2 (N.m per (rad/s)^2)."""
        r = self.rotor_radius_m
        return self.torque_coeff * rho_kgpm3 * self.disc_area_m2 * r * r * r

    @property
    def kv_radps_per_v(self) -> float:
        return self.kv_rpm_per_v / RPM_PER_RADPS

    @property
    def ke_vs_per_rad(self) -> float:
        """Back-EMF constant = torque constant Kt (N.m/A) = 1 / Kv in SI."""
        return 1.0 / self.kv_radps_per_v

    @property
    def rotor_inertia_kgm2(self) -> float:
        """Spinning inertia of one rotor: propeller + armature."""
        return self.propeller_inertia_kgm2 + self.armature_inertia_kgm2

    @property
    def friction_torque_nm(self) -> float:
        """Kt I0: brush and bearing friction, against the spin."""
        return self.ke_vs_per_rad * self.no_load_current_a

    @property
    def weight_n(self) -> float:
        return self.mass_kg * G_MPS2

    @property
    def name(self) -> str:
        """The airframe's (its folder's) and its JSBSim model's name."""
        return self.folder.name

    @property
    def feet(self) -> tuple[Contact, ...]:
        """The contacts it stands on: the lowest ones (body z largest, below the CG)."""
        lowest = max(c.position_m[2] for c in self.contacts)
        return tuple(c for c in self.contacts if c.position_m[2] == lowest)

    @property
    def rest_height_m(self) -> float:
        """Height of the CG above the floor standing level at rest: the feet's depth below it,
        less the springs' static compression m g / sum K."""
        feet = self.feet
        return feet[0].position_m[2] - self.weight_n / sum(c.spring_npm for c in feet)

    def open_circuit_voltage_v(self, soc: float) -> float:
        """The [AMP] table as JSBSim's FGTable reads it: linear, held at the ends."""
        keys, values = self.ocv_soc, self.ocv_v
        if soc <= keys[0]:
            return values[0]
        if soc >= keys[-1]:
            return values[-1]
        r = 1
        while keys[r] < soc:
            r += 1
        factor = (soc - keys[r - 1]) / (keys[r] - keys[r - 1])
        return factor * (values[r] - values[r - 1]) + values[r - 1]


# --------------------------------------------------------------------------------------------
# Steady states (all four motors at the same duty, no wind, level)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SteadyState:
    """All four motors at one duty, in equilibrium: what each motor and the battery carry."""

    duty: float
    omega_radps: float
    motor_current_a: float
    motor_voltage_v: float
    terminal_voltage_v: float
    battery_current_a: float
    thrust_total_n: float
    rho_kgpm3: float
    soc: float

    def thrust_to_weight(self, params: QuadParams) -> float:
        return self.thrust_total_n / params.weight_n


def _steady(params: QuadParams, duty: float, omega: float, rho: float, soc: float) -> SteadyState:
    k = params.torque_factor(rho)
    current = params.no_load_current_a + params.kv_radps_per_v * k * omega * omega
    v_oc = params.open_circuit_voltage_v(soc)
    i_batt = N_MOTORS * duty * current
    v_term = v_oc - params.battery_resistance_ohm * i_batt
    return SteadyState(duty=duty, omega_radps=omega, motor_current_a=current,
                       motor_voltage_v=duty * v_term, terminal_voltage_v=v_term,
                       battery_current_a=i_batt,
                       thrust_total_n=N_MOTORS * params.thrust_factor(rho) * omega * omega,
                       rho_kgpm3=rho, soc=soc)


def steady_omega(params: QuadParams, duty: float, rho_kgpm3: float, soc: float) -> SteadyState:
    """Equilibrium of the four motors at ``duty``: R i = d V_t - Ke w, Kt i = Kt I0 + k w^2,
    V_t = V_oc - R_b 4 d i (the time step's fixed point). 0 rad/s if friction wins."""
    d = min(max(duty, 0.0), 1.0)
    kv, k = params.kv_radps_per_v, params.torque_factor(rho_kgpm3)
    r_eff = params.resistance_ohm + N_MOTORS * params.battery_resistance_ohm * d * d
    a = r_eff * kv * k
    b = params.ke_vs_per_rad
    c = r_eff * params.no_load_current_a - d * params.open_circuit_voltage_v(soc)
    omega = -2.0 * c / (b + math.sqrt(b * b - 4.0 * a * c)) if c < 0.0 else 0.0
    return _steady(params, d, omega, rho_kgpm3, soc)


def hover(params: QuadParams, rho_kgpm3: float, soc: float) -> SteadyState:
    """The duty at which the four thrusts equal the weight (omega = sqrt(m g / 4 b)).

    Raises:
        MotorCannotHoverError: the motor voltage needed exceeds the open-circuit voltage.
        BatteryCannotLiftError: it does not, but the battery's sag leaves no duty <= 1 that works.
    """
    omega = math.sqrt(params.weight_n / (N_MOTORS * params.thrust_factor(rho_kgpm3)))
    s = _steady(params, 1.0, omega, rho_kgpm3, soc)
    needed_v = params.ke_vs_per_rad * omega + params.resistance_ohm * s.motor_current_a
    v_oc = params.open_circuit_voltage_v(soc)
    if needed_v >= v_oc:
        raise MotorCannotHoverError(
            f"the motors cannot hover: {omega:.0f} rad/s needs {needed_v:.2f} V per motor, "
            f"above the battery's {v_oc:.2f} V open-circuit voltage at charge {soc:.2f}")
    # d (V_oc - 4 R_b d i) = needed_v, the smaller root, written without cancellation
    g = N_MOTORS * params.battery_resistance_ohm * s.motor_current_a
    disc = v_oc * v_oc - 4.0 * g * needed_v
    duty = 2.0 * needed_v / (v_oc + math.sqrt(disc)) if disc >= 0.0 else math.inf
    if not duty <= 1.0:
        raise BatteryCannotLiftError(
            f"the battery cannot lift the quadrotor: hover draws {N_MOTORS * s.motor_current_a:.1f} A "
            f"at {needed_v:.2f} V per motor, more than {v_oc:.2f} V behind "
            f"{params.battery_resistance_ohm:g} Ohm delivers at full duty (charge {soc:.2f})")
    return _steady(params, duty, omega, rho_kgpm3, soc)


def full_duty(params: QuadParams, rho_kgpm3: float, soc: float) -> SteadyState:
    """All four motors at duty 1, in equilibrium."""
    return steady_omega(params, 1.0, rho_kgpm3, soc)


# --------------------------------------------------------------------------------------------
# Reading quad.xml
# --------------------------------------------------------------------------------------------


def _convert(text: str | None, unit: str, what: str) -> float:
    return si_value(text, unit, what, QuadParameterError, "quad.xml: ")


def _si(element: ET.Element | None, what: str) -> float:
    if element is None:
        raise QuadParameterError(f"quad.xml: missing {what}")
    return _convert(element.text, element.get("unit", ""), what)


def _location(element: ET.Element | None, what: str) -> tuple[float, float, float]:
    """A structural-frame <location> as a body-axis position from the CG (at the origin)."""
    if element is None:
        raise QuadParameterError(f"quad.xml: missing location of {what}")
    unit = element.get("unit", "IN")
    xyz = []
    for axis, sign in zip("xyz", STRUCTURAL_TO_BODY):
        child = element.find(axis)
        text = None if child is None else child.text
        unit_axis = unit if child is None else child.get("unit", unit)
        xyz.append(sign * _convert(text, unit_axis, f"{what} location {axis}") + 0.0)
    return (xyz[0], xyz[1], xyz[2])


def _get(values: dict[str, float], name: str, low: float = 0.0, strict: bool = True,
         high: float = math.inf) -> float:
    if name not in values:
        raise QuadParameterError(f"quad.xml: missing property {name}")
    v = values[name]
    ok = (v > low if strict else v >= low) and v <= high and math.isfinite(v)
    if not ok:
        rng = f"{'>' if strict else '>='} {low:g}" + (f" and <= {high:g}" if high < math.inf else "")
        raise QuadParameterError(f"quad.xml: property {name} must be {rng}, got {v:g}")
    return v


def _ocv_table(root: ET.Element) -> tuple[tuple[float, ...], tuple[float, ...]]:
    for fn in root.iter("fcs_function"):
        if fn.get("name") == P_OCV:
            data = fn.find(".//tableData")
            break
    else:
        raise QuadParameterError(f"quad.xml: missing the table {P_OCV}")
    try:
        rows = [tuple(float(x) for x in line.split()) for line in (data.text or "").strip().splitlines()]
    except ValueError as exc:
        raise QuadParameterError(f"quad.xml: {P_OCV}: a table entry is not a number") from exc
    if len(rows) < 2 or any(len(r) != 2 for r in rows):
        raise QuadParameterError(f"quad.xml: {P_OCV} needs two or more (charge, volts) rows")
    soc, volts = zip(*rows)
    if soc[0] != 0.0 or soc[-1] != 1.0 or any(b <= a for a, b in zip(soc, soc[1:])):
        raise QuadParameterError(f"quad.xml: {P_OCV}: charges must rise from 0 to 1")
    if any(not v > 0.0 for v in volts) or any(b < a for a, b in zip(volts, volts[1:])):
        raise QuadParameterError(f"quad.xml: {P_OCV}: voltages must be positive and not fall with charge")
    return soc, volts


def _rotor_positions(root: ET.Element) -> tuple[tuple[float, float, float], ...]:
    forces = {f.get("name"): f for f in root.iter("force")}
    positions = []
    for n in range(1, N_MOTORS + 1):
        thrust = forces.get(f"motor{n}-thrust")
        if thrust is None:
            raise QuadParameterError(f"quad.xml: missing <force name=\"motor{n}-thrust\">")
        pos = _location(thrust.find("location"), f"motor{n}-thrust")
        for suffix in ("drag-x", "drag-y"):
            other = forces.get(f"motor{n}-{suffix}")
            if other is None:
                raise QuadParameterError(f"quad.xml: missing <force name=\"motor{n}-{suffix}\">")
            if _location(other.find("location"), f"motor{n}-{suffix}") != pos:
                raise QuadParameterError(f"quad.xml: motor{n}-{suffix} is not at motor{n}'s hub")
        positions.append(pos)
    return tuple(positions)


def _contacts(root: ET.Element) -> tuple[Contact, ...]:
    gr = root.find("ground_reactions")
    if gr is None:
        raise QuadParameterError("quad.xml: missing <ground_reactions>")
    out = []
    for c in gr.iter("contact"):
        name = c.get("name", "?")
        spring = _si(c.find("spring_coeff"), f"contact {name} spring_coeff")
        damping = _si(c.find("damping_coeff"), f"contact {name} damping_coeff")
        rebound = c.find("damping_coeff_rebound")
        damping_rebound = damping if rebound is None else _si(rebound, f"contact {name} damping_coeff_rebound")
        if not (spring > 0.0 and damping > 0.0 and damping_rebound > 0.0):
            raise QuadParameterError(f"quad.xml: contact {name}: spring and damping must be positive")
        out.append(Contact(name, _location(c.find("location"), f"contact {name}"), spring, damping,
                           damping_rebound))
    if len(out) < 3:
        raise QuadParameterError("quad.xml: the quadrotor needs at least three ground contacts")
    return tuple(out)


def load_quad_params(xml_path: Path = QUAD_XML, check_hover: bool = True) -> QuadParams:
    """Read and check the quadrotor's parameters from ``xml_path``.

    With ``check_hover`` it also checks that the airframe hovers on a full battery at the
    reference density (:func:`hover`), so a motor or battery that cannot lift it is refused
    here rather than found out in flight.

    Raises:
        QuadParameterError: missing, malformed or non-physical values.
        MotorCannotHoverError, BatteryCannotLiftError: see :func:`hover`.
    """
    xml_path = Path(xml_path)
    root = read_root(xml_path, QuadParameterError)
    if root.find("metrics") is None:
        raise QuadParameterError("quad.xml: missing <metrics>")
    mass = root.find("mass_balance")
    if mass is None:
        raise QuadParameterError("quad.xml: missing <mass_balance>")
    v = declared_properties(root, QuadParameterError, "quad.xml: ")
    spins = tuple(_get(v, spin_property(n), -math.inf, strict=False) for n in range(1, N_MOTORS + 1))
    if any(s not in (-1.0, 1.0) for s in spins) or not (spins[0] == spins[1] != spins[2] == spins[3]):
        raise QuadParameterError("quad.xml: spin signs must be +1 or -1, the diagonal pairs motor1-motor2 "
                                 "and motor3-motor4 each turning one way")
    soc, volts = _ocv_table(root)
    params = QuadParams(
        folder=xml_path.parent,
        mass_kg=_si(mass.find("emptywt"), "mass_balance/emptywt"),
        ixx_kgm2=_si(mass.find("ixx"), "mass_balance/ixx"),
        iyy_kgm2=_si(mass.find("iyy"), "mass_balance/iyy"),
        izz_kgm2=_si(mass.find("izz"), "mass_balance/izz"),
        rotor_positions_m=_rotor_positions(root),
        spin_signs=spins,  # type: ignore[arg-type]
        rotor_radius_m=_get(v, P_ROTOR_RADIUS),
        thrust_coeff=_get(v, P_CT),
        propeller_inertia_kgm2=_get(v, P_PROP_INERTIA),
        reference_rho_kgpm3=_get(v, P_RHO_REF),
        rotor_drag_coeff=_get(v, P_DRAG, strict=False),
        kv_rpm_per_v=_get(v, P_KV),
        resistance_ohm=_get(v, P_R),
        inductance_h=_get(v, P_L, strict=False),
        no_load_current_a=_get(v, P_I0, strict=False),
        armature_inertia_kgm2=_get(v, P_ARMATURE, strict=False),
        battery_capacity_ah=_get(v, P_CAPACITY),
        battery_resistance_ohm=_get(v, P_RB, strict=False),
        initial_soc=_get(v, P_SOC, strict=False, high=1.0),
        ocv_soc=soc,
        ocv_v=volts,
        contacts=_contacts(root),
    )
    for name in ("mass_kg", "ixx_kgm2", "iyy_kgm2", "izz_kgm2"):
        if not getattr(params, name) > 0.0:
            raise QuadParameterError(f"quad.xml: {name} must be positive, got {getattr(params, name):g}")
    if check_hover:
        hover(params, params.reference_rho_kgpm3, 1.0)
    return params
