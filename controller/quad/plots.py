"""The figures of a quadrotor flight (``flightnode fly --plot``), like the papers'.

The responses against their references (paper 001 Figs. 3.10, 3.11 and 4.5: the height, the
east position (its y), the roll; paper 002 Fig. 7: the body velocity u and theta), the thrust
about the weight with its limits (paper 001's acceleration panel), the four motor voltages and
speeds in channel order with the battery, and the estimation errors (position, velocity, tilt;
paper 002's velocity from the accelerometer beside the truth).
"""

from __future__ import annotations

import math

import numpy as np

_MOTOR_LABELS = ("1 front-right CCW", "2 rear-left CCW", "3 front-left CW", "4 rear-right CW")


def plot(log, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = log["t_s"]
    deg = 180.0 / math.pi
    small = dict(fontsize=8)
    velocity = log.scenario.claims == "velocity"
    fig, ax = plt.subplots(4, 2, figsize=(14, 15), sharex=True)
    fig.suptitle(f"{log.scenario.name}: {log.scenario.description}\n"
                 f"{log.law} law, {log.observer} estimator", fontsize=10)

    a = ax[0, 0]
    a.plot(t, -log["down_m"], label="height (CG above the floor)")
    a.plot(t, -log["down_ref_m"], "--", label="height ref")
    a.plot(t, -log["down_est_m"], ":", label="height est")
    a.set_title("height (m)")
    a.legend(**small)

    a = ax[0, 1]
    if velocity:
        a.plot(t, log["u"], label="u (true)")
        a.plot(t, log["u_ref"], "--", label="u ref = -g theta_r / f1")
        a.plot(t, log["u_drag_est"], ":", label="u est, rotor-drag observer")
        a.set_title("body velocity u (m/s), paper 002 Fig. 7")
    else:
        a.plot(t, log["east_m"], label="east (paper 001's y)")
        a.plot(t, log["east_ref_m"], "--", label="east ref")
        a.plot(t, log["north_m"], label="north")
        a.plot(t, log["north_ref_m"], "--", label="north ref")
        a.set_title("horizontal position (m)")
    a.legend(**small)

    a = ax[1, 0]
    a.plot(t, log["phi"] * deg, label="phi")
    a.plot(t, log["theta"] * deg, label="theta")
    if np.any(np.isfinite(log["phi_ref"])):
        a.plot(t, log["phi_ref"] * deg, "--", label="phi ref (outer loop)")
        a.plot(t, log["theta_ref"] * deg, "--", label="theta ref (outer loop)")
    a.plot(t, log["psi"] * deg, label="psi")
    a.set_title("attitude (deg)")
    a.legend(ncol=3, **small)

    a = ax[1, 1]
    a.plot(t, log["altitude_force_n"], label="u = thrust - weight (paper 001)")
    limited = log["altitude_saturation"] != 0
    a.plot(t[limited], log["altitude_force_n"][limited], ".", markersize=2, label="at a limit")
    a.plot(t, log["vd_mps"], label="vertical speed down (m/s)")
    a.set_title("altitude loop: thrust about the weight (N), vertical speed")
    a.legend(**small)

    a = ax[2, 0]
    for n in range(1, 5):
        a.plot(t, log[f"voltage_{n}_v"], label=f"V{_MOTOR_LABELS[n - 1]}")
    a.plot(t, log["battery_v"], "k--", label="battery (terminal)")
    a.set_title("motor voltages (V), channel order")
    a.legend(ncol=2, **small)

    a = ax[2, 1]
    for n in range(1, 5):
        a.plot(t, log[f"omega_{n}_radps"], label=f"omega {_MOTOR_LABELS[n - 1]}")
    a.set_title("rotor speeds (rad/s)")
    a.legend(ncol=2, **small)

    a = ax[3, 0]
    if np.any(log["position_valid"] > 0.5):   # else no position source: the horizontal drifts
        a.plot(t, log["north_est_m"] - log["north_m"], label="north")
        a.plot(t, log["east_est_m"] - log["east_m"], label="east")
    a.plot(t, log["down_est_m"] - log["down_m"], label="down")
    a.plot(t, log["u_est"] - log["u"], label="u (m/s)")
    a.plot(t, log["v_est"] - log["v"], label="v (m/s)")
    a.set_title("estimation errors: position (m), body velocity (m/s)")
    a.set_xlabel("t (s)")
    a.legend(ncol=3, **small)

    a = ax[3, 1]
    wrap = lambda x: np.angle(np.exp(1j * x)) * deg   # noqa: E731
    a.plot(t, wrap(log["phi_est"] - log["phi"]), label=f"phi ({log.observer})")
    a.plot(t, wrap(log["theta_est"] - log["theta"]), label=f"theta ({log.observer})")
    a.plot(t, wrap(log["theta_est_shadow"] - log["theta"]), ":", label=f"theta ({log.shadow}, shadow)")
    a.plot(t, wrap(log["theta_angle_est"] - log["theta"]), "--", label="theta (eq. 33 observer)")
    a.plot(t, wrap(log["theta_drag_est"] - log["theta"]), "-.", label="theta (rotor-drag observer)")
    a.set_title("attitude estimation errors (deg)")
    a.set_xlabel("t (s)")
    a.legend(ncol=2, **small)

    for a in ax.flat:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
