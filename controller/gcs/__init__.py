"""The ground-station link of a flight node: what QGroundControl, MAVProxy, MAVSDK or a script
see and do (docs/gcs.md). Written once for every airframe; what depends on the airframe comes
from its flight stack's :class:`~controller.gcs.profile.GcsProfile`.

``bridge`` (the node's end) starts ``process`` (the link's own process), which holds ``link``
(sockets, clients, shedding), ``telemetry``, ``commander`` (modes, arming, failsafes),
``missions`` and the parameter protocol (``params``) with its re-designs; ``messages`` is what
the two processes say to each other, ``px4`` PX4's encodings and numbers.
"""
