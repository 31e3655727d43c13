"""The quadrotor's physical parameters, its rotor map and allocation, and its linear subsystems.

Frames: body axes FRD (x forward, y right, z down), world NED. Rotors in PX4's quad-X channel
order (``HIL_ACTUATOR_CONTROLS`` controls[0..3]): 0 front-right CCW, 1 rear-left CCW,
2 front-left CW, 3 rear-right CW. Spin signs follow ``aircraft.quad``: +1 clockwise seen from
above, -1 counter-clockwise.

Per rotor i at hub r_i = (x_i, y_i, h) from the centre of mass, spinning at omega_i (rad/s):

* thrust ``b omega_i^2`` along -z (paper 002 eq. 1, its coefficient ``a``);
* reaction torque about body z ``-s_i (k omega_i^2 + J_r d(omega_i)/dt)`` (eq. 2 and 8, its
  ``b``; a CCW rotor, s_i = -1, yaws the body nose-right, +z in FRD);
* rotor drag ``-lambda1 omega_i V_perp(A_i)``, the in-plane air-relative velocity of the hub
  (eq. 1, the "H-force"), so that the accelerometer reads a_x = -f1 u (eq. 16-17).

The motors are brushed DC motors driven by their voltage: in steady state the rotor's
aerodynamic torque and the friction Kt I0 balance the motor torque Kt i, with Kt = 1/Kv and
i = (V - omega / Kv) / R, so ``V = omega / Kv + R (I0 + Kv k omega^2)`` (the steady map); about a
speed, the rotor follows the voltage's steady speed with the first-order lag ``tau_m`` (for a
motor of rotor inertia J_r, 1/tau_m = (1/(Kv^2 R) + 2 k omega) / J_r: ``motor_time_constant_s``).

The linear subsystems of paper 002 section II-D (eq. 19-22) are written for this model with the
f coefficients either computed from the parameters in closed form (:func:`paper_002_coefficients`)
or read off the JSBSim model's own linearisation at hover (:func:`coefficients_from_hover`, of
``aircraft.quad.hover``: what the flight design uses); the X layout and the voltage drive change
two of them, see ``docs/quad-control.md``. :func:`model_params` fills the parameter set from the
airframe's file and that hover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from aircraft.quad.linear import HoverModel
from aircraft.quad.linear import Subsystem as LinearSubsystem
from aircraft.quad.params import CHANNEL_NAMES, RPM_PER_RADPS, QuadModelError, QuadParams
from common.units import G_MPS2

N_ROTORS = 4
ROTOR_NAMES = CHANNEL_NAMES
"""PX4 quad-X channel order: HIL_ACTUATOR_CONTROLS controls[0..3]."""
PX4_SPIN_SIGNS = (-1.0, -1.0, 1.0, 1.0)
"""+1 CW seen from above, -1 CCW: PX4's 0 FR CCW, 1 RL CCW, 2 FL CW, 3 RR CW."""
_ROTOR_QUADRANTS = ((1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0))   # sign of (x, y)

PAPER_002_COEFFICIENTS = (0.25, 0.76, -9.8, 0.34, 12.74)
"""Paper 002 section IV: (f1, f2, f3, f4, f5) of its quadrotor, for comparison."""


@dataclass(frozen=True)
class QuadModelParams:
    """The physical parameters the designs are made from; SI units (defaults: Parrot Mambo).

    The integrator fills it from the JSBSim model (``aircraft.quad``): mass, inertia, arm, rotor
    height, b, k, lambda1 and the motor constants are in its parameter file; ``motor_time_constant_s``
    should be the time constant measured (or linearised) at hover on that model, electrical and
    battery effects included.
    """

    mass_kg: float = 0.063
    ixx_kgm2: float = 5.82857e-5
    iyy_kgm2: float = 7.16914e-5
    izz_kgm2: float = 1.0e-4
    arm_m: float = 0.0624                       # centre to each hub, the hubs at +-45 deg
    rotor_height_m: float = -0.015876           # body z of the hubs (FRD: negative = above the CG)
    thrust_coeff_n_per_radps2: float = 4.72e-8  # b: thrust = b omega^2
    torque_coeff_nm_per_radps2: float = 1.14e-10  # k: aerodynamic torque = k omega^2
    rotor_drag_kg_per_rad: float = 2.2e-6       # lambda1: in-plane force = -lambda1 omega V_perp
    motor_time_constant_s: float = 0.05         # tau_m: rotor speed after the voltage's steady speed
    rotor_inertia_kgm2: float = 1.06e-7         # J_r: spinning inertia of one rotor (yaw reaction)
    motor_kv_radps_per_v: float = 13000.0 / RPM_PER_RADPS
    motor_resistance_ohm: float = 0.75
    motor_no_load_current_a: float = 0.25
    battery_resistance_ohm: float = 0.175       # internal resistance (the sag under load)
    spin_signs: tuple[float, float, float, float] = PX4_SPIN_SIGNS
    gravity_mps2: float = G_MPS2
    # the f coefficients measured on the JSBSim model at hover (``coefficients_from_hover``):
    # when given, every linear subsystem is the model's; None: in closed form from the above
    identified: Paper002Coefficients | None = None

    def __post_init__(self) -> None:
        positive = ("mass_kg", "ixx_kgm2", "iyy_kgm2", "izz_kgm2", "arm_m", "thrust_coeff_n_per_radps2",
                    "torque_coeff_nm_per_radps2", "rotor_drag_kg_per_rad", "motor_time_constant_s",
                    "motor_kv_radps_per_v", "motor_resistance_ohm", "gravity_mps2")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("spin_signs", "identified"):
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise QuadModelError(f"quad parameter {f.name} = {value!r}: a finite number is needed")
            if f.name in positive and value <= 0.0:
                raise QuadModelError(f"quad parameter {f.name} = {value!r}: must be > 0")
            if f.name not in positive and f.name != "rotor_height_m" and value < 0.0:
                raise QuadModelError(f"quad parameter {f.name} = {value!r}: must be >= 0")
        spins = tuple(float(s) for s in self.spin_signs)
        if len(spins) != N_ROTORS or any(s not in (-1.0, 1.0) for s in spins) or sum(spins) != 0.0:
            raise QuadModelError(f"spin signs {self.spin_signs!r}: four of +-1, two each way")
        # an X quad's diagonal pairs spin the same way, or yaw and roll/pitch are not separable
        if spins[0] != spins[1] or spins[2] != spins[3]:
            raise QuadModelError(f"spin signs {self.spin_signs!r}: the diagonal pairs (0, 1) and "
                                 "(2, 3) of the quad-X order must spin the same way")

    # --- geometry ---------------------------------------------------------------------------
    @property
    def hub_offset_m(self) -> float:
        """|x_i| = |y_i| = arm cos 45 deg: the lever of each rotor about the roll and pitch axes."""
        return self.arm_m * math.sqrt(0.5)

    @property
    def rotor_positions_m(self) -> tuple[tuple[float, float, float], ...]:
        """(x, y, z) of each hub in body axes, channel order."""
        a = self.hub_offset_m
        return tuple((sx * a, sy * a, self.rotor_height_m) for sx, sy in _ROTOR_QUADRANTS)

    @property
    def inertia_kgm2(self) -> tuple[float, float, float]:
        return (self.ixx_kgm2, self.iyy_kgm2, self.izz_kgm2)

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_mps2

    # --- rotor map --------------------------------------------------------------------------
    @property
    def hover_omega_radps(self) -> float:
        """omega_bar = sqrt(m g / (4 b)) (paper 002 section II-B)."""
        return math.sqrt(self.weight_n / (N_ROTORS * self.thrust_coeff_n_per_radps2))

    def thrust_n(self, omega_radps: float) -> float:
        return self.thrust_coeff_n_per_radps2 * omega_radps * omega_radps

    def omega_for_thrust_radps(self, thrust_n: float) -> float:
        """sqrt(T / b); 0 for T <= 0 (a rotor pushes only one way)."""
        return math.sqrt(thrust_n / self.thrust_coeff_n_per_radps2) if thrust_n > 0.0 else 0.0

    def steady_current_a(self, omega_radps: float) -> float:
        """i = I0 + Kv k omega^2: the motor torque Kt i balances friction and k omega^2."""
        return self.motor_no_load_current_a + (self.motor_kv_radps_per_v * self.torque_coeff_nm_per_radps2
                                               * omega_radps * omega_radps)

    def steady_voltage_v(self, omega_radps: float) -> float:
        """The motor voltage that holds ``omega_radps``: omega/Kv + R i (0 V for a stopped rotor:
        below R I0 friction holds it)."""
        if omega_radps <= 0.0:
            return 0.0
        return (omega_radps / self.motor_kv_radps_per_v
                + self.motor_resistance_ohm * self.steady_current_a(omega_radps))

    def steady_omega_radps(self, voltage_v: float, series_resistance_ohm: float = 0.0) -> float:
        """The steady speed at motor voltage ``voltage_v`` (the inverse of ``steady_voltage_v``):
        the positive root of R Kv k w^2 + w/Kv + R I0 - V = 0, with R the motor's plus
        ``series_resistance_ohm``; 0 when the voltage cannot overcome friction."""
        r = self.motor_resistance_ohm + series_resistance_ohm
        a = r * self.motor_kv_radps_per_v * self.torque_coeff_nm_per_radps2
        b = 1.0 / self.motor_kv_radps_per_v
        c = r * self.motor_no_load_current_a - voltage_v
        if c >= 0.0:
            return 0.0
        return 2.0 * (-c) / (b + math.sqrt(b * b - 4.0 * a * c))   # the stable form of the root

    def full_duty_omega_radps(self, open_circuit_v: float) -> float:
        """Speed of all four rotors at full duty from a battery of open-circuit voltage
        ``open_circuit_v``: each motor sees V_oc - R_b 4 i, i.e. a series resistance 4 R_b."""
        return self.steady_omega_radps(open_circuit_v, N_ROTORS * self.battery_resistance_ohm)

    def max_total_thrust_n(self, open_circuit_v: float) -> float:
        """4 b omega_max^2 at full duty (paper 001 section 3.5's F_max, from the motors)."""
        w = self.full_duty_omega_radps(open_circuit_v)
        return N_ROTORS * self.thrust_coeff_n_per_radps2 * w * w

    def open_circuit_voltage_v(self, terminal_v: float, battery_current_a: float) -> float:
        """V_oc = V_t + R_b I: the battery's voltage unloaded, from the terminal voltage the
        node measures and the current it draws (``battery_current_a`` of the last command)."""
        return terminal_v + self.battery_resistance_ohm * battery_current_a

    def hover_voltage_v(self) -> float:
        return self.steady_voltage_v(self.hover_omega_radps)

    # --- time constant helper ---------------------------------------------------------------
    def linearised_time_constant_s(self, omega_radps: float | None = None,
                                   series_resistance_ohm: float = 0.0) -> float:
        """J_r / (1/(Kv^2 R) + 2 k omega): the DC motor + rotor lag about ``omega_radps``
        (hover by default), inductance neglected. A check of ``motor_time_constant_s``, which the
        integrator measures on the JSBSim model."""
        if self.rotor_inertia_kgm2 <= 0.0:
            raise QuadModelError("rotor inertia 0: no time constant to compute")
        w = self.hover_omega_radps if omega_radps is None else omega_radps
        r = self.motor_resistance_ohm + series_resistance_ohm
        damping = 1.0 / (self.motor_kv_radps_per_v ** 2 * r) + 2.0 * self.torque_coeff_nm_per_radps2 * w
        return self.rotor_inertia_kgm2 / damping


def check_hover(params: QuadModelParams, open_circuit_v: float) -> float:
    """Thrust-to-weight at full duty; raises ``QuadModelError`` when the airframe cannot lift."""
    ratio = params.max_total_thrust_n(open_circuit_v) / params.weight_n
    if not ratio > 1.0:
        raise QuadModelError(f"full duty on a {open_circuit_v:.2f} V battery gives {ratio:.2f} of the "
                             "weight: the airframe cannot hover")
    return ratio


# --- allocation -----------------------------------------------------------------------------
def allocation_matrix(params: QuadModelParams) -> np.ndarray:
    """(4, 4): (T, L, M, N_aero) = A (T_0 … T_3) for the rotor thrusts T_i in channel order.

    T total thrust (N, along -z), L, M the roll and pitch moments of the thrusts (N m, body x and
    y: L_i = -y_i T_i, M_i = x_i T_i), N_aero the yaw moment of the rotors' aerodynamic torques
    (N_i = -s_i (k / b) T_i).
    """
    kb = params.torque_coeff_nm_per_radps2 / params.thrust_coeff_n_per_radps2
    A = np.zeros((4, N_ROTORS))
    for i, ((x, y, _), s) in enumerate(zip(params.rotor_positions_m, params.spin_signs)):
        A[:, i] = (1.0, -y, x, -s * kb)
    return A


def mixer_matrix(params: QuadModelParams) -> np.ndarray:
    """(4, 4): the inverse of ``allocation_matrix``, rotor thrusts from (T, L, M, N_aero)."""
    return np.linalg.inv(allocation_matrix(params))


# --- paper 002 section II-D -----------------------------------------------------------------
@dataclass(frozen=True)
class Paper002Coefficients:
    """f1 … f5 of paper 002 (eq. 19-22) for this model, with the yaw and vertical ones.

    With omega_bar the hover speed, h the hubs' body z, a = arm cos 45 deg and the differential
    speeds of the X layout omega_q = (front sum - rear sum)/2, omega_p = (left sum - right sum)/2,
    omega_r = (CCW sum - CW sum)/2, omega_z = sum - 4 omega_bar:

    * f1 = 4 lambda1 omega_bar / m (1/s): rotor drag per unit mass, u' = -f1 u - g theta;
    * f2 = -4 lambda1 omega_bar h / I_yy (1/(m s)): the drag acting at the hubs, above the CG,
      pitches the nose up with forward speed (the paper's 4 mu1' omega_bar / I with mu1 = 0);
    * f3 = 4 lambda1 omega_bar h^2 / I_yy (1/s): the same drag as a pitch-rate damping;
    * f4 = 4 b omega_bar a / I_yy (1/s): pitch acceleration per rad/s of omega_q;
    * f5 = 1 / tau_m (1/s): the voltage-driven rotor's lag (the paper's torque-driven 2 k
      omega_bar / J_r is the aerodynamic damping alone; the back-EMF adds 1/(Kv^2 R));
    * roll: f2, f3, f4 with I_xx; yaw: f_r = 4 lambda1 omega_bar arm^2 / I_zz (drag damping of
      the yaw rate), yaw per omega_r 4 k omega_bar / I_zz, rotor-inertia feed 2 J_r / I_zz;
      vertical: w' per omega_z -2 b omega_bar / m.
    """

    f1_per_s: float
    f2_pitch_per_m_s: float
    f3_pitch_per_s: float
    f4_pitch_per_s: float
    f5_per_s: float
    f2_roll_per_m_s: float
    f3_roll_per_s: float
    f4_roll_per_s: float
    yaw_damping_per_s: float
    yaw_per_speed_per_s: float
    yaw_rotor_inertia_ratio: float   # 2 J_r / I_zz (dimensionless)
    vertical_per_speed_mps2_per_radps: float
    hover_omega_radps: float
    paper: tuple[float, float, float, float, float] = field(default=PAPER_002_COEFFICIENTS)

    def as_paper_tuple(self) -> tuple[float, float, float, float, float]:
        """(f1, f2, f3, f4, f5) with the pitch axis (the paper's longitudinal subsystem)."""
        return (self.f1_per_s, self.f2_pitch_per_m_s, self.f3_pitch_per_s, self.f4_pitch_per_s, self.f5_per_s)

    def table(self) -> list[tuple[str, float, float, str]]:
        """(name, ours, paper's, how) for printing beside the paper's values."""
        how = ("4 lambda1 omega_bar / m", "-4 lambda1 omega_bar h / Iyy (rotor drag at the hubs)",
               "4 lambda1 omega_bar h^2 / Iyy (mu terms of the paper not modelled)",
               "4 b omega_bar (arm cos45) / Iyy, omega_q = (front - rear)/2", "1 / tau_m (voltage drive)")
        return [(f"f{i + 1}", ours, paper, text)
                for i, (ours, paper, text) in enumerate(zip(self.as_paper_tuple(), self.paper, how))]


def paper_002_coefficients(params: QuadModelParams) -> Paper002Coefficients:
    """f1 … f5 and their yaw and vertical companions: those measured on the model
    (``params.identified``) when there are, else from the physical parameters in closed form."""
    if params.identified is not None:
        return params.identified
    return closed_form_coefficients(params)


def closed_form_coefficients(params: QuadModelParams) -> Paper002Coefficients:
    """f1 … f5 and their yaw and vertical companions from the physical parameters."""
    w = params.hover_omega_radps
    drag = 4.0 * params.rotor_drag_kg_per_rad * w          # N s/m: total in-plane drag per m/s
    h = params.rotor_height_m
    a = params.hub_offset_m
    b, k = params.thrust_coeff_n_per_radps2, params.torque_coeff_nm_per_radps2
    return Paper002Coefficients(
        f1_per_s=drag / params.mass_kg,
        f2_pitch_per_m_s=-drag * h / params.iyy_kgm2,
        f3_pitch_per_s=drag * h * h / params.iyy_kgm2,
        f4_pitch_per_s=4.0 * b * w * a / params.iyy_kgm2,
        f5_per_s=1.0 / params.motor_time_constant_s,
        f2_roll_per_m_s=-drag * h / params.ixx_kgm2,
        f3_roll_per_s=drag * h * h / params.ixx_kgm2,
        f4_roll_per_s=4.0 * b * w * a / params.ixx_kgm2,
        yaw_damping_per_s=drag * params.arm_m ** 2 / params.izz_kgm2,
        yaw_per_speed_per_s=4.0 * k * w / params.izz_kgm2,
        yaw_rotor_inertia_ratio=2.0 * params.rotor_inertia_kgm2 / params.izz_kgm2,
        vertical_per_speed_mps2_per_radps=-2.0 * b * w / params.mass_kg,
        hover_omega_radps=w)


def speed_per_moment(params: QuadModelParams) -> tuple[float, float, float]:
    """(omega_p, omega_q, omega_r) per N m of steady (L, M, N_aero) at hover: 1/(4 b omega_bar a)
    for roll and pitch, 1/(4 k omega_bar) for yaw (the inverse of the f4 I and yaw rows)."""
    w = params.hover_omega_radps
    lever = 4.0 * params.thrust_coeff_n_per_radps2 * w * params.hub_offset_m
    return (1.0 / lever, 1.0 / lever, 1.0 / (4.0 * params.torque_coeff_nm_per_radps2 * w))


def longitudinal_subsystem(params: QuadModelParams) -> LinearSubsystem:
    """Eq. 19-22: x = (u, theta, q, omega_q), u = omega_q_cmd, y = (a_x, g_y).

    u' = -f1 (u + h q) - g theta; theta' = q; q' = f2 u - f3 q + f4 omega_q;
    omega_q' = f5 (omega_q_cmd - omega_q); a_x = -f1 (u + h q), g_y = q. The h q terms (the hub's
    velocity from the pitch rate, 0.4 % of f1 per rad/s here) are what the paper's lambda2' = 0
    removes.
    """
    f = paper_002_coefficients(params)
    g, h = params.gravity_mps2, params.rotor_height_m
    A = np.array([[-f.f1_per_s, -g, -f.f1_per_s * h, 0.0],
                  [0.0, 0.0, 1.0, 0.0],
                  [f.f2_pitch_per_m_s, 0.0, -f.f3_pitch_per_s, f.f4_pitch_per_s],
                  [0.0, 0.0, 0.0, -f.f5_per_s]])
    B = np.array([[0.0], [0.0], [0.0], [f.f5_per_s]])
    C = np.array([[-f.f1_per_s, 0.0, -f.f1_per_s * h, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return LinearSubsystem("longitudinal", ("u", "theta", "q", "omega_q"), ("omega_q_cmd",),
                           ("a_x", "g_y"), A, B, C)


def lateral_subsystem(params: QuadModelParams) -> LinearSubsystem:
    """The lateral twin: x = (v, phi, p, omega_p), y = (a_y, g_x).

    v' = -f1 (v - h p) + g phi; phi' = p; p' = -f2 v - f3 p + f4 omega_p (I_xx);
    a_y = -f1 (v - h p). The sign changes are the paper's "sign-reversing coordinate changes".
    """
    f = paper_002_coefficients(params)
    g, h = params.gravity_mps2, params.rotor_height_m
    A = np.array([[-f.f1_per_s, g, f.f1_per_s * h, 0.0],
                  [0.0, 0.0, 1.0, 0.0],
                  [-f.f2_roll_per_m_s, 0.0, -f.f3_roll_per_s, f.f4_roll_per_s],
                  [0.0, 0.0, 0.0, -f.f5_per_s]])
    B = np.array([[0.0], [0.0], [0.0], [f.f5_per_s]])
    C = np.array([[-f.f1_per_s, 0.0, f.f1_per_s * h, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return LinearSubsystem("lateral", ("v", "phi", "p", "omega_p"), ("omega_p_cmd",),
                           ("a_y", "g_x"), A, B, C)


def vertical_subsystem(params: QuadModelParams) -> LinearSubsystem:
    """x = (w, omega_z), y = a_z + g: w' = -(2 b omega_bar / m) omega_z, a_z = -g + w' (no
    axial drag in this model)."""
    f = paper_002_coefficients(params)
    c = f.vertical_per_speed_mps2_per_radps
    A = np.array([[0.0, c], [0.0, -f.f5_per_s]])
    B = np.array([[0.0], [f.f5_per_s]])
    C = np.array([[0.0, c]])
    return LinearSubsystem("vertical", ("w", "omega_z"), ("omega_z_cmd",), ("a_z_plus_g",), A, B, C)


def heading_subsystem(params: QuadModelParams) -> LinearSubsystem:
    """x = (psi, r, omega_r), y = g_z.

    r' = -f_r r + (4 k omega_bar / I_zz) omega_r + (2 J_r / I_zz) omega_r': the rotors' aerodynamic
    torque, and the reaction of the torque that accelerates them (the paper's J_r terms), with
    omega_r' = f5 (omega_r_cmd - omega_r).
    """
    f = paper_002_coefficients(params)
    f5, c_in = f.f5_per_s, f.yaw_rotor_inertia_ratio
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -f.yaw_damping_per_s, f.yaw_per_speed_per_s - c_in * f5],
                  [0.0, 0.0, -f5]])
    B = np.array([[0.0], [c_in * f5], [f5]])
    C = np.array([[0.0, 1.0, 0.0]])
    return LinearSubsystem("heading", ("psi", "r", "omega_r"), ("omega_r_cmd",), ("g_z",), A, B, C)


def linear_subsystems(params: QuadModelParams) -> dict[str, LinearSubsystem]:
    """The four subsystems of paper 002 section II-D for this model."""
    return {s.name: s for s in (longitudinal_subsystem(params), lateral_subsystem(params),
                                vertical_subsystem(params), heading_subsystem(params))}


def coefficients_from_longitudinal(A: np.ndarray) -> tuple[float, float, float, float, float]:
    """(f1 … f5) read off a linearised longitudinal matrix on (u, theta, q, omega_q) in the form of
    :func:`longitudinal_subsystem` (e.g. the JSBSim model's own linearisation, with omega_q as
    defined there): f1 = -A[0, 0], f2 = A[2, 0], f3 = -A[2, 2], f4 = A[2, 3], f5 = -A[3, 3]."""
    A = np.asarray(A, dtype=float)
    if A.shape != (4, 4):
        raise QuadModelError(f"longitudinal matrix of shape {A.shape}: (4, 4) on (u, theta, q, omega_q) "
                             "needed")
    return (float(-A[0, 0]), float(A[2, 0]), float(-A[2, 2]), float(A[2, 3]), float(-A[3, 3]))


def coefficients_from_hover(model: HoverModel, params: QuadModelParams) -> Paper002Coefficients:
    """The f coefficients read off the JSBSim model's own subsystems at hover
    (``aircraft.quad.hover``): f1 = -du'/du, f2 = dq'/du, f3 = -dq'/dq, f4 = dq'/d(omega_q) on the
    longitudinal subsystem, their roll twins on the lateral one (f2 = -dp'/dv), the yaw damping
    and authority on the heading one (the rotor-inertia feed 2 J_r / I_zz from the parameters),
    the vertical authority dw'/d(omega_z), f5 = 1 / tau_m from the measured rotor lag."""
    lon, lat, head, vert = model.longitudinal.A, model.lateral.A, model.heading.A, model.vertical.A
    f5 = 1.0 / model.motor_time_constant_s
    c_in = 2.0 * params.rotor_inertia_kgm2 / params.izz_kgm2
    return Paper002Coefficients(
        f1_per_s=float(-lon[0, 0]), f2_pitch_per_m_s=float(lon[2, 0]), f3_pitch_per_s=float(-lon[2, 2]),
        f4_pitch_per_s=float(lon[2, 3]), f5_per_s=f5, f2_roll_per_m_s=float(-lat[2, 0]),
        f3_roll_per_s=float(-lat[2, 2]), f4_roll_per_s=float(lat[2, 3]),
        yaw_damping_per_s=float(-head[1, 1]), yaw_per_speed_per_s=float(head[1, 2] + c_in * f5),
        yaw_rotor_inertia_ratio=c_in, vertical_per_speed_mps2_per_radps=float(vert[0, 1]),
        hover_omega_radps=model.trim.omega_radps)


def model_params(airframe: QuadParams, hover: HoverModel) -> QuadModelParams:
    """The parameter set of the airframe's file (``aircraft.quad.params``) in the hover measured
    on its JSBSim model: b and k at the air density there, the gravity the thrust holds there,
    the rotor lag measured there, and the f coefficients read off the model's subsystems there
    (``identified``)."""
    rho = hover.trim.rho_kgpm3
    x, y, z = airframe.rotor_positions_m[0]
    physical = QuadModelParams(
        mass_kg=airframe.mass_kg, ixx_kgm2=airframe.ixx_kgm2, iyy_kgm2=airframe.iyy_kgm2,
        izz_kgm2=airframe.izz_kgm2, arm_m=math.hypot(x, y), rotor_height_m=z,
        thrust_coeff_n_per_radps2=airframe.thrust_factor(rho),
        torque_coeff_nm_per_radps2=airframe.torque_factor(rho),
        rotor_drag_kg_per_rad=airframe.rotor_drag_coeff,
        motor_time_constant_s=hover.motor_time_constant_s,
        rotor_inertia_kgm2=airframe.rotor_inertia_kgm2, motor_kv_radps_per_v=airframe.kv_radps_per_v,
        motor_resistance_ohm=airframe.resistance_ohm, motor_no_load_current_a=airframe.no_load_current_a,
        battery_resistance_ohm=airframe.battery_resistance_ohm, spin_signs=airframe.spin_signs,
        gravity_mps2=hover.trim.gravity_mps2)
    return replace(physical, identified=coefficients_from_hover(hover, physical))
