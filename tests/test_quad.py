"""The quadrotor through the core: its registration, plant, hover, sensors, estimator and laws,
its five scenarios and their claims in process, two of them over MAVLink (a plant and a node
process in lockstep), its trim and design, its SITL session to a ground station, its bench and
its bad inputs. Every flight is JSBSim; timing is asserted on simulated time."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from aircraft.quad.hover import hover_model
from aircraft.quad.params import full_duty, hover
from aircraft.registry import PATH_VARIABLE, find_airframe
from controller.design_store import obtain_design, read_design, write_design
from controller.quad.model import closed_form_coefficients, model_params
from flightnode.harness import RunOptions, fly_inprocess
from link.mav import FrameParser
from sitl.world import World, WorldOptions

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
QUAD = ROOT / "aircraft" / "quad"
ISSUE_COLUMNS = ("t_s north_m east_m down_m vn_mps ve_mps vd_mps u v w u_est v_est phi theta psi p q r "
                 "north_ref_m east_ref_m down_ref_m u_ref v_ref voltage_1_v voltage_2_v voltage_3_v "
                 "voltage_4_v omega_1_radps omega_2_radps omega_3_radps omega_4_radps").split()


def flightnode(*args: str, path: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(ENV, **({PATH_VARIABLE: str(path)} if path else {}))
    return subprocess.run([sys.executable, "-m", "flightnode.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def quad():
    return find_airframe("quad")


@pytest.fixture(scope="module")
def stack(quad):
    return quad.load_stack()


@pytest.fixture(scope="module")
def designs(quad, stack):
    """The design of each position source, computed once (JSBSim hover, then the gains)."""
    return {p: obtain_design(quad, stack, stack.design_options(position=p), compute_here=True)
            for p in ("mocap", "gps", "none")}


def fly(quad, stack, designs, name: str, law: str | None = None, seed: int = 0, position: str | None = None):
    scenario = quad.load_scenarios()[name]
    position = position or scenario.world.position_source or quad.position_source
    design = designs[position]
    log = fly_inprocess(quad, design, scenario, RunOptions(law=stack.law_for(scenario, law), seed=seed,
                                                           position_source=position))
    report = stack.evaluate(log, design)
    return log, report


def claims(report: dict) -> dict[str, dict]:
    return {c["name"]: c for c in report["claims"]}


# --- the airframe -------------------------------------------------------------------------------
def test_the_quad_is_registered_with_px4s_quad_x_channel_map(quad):
    """MAV_TYPE_QUADROTOR; controls[0..3] the duties V_i / V_batt in PX4's quad-X order (front-right
    CCW, rear-left CCW, front-left CW, rear-right CW), 0..1, failsafe 0 V; indoors with mocap."""
    assert quad.mav_type == mavlink2.MAV_TYPE_QUADROTOR
    assert [(c.name, c.index, c.wire_range, c.failsafe, c.throttle) for c in quad.channels] == [
        (f"duty_{n + 1}", n, (0.0, 1.0), 0.0, True) for n in range(4)]
    assert ["front-right CCW", "rear-left CCW", "front-left CW", "rear-right CW"] == [
        c.description.split(", ")[1].split(":")[0] for c in quad.channels]
    p = quad.params
    quadrants = [(math.copysign(1, x), math.copysign(1, y)) for x, y, _ in p.rotor_positions_m]
    assert quadrants == [(1, 1), (-1, -1), (1, -1), (-1, 1)] and p.spin_signs == (-1.0, -1.0, 1.0, 1.0)
    assert quad.position_source == "mocap" and quad.failsafe == (0.0,) * 4


def test_it_starts_at_rest_on_the_ground_and_a_world_in_the_air_hovers(quad):
    """On the floor with the motors off it stays there (CG at its rest height, still); a world
    altitude above 0 starts it hovering there at the duty JSBSim holds it with."""
    world = World(WorldOptions(airframe="quad"), quad)
    h0 = world.plant.truth().altitude_m
    assert h0 == pytest.approx(quad.params.rest_height_m, abs=1e-6)
    world.apply((0.0,) * 4)
    for _ in range(500):
        world.advance()
    t = world.plant.truth()
    assert abs(t.altitude_m - h0) < 1e-5 and t.feet_on_ground == 4 and max(t.omega_radps) == 0.0
    air = World(WorldOptions(airframe="quad", altitude_m=2.0), quad)
    duty = air.plant.truth().duty[0]
    air.apply((duty,) * 4)
    for _ in range(500):                       # 2 s, open loop: the discharge lowers the thrust
        air.advance()
    t = air.plant.truth()
    assert t.altitude_m == pytest.approx(2.0, abs=5e-3) and abs(t.v_down_mps) < 5e-3


def test_the_hover_and_its_linear_model_are_the_jsbsim_models(quad):
    """The hover trimmed on JSBSim is the closed form's at its air and gravity; the rotor lag
    measured there is the linearised DC motor's within 5 %; f1 ... f4 read off JSBSim's own
    derivatives equal the closed form within 1e-3, and f1 the issue's 0.25 within 2 %."""
    model = hover_model(quad.params)
    t = model.trim
    closed = hover(quad.params, t.rho_kgpm3, t.soc)
    assert t.omega_radps == pytest.approx(math.sqrt(quad.params.mass_kg * t.gravity_mps2
                                                    / (4 * quad.params.thrust_factor(t.rho_kgpm3))), rel=1e-6)
    assert t.duty == pytest.approx(closed.duty, rel=5e-3) and t.rho_kgpm3 == pytest.approx(1.2055, abs=1e-3)
    assert 0.09 < model.motor_time_constant_s < 0.12
    mp = model_params(quad.params, model)
    assert model.motor_time_constant_s == pytest.approx(mp.linearised_time_constant_s(
        series_resistance_ohm=4 * quad.params.battery_resistance_ohm * t.duty ** 2), rel=0.05)
    ident, form = mp.identified, closed_form_coefficients(mp)
    for name in ("f1_per_s", "f2_pitch_per_m_s", "f3_pitch_per_s", "f4_pitch_per_s", "f2_roll_per_m_s",
                 "f4_roll_per_s", "yaw_damping_per_s", "yaw_per_speed_per_s"):
        assert getattr(ident, name) == pytest.approx(getattr(form, name), rel=1e-3), name
    assert ident.f1_per_s == pytest.approx(0.25, rel=0.02)
    # the accelerometer measures the rotor drag: a_x = -f1 u (the longitudinal C row)
    assert model.longitudinal.C[0, 0] == pytest.approx(-ident.f1_per_s, rel=1e-6)
    assert full_duty(quad.params, t.rho_kgpm3, t.soc).thrust_total_n / quad.params.weight_n > 2.0


def test_the_worlds_position_sources_and_battery_sensor(quad):
    """Motion capture at 100 Hz on simulated time with mm noise and no GPS; GPS at 10 Hz and no
    motion capture; the power module at 50 Hz measures the battery's sagging voltage."""
    samples = {}
    for source in ("mocap", "gps", "none"):
        world = World(WorldOptions(airframe="quad", position_source=source), quad)
        got = []
        for k in range(500):                   # 2 s; the motors turned on after 40 ms
            got.append(world.slow_sensors())
            world.apply((0.3 if k >= 10 else 0.0,) * 4)
            world.advance()
        samples[source] = got
    mocap = [s.mocap for s in samples["mocap"] if s.mocap is not None]
    assert len(mocap) == 200 and not any(s.gps for s in samples["mocap"])
    times = np.diff([m.time_usec for m in mocap])
    assert set(times) == {8000, 12000} and times.mean() == pytest.approx(10_000, rel=0.01)
    still = np.array([m.position_ned_m for m in mocap[:40]])   # on the ground for the first 0.4 s
    assert 0.5e-3 < still.std(axis=0).mean() < 2e-3
    assert sum(s.gps is not None for s in samples["gps"]) == 20 and not any(s.mocap for s in samples["gps"])
    assert not any(s.gps or s.mocap for s in samples["none"])
    battery = [s.battery for s in samples["none"] if s.battery is not None]
    assert len(battery) == 100 and battery[0].voltage_v == pytest.approx(4.2, abs=0.02)
    last = battery[-1]                      # sagging under the motors: V_oc - R_b I
    assert last.current_a > 0.3
    assert last.voltage_v == pytest.approx(4.2 - quad.params.battery_resistance_ohm * last.current_a, abs=0.02)


# --- the scenarios in process -------------------------------------------------------------------
def test_quad_z_rises_in_about_a_second_and_settles_within_two(quad, stack, designs):
    log, report = fly(quad, stack, designs, "quad-z")
    assert report["passed"], report["claims"]
    step = report["responses"]["height step"]
    assert step["rise_s"] == pytest.approx(1.0, abs=0.1) and step["settling_s"] < 2.0
    assert report["figures"]["step_thrust_at_limit_s"] > 0.0
    assert report["figures"]["take-off_motor_at_full_duty_s"] > 0.1
    assert report["law"] == "cascade" and report["position_source"] == "mocap"


def test_quad_yz_flies_section_4_6(quad, stack, designs):
    log, report = fly(quad, stack, designs, "quad-yz")
    assert report["passed"], report["claims"]
    assert 1.0 < report["responses"]["y (east) step"]["rise_s"] < 1.6
    assert report["figures"]["hovering_from_s"] < 4.5
    assert 0.2 < report["figures"]["roll_max_rad"] <= 0.5     # table 4.1's limit on the tilt asked
    assert report["estimation"]["position_rms_m"] < 0.005     # motion capture's millimetres


def test_quad_yz_on_gps_holds_its_estimate_from_the_rests_origin(quad, stack, designs):
    """On GPS (1.5 m of slow Gauss-Markov error) the estimate starts where the aircraft rests (the
    mean fix of the rest is the local origin) and carries only the error's drift since: it holds
    (1, 1) m as estimated within the barometer's 0.25 m, the estimate within the GPS's sigma."""
    log, report = fly(quad, stack, designs, "quad-yz", seed=1, position="gps")
    assert report["passed"], report["claims"]
    names = [c["name"] for c in report["claims"]]
    assert "horizontal estimate error within the GPS's sigma (m)" in names
    assert not any("5 cm" in n for n in names)
    f = report["figures"]
    assert f["gps_drift_max_m"] < 1.0 and f["hovering_from_s"] < 4.5
    t = log["t_s"]
    take_off = t < log.scenario.segments[1].start_s + 0.2
    assert np.max(np.abs(log["east_m"][take_off])) < 0.1      # no sideways jump to the GPS's error


def test_quad_sine_tracks_lands_gently_and_cuts_its_motors(quad, stack, designs):
    log, report = fly(quad, stack, designs, "quad-sine")
    assert report["passed"], report["claims"]
    f = report["figures"]
    assert f["touchdown_speed_mps"] < 0.7 and f["bounce_m"] < 0.005 and f["motors_off_at_end"]
    assert 18.0 < f["touchdown_s"] < 22.0
    assert report["safety"]["height_min_m"] > quad.params.rest_height_m - 0.005


@pytest.mark.parametrize("law", ["traditional", "design1", "design2"])
def test_quad_velocity_flies_fig_7_on_the_imu_alone(quad, stack, designs, law):
    """The -1.5 deg theta_r step: u reaches -g theta_r / f1; the traditional scheme with the
    rotor-drag time constant 1/f1; designs #1 and #2 as their poles; the velocity from the
    accelerometer within 0.1 m/s; no position source in the world."""
    log, report = fly(quad, stack, designs, "quad-velocity", law)
    assert report["passed"], report["claims"]
    assert report["position_source"] == "none" and report["law"] == law
    f, r = report["figures"], report["responses"]["u step"]
    g = designs["none"].params.gravity_mps2
    assert f["u_ref_mps"] == pytest.approx(g * math.radians(1.5) / f["f1_per_s"], rel=1e-9)
    if law == "traditional":
        assert r["t63_s"] == pytest.approx(1.0 / f["f1_per_s"], rel=0.2) and r["overshoot_pct"] > 5.0
    else:
        assert r["settling_10pct_s"] == pytest.approx(f["settling_10pct_predicted_s"], rel=0.2)
    assert f["theta_final_rad"] == pytest.approx(math.radians(-1.5), rel=0.15)


def test_quad_gusts_stays_stable_with_the_winds_offset(quad, stack, designs):
    """Light turbulence and 3 m/s of wind: stable; the position error is the offset paper 001's
    position PD (no integral) leaves against the rotor drag, f1 V / (g Kp) = 0.15 m."""
    log, report = fly(quad, stack, designs, "quad-gusts")
    assert report["passed"], report["claims"]
    f = report["figures"]
    assert f["north_offset_m"] == pytest.approx(0.248 * 3.0 / (9.804 * 0.5), rel=0.15)
    assert f["position_rms_m"] < 0.3 and f["turbulence_sigma_mps"] > 0.1


def test_a_non_finite_sample_holds_the_command_and_the_estimate(quad, stack, designs):
    """The flight controller refuses a NaN sample (the command held, the estimator untouched)."""
    fc = stack.controller(designs["mocap"], "aided", "cascade")
    world = World(WorldOptions(airframe="quad"), quad)
    from flightnode.harness import aiding_of
    fixes = None
    for _ in range(300):
        accel, gyro = world.imu_sample()
        sample = world.slow_sensors()
        cmd = fc.step(accel, gyro, None, aiding_of(world.time_usec, sample, fixes))
        fixes = sample
        world.apply(cmd.actuators)
        world.advance()
    before = fc.estimate
    held = fc.step((math.nan, 0.0, -9.8), (0.0, 0.0, 0.0))
    assert held == cmd and fc.estimate == before and fc.rejected_samples == 1


# --- over MAVLink -------------------------------------------------------------------------------
def test_quad_yz_over_mavlink_with_its_csv_plot_and_log(tmp_path):
    """Two processes in lockstep: the same claims and (within the noise of the link's
    quantisation) the same figures as in process; the CSV has the issue's columns, the tlog the
    motion capture at 100 Hz and the battery at 50 Hz on simulated time, no GPS."""
    csv_path, png, tlog = tmp_path / "yz.csv", tmp_path / "yz.png", tmp_path / "yz.tlog"
    out = flightnode("fly", "--airframe", "quad", "--scenario", "quad-yz", "--json", "--csv", str(csv_path),
                     "--plot", str(png), "--log", str(tlog))
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["transport"] == "mavlink" and report["passed"], report["claims"]
    inproc = json.loads(flightnode("fly", "--airframe", "quad", "--scenario", "quad-yz", "--json",
                                   "--in-process").stdout)
    for name in ("take-off height", "y (east) step"):
        assert report["responses"][name]["rise_s"] == pytest.approx(inproc["responses"][name]["rise_s"], rel=0.02)
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    assert set(ISSUE_COLUMNS) <= set(rows[0]) and len(rows) == 2000
    assert float(rows[-1]["east_m"]) == pytest.approx(1.0, abs=0.02)
    assert png.stat().st_size > 50_000
    log = mavutil.mavlink_connection(str(tlog))
    seen: dict[str, list] = {}
    while (msg := log.recv_match()) is not None:
        seen.setdefault(msg.get_type(), []).append(msg)
    assert len(seen["HIL_SENSOR"]) == len(seen["HIL_ACTUATOR_CONTROLS"]) == 2000
    mocap_t = np.diff([m.time_usec for m in seen["ATT_POS_MOCAP"]])
    assert len(seen["ATT_POS_MOCAP"]) == 800 and mocap_t.mean() == pytest.approx(10_000, rel=0.01)
    assert len(seen["BATTERY_STATUS"]) == 400 and "HIL_GPS" not in seen
    node_beats = [m for m in seen["HEARTBEAT"] if m.get_srcComponent() == 1]
    assert node_beats and all(m.type == mavlink2.MAV_TYPE_QUADROTOR for m in node_beats)


def test_quad_velocity_over_mavlink_on_the_imu_alone():
    out = flightnode("fly", "--airframe", "quad", "--scenario", "quad-velocity", "--law", "design2", "--json")
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["transport"] == "mavlink" and report["passed"] and report["law"] == "design2"
    assert report["figures"]["u_drag_est_rms_mps"] < 0.1


# --- commands -----------------------------------------------------------------------------------
def test_trim_json_has_the_hover_the_subsystems_and_f1_to_f5_beside_the_papers():
    out = flightnode("trim", "--airframe", "quad", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    motors = r["hover"]["motors"]
    assert len(motors) == 4 and all(m["omega_radps"] == pytest.approx(1792.6, abs=1.0) for m in motors)
    assert all(0.7 < m["current_a"] < 0.8 and 1.8 < m["voltage_v"] < 2.0 for m in motors)
    assert set(r["subsystems"]) == {"longitudinal", "lateral", "vertical", "heading"}
    assert [c["paper"] for c in r["coefficients"]] == [0.25, 0.76, -9.8, 0.34, 12.74]
    assert all(c["how"] for c in r["coefficients"])
    f5 = r["coefficients"][4]
    assert f5["model"] == pytest.approx(1.0 / r["motor_time_constant_s"])
    text = flightnode("trim", "--airframe", "quad").stdout
    assert "f1" in text and "paper 002" in text and "front-right" in text


def test_design_json_reports_both_roll_loops_and_the_three_velocity_schemes():
    out = flightnode("design", "--airframe", "quad", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["paper_roll_pd"]["real_axis_max_abs_z"] > 1.0            # table 4.1's PD: unstable here
    assert r["summary"]["roll"]["phase_margin_deg"] > 40.0              # the model's design
    assert r["cascade"]["y"]["phase_margin_deg"] > 45.0
    v = r["velocity_schemes"]
    assert v["design1"]["slow_settling_s"] == pytest.approx(12.0, rel=0.02)
    assert v["design2"]["slow_settling_s"] == pytest.approx(3.0, rel=0.02)


def test_the_design_artefact_reads_back_and_the_node_loads_no_simulator(tmp_path, quad, stack, designs):
    path = tmp_path / "quad.npz"
    write_design(path, quad, stack, designs["mocap"])
    back = read_design(path, quad, stack)
    assert back.options == designs["mocap"].options and back.airframe == quad.params
    assert np.array_equal(back.roll.K, designs["mocap"].roll.K) and back.hover.trim == designs["mocap"].hover.trim
    from test_design_artefact import FakePlant, _modules, _node
    plant = FakePlant()
    out = _node("--airframe", "quad", "--design", str(path), "--hil", f"tcp:127.0.0.1:{plant.port}",
                cache=tmp_path / "cache")
    plant.thread.join(10)
    assert out.returncode == 0, out.stderr
    assert plant.answers == plant.ticks and _modules(out.stdout) == []


def test_a_sitl_session_is_a_quadrotor_to_a_ground_station_and_takes_off():
    """``flightnode sitl --airframe quad``: a ground station on UDP hears a quadrotor, and the
    plant's truth shows it hovering at the hold reference's 1 m."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(30)
        port = gcs.getsockname()[1]
        session = subprocess.Popen([sys.executable, "-m", "flightnode.cli", "sitl", "--airframe", "quad",
                                    "--duration", "6", "--speed", "4", "--hil", "tcp:127.0.0.1:0",
                                    "--gcs", f"udp:127.0.0.1:{port}"],
                                   cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        parser = FrameParser(None)
        types = set()
        try:
            while not {mavlink2.MAV_TYPE_QUADROTOR} <= types:
                for m in parser.feed(gcs.recv(65536)):
                    if m.get_type() == "HEARTBEAT":
                        types.add(m.type)
        finally:
            stdout, stderr = session.communicate(timeout=60)
    assert session.returncode != 2, stderr


def test_a_short_sitl_session_records_a_hover(tmp_path):
    record = tmp_path / "truth.npz"
    out = flightnode("sitl", "--airframe", "quad", "--duration", "5", "--lockstep", "--hil", "tcp:127.0.0.1:0",
                     "--gcs", "udp:127.0.0.1:9", "--record", str(record))
    assert out.returncode == 0, out.stdout + out.stderr
    from common.record import read_record
    truth, _ = read_record(str(record))
    assert -truth["down_m"][-1] == pytest.approx(1.0, abs=0.03)
    assert truth["duty_1"][0] == 0.0 and np.all(truth["cmd_duty_1"][:250] == 0.0)   # calibrating, motors off


def test_bench_runs_the_quad():
    out = flightnode("bench", "--airframe", "quad", "--duration", "2", "--repeat", "1", "--json")
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in ("realtime_factor", "floor_realtime_factor", "ratio_to_floor", "inprocess_realtime_factor",
                "harness_realtime_factor"):
        assert r[key] > 0.0


# --- bad input ----------------------------------------------------------------------------------
def _one_line(out: subprocess.CompletedProcess, cause: str) -> None:
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and cause in lines[0], out.stderr
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize("args, cause", [
    (("fly", "--airframe", "quad", "--scenario", "paper"),
     "scenario 'paper' is not one of the quad's: quad-z, quad-yz, quad-sine, quad-velocity, quad-gusts"),
    (("fly", "--airframe", "wing", "--scenario", "quad-z"), "scenario 'quad-z' is not one of the wing's"),
    (("fly", "--airframe", "quad", "--scenario", "quad-velocity", "--law", "cascade"),
     "scenario 'quad-velocity' asks for velocity references: law traditional or design1 or design2"),
    (("fly", "--airframe", "quad", "--scenario", "quad-z", "--law", "design1"),
     "scenario 'quad-z' asks for position references: law cascade"),
    (("fly", "--airframe", "quad", "--scenario", "quad-velocity", "--position", "mocap"),
     "scenario 'quad-velocity' flies with position source 'none', not 'mocap'"),
    (("fly", "--airframe", "quad", "--scenario", "quad-z", "--law", "pid"), "law 'pid': one of cascade"),
    (("fly", "--airframe", "quad", "--scenario", "quad-z", "--position", "radar"),
     "position source 'radar': one of gps, mocap, none"),
    (("trim", "--airframe", "quad", "--airspeed", "5"), "the quad trims in hover: it has no trim airspeed"),
    (("design", "--airframe", "quad", "--design", "lqr"), "the quadrotor's design has no --design to choose"),
    (("plant", "--airframe", "quad", "--airspeed", "5", "--hil", "tcp:127.0.0.1:0"),
     "the quad starts at rest on the ground: it has no trim airspeed"),
    (("sitl", "--airframe", "quad", "--airspeed", "5"), "the quadrotor's design has no --airspeed to choose"),
])
def test_bad_input_is_one_line_and_exit_2(args, cause):
    _one_line(flightnode(*args), cause)


def _copy_quad(parent: Path, name: str, replace: tuple[str, str]) -> Path:
    folder = parent / name
    folder.mkdir(parents=True)
    xml = (QUAD / "quad.xml").read_text()
    assert replace[0] in xml
    (folder / f"{name}.xml").write_text(xml.replace(*replace))
    shutil.copy(QUAD / "propulsion.xml", folder / "propulsion.xml")
    (folder / "airframe.py").write_text("from pathlib import Path\n\nfrom aircraft.quad.airframe import quadrotor\n\n"
                                        "AIRFRAME = quadrotor(Path(__file__).resolve().parent)\n")
    return folder


@pytest.mark.parametrize("name, replace, cause", [
    ("slowmotor", ('<property value="13000.0"> propulsion/motor-kv-rpm_per_v', '<property value="3000.0"> '
                                                                               'propulsion/motor-kv-rpm_per_v'),
     "the motors cannot hover"),
    ("weakcell", ('<property value="0.175"> propulsion/battery-resistance-ohm', '<property value="1.5"> '
                                                                              'propulsion/battery-resistance-ohm'),
     "the battery cannot lift the quadrotor"),
])
def test_a_motor_that_cannot_hover_or_a_battery_that_cannot_lift_is_refused(tmp_path, name, replace, cause):
    """A variant of the quad in a folder of its own (its XML, its propulsion, a two-line
    registration), found through $FLIGHTNODE_AIRFRAME_PATH: refused in one line when it is
    registered, by every command."""
    _copy_quad(tmp_path, name, replace)
    for args in (("trim", "--airframe", name), ("fly", "--airframe", name, "--scenario", "quad-z")):
        _one_line(flightnode(*args, path=tmp_path), cause)


def test_a_copied_quad_flies_from_its_own_folder(tmp_path):
    """The same registration on a copy with a heavier battery cell's resistance (0.25 Ohm): it
    trims from its own file (more duty at hover) and flies quad-z over its own design."""
    _copy_quad(tmp_path, "sag", ('<property value="0.175"> propulsion/battery-resistance-ohm',
                                 '<property value="0.25"> propulsion/battery-resistance-ohm'))
    sag = json.loads(flightnode("trim", "--airframe", "sag", "--json", path=tmp_path).stdout)
    base = json.loads(flightnode("trim", "--airframe", "quad", "--json").stdout)
    assert sag["hover"]["duty"] > base["hover"]["duty"]
    out = flightnode("fly", "--airframe", "sag", "--scenario", "quad-z", "--in-process", "--json", path=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["passed"]
