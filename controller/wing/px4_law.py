"""The PX4-style fixed-wing baseline at run time: TECS, the attitude and rate loops, the
flying-wing allocation, written from PX4's documentation and parameter reference (no PX4 code).

One cycle per control period, every loop at the IMU rate (PX4 runs its rate loop at the gyro's
rate, its attitude loop at the estimator's and TECS at the position estimate's; running all at
250 Hz can only help it). The equations, each from its PX4 source (docs/px4-baseline.md gives
the URLs and the parameter names):

TECS (``src/lib/tecs``; docs.px4.io flight_stack/controller_diagrams "TECS"), in height-rate mode:

* airspeed filter: x = (V, V'), x-  = (V + T V', V'), x = x- + T K (V_meas - V-, 0 - V'-) with the
  steady-state gain K of FW_T_SPD_STD, FW_T_SPD_DEV_STD, FW_T_SPD_PRC_STD (a = 1/s_V,
  b = q/s_a^2, D = a + b, c = sqrt(q (2a + b)), K = [[a c/D, b/D], [a^2 q/D, b c/D]]);
* airspeed setpoint slewed at 1 m/s^2 inside [FW_AIRSPD_MIN sqrt(n_sp), FW_AIRSPD_MAX];
  V'_sp = (V_sp - V)/FW_T_TAS_TC within [0.5 STE_min/V, 0.5 STE_max/V];
* h'_sp = V sin(gamma_ref) within [-FW_T_SINK_MAX, FW_T_CLMB_MAX], acceleration-limited at
  FW_T_VERT_ACC (PX4's jerk limit, 1000 m/s^3, lasts 7 ms here and is left out);
* specific energy rates SPE' = g h', SKE' = V V' (setpoints and estimates);
  STE_max = g FW_T_CLMB_MAX, STE_min = -g FW_T_SINK_MIN;
* throttle on the total: STE'_sp = SPE'_sp + SKE'_sp + FW_T_RLL2THR (n - 1) within [STE_min,
  STE_max], STE'_est = low-pass(SPE' + SKE', FW_T_STE_R_TC); T = T_ff + e FW_T_THR_DAMPING / (STE_max
  - STE_min) + I_T, I_T += e FW_T_THR_INTEG T/(STE_max - STE_min) (frozen towards a saturated
  throttle, within +-FW_T_THR_I_MAX), T_ff = T_trim + STE'_sp (T_max - T_trim)/STE_max above 0,
  T_trim - STE'_sp (T_trim - T_min)/STE_min below, T_trim = FW_THR_TRIM moved along
  FW_THR_ASPD_MIN/MAX with the airspeed setpoint;
* pitch on the balance: SEB' = w_SPE SPE' - w_SKE SKE' (w = FW_T_SPDWEIGHT, w_SPE = min(2 - w, 1),
  w_SKE = min(w, 1)); theta = [e_SEB FW_T_PTCH_DAMP + FW_T_SEB_R_FF SEB'_sp]/(V g) + I_theta,
  I_theta += e_SEB FW_T_I_GAIN_PIT T/(V g) (frozen at the pitch limits, within
  +-FW_T_PTCH_I_MAX), within [FW_P_LIM_MIN, FW_P_LIM_MAX] - FW_PSP_OFF and slewed at
  FW_T_VERT_ACC/V; theta_sp = theta + FW_PSP_OFF (PX4 PR #27800 adds the offset back);
* underspeed: r = (V_min - b - V)/b in [0, 1], b = 0.15 FW_AIRSPD_TRIM: throttle to max,
  speed weight to 2.

Attitude (``fw_att_control``: fw_roll_controller, fw_pitch_controller, fw_yaw_controller):
phi'_sp = (phi_sp - phi)/FW_R_TC, theta'_sp = (theta_sp - theta)/FW_P_TC,
psi'_sp = tan(phi_c) cos(theta) g / V_c (phi_c the measured roll within +-80 deg and
+-|phi_sp|), p_sp = phi'_sp - sin(theta) psi'_sp within +-FW_R_RMAX, q_sp = cos(phi)
theta'_sp + cos(theta) sin(phi) psi'_sp within [-FW_P_RMAX_NEG, FW_P_RMAX_POS]. phi_sp is
the asked roll within +-FW_R_LIM, slewed at FW_PN_R_SLEW_MAX.

Rates (``fw_rate_control``, ``lib/rate_control``): e = w_sp - w,
tau = s^2 (K_P e + I) + s K_FF w_sp + trim(V_c) within [-1, 1], s = FW_AIRSPD_TRIM / V_c,
V_c the airspeed within [FW_AIRSPD_STALL, FW_AIRSPD_MAX]; I += max(0, 1 - (e/400 deg/s)^2)
K_I e T within +-IMAX, not towards an axis the allocation saturated; trim(V) = TRIM_x plus
FW_DTRIM_x_VMIN/VMAX interpolated from FW_AIRSPD_MIN/TRIM/MAX.

Allocation (generic flying wing ``3000_generic_wing``: CA_SV_CS0 left elevon TRQ_R -0.5,
TRQ_P 0.5; CS1 right elevon 0.5, 0.5; pseudo-inverse): left = -tau_roll + tau_pitch,
right = tau_roll + tau_pitch, within [-1, 1], trailing edge up positive; deflection =
-value * travel in our convention (trailing edge down positive). Throttle to voltage as an
ESC's duty: V = throttle * V_batt. No yaw actuator: the yaw rate loop has nothing to drive.

Airspeed: the pitot's (PX4's sensors module: differential pressure averaged over >= 50 ms,
IAS = sqrt(2 dp / rho_0), TAS from the static pressure and temperature) while it is fresh
(less than 1 s old, as the controllers require), else the observer's estimate (PX4's
airspeed selector with a synthetic fallback). Attitude, rates and the climb rate come from the
observer (the same IMU-only estimate our law flies on).
"""

from __future__ import annotations

import logging
import math
from typing import NamedTuple

from aircraft.propulsion import omega_for_voltage, simplified_thrust_n
from aircraft.wing.mixer import elevator_aileron
from common.units import G_MPS2, RHO_SEA_LEVEL_KGPM3
from controller.flight_controller import AirData
from controller.wing.design import Design
from controller.wing.law import Command, Reference
from controller.wing.px4_params import Px4Params
from observer.luenberger import StateEstimate

log = logging.getLogger(__name__)

R_AIR_JPKGK = 287.05
"""Specific gas constant of dry air (rho = p / (R T), as PX4's TAS from CAS)."""
PITOT_WINDOW_S = 0.05
"""PX4's sensors module averages the differential pressure over windows of at least 50 ms."""
AIRSPEED_TIMEOUT_S = 1.0
"""The controllers use a validated airspeed less than 1 s old (else their fallback)."""
ASPD_SP_SLEW_MPS2 = 1.0
"""TECS's hard-coded airspeed-setpoint slew rate."""
UNDERSPEED_FRACTION = 0.15
"""TECS's hard-coded underspeed error bound, a fraction of the trim airspeed."""
RATE_I_FADE_RADPS = math.radians(400.0)
"""The rate integrator's input fades with (e / 400 deg/s)^2."""
ROLL_COORDINATION_MAX_RAD = math.radians(80.0)


class _State(NamedTuple):
    """Everything a cycle carries to the next (a named tuple: one per cycle)."""

    v_mps: float              # TECS airspeed filter
    vdot_mps2: float
    v_sp_mps: float           # slewed airspeed setpoint
    hdot_sp_mps: float        # smoothed height-rate setpoint
    ste_rate_est: float       # filtered total energy rate
    throttle_i: float
    pitch_i_rad: float
    pitch_sp_rad: float       # TECS pitch, relative to FW_PSP_OFF
    throttle: float
    phi_sp_rad: float         # slewed roll setpoint
    roll_i: float             # rate integrators (normalised torque)
    pitch_rate_i: float
    roll_saturation: int      # +1 / -1: the allocation could not give more / less torque
    pitch_saturation: int
    pitot_sum_pa: float       # the open averaging window of the pitot
    pitot_samples: int
    pitot_window_s: float
    pitot_tas_mps: float      # the last published pitot airspeed and its age
    pitot_age_s: float


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _interpolate(x: float, x0: float, x1: float, y0: float, y1: float) -> float:
    """Linear from (x0, y0) to (x1, y1), held beyond the ends."""
    if x1 == x0:
        return y1
    w = _clamp((x - x0) / (x1 - x0), 0.0, 1.0)
    return y0 + w * (y1 - y0)


def airspeed_filter_gain(p: Px4Params) -> tuple[float, float, float, float]:
    """TECS's steady-state airspeed Kalman gain (K00, K01, K10, K11), continuous, from
    FW_T_SPD_STD, FW_T_SPD_DEV_STD and FW_T_SPD_PRC_STD."""
    a = 1.0 / p.fw_t_spd_std_mps
    q = p.fw_t_spd_prc_std_mps2
    b = q / p.fw_t_spd_dev_std_mps2**2
    d = a + b
    c = math.sqrt(q * (2.0 * a + b))
    return a * c / d, b / d, a * a * q / d, b * c / d


def pitot_tas_mps(mean_diff_pressure_pa: float, static_pressure_pa: float, temperature_k: float) -> float:
    """True airspeed from a differential pressure: IAS = sqrt(2 dp / rho_0) (signed), scaled
    by sqrt(rho_0 / rho), rho = p / (R T)."""
    ias = math.copysign(math.sqrt(2.0 * abs(mean_diff_pressure_pa) / RHO_SEA_LEVEL_KGPM3),
                        mean_diff_pressure_pa)
    rho = static_pressure_pa / (R_AIR_JPKGK * temperature_k)
    return ias * math.sqrt(RHO_SEA_LEVEL_KGPM3 / rho)


class Px4Law:
    """The baseline law: one ``advance_and_command`` per control period (``command`` alone for
    another reference in the same period, changing nothing); ``air_data`` for each air-data
    sample (a pitot), used from the next cycle on."""

    def __init__(self, design: Design, params: Px4Params) -> None:
        self.design = design
        self.params = params
        self.dt_s = 1.0 / design.options.imu_rate_hz
        self._k = airspeed_filter_gain(params)
        self._state: _State | None = None
        self._air: list[AirData] = []
        self.airspeed_source = "observer"   # what the last cycle flew on: observer or pitot
        p = params
        self._travel = design.params.elevon_max_rad
        self._v_batt = design.params.battery_voltage_v
        self._ste_max = p.fw_t_clmb_max_mps * G_MPS2
        self._ste_min = -p.fw_t_sink_min_mps * G_MPS2
        self._psp_off = math.radians(p.fw_psp_off_deg)
        self._pitch_lim = (math.radians(p.fw_p_lim_min_deg) - self._psp_off,
                           math.radians(p.fw_p_lim_max_deg) - self._psp_off)
        self._r_lim = math.radians(p.fw_r_lim_deg)
        self._r_slew = math.radians(p.fw_pn_r_slew_max_degps)
        self._r_rmax = math.radians(p.fw_r_rmax_degps)
        self._p_rmax = (math.radians(p.fw_p_rmax_neg_degps), math.radians(p.fw_p_rmax_pos_degps))

    # --- the FlightController's interface -------------------------------------------------------
    def hold_reference(self) -> Reference:
        """Level flight at the trim airspeed (the wing's hold references)."""
        return Reference(self.design.nominal.model.trim.u_mps, 0.0, 0.0)

    def hold_command(self) -> Command:
        """What the warm-up flies: FW_THR_TRIM and the trim torques through the allocation,
        which for this set-up are the trim's own voltage and elevons."""
        p = self.params
        left, right, _, _ = self._allocate(p.trim_roll, p.trim_pitch)
        thr = p.fw_thr_trim
        return self._command(left, right, thr, self.design.nominal.model.trim.u_mps, 0.0,
                             0.0, False)

    def air_data(self, sample: AirData) -> None:
        """An air-data sample, taken into the next cycle (non-finite ones are dropped)."""
        if all(math.isfinite(v) for v in sample):
            self._air.append(sample)

    def command(self, est: StateEstimate, ref: Reference) -> Command:
        """The command of a cycle from the current state, not kept."""
        return self._cycle(est, ref, self._state or self._initial(est), ())[0]

    def advance_and_command(self, est: StateEstimate, ref: Reference) -> Command:
        """One cycle: the air data received since the last, every loop's state, the command."""
        air, self._air = self._air, []
        cmd, self._state = self._cycle(est, ref, self._state or self._initial(est), air)
        return cmd

    # --- the cycle ------------------------------------------------------------------------------
    def _initial(self, est: StateEstimate) -> _State:
        """The loops engage where the aircraft is: filters at the estimate, setpoints at the
        current airspeed, climb rate, pitch and roll, integrators empty."""
        v = est.airspeed_mps
        hdot = v * math.sin(est.gamma_rad)
        return _State(v_mps=v, vdot_mps2=0.0, v_sp_mps=v, hdot_sp_mps=hdot,
                      ste_rate_est=G_MPS2 * hdot, throttle_i=0.0, pitch_i_rad=0.0,
                      pitch_sp_rad=est.theta_rad - self._psp_off, throttle=self.params.fw_thr_trim,
                      phi_sp_rad=est.phi_rad, roll_i=0.0, pitch_rate_i=0.0, roll_saturation=0,
                      pitch_saturation=0, pitot_sum_pa=0.0, pitot_samples=0, pitot_window_s=0.0,
                      pitot_tas_mps=math.nan, pitot_age_s=math.inf)

    def _pitot(self, s: _State, air: tuple | list) -> tuple[float, int, float, float, float]:
        """The pitot's averaging window after this cycle's samples: (sum, samples, window age,
        published TAS, its age)."""
        total, n, window, tas, age = (s.pitot_sum_pa, s.pitot_samples, s.pitot_window_s + self.dt_s,
                                      s.pitot_tas_mps, s.pitot_age_s + self.dt_s)
        for a in air:
            total += a.diff_pressure_hpa * 100.0
            n += 1
            if window >= PITOT_WINDOW_S:
                tas = pitot_tas_mps(total / n, a.abs_pressure_hpa * 100.0, a.temperature_degc + 273.15)
                total, n, window, age = 0.0, 0, 0.0, 0.0
        return total, n, window, tas, age

    def _cycle(self, est: StateEstimate, ref: Reference, s: _State, air) -> tuple[Command, _State]:
        p, dt = self.params, self.dt_s
        g = G_MPS2
        pitot = self._pitot(s, air)
        fresh = pitot[4] < AIRSPEED_TIMEOUT_S and math.isfinite(pitot[3])
        v_meas = pitot[3] if fresh else est.airspeed_mps
        self.airspeed_source = "pitot" if fresh else "observer"

        # --- TECS: airspeed filter
        k00, k01, k10, k11 = self._k
        v_pred = s.v_mps + dt * s.vdot_mps2
        ev, ea = v_meas - v_pred, -s.vdot_mps2
        v = max(v_pred + dt * (k00 * ev + k01 * ea), 0.0)
        vdot = s.vdot_mps2 + dt * (k10 * ev + k11 * ea)
        v_tecs = max(v, 1.0)

        # --- roll setpoint (the guidance's, slewed) and the load factors
        phi_target = _clamp(ref.phi_rad, -self._r_lim, self._r_lim)
        step = self._r_slew * dt
        phi_sp = s.phi_sp_rad + _clamp(phi_target - s.phi_sp_rad, -step, step)
        phi_m = _clamp(est.phi_rad, -ROLL_COORDINATION_MAX_RAD, ROLL_COORDINATION_MAX_RAD)
        n_load = 1.0 / math.cos(phi_m)

        # --- TECS: setpoints
        # The scenario asks for u; PX4 flies an airspeed: the same flight at the estimate's V/u.
        v_ref = ref.u_mps * est.airspeed_mps / max(est.u_mps, 1.0)
        v_min = p.fw_airspd_min_mps * math.sqrt(1.0 / math.cos(_clamp(phi_sp, -1.4, 1.4)))
        v_target = _clamp(v_ref, v_min, p.fw_airspd_max_mps)
        step = ASPD_SP_SLEW_MPS2 * dt
        v_sp = s.v_sp_mps + _clamp(v_target - s.v_sp_mps, -step, step)
        ste_max, ste_min = self._ste_max, self._ste_min
        vdot_sp = _clamp((v_sp - v_tecs) / p.fw_t_tas_tc_s, 0.5 * ste_min / v_tecs, 0.5 * ste_max / v_tecs)
        hdot_target = _clamp(v_tecs * math.sin(ref.gamma_rad), -p.fw_t_sink_max_mps, p.fw_t_clmb_max_mps)
        step = p.fw_t_vert_acc_mps2 * dt
        hdot_sp = s.hdot_sp_mps + _clamp(hdot_target - s.hdot_sp_mps, -step, step)
        hdot = est.airspeed_mps * math.sin(est.gamma_rad)

        spe_sp, ske_sp = g * hdot_sp, v_tecs * vdot_sp
        spe, ske = g * hdot, v_tecs * vdot
        bound = UNDERSPEED_FRACTION * p.fw_airspd_trim_mps
        r_us = _clamp((v_min - bound - v_tecs) / bound, 0.0, 1.0)

        # --- TECS: throttle on the total energy rate
        ste_sp = _clamp(spe_sp + ske_sp + p.fw_t_rll2thr * (n_load - 1.0), ste_min, ste_max)
        ste_est = s.ste_rate_est + (spe + ske - s.ste_rate_est) * dt / (dt + p.fw_t_ste_r_tc_s)
        t_trim = self._trim_throttle(v_sp)
        if ste_sp >= 0.0:
            t_ff = t_trim + ste_sp * (p.fw_thr_max - t_trim) / ste_max
        else:
            t_ff = t_trim - ste_sp * (t_trim - p.fw_thr_min) / ste_min
        e_ste = ste_sp - ste_est
        span = ste_max - ste_min
        thr_i_in = e_ste * p.fw_t_thr_integ * dt / span * (1.0 - r_us)
        if s.throttle >= p.fw_thr_max:
            thr_i_in = min(thr_i_in, 0.0)
        elif s.throttle <= p.fw_thr_min:
            thr_i_in = max(thr_i_in, 0.0)
        thr_i = _clamp(s.throttle_i + thr_i_in, -p.fw_t_thr_i_max, p.fw_t_thr_i_max)
        throttle = t_ff + e_ste * p.fw_t_thr_damping / span + thr_i
        throttle = r_us * p.fw_thr_max + (1.0 - r_us) * throttle
        throttle = _clamp(throttle, p.fw_thr_min, p.fw_thr_max)

        # --- TECS: pitch on the energy balance rate
        w = _clamp(p.fw_t_spdweight, 0.0, 2.0)
        w = 2.0 * r_us + (1.0 - r_us) * w
        w_spe, w_ske = _clamp(2.0 - w, 0.0, 1.0), _clamp(w, 0.0, 1.0)
        seb_sp = w_spe * spe_sp - w_ske * ske_sp
        e_seb = seb_sp - (w_spe * spe - w_ske * ske)
        vg = v_tecs * g
        lo, hi = self._pitch_lim
        pitch_i_in = e_seb * p.fw_t_i_gain_pit / vg * dt
        if s.pitch_sp_rad >= hi:
            pitch_i_in = min(pitch_i_in, 0.0)
        elif s.pitch_sp_rad <= lo:
            pitch_i_in = max(pitch_i_in, 0.0)
        pitch_i = _clamp(s.pitch_i_rad + pitch_i_in, -p.fw_t_ptch_i_max_rad, p.fw_t_ptch_i_max_rad)
        pitch = _clamp((e_seb * p.fw_t_ptch_damp + p.fw_t_seb_r_ff * seb_sp) / vg + pitch_i, lo, hi)
        step = dt * p.fw_t_vert_acc_mps2 / v_tecs
        pitch = _clamp(_clamp(pitch, s.pitch_sp_rad - step, s.pitch_sp_rad + step), lo, hi)
        theta_sp = pitch + self._psp_off

        # --- attitude: angle P with time constants, turn coordination
        phi, theta = est.phi_rad, est.theta_rad
        v_c = _clamp(v_meas, p.fw_airspd_stall_mps, p.fw_airspd_max_mps)
        phi_dot_sp = (phi_sp - phi) / p.fw_r_tc_s
        theta_dot_sp = (theta_sp - theta) / p.fw_p_tc_s
        phi_c = _clamp(phi_m, -abs(phi_sp), abs(phi_sp))
        psi_dot_sp = math.tan(phi_c) * math.cos(theta) * g / v_c
        st, ct, sf, cf = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
        p_sp = _clamp(phi_dot_sp - st * psi_dot_sp, -self._r_rmax, self._r_rmax)
        q_sp = _clamp(cf * theta_dot_sp + ct * sf * psi_dot_sp, -self._p_rmax[0], self._p_rmax[1])

        # --- rates: PI on the error, feed-forward of the setpoint, airspeed scaling, trims
        scale = p.fw_airspd_trim_mps / v_c if p.fw_arsp_scale_en else 1.0
        e_p, e_q = p_sp - est.p_radps, q_sp - est.q_radps
        tau_r = _clamp(scale * scale * (p.fw_rr_p * e_p + s.roll_i) + scale * p.fw_rr_ff * p_sp
                       + self._trim(v_c, p.trim_roll, p.fw_dtrim_r_vmin, p.fw_dtrim_r_vmax), -1.0, 1.0)
        tau_p = _clamp(scale * scale * (p.fw_pr_p * e_q + s.pitch_rate_i) + scale * p.fw_pr_ff * q_sp
                       + self._trim(v_c, p.trim_pitch, p.fw_dtrim_p_vmin, p.fw_dtrim_p_vmax), -1.0, 1.0)
        roll_i = self._integrate(s.roll_i, e_p, p.fw_rr_i, p.fw_rr_imax, s.roll_saturation)
        pitch_rate_i = self._integrate(s.pitch_rate_i, e_q, p.fw_pr_i, p.fw_pr_imax, s.pitch_saturation)

        # --- allocation, throttle, the command
        left, right, roll_sat, pitch_sat = self._allocate(tau_r, tau_p)
        cmd = self._command(left, right, throttle, v_tecs, hdot_sp, ref.gamma_rad,
                            roll_sat != 0 or pitch_sat != 0, est)
        state = _State(v, vdot, v_sp, hdot_sp, ste_est, thr_i, pitch_i, pitch, throttle, phi_sp,
                       roll_i, pitch_rate_i, roll_sat, pitch_sat, *pitot)
        return cmd, state

    # --- pieces ---------------------------------------------------------------------------------
    def _trim_throttle(self, v_sp: float) -> float:
        """FW_THR_TRIM moved with the airspeed setpoint along FW_THR_ASPD_MIN/MAX (0: off)."""
        p = self.params
        if v_sp < p.fw_airspd_trim_mps and p.fw_thr_aspd_min > 0.0:
            return _interpolate(v_sp, p.fw_airspd_min_mps, p.fw_airspd_trim_mps, p.fw_thr_aspd_min, p.fw_thr_trim)
        if v_sp > p.fw_airspd_trim_mps and p.fw_thr_aspd_max > 0.0:
            return _interpolate(v_sp, p.fw_airspd_trim_mps, p.fw_airspd_max_mps, p.fw_thr_trim, p.fw_thr_aspd_max)
        return p.fw_thr_trim

    def _trim(self, v: float, trim: float, d_vmin: float, d_vmax: float) -> float:
        """TRIM_x plus FW_DTRIM_x_VMIN/VMAX interpolated on the airspeed."""
        p = self.params
        if v < p.fw_airspd_trim_mps:
            return trim + _interpolate(v, p.fw_airspd_min_mps, p.fw_airspd_trim_mps, d_vmin, 0.0)
        return trim + _interpolate(v, p.fw_airspd_trim_mps, p.fw_airspd_max_mps, 0.0, d_vmax)

    def _integrate(self, i: float, e: float, k_i: float, i_max: float, saturation: int) -> float:
        """The rate integrator: its input faded for large errors and held towards a saturated
        axis, the result within +-IMAX."""
        if saturation > 0:
            e = min(e, 0.0)
        elif saturation < 0:
            e = max(e, 0.0)
        fade = max(0.0, 1.0 - (e / RATE_I_FADE_RADPS) ** 2)
        return _clamp(i + fade * k_i * e * self.dt_s, -i_max, i_max)

    def _allocate(self, tau_r: float, tau_p: float) -> tuple[float, float, int, int]:
        """The flying wing's pseudo-inverse allocation: (left, right) deflections in our
        convention, clipped, and each axis's saturation (+1 when it got less torque than
        asked, -1 when more)."""
        a_l = _clamp(-tau_r + tau_p, -1.0, 1.0)
        a_r = _clamp(tau_r + tau_p, -1.0, 1.0)
        miss_r = tau_r - 0.5 * (a_r - a_l)
        miss_p = tau_p - 0.5 * (a_r + a_l)
        sat = lambda m: 1 if m > 1e-6 else -1 if m < -1e-6 else 0   # noqa: E731
        return -a_l * self._travel, -a_r * self._travel, sat(miss_r), sat(miss_p)

    def _command(self, left: float, right: float, throttle: float, v_mps: float, hdot_sp: float,
                 gamma_asked: float, saturated: bool, est: StateEstimate | None = None) -> Command:
        """The wing's Command: elevons, the ESC's voltage (duty x battery), the model's thrust
        at it (what the eq. 27 observer in shadow takes), and the slope TECS flies."""
        voltage = throttle * self._v_batt
        u_air = max(est.u_mps if est is not None else v_mps, 1.0)
        d = self.design
        omega = omega_for_voltage(voltage, u_air, d.propeller, d.params.motor)
        thrust = simplified_thrust_n(omega, u_air, d.propeller) + d.nominal.observer.thrust_offset_n
        v = max(v_mps, 1.0)
        gamma_flown = math.asin(_clamp(hdot_sp / v, -1.0, 1.0))
        limit = math.asin(min(self.params.fw_t_clmb_max_mps / v, 1.0))
        elevator, aileron = elevator_aileron(left, right)
        return Command(left, right, voltage, elevator, aileron, thrust, gamma_flown, limit,
                       gamma_asked > limit, saturated or throttle >= self.params.fw_thr_max
                       or throttle <= self.params.fw_thr_min)

