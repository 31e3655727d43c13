"""The non-linear plant: JSBSim flies the airframe, Python integrates its electric propulsion.

JSBSim's feet, pounds and slugs stay inside this module: everything that leaves it is SI.
The motor and propeller are the plant's own physics (APC table, DC motor with rotor dynamics,
see ``aircraft.propulsion``), integrated at the physics rate and injected as an external force
and moment; they see the air-relative axial speed, so wind and turbulence reach the propeller.
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, replace

import numpy as np

from aircraft.airframe import Airframe
from aircraft.propulsion import PropellerTable, load_apc_table, step_rotor

os.environ.setdefault("JSBSIM_DEBUG", "0")  # before the import: silences JSBSim's banner
import jsbsim  # noqa: E402

log = logging.getLogger(__name__)

FT = 0.3048
LBF = 4.4482216152605
SLUG_PER_FT3_TO_KGPM3 = 515.378818
KT = 0.514444

# Where a flight starts: ENAC's field at Toulouse-Francazal (the paper's lab), 100 m above it.
HOME_LAT_DEG = 43.4453
HOME_LON_DEG = 1.2671
HOME_ALT_M = 166.0


_TRUTH_PATHS = (
    "velocities/u-aero-fps", "velocities/v-aero-fps", "velocities/w-aero-fps",
    "velocities/p-rad_sec", "velocities/q-rad_sec", "velocities/r-rad_sec",
    "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad", "velocities/vt-fps",
    "aero/alpha-rad", "aero/beta-rad", "flight-path/gamma-rad", "position/h-agl-ft",
    "position/lat-geod-deg", "position/long-gc-deg", "velocities/v-north-fps",
    "velocities/v-east-fps", "velocities/v-down-fps", "fcs/elevon-left-pos-rad",
    "fcs/elevon-right-pos-rad",
)


class PlantError(RuntimeError):
    """JSBSim refused the model or its state became non-physical."""


@dataclass(frozen=True)
class FlightCondition:
    """A full state to start from: body air-relative velocity, body rates, attitude, controls."""

    u_mps: float
    v_mps: float
    w_mps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    altitude_m: float
    elevator_rad: float
    aileron_rad: float
    thrust_n: float
    torque_nm: float
    omega_radps: float = 0.0
    voltage_v: float = 0.0


@dataclass(frozen=True)
class Derivatives:
    """State derivatives and outputs of the model at a frozen state (from ``run_ic``)."""

    x_dot: np.ndarray            # (8,) d/dt of (u, v, w, p, q, r, phi, theta), SI
    specific_force_mps2: np.ndarray  # (3,) body FRD, what an ideal accelerometer reads
    altitude_rate_mps: float


@dataclass(frozen=True)
class TruthSample:
    """Simulator truth at one instant, SI, body axes; (u, v, w) are air-relative."""

    time_s: float
    u_mps: float
    v_mps: float
    w_mps: float
    p_radps: float
    q_radps: float
    r_radps: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    gamma_rad: float
    altitude_m: float
    lat_deg: float
    lon_deg: float
    v_north_mps: float
    v_east_mps: float
    v_down_mps: float
    delta_left_rad: float
    delta_right_rad: float
    voltage_v: float
    omega_radps: float
    thrust_n: float
    specific_force_mps2: tuple[float, float, float]
    gyro_radps: tuple[float, float, float]
    quaternion: tuple[float, float, float, float]


def new_fdm(airframe: Airframe, dt_s: float) -> jsbsim.FGFDMExec:
    """Load ``airframe`` into a fresh JSBSim executive stepping at ``dt_s``."""
    fdm = jsbsim.FGFDMExec(str(airframe.jsbsim_root), None)
    fdm.set_aircraft_path("aircraft")
    fdm.set_dt(dt_s)  # before load_model, else actuators and integrators keep 1/120 s
    if not fdm.load_model(airframe.name):
        raise PlantError(f"JSBSim could not load airframe {airframe.name!r}")
    return fdm


class WingPlant:
    """JSBSim + electric propulsion for a fixed-wing airframe with two elevons and one motor.

    One ``step()`` advances the physics by ``dt_s``. Commands are held between steps (zero-order
    hold, as a servo PWM and an ESC do).
    """

    def __init__(self, airframe: Airframe, dt_s: float = 0.001) -> None:
        if not 1e-5 <= dt_s <= 0.02:
            raise ValueError(f"physics step {dt_s} s outside 10 µs … 20 ms")
        self.airframe = airframe
        self.dt_s = dt_s
        self.fdm = new_fdm(airframe, dt_s)
        self.table = PropellerTable.from_raw(load_apc_table(airframe.propeller_table_csv),
                                             airframe.propeller_diameter_m)
        pm = self.fdm.get_property_manager()
        self._node = {}
        for path in (
            "fcs/elevator-cmd-rad", "fcs/aileron-cmd-rad", "propulsion/thrust-n",
            "propulsion/torque-nm", "velocities/u-aero-fps", "atmosphere/rho-slugs_ft3",
            "forces/fbx-total-lbs", "forces/fby-total-lbs", "forces/fbz-total-lbs",
            "velocities/pi-rad_sec", "velocities/qi-rad_sec", "velocities/ri-rad_sec",
            "simulation/sim-time-sec",
        ):
            node = pm.get_node(path, False)
            if node is None:
                raise PlantError(f"property {path} missing from the JSBSim model")
            self._node[path] = node
        # The truth, read each tick by the plant process: cached nodes, in TruthSample's order.
        self._truth_nodes = [pm.get_node(path, False) for path in _TRUTH_PATHS]
        if any(node is None for node in self._truth_nodes):
            raise PlantError("the JSBSim model lacks a truth property")
        n = self._node
        self._elev, self._ail = n["fcs/elevator-cmd-rad"], n["fcs/aileron-cmd-rad"]
        self._thrust, self._torque = n["propulsion/thrust-n"], n["propulsion/torque-nm"]
        self._u_aero, self._rho = n["velocities/u-aero-fps"], n["atmosphere/rho-slugs_ft3"]
        self._fx, self._fy, self._fz = (n["forces/fbx-total-lbs"], n["forces/fby-total-lbs"],
                                        n["forces/fbz-total-lbs"])
        self._pi, self._qi, self._ri = (n["velocities/pi-rad_sec"], n["velocities/qi-rad_sec"],
                                        n["velocities/ri-rad_sec"])
        self._time = n["simulation/sim-time-sec"]
        self._mass_kg = airframe.mass_kg
        self.omega_radps = 0.0
        self.voltage_v = 0.0
        self.thrust_n = 0.0
        self.torque_nm = 0.0
        self._held_thrust: tuple[float, float] | None = None
        # A propeller that differs from its table by a factor (sensitivity studies): 1 = the table.
        self.thrust_scale = 1.0

    # --- state set-up -------------------------------------------------------------------------
    def _set_ic(self, c: FlightCondition) -> None:
        f = self.fdm
        f["ic/lat-geod-deg"] = HOME_LAT_DEG
        f["ic/long-gc-deg"] = HOME_LON_DEG
        f["ic/terrain-elevation-ft"] = HOME_ALT_M / FT
        f["ic/h-agl-ft"] = c.altitude_m / FT
        f["ic/u-fps"] = c.u_mps / FT
        f["ic/v-fps"] = c.v_mps / FT
        f["ic/w-fps"] = c.w_mps / FT
        f["ic/p-rad_sec"] = c.p_radps
        f["ic/q-rad_sec"] = c.q_radps
        f["ic/r-rad_sec"] = c.r_radps
        f["ic/phi-rad"] = c.phi_rad
        f["ic/theta-rad"] = c.theta_rad
        f["ic/psi-true-rad"] = c.psi_rad
        self._elev.set_double_value(c.elevator_rad)
        self._ail.set_double_value(c.aileron_rad)
        self._thrust.set_double_value(c.thrust_n)
        self._torque.set_double_value(c.torque_nm)

    def evaluate(self, c: FlightCondition) -> Derivatives:
        """Derivatives of the non-linear model at state ``c`` with thrust and torque frozen.

        Used for trim and for the finite-difference linearisation: JSBSim's ``run_ic`` puts the
        model at the state and evaluates every force without integrating.
        """
        self._set_ic(c)
        # In trim status JSBSim's actuators pass their command through (no lag, no rate limit),
        # so the surfaces sit exactly at the commanded deflection.
        self.fdm.set_trim_status(True)
        try:
            if not self.fdm.run_ic():
                raise PlantError("JSBSim run_ic failed")
        finally:
            self.fdm.set_trim_status(False)
        f = self.fdm
        x_dot = np.array([
            f["accelerations/udot-ft_sec2"] * FT, f["accelerations/vdot-ft_sec2"] * FT,
            f["accelerations/wdot-ft_sec2"] * FT, f["accelerations/pdot-rad_sec2"],
            f["accelerations/qdot-rad_sec2"], f["accelerations/rdot-rad_sec2"],
            f["velocities/phidot-rad_sec"], f["velocities/thetadot-rad_sec"],
        ])
        return Derivatives(x_dot=x_dot, specific_force_mps2=self._specific_force(),
                           altitude_rate_mps=f["velocities/h-dot-fps"] * FT)

    def start(self, c: FlightCondition, wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Start a flight at condition ``c`` (air-relative velocities) in a steady wind, with the
        rotor at ``c.omega_radps``.

        JSBSim's initial body velocities are relative to the ground, so the wind, rotated into
        body axes, is added to them: the aircraft starts at its trim airspeed, not at trim
        ground speed in a head- or tailwind.
        """
        wind_body = _ned_to_body(c.phi_rad, c.theta_rad, c.psi_rad) @ np.asarray(wind_ned_mps, float)
        c = replace(c, u_mps=c.u_mps + wind_body[0], v_mps=c.v_mps + wind_body[1],
                    w_mps=c.w_mps + wind_body[2])
        self._set_ic(c)
        if not self.fdm.run_ic():
            raise PlantError("JSBSim run_ic failed")
        self.set_wind(*wind_ned_mps)  # after run_ic, which resets the wind
        self.omega_radps = c.omega_radps
        self.voltage_v = c.voltage_v
        self.thrust_n = c.thrust_n
        self.torque_nm = c.torque_nm

    def set_wind(self, north_mps: float, east_mps: float, down_mps: float) -> None:
        """A steady wind, NED, blowing towards the given direction."""
        self.fdm["atmosphere/wind-north-fps"] = north_mps / FT
        self.fdm["atmosphere/wind-east-fps"] = east_mps / FT
        self.fdm["atmosphere/wind-down-fps"] = down_mps / FT

    def set_turbulence(self, level: str, seed: int) -> None:
        """Dryden turbulence (JSBSim turb-type 3, MIL-F-8785C) of a named severity.

        ``level``: none, light, moderate, severe — wind speed at 20 ft of 15, 30 and 45 kt, the
        specification's low-altitude definition of those severities.
        """
        speeds_kt = {"none": 0.0, "light": 15.0, "moderate": 30.0, "severe": 45.0}
        if level not in speeds_kt:
            raise ValueError(f"turbulence level {level!r}: one of {', '.join(speeds_kt)}")
        f = self.fdm
        # JSBSim keeps a generator for the simulation and one for the atmosphere: seed both. It
        # seeds them like C's srand, for which 0 and 1 give the same sequence (measured: the
        # same gusts for seeds 0 and 1), so the seed is shifted to start at 1.
        jsbsim_seed = 1 + seed % 2_147_483_646
        f["simulation/randomseed"] = jsbsim_seed
        f["atmosphere/randomseed"] = jsbsim_seed
        if level == "none":
            f["atmosphere/turb-type"] = 0
            return
        f["atmosphere/turb-type"] = 3
        f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = speeds_kt[level] * KT / FT
        f["atmosphere/turbulence/milspec/severity"] = {"light": 3, "moderate": 4, "severe": 6}[level]

    def hold_thrust(self, thrust_n: float | None, torque_nm: float = 0.0) -> None:
        """Freeze thrust and torque at given values (F as an input, as in the linear model)."""
        self._held_thrust = None if thrust_n is None else (thrust_n, torque_nm)

    # --- commands and stepping ----------------------------------------------------------------
    def command(self, delta_left_rad: float, delta_right_rad: float, voltage_v: float) -> None:
        """Apply elevon and motor-voltage commands (the servos clip and rate-limit them)."""
        # The XML mixer takes (dE, dA) of paper eq. 5-6; this is its exact inverse.
        self._elev.set_double_value(0.5 * (delta_left_rad + delta_right_rad))
        self._ail.set_double_value(0.5 * (delta_right_rad - delta_left_rad))
        self.voltage_v = min(max(voltage_v, 0.0), self.airframe.battery_voltage_v)

    def step(self) -> None:
        """Advance the physics by one step."""
        if self._held_thrust is None:
            va_mps = self._u_aero.get_double_value() * FT
            rho = self._rho.get_double_value() * SLUG_PER_FT3_TO_KGPM3
            self.omega_radps, self.thrust_n, self.torque_nm = step_rotor(
                self.omega_radps, self.voltage_v, va_mps, rho, self.dt_s, self.table,
                self.airframe.motor)
            if self.thrust_scale != 1.0:
                self.thrust_n *= self.thrust_scale
        else:
            self.thrust_n, self.torque_nm = self._held_thrust
        self._thrust.set_double_value(self.thrust_n)
        self._torque.set_double_value(self.torque_nm)
        if not self.fdm.run():
            raise PlantError("JSBSim run() failed")

    @property
    def time_s(self) -> float:
        return self._time.get_double_value()

    # --- outputs --------------------------------------------------------------------------------
    def _specific_force(self) -> np.ndarray:
        return np.array(self.imu_truth()[0])

    def imu_truth(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Ideal IMU: specific force (m/s^2, body FRD) and inertial body rates (rad/s).

        Specific force is the total non-gravitational force (aerodynamic + propulsive) over
        mass, what an accelerometer at the CG measures (-9.81 on z in level flight).
        """
        k = LBF / self._mass_kg
        return ((self._fx.get_double_value() * k, self._fy.get_double_value() * k,
                 self._fz.get_double_value() * k),
                (self._pi.get_double_value(), self._qi.get_double_value(),
                 self._ri.get_double_value()))

    def truth(self) -> TruthSample:
        """Everything a log or a test wants to know about the true state (not for control)."""
        accel, gyro = self.imu_truth()
        (u, v, w, p, q, r, phi, theta, psi, vt, alpha, beta, gamma, h, lat, lon, vn, ve, vd,
         left, right) = [n.get_double_value() for n in self._truth_nodes]
        return TruthSample(
            time_s=self.time_s, u_mps=u * FT, v_mps=v * FT, w_mps=w * FT,
            p_radps=p, q_radps=q, r_radps=r, phi_rad=phi, theta_rad=theta, psi_rad=psi,
            airspeed_mps=vt * FT, alpha_rad=alpha, beta_rad=beta, gamma_rad=gamma,
            altitude_m=h * FT, lat_deg=lat, lon_deg=lon,
            v_north_mps=vn * FT, v_east_mps=ve * FT, v_down_mps=vd * FT,
            delta_left_rad=left, delta_right_rad=right,
            voltage_v=self.voltage_v, omega_radps=self.omega_radps, thrust_n=self.thrust_n,
            specific_force_mps2=accel, gyro_radps=gyro, quaternion=_quat(phi, theta, psi),
        )


def _quat(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Attitude quaternion (w, x, y, z), NED to body, from the Euler angles (ZYX)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def _ned_to_body(phi: float, theta: float, psi: float) -> np.ndarray:
    """(3, 3) rotation of a NED vector into body axes (ZYX Euler angles)."""
    cf, sf, ct, st, cp, sp = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                              math.cos(psi), math.sin(psi))
    return np.array([[ct * cp, ct * sp, -st],
                     [sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct],
                     [cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct]])
