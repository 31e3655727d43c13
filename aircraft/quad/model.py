"""Load the quadrotor's JSBSim model and name its propulsion properties.

Only what a plant needs to drive the model: a loaded executive at the physics step, the
property names (SI, units in the names; motorN is channel N-1 of PX4's quad-X order), and
reading or writing the propulsion state. Flight set-up, sensors and the lockstep belong to the
plant (the wing's is ``aircraft.plant``).

Starting a flight: put the propulsion state (rotor speeds, currents, charge) and the duties in
*before* ``run_ic``. JSBSim integrates in its first step the forces that ``run_ic`` evaluated (and
keeps them in its multistep integrators' history); rotors set after ``run_ic`` would begin the
flight with one step of free fall, an error of -g dt / 2 = -4.9 mm/s that stays in the vertical
speed. ``run_ic`` runs the propulsion with dt = 0, which it treats as a hold (1 ns).
Air density: the thrust uses JSBSim's, so a hover duty is only a hover duty at the density it
was computed for (``aircraft.quad.params.hover``).
"""

from __future__ import annotations

from aircraft.jsbsim_plant import jsbsim, new_fdm
from aircraft.quad.params import N_MOTORS, P_SOC, QUAD_FOLDER
from aircraft.quad.propulsion import PropulsionState

MODEL_NAME = "quad"


def motor_property(n: int, leaf: str) -> str:
    """``propulsion/motor<n>/<leaf>``, n = 1..4 (channel n-1)."""
    return f"propulsion/motor{n}/{leaf}"


MOTORS = range(1, N_MOTORS + 1)
DUTY_CMD = tuple(motor_property(n, "duty-cmd-norm") for n in MOTORS)  # input, 0..1
DUTY = tuple(motor_property(n, "duty-norm") for n in MOTORS)          # as applied (clipped)
VOLTAGE = tuple(motor_property(n, "voltage-v") for n in MOTORS)
CURRENT = tuple(motor_property(n, "current-a") for n in MOTORS)
OMEGA = tuple(motor_property(n, "omega-radps") for n in MOTORS)
THRUST = tuple(motor_property(n, "thrust-n") for n in MOTORS)
TORQUE = tuple(motor_property(n, "torque-nm") for n in MOTORS)
REACTION = tuple(motor_property(n, "reaction-torque-nm") for n in MOTORS)
DRAG_X = tuple(motor_property(n, "drag-x-n") for n in MOTORS)
DRAG_Y = tuple(motor_property(n, "drag-y-n") for n in MOTORS)
BATTERY_VOLTAGE = "propulsion/battery/terminal-voltage-v"
BATTERY_OPEN_CIRCUIT_VOLTAGE = "propulsion/battery/open-circuit-voltage-v"
BATTERY_CURRENT = "propulsion/battery/current-a"
BATTERY_SOC = P_SOC


def new_quad_fdm(dt_s: float = 0.001) -> jsbsim.FGFDMExec:
    """A JSBSim executive with the quadrotor loaded, stepping at ``dt_s`` (set before loading,
    else integrators keep 1/120 s)."""
    return new_fdm(QUAD_FOLDER, MODEL_NAME, dt_s)


def set_propulsion_state(fdm: jsbsim.FGFDMExec, state: PropulsionState) -> None:
    """Put the rotors' speeds and currents and the battery's charge into the model (before
    ``run_ic`` when starting a flight, see the module's note)."""
    for n in range(N_MOTORS):
        fdm[OMEGA[n]] = state.omega_radps[n]
        fdm[CURRENT[n]] = state.current_a[n]
    fdm[BATTERY_SOC] = state.soc


def propulsion_state(fdm: jsbsim.FGFDMExec) -> PropulsionState:
    """The model's propulsion state."""
    return PropulsionState(tuple(fdm[p] for p in OMEGA), tuple(fdm[p] for p in CURRENT),  # type: ignore[arg-type]
                           fdm[BATTERY_SOC])


def set_duties(fdm: jsbsim.FGFDMExec, duties) -> None:
    """Duty commands V_i / V_batt, channel order (PX4 quad-X)."""
    for prop, d in zip(DUTY_CMD, duties, strict=True):
        fdm[prop] = d
