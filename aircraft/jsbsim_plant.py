"""The non-linear plant: a JSBSim aircraft driven by a vector of actuator commands.

One class per kind of airframe derives from :class:`JsbsimPlant`; the plant process and the
in-process harness (through ``sitl.world.World``) drive any of them the same way:
``apply(actuators)`` (physical units, in the airframe's channel order), ``advance(steps)``,
``imu_truth()`` and ``truth()``, the atmosphere (``set_wind``, ``set_turbulence``), and the start
of a flight at the airframe's starting point (``start_point``, ``start_flight``). JSBSim's feet,
pounds and slugs stay inside these classes: everything that leaves them is SI.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from aircraft.scenario import TURBULENCE_W20_KT, WorldSpec
from common.earth import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG
from common.units import M_PER_FT, MPS_PER_KT, N_PER_LBF, PA_PER_PSF

os.environ.setdefault("JSBSIM_DEBUG", "0")  # before the import: silences JSBSim's banner
import jsbsim  # noqa: E402

# JSBSim's MIL-F-8785C severity index of each named level (its milspec turbulence model)
_MILSPEC_SEVERITY = {"light": 3, "moderate": 4, "severe": 6}
_BASE_PATHS = (
    "forces/fbx-total-lbs", "forces/fby-total-lbs", "forces/fbz-total-lbs",
    "velocities/pi-rad_sec", "velocities/qi-rad_sec", "velocities/ri-rad_sec",
    "simulation/sim-time-sec", "attitude/phi-rad", "attitude/theta-rad", "attitude/psi-rad",
    "position/h-agl-ft", "aero/qbar-psf",
)


class PlantError(RuntimeError):
    """JSBSim refused the model or its state became non-physical."""


def new_fdm(folder: Path, model: str, dt_s: float) -> jsbsim.FGFDMExec:
    """Load the JSBSim aircraft ``folder/<model>.xml`` into a fresh executive stepping at ``dt_s``.

    JSBSim finds an aircraft as ``<root>/<aircraft path>/<model>/<model>.xml``, so the root is
    the folder's grandparent and the aircraft path its parent's name: any folder will do.
    """
    fdm = jsbsim.FGFDMExec(str(folder.parent.parent), None)
    fdm.set_aircraft_path(folder.parent.name)
    fdm.set_dt(dt_s)  # before load_model, else actuators and integrators keep 1/120 s
    if not fdm.load_model(model):
        raise PlantError(f"JSBSim could not load the aircraft {folder / model}.xml")
    return fdm


class JsbsimPlant:
    """JSBSim flying one airframe; commands are held between steps (zero-order hold, as a servo
    PWM and an ESC do). Subclasses add what their airframe is driven by and what it tells.

    Class attributes of a subclass: ``RECORD_COLUMNS``, the names of :meth:`record_row`.
    """

    RECORD_COLUMNS: tuple[str, ...] = ()

    def __init__(self, folder: Path, model: str, mass_kg: float, dt_s: float,
                 properties: Sequence[str] = ()) -> None:
        if not 1e-5 <= dt_s <= 0.02:
            raise ValueError(f"physics step {dt_s} s outside 10 µs … 20 ms")
        self.dt_s = dt_s
        self.fdm = new_fdm(folder, model, dt_s)
        self._mass_kg = mass_kg
        pm = self.fdm.get_property_manager()
        self._nodes: dict[str, Any] = {}
        for path in (*_BASE_PATHS, *properties):
            node = pm.get_node(path, False)
            if node is None:
                raise PlantError(f"property {path} missing from the JSBSim model")
            self._nodes[path] = node
        n = self._nodes
        self._fx, self._fy, self._fz = (n["forces/fbx-total-lbs"], n["forces/fby-total-lbs"],
                                        n["forces/fbz-total-lbs"])
        self._pi, self._qi, self._ri = (n["velocities/pi-rad_sec"], n["velocities/qi-rad_sec"],
                                        n["velocities/ri-rad_sec"])
        self._time = n["simulation/sim-time-sec"]
        self._qbar = n["aero/qbar-psf"]
        self._attitude_altitude_nodes = [n[p] for p in ("attitude/phi-rad", "attitude/theta-rad",
                                                        "attitude/psi-rad", "position/h-agl-ft")]

    def node(self, path: str) -> Any:
        """The cached property node of ``path`` (one given to the constructor)."""
        return self._nodes[path]

    # --- what a subclass provides ---------------------------------------------------------------
    @classmethod
    def start_point(cls, params: Any, airspeed_mps: float | None) -> Any:
        """The operating point flights start from (a scenario's deviations are taken from it):
        for a fixed wing its trim at ``airspeed_mps``; None asks for the airframe's default, and
        an airframe with no airspeed to start at (a multirotor starts at rest) refuses any other
        with an ``InputError``."""
        raise NotImplementedError

    def start_flight(self, start: Any, world: WorldSpec) -> None:
        """Put the aircraft at ``start`` moved by the world's initial deviation, at its altitude
        (None: the airframe's own start), in its steady wind (the turbulence is set apart, with
        its seed)."""
        raise NotImplementedError

    def apply(self, actuators: Sequence[float]) -> None:
        """Command the actuators (physical units, channel order) for the coming steps."""
        raise NotImplementedError

    def truth(self) -> Any:
        """The true state, SI, as a named tuple with at least the fields the plant process
        reads: time_s, airspeed_mps, altitude_m, lat_deg, lon_deg, v_north_mps, v_east_mps,
        v_down_mps, p_radps, q_radps, r_radps, quaternion, specific_force_mps2."""
        raise NotImplementedError

    def battery_truth(self) -> tuple[float, float] | None:
        """(terminal voltage V, current A) of the battery, what a power module measures; None
        for a plant whose battery is ideal (no model of its voltage: nothing to measure)."""
        return None

    @staticmethod
    def record_row(truth: Any) -> tuple:
        """The values of ``RECORD_COLUMNS`` in a truth sample."""
        raise NotImplementedError

    @property
    def thrust_scale(self) -> float:
        """Propulsion thrust over its model's (a model-error knob; 1 = the model)."""
        raise PlantError(f"{type(self).__name__} has no thrust scale")

    @thrust_scale.setter
    def thrust_scale(self, scale: float) -> None:
        raise PlantError(f"{type(self).__name__} has no thrust scale")

    def set_motor_thrust_scale(self, motor: int, scale: float) -> None:
        """Motor ``motor``'s (0-based, among the airframe's motors) thrust over its model's, from
        now on (a fault: a damaged propeller, a failing motor)."""
        raise PlantError(f"{type(self).__name__} has no motor {motor}")

    def sag_battery(self, volts: float) -> None:
        """The battery's voltage falls by ``volts`` from now on (a fault: a failing cell)."""
        raise PlantError(f"{type(self).__name__} has no battery to sag")

    # --- stepping -------------------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """``steps`` physics steps under the held commands (one call, the hot path)."""
        run = self.fdm.run
        for _ in range(steps):
            if not run():
                raise PlantError("JSBSim run() failed")

    @property
    def time_s(self) -> float:
        return self._time.get_double_value()

    # --- the start ------------------------------------------------------------------------------
    def _set_ic_state(self, u_mps: float, v_mps: float, w_mps: float, p_radps: float,
                      q_radps: float, r_radps: float, phi_rad: float, theta_rad: float,
                      psi_rad: float, altitude_m: float) -> None:
        """JSBSim's initial condition above the home field (body velocities over the ground)."""
        f = self.fdm
        f["ic/lat-geod-deg"] = HOME_LAT_DEG
        f["ic/long-gc-deg"] = HOME_LON_DEG
        f["ic/terrain-elevation-ft"] = HOME_ALT_M / M_PER_FT
        f["ic/h-agl-ft"] = altitude_m / M_PER_FT
        f["ic/u-fps"] = u_mps / M_PER_FT
        f["ic/v-fps"] = v_mps / M_PER_FT
        f["ic/w-fps"] = w_mps / M_PER_FT
        f["ic/p-rad_sec"] = p_radps
        f["ic/q-rad_sec"] = q_radps
        f["ic/r-rad_sec"] = r_radps
        f["ic/phi-rad"] = phi_rad
        f["ic/theta-rad"] = theta_rad
        f["ic/psi-true-rad"] = psi_rad

    # --- atmosphere -----------------------------------------------------------------------------
    def set_wind(self, north_mps: float, east_mps: float, down_mps: float) -> None:
        """A steady wind, NED, blowing towards the given direction."""
        self.fdm["atmosphere/wind-north-fps"] = north_mps / M_PER_FT
        self.fdm["atmosphere/wind-east-fps"] = east_mps / M_PER_FT
        self.fdm["atmosphere/wind-down-fps"] = down_mps / M_PER_FT

    def set_turbulence(self, level: str, seed: int) -> None:
        """Dryden turbulence (JSBSim turb-type 3, MIL-F-8785C) of a named severity
        (``aircraft.scenario.TURBULENCE_W20_KT``: the specification's low-altitude wind speeds
        at 20 ft of each severity)."""
        if level not in TURBULENCE_W20_KT:
            raise ValueError(f"turbulence level {level!r}: one of {', '.join(TURBULENCE_W20_KT)}")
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
        f["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = (
            TURBULENCE_W20_KT[level] * MPS_PER_KT / M_PER_FT)
        f["atmosphere/turbulence/milspec/severity"] = _MILSPEC_SEVERITY[level]

    # --- outputs --------------------------------------------------------------------------------
    def imu_truth(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Ideal IMU: specific force (m/s^2, body FRD) and inertial body rates (rad/s).

        Specific force is the total non-gravitational force (aerodynamic + propulsive) over
        mass, what an accelerometer at the CG measures (-9.81 on z in level flight).
        """
        k = N_PER_LBF / self._mass_kg
        return ((self._fx.get_double_value() * k, self._fy.get_double_value() * k,
                 self._fz.get_double_value() * k),
                (self._pi.get_double_value(), self._qi.get_double_value(),
                 self._ri.get_double_value()))

    def dynamic_pressure_pa(self) -> float:
        """1/2 rho V^2 of the air-relative velocity (wind and turbulence included): what a
        pitot-static probe's differential pressure reads, as PX4's JSBSim bridge takes it."""
        return self._qbar.get_double_value() * PA_PER_PSF

    def attitude_altitude(self) -> tuple[float, float, float, float]:
        """(phi, theta, psi, altitude_m): the part of :meth:`truth` the barometer and the
        magnetometer need, for the plant to sample them before the whole truth."""
        phi, theta, psi, h = self._attitude_altitude_nodes
        return (phi.get_double_value(), theta.get_double_value(), psi.get_double_value(),
                h.get_double_value() * M_PER_FT)
