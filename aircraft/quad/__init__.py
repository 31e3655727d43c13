"""The quadrotor airframe: Parrot Mambo, X layout (JSBSim model ``quad.xml``).

``params`` reads and checks its parameters (the XML is their only source) and gives the steady
states (hover, full duty); ``propulsion`` is the Python reference of the JSBSim propulsion
system ``propulsion.xml``, which ``propulsion_xml`` generates; ``model`` loads the JSBSim model
and names its properties; ``plant`` is the core's plant of it, ``hover`` its hover and linear
model measured on JSBSim (``linear`` their data), ``scenarios`` its scenarios, ``airframe`` its
registration; ``figures`` prints the figures of docs/quad-model.md.
"""

from aircraft.quad.params import (
    CHANNEL_NAMES,
    CHANNEL_SPIN,
    BatteryCannotLiftError,
    MotorCannotHoverError,
    QuadModelError,
    QuadParameterError,
    QuadParams,
    SteadyState,
    full_duty,
    hover,
    load_quad_params,
    steady_omega,
)
from aircraft.quad.propulsion import AirInput, PropulsionOutput, PropulsionState, step_propulsion

__all__ = [
    "CHANNEL_NAMES", "CHANNEL_SPIN", "AirInput", "BatteryCannotLiftError", "MotorCannotHoverError",
    "PropulsionOutput", "PropulsionState", "QuadModelError", "QuadParameterError", "QuadParams",
    "SteadyState", "full_duty", "hover", "load_quad_params", "steady_omega", "step_propulsion",
]
