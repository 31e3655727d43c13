"""Write the quadrotor's JSBSim propulsion system ``aircraft/quad/propulsion.xml``.

Usage: python -m aircraft.quad.propulsion_xml [--check]

Four identical motors make a long, regular file; it is generated so that the four are the same
by construction. The constants stay properties of ``quad.xml`` (read at run time, so a study may
change them); only the rotor hubs are written in as numbers, read from the thrust forces'
locations in ``quad.xml`` (the one place they are written), for the rotor drag's Omega x r term.
The operations are those of ``aircraft.quad.propulsion.step_propulsion``, in the same order, so
that both give the same numbers (tests/test_quad_model.py). ``--check`` exits 1 if the file is
not what ``quad.xml`` gives.
"""

from __future__ import annotations

import argparse
import sys

from aircraft.quad import params as qp
from common.generated import write_or_check
from aircraft.quad.params import N_MOTORS, QuadParams, load_quad_params

PROPULSION_FILE = "propulsion.xml"
RHO_SI_PER_SLUGFT3 = 515.378818  # kg/m3 per slug/ft3, as the wing's rotor.xml
MPS_PER_FPS = 0.3048


# --- a tiny writer for JSBSim function trees --------------------------------------------------
def P(name: str) -> str:
    return f"<property> {name} </property>"


def V(x: float) -> str:
    return f"<value> {x!r} </value>"


def op(name: str, *args: str) -> str:
    return f"<{name}> " + " ".join(args) + f" </{name}>"


def fn(name: str, body: str, comment: str = "", output: str | None = None) -> str:
    lines = []
    if comment:
        lines.append(f"    <!-- {comment} -->")
    lines.append(f'    <fcs_function name="{name}">')
    lines.append(f"      <function> {body} </function>")
    if output:
        lines.append(f"      <output> {output} </output>")
    lines.append("    </fcs_function>")
    return "\n".join(lines)


def m(n: int, leaf: str) -> str:
    """Property of motor n (1..4)."""
    return f"propulsion/motor{n}/{leaf}"


# Derived quantities (names used by the Python test too).
RHO = "propulsion/air/rho-kgpm3"
U, VV = "propulsion/air/u-mps", "propulsion/air/v-mps"
PA, QA, RA = "velocities/p-aero-rad_sec", "velocities/q-aero-rad_sec", "velocities/r-aero-rad_sec"
PI, QI = "velocities/pi-rad_sec", "velocities/qi-rad_sec"
CQ = "propulsion/rotor/torque-coeff"
AREA = "propulsion/rotor/disc-area-m2"
B = "propulsion/rotor/thrust-factor-n_per_radps2"
K = "propulsion/rotor/torque-factor-nm_per_radps2"
KE = "propulsion/motor/ke-vs_per_rad"
J = "propulsion/rotor/inertia-kgm2"
TAU_F = "propulsion/motor/friction-torque-nm"
DT = "propulsion/step-s"
MIN_STEP_S = 1e-9
L_DT = "propulsion/motor/inductance-per-step-ohm"
D = "propulsion/motor/step-impedance-ohm"
D_LOCK = "propulsion/motor/locked-step-impedance-ohm"
V1 = "propulsion/battery/terminal-voltage-pass1-v"
VT = "propulsion/battery/terminal-voltage-step-v"
IB = "propulsion/battery/current-a"
VTERM = "propulsion/battery/terminal-voltage-v"
YAW = "propulsion/yaw-moment-nm"
GX, GY = "propulsion/gyroscopic-roll-moment-nm", "propulsion/gyroscopic-pitch-moment-nm"


def _rotor_momentum() -> str:
    """J sum(spin x omega): the rotors' angular momentum along body z (N.m.s)."""
    return op("product", P(J), op("sum", *(op("product", P(qp.spin_property(n)), P(m(n, "omega-radps")))
                                          for n in range(1, N_MOTORS + 1))))


def _battery_pass(tag: str, member: str | None, v_name: str, comment: str) -> list[str]:
    """Sums over the motors in the set and the terminal voltage they give (implicit in V_t)."""
    dc = f"propulsion/battery/{tag}-sum-duty-c"
    dd = f"propulsion/battery/{tag}-sum-duty2"

    def member_of(n: int) -> str:  # pass 1: every motor with a duty
        return op("gt", P(m(n, "duty-norm")), V(0.0)) if member is None else P(m(n, member))

    out = [
        fn(dc, op("sum", *(op("product", member_of(n), P(m(n, "duty-norm")), P(m(n, "step-c-v")))
                           for n in range(1, N_MOTORS + 1))), comment),
        fn(dd, op("sum", *(op("product", member_of(n), P(m(n, "duty-norm")), P(m(n, "duty-norm")))
                           for n in range(1, N_MOTORS + 1)))),
        fn(v_name, op("quotient",
                      op("difference", P(qp.P_OCV),
                         op("product", P(qp.P_RB), op("quotient", P(dc), P(D)))),
                      op("sum", V(1.0), op("product", P(qp.P_RB), op("quotient", P(dd), P(D)))))),
    ]
    return out


def _motor_inputs(n: int) -> list[str]:
    return [
        fn(m(n, "duty-norm"),
           op("ifthen", op("gt", P(m(n, "duty-cmd-norm")), V(0.0)),
              op("min", P(m(n, "duty-cmd-norm")), V(1.0)), V(0.0)),
           f"motor{n}: duty clipped to 0..1 (NaN gives 0)"),
        fn(m(n, "aero-torque-old-nm"), op("product", P(K), P(m(n, "omega-radps")), P(m(n, "omega-radps")))),
        fn(m(n, "step-c-v"),
           op("sum",
              op("difference", op("product", P(L_DT), P(m(n, "current-a"))),
                 op("product", P(KE), P(m(n, "omega-radps")))),
              op("quotient", op("product", P(KE), P(DT), op("sum", P(TAU_F), P(m(n, "aero-torque-old-nm")))),
                 P(J)))),
    ]


def _motor_pass2(n: int) -> str:
    return fn(m(n, "in-pass2"),
              op("product", op("gt", P(m(n, "duty-norm")), V(0.0)),
                 op("gt", op("sum", op("product", P(m(n, "duty-norm")), P(V1)), P(m(n, "step-c-v"))), V(0.0))))


def _motor_step(n: int, pos: tuple[float, float, float]) -> list[str]:
    x, y, z = pos
    w = P(m(n, "omega-radps"))  # the old speed until omega-next-radps writes the new one
    duty, c, i_drv = P(m(n, "duty-norm")), P(m(n, "step-c-v")), P(m(n, "driven-current-a"))
    q_old, w_free = P(m(n, "aero-torque-old-nm")), P(m(n, "omega-free-radps"))
    driven_rate = op("difference", op("product", P(KE), i_drv), P(TAU_F), q_old)
    return [
        fn(m(n, "driven-current-a"), op("quotient", op("sum", op("product", duty, P(VT)), c), P(D)),
           f"motor{n}: the step (current, speed, torque on the rotor), then its forces"),
        fn(m(n, "driven"), op("product", P(m(n, "in-pass2")), op("gt", i_drv, V(0.0)))),
        fn(m(n, "omega-free-radps"),
           op("ifthen", P(m(n, "driven")),
              op("sum", w, op("quotient", op("product", P(DT), driven_rate), P(J))),
              op("difference", w, op("quotient", op("product", P(DT), op("sum", P(TAU_F), q_old)), P(J))))),
        fn(m(n, "torque-nm"),
           op("sum", op("quotient", op("product", P(J), op("difference", op("max", V(0.0), w_free), w)), P(DT)),
              q_old)),
        fn(m(n, "omega-next-radps"), op("max", V(0.0), w_free), output=m(n, "omega-radps")),
        fn(m(n, "current-next-a"),
           op("ifthen", op("gt", w_free, V(0.0)),
              op("ifthen", P(m(n, "driven")), i_drv, V(0.0)),
              op("max", V(0.0), op("quotient", op("sum", op("product", duty, P(VT)),
                                                  op("product", P(L_DT), P(m(n, "current-a")))),
                                   P(D_LOCK)))),
           output=m(n, "current-a")),
        fn(m(n, "voltage-v"), op("product", duty, P(VT))),
        fn(m(n, "reaction-torque-nm"), op("product", V(-1.0), P(qp.spin_property(n)), P(m(n, "torque-nm")))),
        # from here on omega-radps is the new speed
        fn(m(n, "thrust-n"), op("product", P(B), w, w, P(m(n, "thrust-scale")))),
        fn(m(n, "drag-x-n"), op("product", V(-1.0), P(qp.P_DRAG), w,
                                op("sum", P(U), op("product", V(z), P(QA)), op("product", V(-y), P(RA))))),
        fn(m(n, "drag-y-n"), op("product", V(-1.0), P(qp.P_DRAG), w,
                                op("sum", P(VV), op("product", V(x), P(RA)), op("product", V(-z), P(PA))))),
    ]


_HEADER = """<?xml version="1.0"?>
<!--
  GENERATED by python -m aircraft.quad.propulsion_xml from quad.xml: do not edit.

  The quadrotor's propulsion, one step per JSBSim frame (dt = simulation/dt, at least 1 ns): a 1S LiPo
  (open-circuit voltage V_oc(SoC), internal resistance R_b) feeding four brushed coreless DC
  motors through PWM (duty d_k, the average motor voltage d_k V_t), each driving a rotor.
  Its Python reference is aircraft.quad.propulsion.step_propulsion, with the same operations
  in the same order (tests/test_quad_model.py compares them step by step).

  Each motor, with i its current, w its speed (rad/s), Ke = Kt = 1/Kv (SI):
      L di/dt = d V_t - R i - Ke w
      J dw/dt = Kt i - Kt I0 - k w^2                   (J = propeller + armature)
  integrated by backward Euler, implicit in i and w together and explicit in the propeller's
  k w^2 (evaluated at the old speed). L/R is tens of microseconds, below the step: the implicit
  current is stable for any L and settles to the quasi-static i = (d V_t - Ke w)/R. Eliminating
  w1 gives the current as an affine function of the terminal voltage,
      i1 = (d V_t + c) / D,   D = L/dt + R + Ke Kt dt/J,
      c = (L/dt) i0 - Ke w0 + Ke dt (Kt I0 + k w0^2)/J,
  and the battery, V_t = V_oc - R_b sum(d_k i_k), is then solved in closed form with them:
      V_t = (V_oc - R_b sum(d c)/D) / (1 + R_b sum(d^2)/D)
  (implicit, so any R_b is stable). The driver is a single switch with a freewheeling diode:
  the current never reverses. A motor whose current would be <= 0 is off (pass 2 solves V_t
  again without the motors pass 1 found off; a motor still <= 0 after it gets i = 0) and
  coasts, J dw/dt = -Kt I0 - k w^2. The speed never goes below 0; a rotor held at rest by
  friction carries the locked current (d V_t + (L/dt) i0)/(L/dt + R). The torque the motor
  put on its rotor over the step is J (w1 - w0)/dt + k w0^2 (= Kt i1 - Kt I0 when driven);
  its stator takes the opposite, -spin-sign x torque about body z. Battery current
  sum(d_k i_k), state of charge SoC - dt I_b / (3600 C).

  Forces at each hub, at the new speed: thrust b w^2 (b = Ct rho A r^2), and the rotor drag
  of [MS09] eq. 1, -lambda1 w V_perp, with V_perp the in-plane air-relative velocity of the
  hub: (u + q z - r y, v + r x - p z) from the air-relative body velocity and rates (so wind
  and turbulence reach the rotors). Gyroscopic moment of the rotors: -Omega x (0, 0, J sum(s w)).
  Units SI, in every property name; JSBSim's ft/s and slug/ft3 are converted where read.
-->
<system name="quad-propulsion">
  <!-- Inputs (set from Python) and the rotor states; the battery state is in quad.xml. -->
{inputs}

  <channel name="quad-propulsion">
"""


def render(params: QuadParams) -> str:
    inputs = []
    for n in range(1, N_MOTORS + 1):
        inputs += [f'  <property value="0.0"> {m(n, "duty-cmd-norm")} </property>',
                   f'  <property value="0.0"> {m(n, "omega-radps")} </property>',
                   f'  <property value="0.0"> {m(n, "current-a")} </property>',
                   # a study's or a fault's: the rotor's thrust over its model's (1: the model)
                   f'  <property value="1.0"> {m(n, "thrust-scale")} </property>']
    body: list[str] = []
    body += [
        fn(RHO, op("product", P("atmosphere/rho-slugs_ft3"), V(RHO_SI_PER_SLUGFT3)),
           "What the rotors see, SI: air density, air-relative velocity of the CG and body rates"),
        fn(U, op("product", P("velocities/u-aero-fps"), V(MPS_PER_FPS))),
        fn(VV, op("product", P("velocities/v-aero-fps"), V(MPS_PER_FPS))),
        fn(CQ, op("product", P(qp.P_CT), op("sqrt", op("product", P(qp.P_CT), V(0.5)))),
           "Rotor [MW]: Cq = Ct sqrt(Ct/2), A = pi r^2, b = Ct rho A r^2, k = Cq rho A r^3"),
        fn(AREA, op("product", V(3.141592653589793), P(qp.P_ROTOR_RADIUS), P(qp.P_ROTOR_RADIUS))),
        fn(B, op("product", P(qp.P_CT), P(RHO), P(AREA), P(qp.P_ROTOR_RADIUS), P(qp.P_ROTOR_RADIUS))),
        fn(K, op("product", P(CQ), P(RHO), P(AREA), P(qp.P_ROTOR_RADIUS), P(qp.P_ROTOR_RADIUS),
                 P(qp.P_ROTOR_RADIUS))),
        fn(KE, op("quotient", V(qp.RPM_PER_RADPS), P(qp.P_KV)), "Motor: Ke = Kt = 1/Kv, Kv in rad/s/V"),
        fn(J, op("sum", P(qp.P_PROP_INERTIA), P(qp.P_ARMATURE))),
        fn(TAU_F, op("product", P(KE), P(qp.P_I0))),
        fn(DT, op("max", P("simulation/dt"), V(MIN_STEP_S)),
           "Step: simulation/dt; a frame with dt = 0 (run_ic, a paused simulation) advances 1 ns, a hold"),
        fn(L_DT, op("quotient", P(qp.P_L), P(DT)), "Step constants: L/dt, D, and D for a rotor at rest"),
        fn(D, op("sum", P(L_DT), P(qp.P_R), op("quotient", op("product", P(KE), P(KE), P(DT)), P(J)))),
        fn(D_LOCK, op("sum", P(L_DT), P(qp.P_R))),
    ]
    for n in range(1, N_MOTORS + 1):
        body += _motor_inputs(n)
    body += _battery_pass("pass1", None, V1, "Battery, pass 1: every motor with a duty")
    for n in range(1, N_MOTORS + 1):
        body.append(_motor_pass2(n))
    body += _battery_pass("pass2", "in-pass2", VT, "Battery, pass 2: without the motors pass 1 found off")
    for n, pos in enumerate(params.rotor_positions_m, start=1):
        body += _motor_step(n, pos)
    body += [
        fn(IB, op("sum", *(op("product", P(m(n, "duty-norm")), P(m(n, "current-a")))
                           for n in range(1, N_MOTORS + 1))),
           "Battery: current, terminal voltage, state of charge"),
        fn(VTERM, op("difference", P(qp.P_OCV), op("product", P(qp.P_RB), P(IB)))),
        fn("propulsion/battery/soc-next-norm",
           op("max", V(0.0), op("difference", P(qp.P_SOC),
                                op("quotient", op("product", P(DT), P(IB)),
                                   op("product", V(3600.0), P(qp.P_CAPACITY))))),
           output=qp.P_SOC),
        fn(YAW, op("sum", *(P(m(n, "reaction-torque-nm")) for n in range(1, N_MOTORS + 1))),
           "Moments on the airframe: the stators' reactions about body z, the rotors' gyroscopic moment"),
        fn(GX, op("product", V(-1.0), P(QI), _rotor_momentum())),
        fn(GY, op("product", P(PI), _rotor_momentum())),
    ]
    text = _HEADER.replace("{inputs}", "\n".join(inputs))
    return text + "\n".join(body) + "\n  </channel>\n</system>\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="propulsion_xml", description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="exit 1 if the file is out of date")
    args = p.parse_args(argv)
    params = load_quad_params(check_hover=False)
    return write_or_check(params.folder / PROPULSION_FILE, render(params), args.check,
                          "python -m aircraft.quad.propulsion_xml")


if __name__ == "__main__":
    sys.exit(main())
