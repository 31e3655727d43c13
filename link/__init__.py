"""The MAVLink contract shared by the plant (``sitl``) and the flight node (``controller``).

MAVLink 2, PX4's simulator API: HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION from the plant,
HEARTBEAT then HIL_ACTUATOR_CONTROLS from the node, in lockstep over TCP; the node's
ground-station link over UDP.  Depends on pymavlink and the standard library only.

* :mod:`link.mav` - MAVLink objects and the hardened receive parser (:class:`FrameParser`)
* :mod:`link.codec` - hand-written pack/decode of the two lockstep messages (pymavlink's bytes)
* :mod:`link.hil` - the HIL messages as frozen SI-unit dataclasses, pack/decode/validate
* :mod:`link.transport` - bounded-wait TCP (lockstep) and UDP (GCS) sockets
* :mod:`link.tlog` - .tlog telemetry log writer
"""

from .hil import (
    LEFT_ELEVON,
    MOTOR,
    N_CONTROLS,
    QUAD_MOTORS,
    QUAD_RANGES,
    RIGHT_ELEVON,
    WING_RANGES,
    ActuatorCommand,
    GpsFix,
    ImuSample,
    TruthState,
    decode_hil_gps,
    decode_hil_sensor,
    decode_hil_state_quaternion,
    pack_actuator_controls,
    pack_heartbeat,
    pack_hil_gps,
    pack_hil_sensor,
    pack_hil_state_quaternion,
    pack_truth_state,
    validate_actuator_controls,
)
from .mav import FrameParser, LinkStats, MAVLink, MAVLinkMessage, new_mavlink, pack_message
from .tlog import TlogWriter
from .transport import (
    Endpoint,
    HilConnection,
    HilServer,
    LinkError,
    LinkTimeout,
    PeerClosed,
    UdpEndpoint,
    connect_with_retry,
    parse_endpoint,
)

__all__ = [
    "LEFT_ELEVON",
    "MOTOR",
    "N_CONTROLS",
    "QUAD_MOTORS",
    "QUAD_RANGES",
    "RIGHT_ELEVON",
    "WING_RANGES",
    "ActuatorCommand",
    "Endpoint",
    "FrameParser",
    "GpsFix",
    "HilConnection",
    "HilServer",
    "ImuSample",
    "LinkError",
    "LinkStats",
    "LinkTimeout",
    "MAVLink",
    "MAVLinkMessage",
    "PeerClosed",
    "TlogWriter",
    "TruthState",
    "UdpEndpoint",
    "connect_with_retry",
    "decode_hil_gps",
    "decode_hil_sensor",
    "decode_hil_state_quaternion",
    "new_mavlink",
    "pack_actuator_controls",
    "pack_heartbeat",
    "pack_hil_gps",
    "pack_hil_sensor",
    "pack_hil_state_quaternion",
    "pack_message",
    "pack_truth_state",
    "parse_endpoint",
    "validate_actuator_controls",
]
