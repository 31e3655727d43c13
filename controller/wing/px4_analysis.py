"""Why the PX4-style roll loop cannot bank this wing: its linear analysis on the design's model.

On the lateral subsystem (v, p, r, phi; aileron) of each schedule point, the roll angle's
transfer function from the aileron phi/dA has a real right-half-plane zero (+0.37 to +0.72 1/s
from 12.5 to 25 m/s: the elevons' adverse yaw, Cn_dA = -0.00328, outweighs the book's
weathercock term, Cn_beta = -0.0004, itself of the unstable sign). A loop that holds phi with
the aileron alone moves a closed-loop pole towards that zero as its gain grows: past a small
gain the wing diverges in yaw (sideslip and yaw rate grow at about the zero's rate while the
wings are held level), and below it the loop's steady bank has the wrong sign (phi/dA changes
sign between high and low frequency). PX4's cascade (phi'_sp = e/FW_R_TC, p_sp, the rate PI
with feed-forward, ``controller.wing.px4_law``) has no sideslip or yaw-rate path to the
aileron, so no tuning of it escapes this; our law's state feedback uses v and r (K_dA,r = 6.6
rad per rad/s at 15 m/s), which is what stabilises the directional mode.

Design time (python-control for the zeros), for ``flightnode design --law px4`` and the tests.
"""

from __future__ import annotations

import math

import numpy as np

from common.units import G_MPS2
from controller.wing.design import Design, PointDesign
from controller.wing.px4_params import Px4Params

LATERAL = (1, 3, 5, 6)   # v, p, r, phi in the design's state (u, v, w, p, q, r, phi, theta)


def roll_zeros(point: PointDesign) -> np.ndarray:
    """The transmission zeros of phi/dA on the point's lateral subsystem (1/s)."""
    import control
    A, B = point.model.A, point.model.B
    lat = list(LATERAL)
    system = control.ss(A[np.ix_(lat, lat)], B[lat, 1:2], np.array([[0.0, 0.0, 0.0, 1.0]]), 0.0)
    zeros = np.asarray(control.zeros(system), dtype=complex)
    return zeros[np.abs(zeros) < 1e6]   # a zero at infinity comes back as a huge number


def px4_roll_loop(design: Design, point: PointDesign, p: Px4Params) -> tuple[np.ndarray, np.ndarray]:
    """(M, b): the lateral subsystem under PX4's roll cascade at the point's airspeed,
    x' = M x + b phi_sp, linearised about wings level: p_sp = (phi_sp - phi)/FW_R_TC - sin(theta)
    g cos(theta) phi / V (the turn coordination), tau = s^2 (FW_RR_P (p_sp - p) + I) + s FW_RR_FF
    p_sp, I' = FW_RR_I (p_sp - p), s = FW_AIRSPD_TRIM / V; dA = -tau * travel (PX4's positive
    roll torque lowers the left elevon and raises the right one); x = (v, p, r, phi, I), without
    I when FW_RR_I is 0."""
    A, B = point.model.A, point.model.B
    lat = list(LATERAL)
    trim = point.model.trim
    v = trim.airspeed_mps
    s = p.fw_airspd_trim_mps / v if p.fw_arsp_scale_en else 1.0
    theta = trim.theta_rad
    k_phi = 1.0 / p.fw_r_tc_s + math.sin(theta) * math.cos(theta) * G_MPS2 / v   # p_sp = -k_phi phi
    travel = design.params.elevon_max_rad
    M = np.zeros((5, 5))                       # x = (v, p, r, phi, I)
    M[:4, :4] = A[np.ix_(lat, lat)]
    tau = np.zeros(5)                          # tau = row . x
    tau[1] = -s * s * p.fw_rr_p                # -P p
    tau[3] = -(s * s * p.fw_rr_p + s * p.fw_rr_ff) * k_phi
    tau[4] = s * s
    M[:4] += np.outer(B[lat, 1], -travel * tau)
    M[4, 1], M[4, 3] = -p.fw_rr_i, -p.fw_rr_i * k_phi
    b = np.zeros(5)                            # phi_sp enters p_sp as +phi_sp / FW_R_TC
    b[:4] = -travel * B[lat, 1] * (s * s * p.fw_rr_p + s * p.fw_rr_ff) / p.fw_r_tc_s
    b[4] = p.fw_rr_i / p.fw_r_tc_s
    if p.fw_rr_i == 0.0:   # no integrator: its state is no state of the loop
        return M[:4, :4], b[:4]
    return M, b


def px4_roll_loop_poles(design: Design, point: PointDesign, p: Px4Params) -> np.ndarray:
    """Closed-loop poles (1/s) of :func:`px4_roll_loop`."""
    return np.linalg.eigvals(px4_roll_loop(design, point, p)[0])


def px4_steady_bank_per_asked(design: Design, point: PointDesign, p: Px4Params) -> float:
    """The steady bank of :func:`px4_roll_loop` per unit of asked bank (1 for a loop that
    tracks; negative: it banks the other way); meaningful when the loop is stable."""
    M, b = px4_roll_loop(design, point, p)
    return float(-np.linalg.solve(M, b)[3])


def roll_analysis(design: Design, p: Px4Params) -> list[dict]:
    """Per schedule point: its airspeed, the zeros of phi/dA, the open-loop lateral poles and
    those of PX4's roll cascade with ``p``, whether that loop is stable, and its steady bank
    per unit of asked bank."""
    out = []
    lat = list(LATERAL)
    for point in design.points:
        closed = px4_roll_loop_poles(design, point, p)
        out.append({"airspeed_mps": point.model.trim.airspeed_mps,
                    "roll_zeros": [[float(z.real), float(z.imag)] for z in roll_zeros(point)],
                    "open_loop": [[float(z.real), float(z.imag)]
                                  for z in np.linalg.eigvals(point.model.A[np.ix_(lat, lat)])],
                    "px4_closed_loop": [[float(z.real), float(z.imag)] for z in closed],
                    "px4_stable": bool(np.max(closed.real) < 0.0),
                    "px4_steady_bank_per_asked": px4_steady_bank_per_asked(design, point, p)})
    return out
