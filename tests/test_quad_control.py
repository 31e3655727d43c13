"""The quadrotor's laws and observers (controller.quad, observer.quad): designs against
hand-checkable values, the closed loops on the linear models (motor lag, one sample of delay),
paper 001's altitude step and y-z steps and paper 002's velocity step on a small non-linear
6-DoF model written here, the estimators on noisy IMU data of known motions, and the rejection
of non-finite samples."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from common.discrete import zoh
from controller.quad.design import (
    AltitudePD, AxisPoles, PositionPD, QuadDesignError, QuadDesignOptions, TraditionalGains,
    augment_delay,
)
from controller.quad.synthesis import (
    altitude_thrust_limits_n, analyse_cascade, analyse_velocity_scheme, axis_law_command,
    axis_law_next, build_quad_design, design_attitude_axis, design_summary, ideal_cascade_step,
    linear_map, paper_roll_loop_ideal_poles, paper_roll_pd_on_real_axis, revisited_slow_loop,
    simulate, slow_step, step_metrics, traditional_slow_loop,
)
from controller.quad.law import (
    AxisLoop, Mixer, PositionCascadeLaw, PositionReference, VelocityLaw, VelocityReference,
)
from controller.quad.model import (
    PAPER_002_COEFFICIENTS, QuadModelError, QuadModelParams, allocation_matrix,
    coefficients_from_longitudinal, heading_subsystem, lateral_subsystem, longitudinal_subsystem,
    mixer_matrix, paper_002_coefficients, speed_per_moment, vertical_subsystem,
)
from common.frames import attitude_quaternion as quat_from_euler
from observer.quad import (
    GPS, AngleObserver, AngleObserverGains, _quat_step, MahonyAttitudeEstimator, MahonyGains,
    PositionVelocityFilter, QuadEstimate, QuadEstimator, RestCalibration, RotorDragObserver,
    quat_to_dcm, quat_to_euler,
)
from observer.quad_synthesis import design_position_filter, design_rotor_drag_observer

G = 9.80665
DT = 0.004
THETA_R = math.radians(-1.5)     # paper 002 Fig. 7


@pytest.fixture(scope="module")
def params() -> QuadModelParams:
    return QuadModelParams()


@pytest.fixture(scope="module")
def design(params):
    return build_quad_design(params)


# =============================================================================================
# A small non-linear 6-DoF quadrotor for the tests (not the project's JSBSim plant)
# =============================================================================================
class RigidQuad:
    """Rigid body; per rotor thrust b w^2 and rotor drag -lambda1 w V_perp at its hub; reaction
    torques -s (k w^2 + J_r w'); each rotor lags the steady speed of its voltage (duty x the
    terminal voltage) by tau; a battery of open-circuit voltage V_oc and resistance R_b."""

    def __init__(self, params, open_circuit_v=3.8, tau=None, euler=(0.0, 0.0, 0.0)):
        self.p = params
        self.tau = params.motor_time_constant_s if tau is None else tau
        w = params.hover_omega_radps
        self.x = [0.0] * 6 + list(quat_from_euler(*euler)) + [0.0] * 3 + [w] * 4
        self.v_oc = open_circuit_v
        self.duty = [0.0] * 4
        self.terminal_v = open_circuit_v
        self._f = (0.0, 0.0, -G)

    def _terminal(self, om):
        p = self.p
        r, rb, kv = p.motor_resistance_ohm, p.battery_resistance_ohm, p.motor_kv_radps_per_v
        d = self.duty
        s2 = sum(x * x for x in d)
        s1 = sum(x * w for x, w in zip(d, om)) / kv
        return (self.v_oc + rb * s1 / r) / (1.0 + rb * s2 / r)   # V_t = V_oc - R_b sum d_i i_i

    def hover_duty(self):
        v = self.p.hover_voltage_v()
        self.duty = [0.5] * 4
        for _ in range(50):
            self.duty = [v / self._terminal([self.p.hover_omega_radps] * 4)] * 4
        return self.duty[0]

    def deriv(self, x):
        p = self.p
        vn, ve, vd = x[3:6]
        qw, qx, qy, qz = x[6:10]
        wx, wy, wz = x[10:13]
        om = x[13:17]
        R = quat_to_dcm((qw, qx, qy, qz))
        ub = R[0][0] * vn + R[1][0] * ve + R[2][0] * vd
        vb = R[0][1] * vn + R[1][1] * ve + R[2][1] * vd
        vt = self._terminal(om)
        b, k, lam, jr = (p.thrust_coeff_n_per_radps2, p.torque_coeff_nm_per_radps2, p.rotor_drag_kg_per_rad,
                         p.rotor_inertia_kgm2)
        F = [0.0, 0.0, 0.0]
        M = [0.0, 0.0, 0.0]
        dom = []
        for i, ((hx, hy, hz), s) in enumerate(zip(p.rotor_positions_m, p.spin_signs)):
            o = om[i]
            do = (p.steady_omega_radps(self.duty[i] * vt) - o) / self.tau
            dom.append(do)
            fx = -lam * o * (ub + wy * hz - wz * hy)
            fy = -lam * o * (vb + wz * hx - wx * hz)
            fz = -b * o * o
            F = [F[0] + fx, F[1] + fy, F[2] + fz]
            M = [M[0] + hy * fz - hz * fy, M[1] + hz * fx - hx * fz,
                 M[2] + hx * fy - hy * fx - s * (k * o * o + jr * do)]
        m = p.mass_kg
        ix, iy, iz = p.ixx_kgm2, p.iyy_kgm2, p.izz_kgm2
        self._f, self.terminal_v = (F[0] / m, F[1] / m, F[2] / m), vt
        return [vn, ve, vd,
                (R[0][0] * F[0] + R[0][1] * F[1] + R[0][2] * F[2]) / m,
                (R[1][0] * F[0] + R[1][1] * F[1] + R[1][2] * F[2]) / m,
                (R[2][0] * F[0] + R[2][1] * F[1] + R[2][2] * F[2]) / m + p.gravity_mps2,
                0.5 * (-qx * wx - qy * wy - qz * wz), 0.5 * (qw * wx + qy * wz - qz * wy),
                0.5 * (qw * wy - qx * wz + qz * wx), 0.5 * (qw * wz + qx * wy - qy * wx),
                (M[0] - (iz - iy) * wy * wz) / ix, (M[1] - (ix - iz) * wz * wx) / iy,
                (M[2] - (iy - ix) * wx * wy) / iz, *dom]

    def step(self, dt):
        x = self.x
        k1 = self.deriv(x)
        k2 = self.deriv([a + 0.5 * dt * b for a, b in zip(x, k1)])
        k3 = self.deriv([a + 0.5 * dt * b for a, b in zip(x, k2)])
        k4 = self.deriv([a + dt * b for a, b in zip(x, k3)])
        x = [a + dt / 6.0 * (b + 2.0 * c + 2.0 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
        n = math.sqrt(sum(v * v for v in x[6:10]))
        x[6:10] = [v / n for v in x[6:10]]
        self.x = x

    def imu(self):
        """Exact (specific force, body rates) now."""
        self.deriv(self.x)
        return list(self._f), list(self.x[10:13])

    def truth(self) -> QuadEstimate:
        x = self.x
        R = quat_to_dcm(x[6:10])
        vn, ve, vd = x[3:6]
        body = [R[0][j] * vn + R[1][j] * ve + R[2][j] * vd for j in range(3)]
        return QuadEstimate(*x[0:6], *body, *quat_to_euler(x[6:10]), *x[10:13], (0.0, 0.0, 0.0), True)

    @property
    def u_mps(self):
        return body_u(self.x)


def body_u(x):
    """The body-axis forward velocity of a RigidQuad state."""
    R = quat_to_dcm(x[6:10])
    return R[0][0] * x[3] + R[1][0] * x[4] + R[2][0] * x[5]


def fly(plant, law_fn, duration_s, delay=1, substeps=4):
    """The law at 250 Hz; its command applied one sample later (``delay`` 1) or at once; physics
    by RK4 at 1 kHz. Returns [(t, state, command)]."""
    pending = [plant.hover_duty()] * 4
    log = []
    for k in range(int(round(duration_s / DT))):
        t = k * DT
        cmd = law_fn(t, plant)
        if delay:
            plant.duty, pending = pending, list(cmd.duty)
        else:
            plant.duty = list(cmd.duty)
        log.append((t, list(plant.x), cmd))
        for _ in range(substeps):
            plant.step(DT / substeps)
    return log


class NoisyImu:
    """White noise over the sample band (density x sqrt(rate / 2), as sitl.sensors) and biases of
    the size a start-up calibration leaves (0.01 m/s^2, 0.05 deg/s)."""

    def __init__(self, seed=0, accel_bias=(0.01, -0.01, 0.01),
                 gyro_bias=(math.radians(0.05), math.radians(-0.05), math.radians(0.03))):
        self.rng = np.random.default_rng(seed)
        self.sa = 400e-6 * G * math.sqrt(125.0)
        self.sg = math.radians(0.005) * math.sqrt(125.0)
        self.ba, self.bg = accel_bias, gyro_bias

    def sample(self, f, w):
        n = self.rng.standard_normal(6)
        return ([f[i] + self.ba[i] + self.sa * n[i] for i in range(3)],
                [w[i] + self.bg[i] + self.sg * n[3 + i] for i in range(3)])


def hover_by(t, y, vy, target, start, pos_tol=0.05, vel_tol=0.05):
    """The first time after which the axis stays within tolerances of the target, at rest."""
    ok = (np.abs(y - target) < pos_tol) & (np.abs(vy) < vel_tol)
    bad = np.where(~ok & (t >= start))[0]
    return float(t[bad[-1] + 1]) if len(bad) else start


# =============================================================================================
# The model
# =============================================================================================
def test_mambo_rotor_map(params):
    w = params.hover_omega_radps
    assert w == pytest.approx(math.sqrt(0.063 * G / (4 * 4.72e-8)))
    assert w == pytest.approx(1810.0, rel=2e-3)                        # issue: hover about 1810 rad/s
    # full duty on a 3.8 V battery with its sag: each motor sees 3.8 V - 4 R_b i
    w_max = params.full_duty_omega_radps(3.8)
    i_max = params.steady_current_a(w_max)
    v_motor = w_max / params.motor_kv_radps_per_v + params.motor_resistance_ohm * i_max
    assert v_motor == pytest.approx(3.8 - 4 * 0.175 * i_max, rel=1e-12)
    assert w_max == pytest.approx(2630.0, rel=0.02)                    # full speed about 2630 rad/s
    assert params.max_total_thrust_n(3.8) / params.weight_n == pytest.approx(2.1, abs=0.05)
    for omega in (0.0, 500.0, w, 2500.0):
        assert params.steady_omega_radps(params.steady_voltage_v(omega)) == pytest.approx(omega, abs=1e-9)
    # V = w / Kv + R (I0 + Kv k w^2) by hand at hover
    kv = 13000 * 2 * math.pi / 60
    assert params.hover_voltage_v() == pytest.approx(w / kv + 0.75 * (0.25 + kv * 1.14e-10 * w * w))
    # the linearised DC-motor lag is a check of tau_m (J_r / (1/(Kv^2 R) + 2 k w))
    tau = 1.06e-7 / (1 / (kv**2 * 0.75) + 2 * 1.14e-10 * w)
    assert params.linearised_time_constant_s() == pytest.approx(tau)


def test_paper_002_coefficients_by_hand(params):
    f = paper_002_coefficients(params)
    w = params.hover_omega_radps
    a = 0.0624 / math.sqrt(2)
    h = -0.015876
    assert f.f1_per_s == pytest.approx(4 * 2.2e-6 * w / 0.063)
    assert f.f1_per_s == pytest.approx(PAPER_002_COEFFICIENTS[0], rel=0.02)   # the paper's 0.25
    assert f.f2_pitch_per_m_s == pytest.approx(-4 * 2.2e-6 * w * h / 7.16914e-5)
    assert f.f2_pitch_per_m_s > 0.0       # forward speed pitches the nose up, as the paper's 0.76
    assert f.f3_pitch_per_s == pytest.approx(4 * 2.2e-6 * w * h * h / 7.16914e-5)
    assert f.f4_pitch_per_s == pytest.approx(4 * 4.72e-8 * w * a / 7.16914e-5)
    assert f.f5_per_s == pytest.approx(1.0 / params.motor_time_constant_s)
    assert f.f4_roll_per_s == pytest.approx(4 * 4.72e-8 * w * a / 5.82857e-5)
    assert f.yaw_damping_per_s == pytest.approx(4 * 2.2e-6 * w * 0.0624**2 / 1e-4)
    assert f.yaw_per_speed_per_s == pytest.approx(4 * 1.14e-10 * w / 1e-4)
    assert [row[2] for row in f.table()] == list(PAPER_002_COEFFICIENTS)
    # read back off the subsystem's matrix (what the integrator does with a linearisation)
    lon = longitudinal_subsystem(params)
    assert coefficients_from_longitudinal(lon.A) == pytest.approx(f.as_paper_tuple())


def test_linear_subsystems_structure(params):
    f = paper_002_coefficients(params)
    lon, lat = longitudinal_subsystem(params), lateral_subsystem(params)
    assert lon.A[0, 1] == -G and lat.A[0, 1] == G                 # u' = -g theta, v' = +g phi
    assert lon.A[2, 0] == pytest.approx(f.f2_pitch_per_m_s)
    assert lat.A[2, 0] == pytest.approx(-f.f2_roll_per_m_s)
    assert lon.C[0, 0] == pytest.approx(-f.f1_per_s) and lat.C[0, 0] == pytest.approx(-f.f1_per_s)
    assert lon.B[3, 0] == pytest.approx(f.f5_per_s)
    vert, head = vertical_subsystem(params), heading_subsystem(params)
    assert vert.A[0, 1] == pytest.approx(-2 * 4.72e-8 * params.hover_omega_radps / 0.063)
    # yaw: the rotors' torque and the reaction of the torque that accelerates them
    assert head.B[1, 0] == pytest.approx(2 * 1.06e-7 / 1e-4 * f.f5_per_s)
    # (u, theta, q): det(sI - A) = s (s + f1) (s + f3) + f1 h f2 s + g f2 — with f2 > 0 (the drag
    # acting above the CG) Routh fails: the hover is an unstable oscillation, as a helicopter's
    f1, f2, f3, h = f.f1_per_s, f.f2_pitch_per_m_s, f.f3_pitch_per_s, params.rotor_height_m
    poly = [1.0, f1 + f3, f1 * f3 + f1 * h * f2, G * f2]
    assert np.sort_complex(np.linalg.eigvals(lon.A[:3, :3])) == pytest.approx(np.sort_complex(np.roots(poly)))
    assert poly[1] * poly[2] < poly[3]
    assert np.max(np.linalg.eigvals(lon.A).real) > 1.0
    flat = longitudinal_subsystem(replace(params, rotor_height_m=0.0))   # hubs at the CG: f2 = f3 = 0
    assert np.max(np.linalg.eigvals(flat.A).real) == pytest.approx(0.0, abs=1e-9)


def test_allocation_in_px4_quad_x_order(params):
    A = allocation_matrix(params)
    mix = mixer_matrix(params)
    assert np.allclose(A @ mix, np.eye(4))
    # roll right (L > 0): the left rotors (1 rear-left, 2 front-left) push harder
    t = mix @ np.array([0.0, 1e-3, 0.0, 0.0])
    assert t[1] > 0 and t[2] > 0 and t[0] < 0 and t[3] < 0
    # nose up (M > 0): the front rotors (0 front-right, 2 front-left)
    t = mix @ np.array([0.0, 0.0, 1e-3, 0.0])
    assert t[0] > 0 and t[2] > 0 and t[1] < 0 and t[3] < 0
    # nose right (N > 0): the CCW rotors (0, 1), whose reaction turns the body clockwise from above
    t = mix @ np.array([0.0, 0.0, 0.0, 1e-6])
    assert t[0] > 0 and t[1] > 0 and t[2] < 0 and t[3] < 0
    lever = 4 * 4.72e-8 * params.hover_omega_radps * 0.0624 / math.sqrt(2)
    assert speed_per_moment(params)[0] == pytest.approx(1 / lever)


def test_bad_parameters_raise(params):
    with pytest.raises(QuadModelError):
        replace(params, mass_kg=-1.0)
    with pytest.raises(QuadModelError):
        replace(params, thrust_coeff_n_per_radps2=math.nan)
    with pytest.raises(QuadModelError):
        replace(params, spin_signs=(1.0, -1.0, 1.0, -1.0))   # diagonal pairs must match
    with pytest.raises(QuadDesignError):
        build_quad_design(replace(params, thrust_coeff_n_per_radps2=1e-8))   # cannot hover
    with pytest.raises(QuadDesignError):
        QuadDesignOptions(delay_samples=2)
    with pytest.raises(QuadDesignError):
        build_quad_design(params, QuadDesignOptions(roll_pitch_poles=AxisPoles(300.0)))


# =============================================================================================
# Paper 001
# =============================================================================================
def test_altitude_pd_of_section_3_5(params, design):
    # eq. 3.13: s^2 + 7.778 s + 12.86, poles -5.3943 and -2.3835
    assert AltitudePD().closed_loop_poles(0.063) == pytest.approx([-5.3943, -2.3835], abs=1e-3)
    assert design.altitude.kp_n_per_m == 0.81 and design.altitude.kd_ns_per_m == 0.49
    # the paper's [-0.62, +0.38] N rescaled to the motors: [-m g, 4 b w_max^2 - m g]
    u_min, u_max = altitude_thrust_limits_n(params, 3.8)
    w_max = params.full_duty_omega_radps(3.8)
    assert u_min == pytest.approx(-0.063 * G)
    assert u_max == pytest.approx(4 * 4.72e-8 * w_max**2 - 0.063 * G)
    assert 0.6 < u_max < 0.75
    assert (design.altitude.u_min_n, design.altitude.u_max_n) == (u_min, u_max)


def test_paper_roll_loop_needs_an_ideal_actuator(params):
    """Table 4.1's roll PD: on the ideal actuator, roots of I s^2 + 0.7 s + 50; on the real one
    (motor lag, 250 Hz, one sample of delay) unstable, and stable only with its gains scaled by
    less than 1e-4."""
    ideal = paper_roll_loop_ideal_poles(5.82857e-5)
    assert ideal == pytest.approx(np.sort(np.roots([5.82857e-5, 0.7, 50.0])))
    assert ideal == pytest.approx([-11937.9, -71.86], rel=1e-4)
    closed, margins, scale = paper_roll_pd_on_real_axis(params, DT)
    assert np.max(np.abs(closed)) > 1.5
    assert margins.phase_margin_deg < 0.0
    assert scale < 1e-4


@pytest.mark.parametrize("tau_s", [0.02, 0.05, 0.1])
def test_attitude_design_places_its_poles_with_margins(params, tau_s):
    p = replace(params, motor_time_constant_s=tau_s)
    d = build_quad_design(p)
    for axis in (d.roll, d.pitch, d.yaw):
        Aa, Ba = axis.augmented()
        assert np.sort_complex(np.linalg.eigvals(Aa - Ba @ axis.K[None, :])) == pytest.approx(
            np.sort_complex(axis.poles_z), abs=1e-6)
        assert np.sort_complex(axis.poles_z[:3]) == pytest.approx(np.sort_complex(np.exp(axis.poles_s * DT)))
        n = Aa.shape[0]
        Ai = np.zeros((n + 1, n + 1))
        Ai[:n, :n], Ai[n, 0], Ai[n, n] = Aa, DT, 1.0
        Bi = np.vstack([Ba, [[0.0]]])
        assert np.sort_complex(np.linalg.eigvals(Ai - Bi @ axis.K_e[None, :])) == pytest.approx(
            np.sort_complex(axis.error_poles_z), abs=1e-6)
        m = axis.margins
        assert m.phase_margin_deg > 40.0 and m.gain_margin_db > 12.0 and m.gain_reduction_margin_db < -12.0
        assert m.delay_margin_s > 0.025          # six samples
    # hand-checkable: the roll pair at omega_n 20 rad/s, damping 0.85, the rotor at -2 max(1/tau, 20)
    assert np.sort_complex(d.roll.poles_s) == pytest.approx(np.sort_complex(
        [-17 + 20 * math.sqrt(1 - 0.85**2) * 1j, -17 - 20 * math.sqrt(1 - 0.85**2) * 1j,
         -2 * max(1 / tau_s, 20.0)]))


def _axis_with_plant_tau(params, design_tau, plant_tau, delay_design=1, delay_plant=1):
    """Eigenvalues of the roll law designed for ``design_tau`` on an axis whose rotors have
    ``plant_tau`` (and a delay of ``delay_plant``)."""
    axis = design_attitude_axis("roll", lateral_subsystem(replace(params, motor_time_constant_s=design_tau)),
                                1.0, design_tau, AxisPoles(20.0), DT, delay_design)
    sub = lateral_subsystem(replace(params, motor_time_constant_s=plant_tau))
    Ad, Bd = zoh(sub.A[1:, 1:], sub.B[1:], DT)
    Ap, Bp = augment_delay(Ad, Bd, delay_plant)
    n_p = Ap.shape[0]

    def step(x, r):
        u, u_m = axis_law_command(axis, x[n_p:], x[0], x[1], r, 0.0)
        return np.concatenate([Ap @ x[:n_p] + Bp.ravel() * u, axis_law_next(axis, x[n_p:], x[0], u_m, u)])

    return linear_map(step, n_p + axis.n_law)


@pytest.mark.parametrize("design_tau,plant_tau,delay_plant", [
    (0.05, 0.05, 1), (0.05, 0.025, 1), (0.05, 0.1, 1), (0.05, 0.05, 0), (0.1, 0.05, 0)])
def test_attitude_loop_stable_with_the_motor_lag_and_the_delay(params, design_tau, plant_tau, delay_plant):
    """The law's own rotor model against rotors twice as fast or as slow, and a plant without
    the sample of delay it was designed for: still stable, and the angle reaches its reference."""
    A, B = _axis_with_plant_tau(params, design_tau, plant_tau, delay_plant=delay_plant)
    assert np.max(np.abs(np.linalg.eigvals(A))) < 0.999
    t = np.arange(500) * DT
    x = simulate(A, B, np.full(len(t), 0.1))
    m = step_metrics(t, x[:, 0], 0.1)
    assert m.settling_s < 1.0 and m.overshoot_pct < 25.0


def test_nominal_attitude_step_is_the_reference_model(params, design):
    """On the model the integrator sees nothing: the roll step is the nominal design's
    (no overshoot, about 0.2 s), the integrator state stays at 0."""
    A, B = _axis_with_plant_tau(params, params.motor_time_constant_s, params.motor_time_constant_s)
    t = np.arange(300) * DT
    x = simulate(A, B, np.full(len(t), 0.5))
    m = step_metrics(t, x[:, 0], 0.5)
    assert m.overshoot_pct < 1.0 and 0.1 < m.rise_s < 0.2 and m.settling_s < 0.4
    assert np.max(np.abs(x[:, -1])) < 1e-9


def test_run_time_axis_loop_is_the_design_law(design):
    """AxisLoop (floats, relative to the reference) computes what axis_law_command / _next do."""
    rng = np.random.default_rng(4)
    for axis_design in (design.roll, design.yaw):
        loop = AxisLoop(axis_design)
        s = None
        ref_prev = None
        for k in range(200):
            angle, rate = rng.normal(0, 0.1), rng.normal(0, 1.0)
            ref = 0.05 * math.sin(0.1 * k)
            change = 0.0 if ref_prev is None else ref - ref_prev
            u_rt, memo = loop.command(angle - ref, rate, 0.0, change)
            # the state the command used: its reference model (memo), the rotor model and the
            # integrator as they were
            used = np.array(list(memo[0]) + loop.state[axis_design.n_aug:])
            if s is None:
                s = used.copy()                # the reference model starts where the axis is
            else:
                s[0] -= change                 # held relative to the reference
            assert np.allclose(used, s, rtol=1e-9, atol=1e-12)
            u, u_m = axis_law_command(axis_design, s, angle - ref, rate, 0.0, 0.0)
            assert u_rt == pytest.approx(u, rel=1e-9, abs=1e-9)
            applied = u if k % 7 else 0.5 * u   # sometimes saturated
            loop.advance(memo, applied, integrate=True)
            s = axis_law_next(axis_design, s, angle - ref, u_m, applied)
            ref_prev = ref


def test_cascade_margins_with_the_digital_inner_loop(params, design):
    """Table 4.1's outer gains on the digital roll and pitch loops: stable, the outer loop's
    margins close to the ideal actuator's (PM 73 deg there), the linear unit step as the paper's
    linear cascade (rise 1.26 s, settled by 2.1 s) give or take a tenth of a second."""
    ideal = PositionPD().ideal_closed_loop_poles(G)
    assert np.sort_complex(ideal) == pytest.approx(np.sort_complex(np.roots([1, G * 0.4, G * 0.5])))
    _, _, paper = ideal_cascade_step(PositionPD(), G, params.ixx_kgm2)
    assert paper.rise_s == pytest.approx(1.26, abs=0.02)
    for horizontal, axis in (("y", design.roll), ("x", design.pitch)):
        c = analyse_cascade(params, axis, design.position, horizontal)
        assert np.max(np.abs(c.closed_loop_z)) < 0.999
        assert c.outer_margins.phase_margin_deg > 45.0 and c.outer_margins.gain_margin_db > 10.0
        assert 3.5 < c.outer_margins.crossover_radps < 4.5       # the ideal loop's 4.1 rad/s
        assert c.step.rise_s == pytest.approx(paper.rise_s, abs=0.1)
        assert c.step.settling_s < paper.settling_s + 0.4
        assert c.step.overshoot_pct < 2.0


def test_altitude_step_on_the_non_linear_model(params, design):
    """Paper 001 section 3.6: from hover, a 1 m step: rise about 1 s, settled within 2 s, the
    thrust limiter active during the rise (here the motors' real limit)."""
    law = PositionCascadeLaw(design)
    plant = RigidQuad(params)
    limited = []

    def fn(t, pl):
        cmd = law.advance_and_command(pl.truth(), PositionReference(0.0, 0.0, -1.0), pl.terminal_v)
        limited.append(cmd.altitude_saturation > 0)
        return cmd

    log = fly(plant, fn, 4.0)
    t = np.array([row[0] for row in log])
    h = np.array([-row[1][2] for row in log])
    m = step_metrics(t, h, 1.0)
    assert m.rise_s == pytest.approx(1.0, abs=0.15)
    assert m.settling_s < 2.0
    assert m.overshoot_pct < 2.0
    limited = np.array(limited)
    assert limited[:10].all()                  # at full thrust from the start
    assert not limited[t > 0.5].any()


def test_yz_steps_of_section_4_6(params, design):
    """(y, z) = (1, 1) m: z step at t = 1 s, y step at t = 2 s: y rises in about 1.5 s (here
    1.25 s) and hovers there by about t = 4 s; the roll stays within table 4.1's 0.5 rad."""
    law = PositionCascadeLaw(design)
    plant = RigidQuad(params)

    def fn(t, pl):
        ref = PositionReference(0.0, 1.0 if t >= 2.0 else 0.0, -1.0 if t >= 1.0 else 0.0)
        return law.advance_and_command(pl.truth(), ref, pl.terminal_v)

    log = fly(plant, fn, 6.0)
    t = np.array([row[0] for row in log])
    y = np.array([row[1][1] for row in log])
    vy = np.array([row[1][4] for row in log])
    h = np.array([-row[1][2] for row in log])
    phi = np.array([quat_to_euler(row[1][6:10])[0] for row in log])
    after = t >= 2.0
    my = step_metrics(t[after] - 2.0, y[after], 1.0)
    assert 1.0 < my.rise_s < 1.6
    assert hover_by(t, y, vy, 1.0, 2.0) < 4.5
    assert np.max(np.abs(phi)) < 0.5
    assert hover_by(t, h, -np.array([row[1][5] for row in log]), 1.0, 1.0) < 3.5
    assert abs(log[-1][1][0]) < 1e-3           # x untouched


# =============================================================================================
# Paper 002
# =============================================================================================
def test_traditional_scheme_is_a_velocity_controller(params, design):
    """Section IV-C: eq. 32-33 on the revisited model. Characteristic polynomial
    s^3 + (k + l + f1) s^2 + f1 (k + l) s + f1 k l, steady u = -g theta_r / f1, reached with
    about the rotor-drag time constant 1/f1; on the traditional model u grows without bound."""
    f1 = design.coefficients.f1_per_s
    gains = TraditionalGains()
    k, l = 1 / 0.3, 1 / 12
    assert (gains.k_per_s, gains.l_per_s) == (k, l)
    A, B = traditional_slow_loop(f1, G, gains)
    assert np.sort_complex(np.linalg.eigvals(A)) == pytest.approx(
        np.sort_complex(np.roots([1, k + l + f1, f1 * (k + l), f1 * k * l])))
    a = analyse_velocity_scheme(params, design.pitch, "traditional", traditional=gains, duration_s=40.0)
    assert a.u_final_mps == pytest.approx(-G * THETA_R / f1)
    assert a.u_final_mps == pytest.approx(1.0, rel=0.03)          # the paper's 1 m/s
    assert a.slow_step.t63_s == pytest.approx(1 / f1, rel=0.1)
    assert a.digital_step.t63_s == pytest.approx(a.slow_step.t63_s, rel=0.05)
    assert a.u_digital_mps[-1] == pytest.approx(a.u_final_mps, rel=0.03)
    assert np.max(np.abs(a.digital_closed_loop_z)) < 1.0
    # eq. 35 on the traditional model: u = -g k theta_r / (s (s + k)), a ramp -g theta_r (t - 1/k)
    At, Bt = traditional_slow_loop(f1, G, gains, revisited_model=False)
    t, x = slow_step(At, Bt, THETA_R, 20.0)
    assert x[-1, 0] == pytest.approx(-G * THETA_R * (t[-1] - 1 / k), rel=0.01)


def test_revisited_designs_by_hand(design):
    f1 = design.coefficients.f1_per_s
    for gains, (tc, to) in ((design.design1, (12.0, 48.0)), (design.design2, (3.0, 48.0))):
        p, po = 5.83392 / tc, 5.83392 / to
        assert gains.controller_pole_per_s == pytest.approx(p, rel=1e-5)
        assert gains.k2_per_s == pytest.approx(2 * p - f1, rel=1e-5)
        assert gains.k1_radps_per_mps == pytest.approx((f1 * (2 * p - f1) - p * p) / G, rel=1e-5)
        assert gains.observer.l1 == pytest.approx(1 - 2 * po / f1, rel=1e-5)
        assert gains.observer.l2_rad_per_m == pytest.approx(po * po / (G * f1), rel=1e-5)
        A, _ = revisited_slow_loop(f1, G, gains)
        assert np.sort(np.linalg.eigvals(A).real) == pytest.approx(np.sort([-p, -p, -po, -po]), rel=1e-3)
    assert design.design2.controller_pole_per_s == pytest.approx(4 * design.design1.controller_pole_per_s)
    with pytest.raises(ValueError):
        design_rotor_drag_observer(0.0, 48.0)


@pytest.mark.parametrize("name,settling_s", [("design1", 12.0), ("design2", 3.0)])
def test_revisited_velocity_step_on_the_linear_subsystem(params, design, name, settling_s):
    """Fig. 7: the 1 m/s velocity step (u_r = -g theta_r / f1) settles in the designed time on
    the slow model, and digitally through the attitude loop on the full subsystem (f2, f3, the
    motor lag, the delay); theta settles at -f1 u_r / g."""
    gains = getattr(design, name)
    a = analyse_velocity_scheme(params, design.pitch, "revisited", revisited=gains, duration_s=25.0)
    assert np.max(np.abs(a.digital_closed_loop_z)) < 1.0
    assert a.slow_step.settling_s == pytest.approx(settling_s, rel=0.02)
    assert a.digital_step.settling_s == pytest.approx(settling_s, rel=0.06)
    assert a.slow_step.overshoot_pct < 0.5 and a.digital_step.overshoot_pct < 1.0
    f1 = design.coefficients.f1_per_s
    assert a.u_digital_mps[-1] == pytest.approx(-G * THETA_R / f1, rel=0.01)
    assert a.theta_digital_rad[-1] == pytest.approx(THETA_R, rel=0.02)
    assert a.u_estimate_digital_mps[-1] == pytest.approx(a.u_digital_mps[-1], rel=0.01)


@pytest.mark.parametrize("scheme", ["traditional", "design1", "design2"])
def test_velocity_laws_on_the_non_linear_model(params, design, scheme):
    """The run-time laws and observers fly the Fig. 7 step on the 6-DoF model from exact IMU
    samples: the responses of the linear analysis."""
    law = VelocityLaw(design, scheme)
    obs = (AngleObserver(design.angle_observer, DT) if scheme == "traditional"
           else RotorDragObserver(getattr(design, scheme).observer, DT))
    u_r = -G * THETA_R / design.coefficients.f1_per_s
    plant = RigidQuad(params)
    # the hover assumption, no reference, no bias integration (which would hold a part of the
    # transient's error and give it back over its 23 s time constant)
    mahony = MahonyAttitudeEstimator(MahonyGains(ki_per_s2=0.0), DT)
    mahony.reset(0.0, 0.0, 0.0)
    tilt_error = []

    def fn(t, pl):
        f, w = pl.imu()
        tilt = obs.update(f, w)
        tilt_error.append(mahony.update(f, w).theta_rad - pl.truth().theta_rad)
        return law.advance_and_command(pl.truth(), tilt, VelocityReference(u_r, 0.0, 0.0), pl.terminal_v)

    duration = {"traditional": 12.0, "design1": 16.0, "design2": 12.0}[scheme]
    log = fly(plant, fn, duration)
    t = np.array([row[0] for row in log])
    u = np.array([body_u(row[1]) for row in log])
    m = step_metrics(t, u, u_r)
    if scheme == "traditional":
        lin = analyse_velocity_scheme(params, design.pitch, "traditional", duration_s=12.0)
        assert m.t63_s == pytest.approx(lin.digital_step.t63_s, rel=0.03)
        assert m.t63_s == pytest.approx(1 / design.coefficients.f1_per_s, rel=0.1)
    else:
        assert m.settling_s == pytest.approx({"design1": 12.0, "design2": 3.0}[scheme], rel=0.06)
    assert abs(log[-1][1][4]) < 1e-3 and abs(log[-1][1][2]) < 2e-3     # no lateral drift, altitude held
    if scheme == "design2":
        # in steady translation at 1 m/s (tilt -1.5 deg) a hover-assumption attitude filter is
        # right: the specific force is -g whatever balances the weight, rotor drag included; it
        # erred (by degrees) only while the velocity changed, a_x = -f1 u lagging g theta
        assert abs(tilt_error[-1]) < math.radians(0.05)
        assert max(abs(e) for e in tilt_error) > math.radians(2.0)


def test_lateral_and_heading_signs(params, design):
    """The lateral twin of design #2 flies v_r (phi settles at f1 v_r / g); the cascade reaches
    a north-east point at any heading, and a 1 rad yaw step settles within 1.5 s."""
    law = VelocityLaw(design, "design2")
    obs = RotorDragObserver(design.design2.observer, DT)
    plant = RigidQuad(params)

    def lateral(t, pl):
        f, w = pl.imu()
        return law.advance_and_command(pl.truth(), obs.update(f, w), VelocityReference(0.0, 0.8, 0.0), pl.terminal_v)

    fly(plant, lateral, 6.0)
    tr = plant.truth()
    assert tr.v_mps == pytest.approx(0.8, abs=0.01) and abs(tr.u_mps) < 1e-3
    assert tr.phi_rad == pytest.approx(design.coefficients.f1_per_s * 0.8 / G, rel=0.02)
    for yaw in (math.pi / 2, -2.5):
        law = PositionCascadeLaw(design)
        plant = RigidQuad(params, euler=(0.0, 0.0, yaw))
        ref = PositionReference(1.0, 0.5, -0.5, yaw)
        fly(plant, lambda t, pl: law.advance_and_command(pl.truth(), ref, pl.terminal_v), 6.0)
        tr = plant.truth()
        assert (tr.north_m, tr.east_m, tr.down_m, tr.psi_rad) == pytest.approx((1.0, 0.5, -0.5, yaw),
                                                                               abs=0.01)
    law = PositionCascadeLaw(design)
    plant = RigidQuad(params)
    ref = PositionReference(0.0, 0.0, 0.0, 1.0)
    log = fly(plant, lambda t, pl: law.advance_and_command(pl.truth(), ref, pl.terminal_v), 3.0)
    t = np.array([row[0] for row in log])
    psi = np.array([quat_to_euler(row[1][6:10])[2] for row in log])
    m = step_metrics(t, psi, 1.0)
    assert m.settling_s < 1.5 and m.overshoot_pct < 5.0


# =============================================================================================
# Estimators
# =============================================================================================
def _rest_imu(phi, theta, n, imu):
    f = list(np.array(quat_to_dcm(quat_from_euler(phi, theta, 0.0))).T @ np.array([0.0, 0.0, -G]))
    return [imu.sample(f, [0.0, 0.0, 0.0]) for _ in range(n)]


def test_mahony_converges_and_estimates_the_gyro_bias():
    """At rest tilted by (10, -5) deg, started level with the gyro biases of a good calibration
    left: the tilt converges within a few seconds, the roll and pitch gyro biases within a minute
    (s^2 + kp s + ki: poles -0.046 and -0.454 1/s)."""
    gains = MahonyGains()
    assert gains.error_poles_per_s() == pytest.approx(sorted(np.roots([1, 0.5, 0.02]).real))
    imu = NoisyImu(3)
    est = MahonyAttitudeEstimator(gains, DT)
    est.reset(0.0, 0.0, 0.0)
    phi, theta = math.radians(10.0), math.radians(-5.0)
    samples = _rest_imu(phi, theta, int(90 / DT), imu)
    errors = []
    for f, w in samples:
        e = est.update(f, w)
        errors.append((e.phi_rad - phi, e.theta_rad - theta))
    errors = np.array(errors)
    assert np.max(np.abs(errors[int(5 / DT):])) < math.radians(0.3)
    # the accelerometer bias tilts the estimate by b / g (it cannot be told from a tilt)
    assert np.abs(errors[-1]).max() < 0.01 / G + math.radians(0.05)
    assert est.update(*samples[-1]).gyro_bias_radps[:2] == pytest.approx(imu.bg[:2], abs=math.radians(0.01))


def test_mahony_on_a_known_rotation():
    """A coning motion at a fixed place (specific force -R^T g): from a 20 deg initial error the
    estimate follows within half a degree once converged."""
    est = MahonyAttitudeEstimator(MahonyGains(), DT)
    q = quat_from_euler(0.0, 0.0, 0.3)
    est.reset(math.radians(20.0), math.radians(-15.0), 0.3)
    rng = np.random.default_rng(8)
    worst = 0.0
    for k in range(int(30 / DT)):
        t = k * DT
        w = (0.4 * math.sin(0.7 * t), 0.4 * math.cos(0.9 * t), 0.2)
        R = np.array(quat_to_dcm(q))
        f = list(R.T @ np.array([0.0, 0.0, -G]) + 0.04 * rng.standard_normal(3))
        e = est.update(f, list(np.array(w) + 1e-3 * rng.standard_normal(3)))
        q = _quat_step(q, *w, DT)
        true = quat_to_euler(q)
        if t > 8.0:
            worst = max(worst, abs(e.phi_rad - true[0]), abs(e.theta_rad - true[1]))
    assert worst < math.radians(0.5)


def _estimated_flight(params, design, source, aiding=True, seed=1, duration=8.0):
    """The y-z steps flown on the estimates of QuadEstimator (noisy IMU with biases, mocap at
    100 Hz with 1 mm noise or GPS at 10 Hz). Returns (t, errors, y, log)."""
    est_design = design.estimator if aiding else replace(design.estimator, aiding_timeout_s=-1.0)
    law = PositionCascadeLaw(design)
    est = QuadEstimator(est_design)
    imu = NoisyImu(seed)
    rng = np.random.default_rng(seed + 10)
    plant = RigidQuad(params)
    errors = []

    def fn(t, pl):
        k = int(round(t / DT))
        f, w = pl.imu()
        fm, wm = imu.sample(f, w)
        tr = pl.truth()
        pos = vel = None
        if source == "mocap" and int(k * 0.4) != int((k - 1) * 0.4):   # 100 Hz on a 250 Hz tick
            pos = [tr.north_m, tr.east_m, tr.down_m] + 0.001 * rng.standard_normal(3)
        if source == "gps" and k % 25 == 0:
            pos = [tr.north_m, tr.east_m, tr.down_m] + np.array([1.5, 1.5, 0.05]) * rng.standard_normal(3)
            vel = [tr.vn_mps, tr.ve_mps, tr.vd_mps] + 0.1 * rng.standard_normal(3)
        e = est.update(fm, wm, pos, vel, tr.psi_rad if source == "mocap" else None)
        errors.append([e[i] - tr[i] for i in range(15)])
        return law.advance_and_command(e, PositionReference(0.0, 1.0 if t >= 2.0 else 0.0, -1.0 if t >= 1.0 else 0.0),
                           pl.terminal_v)

    log = fly(plant, fn, duration)
    t = np.array([row[0] for row in log])
    return t, np.array(errors), np.array([row[1][1] for row in log]), log


def test_estimators_in_the_loop_with_motion_capture(params):
    """Noisy IMU (biases 0.01 m/s^2, 0.05 deg/s) and mocap: the estimates converge and stay
    within a degree, millimetres and centimetres per second through the y-z steps, and the
    steps are flown as on the true state. Without the filter's acceleration as the attitude
    filter's reference, the tilt errs by the manoeuvre's acceleration over g (several times
    more)."""
    design = build_quad_design(params, QuadDesignOptions(position_source="mocap"))
    t, err, y, _ = _estimated_flight(params, design, "mocap")
    late = t > 1.0
    assert np.max(np.abs(err[late, 9:11])) < math.radians(1.0)     # phi, theta
    assert np.max(np.abs(err[late, 0:3])) < 0.005                   # position
    assert np.max(np.abs(err[late, 3:6])) < 0.04                    # velocity
    m = step_metrics(t[t >= 2] - 2, y[t >= 2], 1.0)
    assert 1.0 < m.rise_s < 1.6 and m.settling_s < 3.0
    t2, err2, _, _ = _estimated_flight(params, design, "mocap", aiding=False)
    assert np.max(np.abs(err2[t2 > 1, 9])) > 3.0 * np.max(np.abs(err[late, 9]))


def test_estimators_with_gps(params):
    """GPS at 10 Hz (1.5 m, 0.1 m/s): the position follows the fixes' noise (metres), the velocity
    and the attitude stay good; the filter's error poles are stable."""
    design = build_quad_design(params, QuadDesignOptions(position_source="gps"))
    for poles in design.estimator.position.error_poles_per_s:
        assert np.all(poles.real < 0.0)
    t, err, _, _ = _estimated_flight(params, design, "gps", duration=6.0)
    late = t > 1.0
    assert np.max(np.abs(err[late, 9:11])) < math.radians(1.5)
    assert np.sqrt(np.mean(err[late, 3:5] ** 2)) < 0.1
    assert np.max(np.abs(err[late, 0:2])) < 3.0


def test_position_filter_gain_is_the_steady_kalman_gain():
    g = design_position_filter(GPS)
    K = g.gains[0]
    P = g.prior_covariances[0]
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    R = np.diag([1.5**2, 0.1**2])
    assert K == pytest.approx(P @ H.T @ np.linalg.inv(H @ P @ H.T + R))
    assert K.shape == (3, 2)


def test_rotor_drag_observer_error_dynamics_and_bias_sensitivity(design):
    """s^2 + f1 (1 - l1) s + g f1 l2 = (s + p)^2; a constant gyro bias b gives the steady error
    u^ - u = -g b / p^2, an accelerometer bias b_a gives -b_a / f1."""
    gains = design.design1.observer
    p = gains.pole_per_s
    assert gains.error_poles_per_s() == pytest.approx([-p, -p], rel=1e-6)
    A, B = gains.continuous()
    f1 = gains.f1_per_s
    # error e = (u^ - u, theta^ - theta): e' = A e + B (b_gyro, b_accel) with a_x = -f1 u + b_a
    Ae = np.array([[-f1 + gains.l1 * f1, -G], [gains.l2_rad_per_m * f1, 0.0]])
    assert np.allclose(Ae, A)
    b = math.radians(0.05)
    e_gyro = -np.linalg.solve(Ae, B @ np.array([b, 0.0]))
    assert e_gyro[0] == pytest.approx(-G * b / p**2, rel=1e-9)
    e_acc = -np.linalg.solve(Ae, B @ np.array([0.0, 0.01]))
    assert e_acc[0] == pytest.approx(-0.01 / f1, rel=1e-9)


@pytest.mark.parametrize("scheme", ["design1", "design2"])
def test_rotor_drag_observer_in_flight_on_noisy_imu(params, design, scheme):
    """The Fig. 7 step flown on the noisy IMU alone (the altitude from a barometer through
    QuadEstimator, no position source), the gyro calibrated at rest first: u^ follows u within
    the accelerometer bias's -b_a / f1 (0.04 m/s) and the noise; the altitude is held."""
    g = G
    imu = NoisyImu(2)
    cal = RestCalibration()
    for f, w in _rest_imu(0.0, 0.0, 500, imu):
        assert cal.add(f, w)
    bias = cal.gyro_bias_radps
    assert bias == pytest.approx(imu.bg, abs=2e-4)
    obs = RotorDragObserver(getattr(design, scheme).observer, DT, bias)
    est = QuadEstimator(design.estimator, bias)
    est.attitude.reset(0.0, 0.0, 0.0)
    law = VelocityLaw(design, scheme)
    u_r = -g * THETA_R / design.coefficients.f1_per_s
    plant = RigidQuad(params)
    rng = np.random.default_rng(21)
    err = []

    def fn(t, pl):
        f, w = pl.imu()
        fm, wm = imu.sample(f, w)
        tilt = obs.update(fm, wm)
        tr = pl.truth()
        k = int(round(t / DT))
        baro = tr.down_m + 0.25 * rng.standard_normal() if k % 5 == 0 else None   # 50 Hz
        e = est.update(fm, wm, altitude_down_m=baro)
        err.append(tilt.u_mps - tr.u_mps)
        return law.advance_and_command(e, tilt, VelocityReference(u_r if t >= 1.0 else 0.0, 0.0, 0.0), pl.terminal_v)

    log = fly(plant, fn, 16.0 if scheme == "design1" else 8.0)
    err = np.array(err)
    assert np.max(np.abs(err)) < 0.1
    assert plant.u_mps == pytest.approx(u_r, abs=0.1)
    assert max(abs(row[1][2]) for row in log) < 0.3          # the altitude held on the barometer
    assert not est.position.initialised                       # no position source was used


# =============================================================================================
# Mixer and non-finite inputs
# =============================================================================================
def test_mixer_keeps_the_moments_before_the_thrust(params):
    mixer = Mixer(params)
    t_max = mixer.rotor_thrust_limit_n(3.8)
    lever = 0.0624 / math.sqrt(2)
    # full collective and a roll moment: the collective gives way, the moment is kept
    cmd = mixer.command(4 * t_max, (0.01, 0.0, 0.0), 3.8, 3.6)
    assert cmd.saturated
    assert cmd.moment_nm[0] == pytest.approx(0.01, rel=1e-9)
    assert cmd.collective_n < 4 * t_max
    assert max(cmd.thrust_n) == pytest.approx(t_max)
    # a yaw moment that cannot fit with the roll moment: yaw gives way first
    cmd = mixer.command(2 * t_max, (0.8 * 2 * t_max * lever, 0.0, 5e-3), 3.8, 3.6)
    assert cmd.moment_nm[0] == pytest.approx(0.8 * 2 * t_max * lever, rel=1e-6)
    assert 0.0 <= cmd.moment_nm[2] < 5e-3
    # the motor inversion: duty x V_batt = the steady voltage of the rotor speed
    cmd = mixer.command(params.weight_n, (0.0, 0.0, 0.0), 3.8, 3.6)
    assert cmd.omega_radps == pytest.approx([params.hover_omega_radps] * 4)
    assert cmd.duty == pytest.approx([params.hover_voltage_v() / 3.6] * 4)
    assert not cmd.saturated
    cmd = mixer.command(0.0, (0.0, 0.0, 0.0), 3.8, 3.6)
    assert cmd.duty == (0.0, 0.0, 0.0, 0.0)


def test_non_finite_samples_do_not_poison_the_states(design):
    """Each estimator and law fed a NaN (or inf) sample leaves its state as it was: afterwards it
    gives exactly what a twin that never saw the bad sample gives."""
    rng = np.random.default_rng(11)
    samples = [([0.02 * rng.standard_normal(), 0.02 * rng.standard_normal(),
                 -G + 0.05 * rng.standard_normal()],
                list(0.01 * rng.standard_normal(3))) for _ in range(60)]
    bad = ([math.nan, 0.0, -G], [0.0, 0.0, 0.0])
    bad_gyro = ([0.0, 0.0, -G], [0.0, math.inf, 0.0])

    def run(make, feed, inject):
        obj = make()
        out = None
        for i, s in enumerate(samples):
            if inject and i == 30:
                feed(obj, bad, i)
                feed(obj, bad_gyro, i)
            out = feed(obj, s, i)
        return obj, out

    cases = {
        "mahony": (lambda: MahonyAttitudeEstimator(MahonyGains(), DT), lambda o, s, i: o.update(*s)),
        "angle": (lambda: AngleObserver(AngleObserverGains(), DT), lambda o, s, i: o.update(*s)),
        "drag": (lambda: RotorDragObserver(design.design1.observer, DT), lambda o, s, i: o.update(*s)),
        "estimator": (lambda: QuadEstimator(design.estimator),
                      lambda o, s, i: o.update(*s, [0.0, 0.0, -1.0] if i % 3 == 0 else None)),
    }
    for name, (make, feed) in cases.items():
        clean, out_clean = run(make, feed, False)
        dirty, out_dirty = run(make, feed, True)
        assert dirty.rejected == 2, name
        assert tuple(out_dirty) == tuple(out_clean), name
    # a bad position fix is rejected on its own, the IMU sample still used
    f = PositionVelocityFilter(design.estimator.position)
    assert f.correct([0.0, 0.0, -1.0])
    assert not f.correct([math.nan, 0.0, -1.0])
    assert f.position_ned_m == (0.0, 0.0, -1.0)
    assert not f.correct_down(-1.0)                # no altitude design in this filter
    f = PositionVelocityFilter(design.estimator.position, design.estimator.altitude)
    assert f.correct_down(-2.0) and not f.correct_down(math.nan)
    assert f.position_ned_m[2] == -2.0 and not f.initialised
    cal = RestCalibration()
    assert not cal.add([math.nan, 0.0, -G], [0.0, 0.0, 0.0]) and cal.count == 0
    # the laws: a NaN estimate or battery voltage holds the last command, the state untouched
    law, twin = PositionCascadeLaw(design), PositionCascadeLaw(design)
    hover = QuadEstimate(0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, -0.01, 0.0, 0.0, 0.0, 0.0,
                         (0.0, 0.0, 0.0), True)
    ref = PositionReference(0.0, 0.2, -1.2)
    first = law.advance_and_command(hover, ref, 3.6)
    twin.advance_and_command(hover, ref, 3.6)
    held = law.advance_and_command(hover._replace(phi_rad=math.nan), ref, 3.6)
    assert held.held and held.duty == first.duty
    assert law.advance_and_command(hover, ref, math.nan).held
    assert law.advance_and_command(hover, replace(ref, down_m=math.inf), 3.6).held
    assert law.advance_and_command(hover, ref, 3.6) == twin.advance_and_command(hover, ref, 3.6)
    assert PositionCascadeLaw(design).advance_and_command(hover._replace(down_m=math.nan), ref, 3.6).duty == (0.0,) * 4
    vlaw = VelocityLaw(design, "design2")
    assert vlaw.advance_and_command(hover, (math.nan, 0.0, 0.0, 0.0), VelocityReference(1.0, 0.0, -1.0), 3.6).held


def test_design_summary_has_every_number(design):
    s = design_summary(design)
    assert s["f"]["f1"]["paper"] == 0.25
    assert s["altitude"]["poles_per_s"] == pytest.approx([-5.3943, -2.3835], abs=1e-3)
    assert s["roll"]["integrator_pole_per_s"] == pytest.approx(3.0)
    assert s["design2"]["controller_pole_per_s"] == pytest.approx(4 * s["design1"]["controller_pole_per_s"])
    assert not s["notes"]
    # the artefact pickles, and every dataclass in it is one of DESIGN_TYPES
    import dataclasses
    import pickle
    from controller.quad.design import DESIGN_TYPES
    assert pickle.loads(pickle.dumps(design)).design2 == design.design2
    seen = set()

    def walk(o):
        if dataclasses.is_dataclass(o) and not isinstance(o, type):
            seen.add(type(o))
            for fld in dataclasses.fields(o):
                walk(getattr(o, fld.name))
        elif isinstance(o, (tuple, list)):
            for x in o:
                walk(x)

    walk(design)
    assert seen <= set(DESIGN_TYPES)


def test_attitude_entry_flies_tilt_steps_heading_and_climb_rates(params, design):
    """The cascade's attitude entry (Stabilized's and Altitude's, offboard attitudes) on the
    same digital attitude loops: from a position hold, a roll and pitch step with the thrust
    that keeps the weight: the angles follow as the loops' reference model (rise ~0.15 s; the
    rotor drag's moment, growing with the speed, holds them some 6 % short) and it accelerates
    north (nose down) and east (right wing down); then level, a heading rate
    and a climb rate (the altitude PD on a moving height), then the height held."""
    from controller.quad.law import AttitudeReference
    law = PositionCascadeLaw(design)
    plant = RigidQuad(params)
    phi_r, theta_r = 0.1, -0.15
    tilt = AttitudeReference(phi_r, theta_r, params.weight_n / (math.cos(phi_r) * math.cos(theta_r)))
    refs = ((0.5, PositionReference(0.0, 0.0, 0.0)), (2.0, tilt),
            (3.0, AttitudeReference(0.0, 0.0, None, None, 0.5, -0.5)),
            (4.5, AttitudeReference(0.0, 0.0, None, None, 0.0, 0.0)))

    def fn(t, pl):
        ref = next(r for end, r in refs if t < end)
        return law.advance_and_command(pl.truth(), ref, pl.terminal_v)

    log = fly(plant, fn, 4.5)
    t = np.array([row[0] for row in log])
    x = np.array([row[1] for row in log])
    euler = np.array([quat_to_euler(row[1][6:10]) for row in log])
    step = (t >= 0.5) & (t < 2.0)
    for axis, ref in ((0, phi_r), (1, theta_r)):
        m = step_metrics(t[step] - 0.5, euler[step, axis], ref, settle_band=0.1)
        assert m.rise_s < 0.25 and m.overshoot_pct < 5.0 and m.settling_s < 0.5, (axis, m)
    at = lambda s: int(round(s / DT)) - 1   # noqa: E731
    vn, ve, vd = x[at(2.0), 3:6]
    assert vn > 0.5 and ve > 0.3 and abs(vd) < 0.1, (vn, ve, vd)
    assert abs(euler[at(2.0), 2]) < 0.01                                  # the heading held
    climb = -(x[at(3.0), 2] - x[at(2.5), 2]) / 0.5
    turn = (euler[at(3.0), 2] - euler[at(2.5), 2]) / 0.5
    assert climb == pytest.approx(0.5, abs=0.05) and turn == pytest.approx(0.5, abs=0.05)
    held = -x[at(3.5):at(4.5), 2]
    assert np.ptp(held) < 0.03
