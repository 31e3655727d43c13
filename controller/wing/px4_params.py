"""The PX4-style baseline's parameter set: PX4's defaults, the wing's set-up, the tuned gains.

Every field is a PX4 parameter, named as in PX4's parameter reference
(https://docs.px4.io/main/en/advanced_config/parameter_reference.html) in lower case with its
unit appended, in PX4's own units (degrees where PX4 takes degrees), so that a value can be
read against the reference and typed into a real autopilot. The defaults are PX4's (the
``fw_att_control``, ``fw_rate_control``, ``fw_lat_lon_control``/TECS and control-allocation
parameter files of v1.15-v1.18); the table in docs/px4-baseline.md gives the source of each.

Three layers, as a user builds a PX4 airframe:

1. :class:`Px4Params` with no argument: PX4's defaults.
2. :func:`airframe_setup`: what PX4's trimming and TECS guides have the user set for the
   airframe before any gain is touched (airspeeds, trims, throttle at trim, climb and sink
   limits), each the value a trimmed flight of this wing shows, computed from the plant's own
   trim (the same numbers a log gives, without its noise).
3. The tuned gains (``px4_tuned.json`` in the airframe's folder, written by ``flightnode tune
   --law px4 --write``): what the documented tuning procedure found (``controller.wing.px4_tuning``).

Plain numbers and numpy-free arithmetic: the flight node imports this.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from aircraft.propulsion import omega_for_voltage, simplified_thrust_n
from common.errors import InputError
from common.units import G_MPS2
from controller.wing.design import Design, PointDesign

TUNED_FILE_NAME = "px4_tuned.json"
"""The tuned gains of an airframe, in its folder, as a PX4 user keeps a parameter file for an
airframe (``flightnode tune --law px4 --write`` writes it)."""


@dataclass(frozen=True)
class Px4Params:
    """PX4 fixed-wing parameters the baseline uses; the defaults are PX4's.

    Units: the suffix of each name (``_s``, ``_deg``, ``_degps``, ``_mps``, ``_mps2``); rate
    gains in normalised torque (-1..1) per rad/s (P, FF) or per rad of integrated rate error
    (I), as PX4's "%/rad/s"; throttle and trims normalised (0..1, -1..1).
    """

    # --- attitude loops (fw_att_control_params.yaml)
    fw_r_tc_s: float = 0.4
    fw_p_tc_s: float = 0.4
    fw_r_rmax_degps: float = 70.0
    fw_p_rmax_pos_degps: float = 60.0
    fw_p_rmax_neg_degps: float = 60.0
    # --- rate loops (fw_rate_control_params.yaml); D terms default to 0 and are left there
    fw_rr_p: float = 0.05
    fw_rr_i: float = 0.1
    fw_rr_ff: float = 0.5
    fw_rr_imax: float = 0.2
    fw_pr_p: float = 0.08
    fw_pr_i: float = 0.1
    fw_pr_ff: float = 0.5
    fw_pr_imax: float = 0.4
    fw_arsp_scale_en: bool = True
    # --- airspeeds (calibrated in PX4; taken as true airspeed here, see docs/px4-baseline.md)
    fw_airspd_stall_mps: float = 7.0
    fw_airspd_min_mps: float = 10.0
    fw_airspd_trim_mps: float = 15.0
    fw_airspd_max_mps: float = 20.0
    # --- trims (commander_params.c, fw_rate_control, control allocation)
    fw_psp_off_deg: float = 0.0
    trim_roll: float = 0.0             # normalised torque of level flight at trim airspeed
    trim_pitch: float = 0.0
    fw_dtrim_r_vmin: float = 0.0
    fw_dtrim_r_vmax: float = 0.0
    fw_dtrim_p_vmin: float = 0.0
    fw_dtrim_p_vmax: float = 0.0
    # --- attitude limits of the altitude-controlled modes (fw_lat_lon / path navigation)
    fw_r_lim_deg: float = 50.0
    fw_p_lim_min_deg: float = -30.0
    fw_p_lim_max_deg: float = 30.0
    fw_pn_r_slew_max_degps: float = 90.0
    # --- TECS (fw_lat_long_params)
    fw_t_clmb_max_mps: float = 5.0
    fw_t_sink_min_mps: float = 2.0
    fw_t_sink_max_mps: float = 5.0
    fw_t_tas_tc_s: float = 5.0
    fw_t_thr_damping: float = 0.05
    fw_t_thr_integ: float = 0.02
    fw_t_thr_i_max: float = 0.3
    fw_t_i_gain_pit: float = 0.1
    fw_t_ptch_i_max_rad: float = 0.5
    fw_t_ptch_damp: float = 0.1
    fw_t_spdweight: float = 1.0
    fw_t_seb_r_ff: float = 1.0
    fw_t_ste_r_tc_s: float = 0.4
    fw_t_vert_acc_mps2: float = 7.0
    fw_t_rll2thr: float = 15.0
    fw_t_spd_std_mps: float = 0.07
    fw_t_spd_dev_std_mps2: float = 0.2
    fw_t_spd_prc_std_mps2: float = 0.2
    # --- throttle and its performance model
    fw_thr_trim: float = 0.6
    fw_thr_min: float = 0.0
    fw_thr_max: float = 1.0
    fw_thr_aspd_min: float = 0.0       # 0: no mapping of trim throttle on airspeed
    fw_thr_aspd_max: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, bool) or math.isfinite(value)):
                raise ValueError(f"PX4 parameter {px4_name(f.name)} = {value} is not a number")
        for name in ("fw_r_tc_s", "fw_p_tc_s", "fw_t_tas_tc_s", "fw_t_ste_r_tc_s",
                     "fw_airspd_stall_mps", "fw_t_clmb_max_mps", "fw_t_sink_min_mps"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"PX4 parameter {px4_name(name)} must be positive")
        if not (self.fw_airspd_stall_mps <= self.fw_airspd_min_mps < self.fw_airspd_trim_mps
                < self.fw_airspd_max_mps):
            raise ValueError("PX4 airspeeds must satisfy STALL <= MIN < TRIM < MAX")
        if not self.fw_thr_min <= self.fw_thr_trim <= self.fw_thr_max:
            raise ValueError("PX4 throttles must satisfy FW_THR_MIN <= FW_THR_TRIM <= FW_THR_MAX")

    def replaced(self, **changes: float) -> Px4Params:
        return dataclasses.replace(self, **changes)

    def as_px4(self) -> dict[str, float]:
        """{PX4 name: value}, as a parameter file holds them."""
        return {px4_name(f.name): getattr(self, f.name) for f in fields(self)}


_UNIT_SUFFIXES = ("_degps", "_deg", "_mps2", "_mps", "_rad", "_s")


def px4_name(field_name: str) -> str:
    """``fw_r_tc_s`` -> ``FW_R_TC``: the PX4 parameter a field is."""
    for suffix in _UNIT_SUFFIXES:
        if field_name.endswith(suffix):
            field_name = field_name[: -len(suffix)]
            break
    return field_name.upper()


def field_of(px4: str) -> str:
    """``FW_R_TC`` -> ``fw_r_tc_s``: the field of a PX4 parameter name."""
    for f in fields(Px4Params):
        if px4_name(f.name) == px4.upper():
            return f.name
    raise KeyError(f"no PX4 parameter {px4!r} in the baseline")


# --------------------------------------------------------------------------------------------
# the airframe's set-up (PX4's trimming guide and TECS tuning guide, before any gain)
# --------------------------------------------------------------------------------------------


def _surface_norm(design: Design, deflection_rad: float) -> float:
    """A deflection of ours (trailing edge down positive) as PX4's normalised actuator value
    (trailing edge up positive: docs.px4.io, "Control Surface Deflection Convention")."""
    return -deflection_rad / design.params.elevon_max_rad


def _trim_torques(design: Design, point: PointDesign) -> tuple[float, float]:
    """(roll, pitch) normalised torque of a trim's surfaces through PX4's flying-wing
    allocation (left = -roll + pitch, right = roll + pitch, surfaces TE up positive)."""
    t = point.model.trim
    left = _surface_norm(design, t.elevator_rad - t.aileron_rad)
    right = _surface_norm(design, t.elevator_rad + t.aileron_rad)
    return 0.5 * (right - left), 0.5 * (right + left)


def _steady_climb_rate_mps(design: Design, point: PointDesign, voltage_v: float) -> float:
    """The climb rate at ``voltage_v`` and the point's airspeed: V (F - D) / (m g), F the
    propeller model's thrust there and D the level drag (the trim thrust). Positive: climb."""
    t = point.model.trim
    omega = omega_for_voltage(voltage_v, t.airspeed_mps, design.propeller, design.params.motor)
    thrust = simplified_thrust_n(omega, t.airspeed_mps, design.propeller) + point.observer.thrust_offset_n
    return t.airspeed_mps * (thrust - t.thrust_n) / (design.params.mass_kg * G_MPS2)


def airframe_setup(design: Design, base: Px4Params | None = None) -> Px4Params:
    """PX4's defaults (or ``base``) with what the trimming and TECS guides have the user set
    for this airframe, from its trimmed flight at the design airspeed and at the ends of the
    airspeed range it is flown over (docs.px4.io config_fw/trimming_guide_fixedwing and
    position_tuning_guide_fixedwing):

    * FW_AIRSPD_TRIM the cruise airspeed; FW_AIRSPD_MIN and FW_AIRSPD_MAX the slowest and the
      fastest trimmed flight of the design's schedule (the elevons' travel ends below the one,
      the battery above the other); FW_AIRSPD_STALL the stall speed;
    * FW_PSP_OFF the pitch of level flight at trim airspeed;
    * TRIM_PITCH and TRIM_ROLL the torques of the trim elevons through the flying-wing
      allocation (the wing flies with 16 deg of reflex: TRIM_PITCH 0.54, past the +-0.5 a PX4
      ground station accepts, so a real user would put the excess in the linkage, which acts
      the same); FW_DTRIM_P/R_VMIN/VMAX the change of the trim torque at FW_AIRSPD_MIN and
      FW_AIRSPD_MAX (the trimming guide's optional step);
    * FW_THR_TRIM the throttle (ESC duty, motor voltage over battery voltage) of level flight at
      trim airspeed, FW_THR_ASPD_MIN/MAX at FW_AIRSPD_MIN/MAX;
    * FW_T_CLMB_MAX the climb rate at full throttle and FW_T_SINK_MIN the sink rate at zero
      throttle, both at trim airspeed.
    """
    p = base or Px4Params()
    points = design.points
    nominal, slow, fast = design.nominal, points[0], points[-1]
    v_batt = design.params.battery_voltage_v
    t = nominal.model.trim
    roll0, pitch0 = _trim_torques(design, nominal)
    roll_lo, pitch_lo = _trim_torques(design, slow)
    roll_hi, pitch_hi = _trim_torques(design, fast)
    return p.replaced(
        fw_airspd_trim_mps=t.airspeed_mps,
        fw_airspd_min_mps=slow.model.trim.airspeed_mps,
        fw_airspd_max_mps=fast.model.trim.airspeed_mps,
        fw_airspd_stall_mps=t.stall_speed_mps,
        fw_psp_off_deg=math.degrees(t.theta_rad),
        trim_roll=roll0, trim_pitch=pitch0,
        fw_dtrim_r_vmin=roll_lo - roll0, fw_dtrim_r_vmax=roll_hi - roll0,
        fw_dtrim_p_vmin=pitch_lo - pitch0, fw_dtrim_p_vmax=pitch_hi - pitch0,
        fw_thr_trim=t.voltage_v / v_batt,
        fw_thr_aspd_min=slow.model.trim.voltage_v / v_batt,
        fw_thr_aspd_max=fast.model.trim.voltage_v / v_batt,
        fw_t_clmb_max_mps=_steady_climb_rate_mps(design, nominal, v_batt),
        fw_t_sink_min_mps=-_steady_climb_rate_mps(design, nominal, 0.0),
    )


# --------------------------------------------------------------------------------------------
# the tuned gains
# --------------------------------------------------------------------------------------------


def tuned_path(design: Design) -> Path:
    """Where the tuned gains of the design's airframe are kept."""
    return Path(design.params.folder) / TUNED_FILE_NAME


def read_tuned(path: Path) -> dict[str, Any]:
    """The tuning record: ``{"params": {PX4 name: value}, ...}`` (the search's provenance
    beside it); an empty set of params if the file does not exist."""
    if not path.is_file():
        return {"params": {}}
    try:
        record = json.loads(path.read_text())
        params = record["params"]
        if not isinstance(params, dict):
            raise TypeError("params is not a mapping")
        for name, value in params.items():
            field_of(name)
            float(value)
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a tuning record of the PX4 baseline ({exc})") from None
    return record


def with_tuned(setup: Px4Params, tuned: dict[str, float]) -> Px4Params:
    """The set-up with the tuned parameters (PX4 names) in place."""
    return setup.replaced(**{field_of(k): float(v) for k, v in tuned.items()})


def tuned_params(design: Design, tuning: str = "tuned", path: Path | None = None) -> Px4Params:
    """The parameter set the baseline flies: ``tuning`` "defaults" (PX4's defaults with the
    airframe's set-up) or "tuned" (with the tuned gains of ``path``, by default the airframe's
    :func:`tuned_path`, on top)."""
    setup = airframe_setup(design)
    if tuning == "defaults":
        return setup
    if tuning != "tuned":
        raise ValueError(f"PX4 tuning {tuning!r}: defaults or tuned")
    return with_tuned(setup, read_tuned(path or tuned_path(design))["params"])


LAW_TUNINGS = {"px4": "tuned", "px4-default": "defaults"}
"""The baseline's law names: the tuned set, or PX4's defaults with the airframe's set-up."""


def law_params(design: Design, law: str, path: Path | None = None) -> Px4Params:
    """The parameters of a law name: ``px4`` or ``px4-default``, optionally followed by
    ``:NAME=VALUE,...`` (PX4 names) set on top, e.g. ``px4:FW_R_TC=0.5,FW_RR_P=0.1``."""
    base, _, overrides = law.partition(":")
    if base not in LAW_TUNINGS:
        raise InputError(f"law {law!r}: {', '.join(LAW_TUNINGS)}, optionally with :NAME=VALUE,...")
    params = tuned_params(design, LAW_TUNINGS[base], path)
    changes: dict[str, float] = {}
    for item in filter(None, overrides.split(",")):
        name, eq, value = item.partition("=")
        try:
            changes[field_of(name.strip())] = float(value)
        except (KeyError, ValueError):
            raise InputError(f"law {law!r}: {item!r} is not NAME=VALUE of a PX4 parameter the "
                             "baseline has") from None
        if not eq:
            raise InputError(f"law {law!r}: {item!r} is not NAME=VALUE")
    try:
        return params.replaced(**changes)
    except ValueError as exc:
        raise InputError(f"law {law!r}: {exc}") from None


# --------------------------------------------------------------------------------------------
# what `flightnode design --law px4` prints
# --------------------------------------------------------------------------------------------


def parameter_report(design: Design, law: str) -> dict[str, Any]:
    """Every PX4 parameter the law flies, with PX4's default and where its value comes from
    (PX4's default, the airframe's set-up, the tuning, or the law name's own NAME=VALUE)."""
    defaults = Px4Params().as_px4()
    setup = airframe_setup(design).as_px4()
    path = tuned_path(design)
    tuned = read_tuned(path)
    flown = law_params(design, law).as_px4()
    base = law.partition(":")[0]
    rows = []
    for name, value in flown.items():
        if base == "px4" and name in tuned["params"] and value == float(tuned["params"][name]):
            source = "tuned"
        elif value == setup[name] and setup[name] != defaults[name]:
            source = "set-up"
        elif value == defaults[name]:
            source = "PX4 default"
        else:
            source = "law name"
        rows.append({"name": name, "value": value, "default": defaults[name], "source": source})
    return {"airframe": design.params.name, "law": law, "parameters": rows,
            "tuned_file": str(path), "tuned_by": tuned.get("command"),
            "tuning": {k: tuned.get("found_by", {}).get(k) for k in
                       ("flights", "budget_flights", "cost_of_the_set_up", "cost_tuned", "scenario", "seed")}}


def parameter_text(report: dict[str, Any]) -> str:
    """The parameter report as ``flightnode design --law px4`` prints it."""
    from common.text import table

    def show(v: Any) -> str:
        return str(int(v)) if isinstance(v, bool) else f"{v:.6g}"

    rows = [(r["name"], show(r["value"]), show(r["default"]), r["source"]) for r in report["parameters"]]
    t = report["tuning"]
    head = [f"PX4-style baseline of the {report['airframe']}: law {report['law']}"]
    if report["law"].partition(":")[0] == "px4":
        head.append(f"tuned gains from {report['tuned_file']} ({report['tuned_by']}): {t['flights']} "
                    f"flights of {t['scenario']} (seed {t['seed']}), cost {t['cost_of_the_set_up']:.3f} "
                    f"with PX4's defaults and the set-up, {t['cost_tuned']:.3f} tuned"
                    if t.get("flights") else f"no tuned gains yet ({report['tuned_file']} does not exist): "
                    "PX4's defaults with the set-up")
    out = head + ["", table(rows, ("parameter", "value", "PX4 default", "from"))]
    if report.get("roll_analysis"):
        out += ["", "The roll cascade on the design's linear lateral model (v, p, r, phi; aileron), "
                "wings level:"]
        rows = []
        for a in report["roll_analysis"]:
            zeros = ", ".join(f"{re:+.3f}" + (f"{im:+.3f}j" if im else "") for re, im in a["roll_zeros"])
            slowest = max(re for re, _ in a["px4_closed_loop"])
            rows.append((f"{a['airspeed_mps']:g}", zeros, f"{slowest:+.3f}",
                         "yes" if a["px4_stable"] else "no",
                         f"{a['px4_steady_bank_per_asked']:+.2f}" if a["px4_stable"] else "-"))
        out.append(table(rows, ("airspeed (m/s)", "zeros of phi/dA (1/s)", "largest closed-loop real part (1/s)",
                                "stable", "steady bank per asked bank")))
    return "\n".join(out)
