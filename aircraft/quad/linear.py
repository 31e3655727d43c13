"""The quadrotor's operating points and linear model as data (no simulator).

Where its flights start (:class:`QuadStart`), its hover and the linear subsystems of paper 002
section II-D measured there on the JSBSim model (:class:`HoverModel`, computed by
``aircraft.quad.hover`` at design time): the design artefact holds them, and the flight node reads
them back with nothing but numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class QuadStart:
    """Where the quadrotor's flights start: at rest on the floor (its CG ``rest_height_m`` above
    it), the battery charged to ``soc``."""

    rest_height_m: float
    soc: float


@dataclass(frozen=True)
class HoverTrim:
    """Hover on the JSBSim model: per motor (all four alike) and the battery; ``gravity_mps2``
    the specific force the accelerometer reads there (JSBSim's gravity less the Earth's rotation
    at the field: what the thrust holds)."""

    height_m: float
    rho_kgpm3: float
    gravity_mps2: float
    soc: float
    duty: float
    omega_radps: float
    motor_voltage_v: float
    motor_current_a: float
    battery_voltage_v: float
    battery_current_a: float
    thrust_per_motor_n: float


@dataclass(frozen=True)
class Subsystem:
    """x' = A x + B u, y = C x about hover (one of paper 002's section II-D subsystems)."""

    name: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray


@dataclass(frozen=True)
class HoverModel:
    """The hover trim, the rotor lag and the four linear subsystems, all measured on JSBSim.

    ``motor_time_constant_s`` is the time to 63 % of a ``motor_step`` (relative duty step) of
    the four motors from hover; ``subsystems`` holds the longitudinal, lateral, vertical and
    heading subsystems on the states of ``controller.quad.model``'s, with the rotor rows
    omega' = (omega_cmd - omega) / tau_m.
    """

    trim: HoverTrim
    motor_time_constant_s: float
    motor_step: float
    longitudinal: Subsystem
    lateral: Subsystem
    vertical: Subsystem
    heading: Subsystem

    @property
    def subsystems(self) -> tuple[Subsystem, ...]:
        return (self.longitudinal, self.lateral, self.vertical, self.heading)
