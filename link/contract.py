"""The MAVLink contract between the plant process and the flight node, written once.

PX4's simulator API over MAVLink 2. The plant listens on TCP (127.0.0.1:4560 by default); the
node connects and says HEARTBEAT first. Then, every IMU tick (250 Hz by default, physics at
1 kHz), the plant sends HIL_SENSOR (#107) with ``time_usec`` = simulated time and honest
``fields_updated`` bits (accelerometer: specific force in body FRD, -9.81 m/s^2 on z at rest;
gyroscope: body rates; magnetometer and barometer at their own rates; never a differential
pressure: the airframes have no pitot), HIL_GPS (#113) at 10 Hz and HIL_STATE_QUATERNION (#115),
the truth, for logs and tests only; where the world has them, ATT_POS_MOCAP (#138) from a
motion-capture system at 100 Hz (instead of HIL_GPS: indoors) and BATTERY_STATUS (#147), the
battery's terminal voltage and current as the airframe's power module measures them, at 50 Hz;
each of these belongs to the state of the tick whose HIL_SENSOR it follows. The node answers each HIL_SENSOR with one
HIL_ACTUATOR_CONTROLS (#93) for that ``time_usec``: ``mode`` bit 128 = armed, ``flags`` bit 1 =
lockstep. The plant steps only when the answer has come; every wait is bounded. A normal end of
run is a HEARTBEAT from the plant in MAV_STATE_POWEROFF.

Channel semantics of HIL_ACTUATOR_CONTROLS.controls (the spec says only "-1 .. 1, channel
assignment depends on the simulated hardware"): each airframe registers its actuator channels
(``aircraft.registry.Channel``): ``controls[channel.index] = physical value / channel.scale``,
within the channel's range over its scale. The wing: ``controls[0]`` left elevon and
``controls[1]`` right elevon, deflection over maximum deflection (-1..1, trailing edge down
positive), ``controls[2]`` motor voltage over battery voltage (0..1). Unused channels are 0.
Disarmed (mode bit 128 clear): every channel at its failsafe value (0 V, neutral surfaces). A
command that is not finite or out of range must not reach the plant: the plant counts it and
holds the last good command.

Standard library only (the numbers are pymavlink's, checked by tests/test_link.py), so that
the command line can name them without loading a MAVLink dialect.
"""

from __future__ import annotations

# --- message ids
MSG_ID_HEARTBEAT = 0
MSG_ID_HIL_ACTUATOR_CONTROLS = 93
MSG_ID_HIL_SENSOR = 107
MSG_ID_HIL_GPS = 113
MSG_ID_HIL_STATE_QUATERNION = 115
MSG_ID_ATT_POS_MOCAP = 138
MSG_ID_BATTERY_STATUS = 147

# --- HIL_SENSOR fields_updated (HIL_SENSOR_UPDATED_FLAGS)
UPDATED_ACCEL = 0b111
UPDATED_GYRO = 0b111000
UPDATED_MAG = 0b111000000
UPDATED_ABS_PRESSURE = 1 << 9
UPDATED_DIFF_PRESSURE = 1 << 10
UPDATED_PRESSURE_ALT = 1 << 11
UPDATED_TEMPERATURE = 1 << 12
UPDATED_RESET = 1 << 31
"""'full reset of attitude/position/velocities/etc was performed in sim'"""
IMU_ONLY = UPDATED_ACCEL | UPDATED_GYRO
"""fields_updated of a tick without barometer or magnetometer."""

# --- HEARTBEAT and HIL_ACTUATOR_CONTROLS bits and states
MAV_MODE_FLAG_HIL_ENABLED = 32
MAV_MODE_FLAG_SAFETY_ARMED = 128
ARMED_MODE = MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_HIL_ENABLED
HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP = 1
MAV_AUTOPILOT_GENERIC = 0
MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GENERIC = 0
MAV_BATTERY_FUNCTION_ALL = 1
MAV_BATTERY_TYPE_LIPO = 1
MAV_STATE_ACTIVE = 4
MAV_STATE_POWEROFF = 7
"""The plant's last HEARTBEAT: the run is over (not a crash)."""

N_CONTROLS = 16
CONTROL_TOLERANCE = 1e-6
"""A channel this close outside its range is clamped into it, not refused."""

# --- who is who
PLANT_SYSTEM_ID = 1
PLANT_COMPONENT_ID = 51
"""MAVLink 'user 27': the simulator, not the autopilot."""
NODE_SYSTEM_ID = 1
NODE_COMPONENT_ID = 1
"""MAV_COMP_ID_AUTOPILOT1: what a ground station looks for."""

# --- exit codes of the flightnode processes and commands
EXIT_OK = 0
EXIT_FAILED = 1
"""The process failed on its own (the plant's model, the node's controller), or a flown
scenario failed one of its claims."""
EXIT_USAGE = 2
"""Bad input: an option, an airframe, a scenario, an address, an infeasible flight condition."""
EXIT_LINK_FAILURE = 3
"""The peer went silent or away (the plant then applied its failsafe), or a MAVLink flight could
not be flown to its end."""
