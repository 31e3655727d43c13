"""The quadrotor as the plant: JSBSim flies the airframe and integrates its battery and motors.

The battery, the four brushed motors and their rotors are the airframe's ``propulsion.xml``
system (``aircraft.quad.propulsion_xml`` generates it; ``aircraft.quad.propulsion.step_propulsion``
is its reference), so that one ``FGFDMExec.run()`` is a whole physics step. Thrusts, rotor drag,
yaw reactions and gyroscopic moments act through ``<external_reactions>``, driven by the
air-relative velocities, so wind and turbulence reach the rotors. The actuators, in channel order
(PX4 quad-X: front-right CCW, rear-left CCW, front-left CW, rear-right CW), are the four duties
V_i / V_batt: the motor voltage is the duty times the battery's sagging terminal voltage.

A flight starts at rest on the floor, motors stopped (the ground contacts hold it), or, with a
world altitude above 0, hovering there at the duty that holds it in JSBSim's own air and gravity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

from aircraft.jsbsim_plant import JsbsimPlant, PlantError
from aircraft.quad.linear import QuadStart
from aircraft.quad.model import (
    BATTERY_CURRENT, BATTERY_SOC, BATTERY_VOLTAGE, CURRENT, DUTY, DUTY_CMD, OMEGA, THRUST, VOLTAGE,
    motor_property,
)
from aircraft.quad.params import N_MOTORS, QuadParams
from aircraft.quad.propulsion import PropulsionState
from aircraft.scenario import WorldSpec
from common.earth import local_ned_m
from common.errors import InputError
from common.frames import attitude_quaternion
from common.units import KGPM3_PER_SLUGPFT3, M_PER_FT

_TRUTH_PATHS = (
    "velocities/v-north-fps", "velocities/v-east-fps", "velocities/v-down-fps",
    "velocities/u-fps", "velocities/v-fps", "velocities/w-fps",
    "velocities/u-aero-fps", "velocities/v-aero-fps", "velocities/w-aero-fps",
    "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
    "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad", "velocities/vt-fps",
    "position/h-agl-ft", "position/lat-geod-deg", "position/long-gc-deg",
)
_RHO = "atmosphere/rho-slugs_ft3"
_PER_MOTOR = (DUTY, VOLTAGE, OMEGA, CURRENT, THRUST)
_BATTERY = (BATTERY_VOLTAGE, BATTERY_CURRENT, BATTERY_SOC)
_THRUST_SCALE = tuple(motor_property(n, "thrust-scale") for n in range(1, N_MOTORS + 1))


def _wow(n: int) -> str:
    return "contact/unit/WOW" if n == 0 else f"contact/unit[{n}]/WOW"


class TruthSample(NamedTuple):
    """Simulator truth at one instant, SI. Position in the field's NED frame (origin on the floor
    at the home point), ``u_mps``… body-axis velocity over the ground, ``u_air_mps``… relative to
    the air; the heading in -pi..pi; per-motor tuples in channel order. A named tuple: one is made
    every tick."""

    time_s: float
    north_m: float
    east_m: float
    down_m: float
    v_north_mps: float
    v_east_mps: float
    v_down_mps: float
    u_mps: float
    v_mps: float
    w_mps: float
    u_air_mps: float
    v_air_mps: float
    w_air_mps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    airspeed_mps: float
    altitude_m: float
    lat_deg: float
    lon_deg: float
    duty: tuple[float, ...]
    voltage_v: tuple[float, ...]
    omega_radps: tuple[float, ...]
    current_a: tuple[float, ...]
    thrust_n: tuple[float, ...]
    battery_v: float
    battery_a: float
    soc: float
    feet_on_ground: int
    specific_force_mps2: tuple[float, float, float]
    gyro_radps: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]


def _motor_columns(stem: str, unit: str) -> tuple[str, ...]:
    return tuple(f"{stem}_{n}{unit}" for n in range(1, N_MOTORS + 1))


class QuadPlant(JsbsimPlant):
    """JSBSim + battery, motors and rotors of a quad-X airframe (module docstring)."""

    RECORD_COLUMNS = (
        "time_s", "north_m", "east_m", "down_m", "v_north_mps", "v_east_mps", "v_down_mps",
        "u_mps", "v_mps", "w_mps", "u_air_mps", "v_air_mps", "w_air_mps",
        "p_radps", "q_radps", "r_radps", "phi_rad", "theta_rad", "psi_rad", "airspeed_mps",
        "altitude_m", "lat_deg", "lon_deg",
        *_motor_columns("duty", ""), *_motor_columns("voltage", "_v"),
        *_motor_columns("omega", "_radps"), *_motor_columns("current", "_a"),
        *_motor_columns("thrust", "_n"), "battery_v", "battery_a", "soc", "feet_on_ground",
    )

    def __init__(self, params: QuadParams, dt_s: float = 0.001) -> None:
        feet = range(len(params.feet))
        super().__init__(params.folder, params.name, params.mass_kg, dt_s,
                         _TRUTH_PATHS + (_RHO,) + DUTY_CMD + tuple(p for per in _PER_MOTOR for p in per)
                         + _BATTERY + _THRUST_SCALE + tuple(_wow(n) for n in feet))
        self.params = params
        n = self.node
        self._duty_cmd = [n(p) for p in DUTY_CMD]
        self._omega = [n(p) for p in OMEGA]
        self._current = [n(p) for p in CURRENT]
        self._soc = n(BATTERY_SOC)
        self._battery_v, self._battery_a = n(BATTERY_VOLTAGE), n(BATTERY_CURRENT)
        self._truth_nodes = [n(p) for p in _TRUTH_PATHS]
        self._motor_nodes = [[n(p) for p in per] for per in _PER_MOTOR]
        self._battery_nodes = [n(p) for p in _BATTERY]
        self._feet = [n(_wow(k)) for k in feet]
        self._thrust_scale = [n(p) for p in _THRUST_SCALE]

    # --- the start --------------------------------------------------------------------------
    @classmethod
    def start_point(cls, params: QuadParams, airspeed_mps: float | None) -> QuadStart:
        """At rest on the floor with the battery as ``quad.xml`` charges it; a multirotor has no
        trim airspeed to start at."""
        if airspeed_mps is not None:
            raise InputError(f"the {params.name} starts at rest on the ground: it has no trim airspeed "
                             f"(--airspeed {airspeed_mps:g} is a fixed wing's)")
        return QuadStart(params.rest_height_m, params.initial_soc)

    @property
    def rho_kgpm3(self) -> float:
        """JSBSim's air density at the aircraft (the rotors' thrust is computed with it)."""
        return self.node(_RHO).get_double_value() * KGPM3_PER_SLUGPFT3

    def set_propulsion(self, state: PropulsionState, duties: Sequence[float]) -> None:
        """Rotor speeds, motor currents, the charge and the duties: before ``run_ic`` when a
        flight starts (JSBSim integrates in its first step the forces ``run_ic`` evaluated)."""
        for k in range(N_MOTORS):
            self._omega[k].set_double_value(state.omega_radps[k])
            self._current[k].set_double_value(state.current_a[k])
            self._duty_cmd[k].set_double_value(duties[k])
        self._soc.set_double_value(state.soc)

    def start_flight(self, start: QuadStart, world: WorldSpec) -> None:
        """At rest on the floor, motors stopped (a world altitude None or 0), or hovering at the
        world's altitude at the hover duty of ``aircraft.quad.hover``; no velocity over the
        ground, level, heading north, in the world's steady wind."""
        if world.initial_deviation:
            raise InputError(f"the {self.params.name} starts at rest or in hover: no initial deviation "
                             f"({len(world.initial_deviation)} values given)")
        altitude = world.altitude_m or 0.0
        if altitude < 0.0:
            raise InputError(f"the {self.params.name} cannot start {-altitude:g} m below the ground")
        airborne = altitude > 0.0
        self._set_ic_state(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                           altitude if airborne else start.rest_height_m)
        if airborne:
            from aircraft.quad.hover import hover_duty
            self.set_propulsion(PropulsionState((0.0,) * 4, (0.0,) * 4, start.soc), (0.0,) * 4)
            self._run_ic()   # JSBSim's air at the altitude, for the hover duty
            duty, state = hover_duty(self, start.soc)
            self.set_propulsion(state, (duty,) * N_MOTORS)
        else:
            self.set_propulsion(PropulsionState((0.0,) * 4, (0.0,) * 4, start.soc), (0.0,) * 4)
        self._run_ic()
        self.set_wind(*world.wind_ned_mps)  # after run_ic, which resets the wind

    def _run_ic(self) -> None:
        if not self.fdm.run_ic():
            raise PlantError("JSBSim run_ic failed")

    # --- commands ---------------------------------------------------------------------------
    def apply(self, actuators: Sequence[float]) -> None:
        """The four duties V_i / V_batt, channel order (the propulsion clips them to 0..1 and
        takes anything not above 0, NaN included, as 0)."""
        d0, d1, d2, d3 = actuators
        self._duty_cmd[0].set_double_value(d0)
        self._duty_cmd[1].set_double_value(d1)
        self._duty_cmd[2].set_double_value(d2)
        self._duty_cmd[3].set_double_value(d3)

    @property
    def thrust_scale(self) -> float:
        """The rotors' thrust over their model's, all four alike (a model-error knob)."""
        return self._thrust_scale[0].get_double_value()

    @thrust_scale.setter
    def thrust_scale(self, scale: float) -> None:
        for node in self._thrust_scale:
            node.set_double_value(scale)

    def set_motor_thrust_scale(self, motor: int, scale: float) -> None:
        """Rotor ``motor`` (0-based, channel order): its thrust times ``scale`` from now on."""
        if not 0 <= motor < N_MOTORS:
            raise PlantError(f"the {self.params.name} has motors 1 to {N_MOTORS}, not {motor + 1}")
        node = self._thrust_scale[motor]
        node.set_double_value(node.get_double_value() * scale)

    def sag_battery(self, volts: float) -> None:
        """The cell's open-circuit voltage falls by ``volts``: its charge is set to where the
        open-circuit voltage curve is that much lower (0 if it never is), and drains on from
        there."""
        p = self.params
        soc = self._soc.get_double_value()
        target = p.open_circuit_voltage_v(soc) - volts
        low, high = 0.0, soc
        if p.open_circuit_voltage_v(low) >= target:
            high = 0.0
        for _ in range(60):   # the curve rises with the charge: bisection
            mid = 0.5 * (low + high)
            low, high = (mid, high) if p.open_circuit_voltage_v(mid) < target else (low, mid)
        self._soc.set_double_value(high)

    def battery_truth(self) -> tuple[float, float]:
        return self._battery_v.get_double_value(), self._battery_a.get_double_value()

    # --- outputs ----------------------------------------------------------------------------
    def truth(self) -> TruthSample:
        """Everything a log or a test wants to know about the true state (not for control)."""
        accel, gyro = self.imu_truth()
        (vn, ve, vd, u, v, w, ua, va, wa, p, q, r, phi, theta, psi, vt, h, lat, lon) = [
            x.get_double_value() * M_PER_FT if i in _FEET_VALUES else x.get_double_value()
            for i, x in enumerate(self._truth_nodes)]
        north, east, down = local_ned_m(lat, lon, h)
        psi = math.remainder(psi, 2.0 * math.pi)   # JSBSim's 0..2 pi: about north, -pi..pi
        duty, volts, omega, current, thrust = [tuple(x.get_double_value() for x in per)
                                               for per in self._motor_nodes]
        battery_v, battery_a, soc = [x.get_double_value() for x in self._battery_nodes]
        return TruthSample(
            self.time_s, north, east, down, vn, ve, vd, u, v, w, ua, va, wa, p, q, r, phi, theta, psi,
            vt, h, lat, lon, duty, volts, omega, current, thrust, battery_v, battery_a, soc,
            sum(1 for f in self._feet if f.get_double_value() > 0.5), accel, gyro,
            attitude_quaternion(phi, theta, psi))

    @staticmethod
    def record_row(t: TruthSample) -> tuple:
        return (t.time_s, t.north_m, t.east_m, t.down_m, t.v_north_mps, t.v_east_mps, t.v_down_mps,
                t.u_mps, t.v_mps, t.w_mps, t.u_air_mps, t.v_air_mps, t.w_air_mps,
                t.p_radps, t.q_radps, t.r_radps, t.phi_rad, t.theta_rad, t.psi_rad, t.airspeed_mps,
                t.altitude_m, t.lat_deg, t.lon_deg, *t.duty, *t.voltage_v, *t.omega_radps,
                *t.current_a, *t.thrust_n, t.battery_v, t.battery_a, t.soc, float(t.feet_on_ground))


#: the indices of _TRUTH_PATHS in feet (or ft/s), converted to SI in ``truth``
_FEET_VALUES = frozenset(i for i, path in enumerate(_TRUTH_PATHS) if path.endswith(("-fps", "-ft")))
