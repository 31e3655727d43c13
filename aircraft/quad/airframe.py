"""Registration of the quadrotor (the Parrot Mambo, X layout: papers 001 and 002's airframe).

:func:`quadrotor` registers any folder holding a quad-X airframe of this kind (``<name>.xml``
with the battery, motors and rotors of ``quad.xml`` and its generated ``propulsion.xml``): a
variant (another motor, another battery) is a copy of this folder with its own numbers and an
``airframe.py`` of two lines, ``AIRFRAME = quadrotor(folder)``. Its parameters are checked when it
is registered: a motor that cannot hover or a battery that cannot lift it is refused there.
"""

from __future__ import annotations

from pathlib import Path

from aircraft.quad.params import CHANNEL_NAMES, CHANNEL_SPIN, N_MOTORS, load_quad_params
from aircraft.registry import AirframeDescription, Channel

MAV_TYPE_QUADROTOR = 2


def quadrotor(folder: Path) -> AirframeDescription:
    """The quadrotor in ``folder``: four motors on HIL_ACTUATOR_CONTROLS 0..3 in PX4's quad-X
    order, each the duty V_i / V_batt (0..1, failsafe 0 V), the plant of ``aircraft.quad.plant``,
    the scenarios of ``aircraft.quad.scenarios`` and the flight stack of ``controller.quad``
    (papers 001 and 002); indoors, with motion capture, by default."""
    folder = Path(folder).resolve()
    params = load_quad_params(folder / f"{folder.name}.xml")
    return AirframeDescription(
        name=folder.name, folder=folder, mav_type=MAV_TYPE_QUADROTOR, params=params,
        channels=tuple(
            Channel(f"duty_{n + 1}", "1", n, 0.0, 1.0, 0.0, 1.0,
                    f"motor {n + 1}, {CHANNEL_NAMES[n]} {CHANNEL_SPIN[n]}: V_{n + 1} / V_batt",
                    throttle=True)
            for n in range(N_MOTORS)),
        plant="aircraft.quad.plant:QuadPlant",
        scenarios="aircraft.quad.scenarios:SCENARIOS",
        stack="controller.quad.stack:STACK",
        description="quadrotor, X layout, four brushed motors on a 1S battery",
        position_source="mocap",
    )


AIRFRAME = quadrotor(Path(__file__).parent)
