"""Faults in the world and the node's reactions: the fault texts, the world's faulty IMU,
actuators, motors and battery (one model for both drivers), the plant off its model, the IMU
checks, and real closed-loop flights (JSBSim) with each fault, in process and over MAVLink:
what the node detects, how it reacts, and that its log says so (docs/faults.md)."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aircraft.perturbed import perturbed_params
from aircraft.registry import find_airframe
from controller.design_store import obtain_design
from controller.health import FAILSAFE, REJECT, USE, ImuHealth
from flightnode.harness import RunOptions, fly_inprocess
from sitl.faults import Fault, FaultError, WorldFaults, parse_fault
from sitl.world import World, WorldOptions

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


# --- the fault texts ----------------------------------------------------------------------------
@pytest.mark.parametrize("text", [
    "imu-stuck:gyro.y@20.0", "imu-bias:accel.x=0.3@20.0", "imu-dropout@20.0+0.2",
    "imu-spike:accel.z=100.0@20.0+10.0", "imu-nan:gyro.x@20.0+0.1", "elevon-stuck:left@20.0",
    "elevon-slow:right=0.5@20.0", "motor-loss:2=0.3@5.0", "battery-sag=0.3@5.0",
    "link-loss=0.2@20.0+10.0", "link-duplicate=0.2@20.0+10.0", "link-delay=0.05@20.0+10.0"])
def test_a_fault_text_reads_back_as_itself(text):
    assert parse_fault(text).text() == text


@pytest.mark.parametrize("text, why", [
    ("imu-melt@1", "kind 'imu-melt'"), ("imu-stuck:gyro.w@1", "accel.x|y|z or gyro.x|y|z"),
    ("imu-dropout@1", "needs a duration"), ("imu-bias:accel.x@1", "needs a =VALUE"),
    ("motor-loss:1=1.5@1", "fraction"), ("elevon-stuck:middle@1", "left or right"),
    ("battery-sag=0.5@1+2", "no duration"), ("imu-stuck:gyro.x@-1", ">= 0"), ("imu-stuck", "expected KIND"),
])
def test_a_bad_fault_is_one_message_naming_what(text, why):
    with pytest.raises(FaultError, match=why.replace("|", r"\|").replace("(", r"\(")):
        parse_fault(text)


# --- the world's faults -------------------------------------------------------------------------
def test_the_faulty_imu_sample_by_sample():
    wing = find_airframe("wing")
    faults = WorldFaults(tuple(parse_fault(f) for f in (
        "imu-stuck:gyro.y@0.008", "imu-bias:accel.x=0.5@0.004", "imu-nan:accel.z@0.012+0.008",
        "imu-spike:gyro.z=100@0.0+1.0", "imu-dropout@0.02+0.008")), 250.0, wing.channels)
    seen = [faults.imu(k, (1.0 * k, 2.0, -9.8), (0.1 * k, 0.2 * k, 0.0)) for k in range(8)]
    assert [a[0] for a, _ in seen] == [0.0] + [k + 0.5 for k in range(1, 8)]   # the bias from tick 1
    assert [g[1] for _, g in seen] == [0.0, 0.2, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4]   # stuck from tick 2
    assert [math.isnan(a[2]) for a, _ in seen] == [False, False, False, True, True, False, False, False]
    # a spike every 0.5 s (tick 0 here), clipped to the part's +-2000 deg/s
    assert seen[0][1][2] == pytest.approx(math.radians(2000.0)) and seen[1][1][2] == 0.0
    assert [faults.dropped(k) for k in range(4, 9)] == [False, True, True, False, False]


def test_faulty_actuators_follow_the_command_as_a_stuck_or_slow_servo_would():
    wing = find_airframe("wing")
    faults = WorldFaults((parse_fault("elevon-stuck:left@0.008"), parse_fault("elevon-slow:right=2.5@0.0")),
                         250.0, wing.channels)
    out = [faults.actuators(k, (0.1 * k, 0.3 if k else 0.0, 5.0)) for k in range(5)]
    assert [o[0] for o in out] == [0.0, 0.1, 0.1, 0.1, 0.1]   # held at its position before t = 8 ms
    assert [o[1] for o in out] == pytest.approx([0.0, 0.01, 0.02, 0.03, 0.04])   # 2.5 rad/s x 4 ms
    assert [o[2] for o in out] == [5.0] * 5
    with pytest.raises(FaultError, match="no left elevon"):
        WorldFaults((parse_fault("elevon-stuck:left@1"),), 250.0, find_airframe("quad").channels)
    with pytest.raises(FaultError, match="4 motor"):
        WorldFaults((parse_fault("motor-loss:5=0.2@1"),), 250.0, find_airframe("quad").channels)


def test_a_motor_loses_its_thrust_and_a_battery_sags_in_the_plant_itself():
    """The wing's propeller and the quad's rotor 2 lose 30 % of their thrust at 0.1 s (as JSBSim
    computes it), the wing's supply and the quad's cell lose volts."""
    w = World(WorldOptions(faults=(parse_fault("motor-loss:1=0.3@0.1"), parse_fault("battery-sag=2.0@0.1"))))
    for _ in range(40):
        w.apply((0.0, 0.0, 8.0))
        w.advance()
    assert w.plant.thrust_scale == pytest.approx(0.7)
    assert w.plant.truth().voltage_v == pytest.approx(8.0 * 9.1 / 11.1, rel=1e-9)
    quad = World(WorldOptions(airframe="quad", position_source="mocap",
                              faults=(parse_fault("motor-loss:2=0.3@0.1+0.1"), parse_fault("battery-sag=0.5@0.1"))))
    v_before = quad.plant.params.open_circuit_voltage_v(quad.plant.truth().soc)
    thrusts = []
    for _ in range(60):
        quad.apply((0.5,) * 4)
        quad.advance()
        thrusts.append(quad.plant.truth().thrust_n)
    ratio_during = thrusts[40][1] / thrusts[40][0]   # t = 0.164 s: the loss on
    assert ratio_during == pytest.approx(0.7, rel=0.02)
    assert thrusts[-1][1] / thrusts[-1][0] == pytest.approx(1.0, rel=0.05)   # given back at 0.2 s
    soc = quad.plant.truth().soc
    assert quad.plant.params.open_circuit_voltage_v(soc) == pytest.approx(v_before - 0.5, abs=0.01)


def test_the_plant_off_its_model_is_a_scaled_copy_and_the_design_is_not():
    wing = find_airframe("wing")
    p = perturbed_params(wing.params, mass_scale=1.1, inertia_scale=0.8, lag_scale=2.0)
    assert p.mass_kg == pytest.approx(1.1 * wing.params.mass_kg) and p.ixx_kgm2 == pytest.approx(0.8 * wing.params.ixx_kgm2)
    xml = (p.folder / "wing.xml").read_text()
    assert "<lag> 25.0 </lag>" in xml and repr(1.1 * 1.56) in xml
    assert perturbed_params(wing.params) is wing.params
    heavy = World(WorldOptions(mass_scale=1.1))
    nominal = World(WorldOptions())
    assert heavy.plant.fdm["inertia/mass-slugs"] == pytest.approx(1.1 * nominal.plant.fdm["inertia/mass-slugs"])
    stack = wing.load_stack()
    assert obtain_design(wing, stack, stack.design_options(), compute_here=True).params == wing.params


# --- the IMU checks -----------------------------------------------------------------------------
def _sample(k: int) -> tuple[float, ...]:
    rng = np.random.default_rng(k)
    return tuple((np.array([0.0, 0.0, -9.81, 0.0, 0.0, 0.0]) + 0.01 * rng.standard_normal(6)).tolist())


def test_the_imu_checks_hold_a_spike_and_take_a_real_step():
    h = ImuHealth(250.0)
    assert [h.check(k / 250, _sample(k)).action for k in range(5)] == [USE] * 5
    spike = list(_sample(5))
    spike[2] += 60.0
    assert h.check(5 / 250, tuple(spike)).action == REJECT
    assert h.check(6 / 250, _sample(6)).action == USE
    step = [list(_sample(k)) for k in range(7, 11)]
    for s in step:
        s[0] += 50.0   # a shock that lasts: after three samples it is the aircraft's
    assert [h.check((7 + i) / 250, tuple(s)).action for i, s in enumerate(step)] == [REJECT, REJECT, USE, USE]
    rail = list(_sample(11))
    rail[3] = math.radians(2000.0)
    assert h.check(11 / 250, tuple(rail)).action == REJECT
    assert h.check(11 / 250, _sample(12)).action == REJECT   # the same time again: a duplicate
    assert h.counts["duplicates"] == 1 and h.counts["spikes"] == 4
    back = list(_sample(14))
    back[0] += 50.0   # the new level
    assert h.check(14 / 250, tuple(back)).action == USE and h.counts["lost"] == 2


def test_the_imu_checks_fail_safe_on_a_stuck_axis_and_a_lost_imu():
    h = ImuHealth(250.0)
    for k in range(20):
        s = list(_sample(k))
        if k >= 5:
            s[4] = 0.125   # gyro y stuck from sample 5: 25 equal values in 0.1 s
        verdict = h.check(k / 250, tuple(s))
    assert verdict.action == USE
    for k in range(20, 40):
        s = list(_sample(k))
        s[4] = 0.125
        verdict = h.check(k / 250, tuple(s))
        if verdict.action != USE:
            break
    assert verdict == (FAILSAFE, "gyro y stuck") and k == 5 + 25 - 1
    h = ImuHealth(250.0)
    h.check(0.0, _sample(0))
    actions = [h.missing(k / 250).action for k in range(1, 60)]
    assert actions.index(FAILSAFE) == 49   # 0.2 s after the last good sample
    assert [e.text for e in h.events] == ["IMU no data: holding", "IMU lost 0.20s: failsafe"]


# --- the node's reactions, in closed loop -------------------------------------------------------
@pytest.fixture(scope="module")
def wing_design():
    wing = find_airframe("wing")
    stack = wing.load_stack()
    return wing, stack, obtain_design(wing, stack, stack.design_options(), compute_here=True)


def _fly(wing_design, scenario: str, *faults: str, **options):
    airframe, stack, design = wing_design
    log = fly_inprocess(airframe, design, airframe.load_scenarios()[scenario],
                        RunOptions(faults=tuple(parse_fault(f) for f in faults), **options))
    return log, stack.evaluate(log, design)


def _texts(log) -> list[str]:
    return [e["text"] for e in log.events]


def test_wing_no_fault_no_event(wing_design):
    log, report = _fly(wing_design, "level")
    assert log.events == [] and log.failsafe is None and report["passed"]


def test_wing_holds_through_short_imu_faults_and_says_so(wing_design):
    """A 0.1 s dropout, 0.1 s of NaN and spikes every 0.5 s: every bad sample held, the flight
    passes every claim (the log's NaN is the sensor's)."""
    log, report = _fly(wing_design, "level", "imu-dropout@5+0.1", "imu-nan:gyro.x@10+0.1",
                       "imu-spike:accel.z=100@12+5")
    assert _texts(log) == ["IMU no data: holding", "IMU sample not finite: held", "IMU accel z spike: rejected"]
    assert [e["severity"] for e in log.events] == ["WARNING"] * 3
    assert log.failsafe is None and report["passed"], [c for c in report["claims"] if not c["ok"]]
    assert np.isnan(log["gyro_x"]).sum() == 25


@pytest.mark.parametrize("fault, reason, at_s", [
    ("imu-stuck:gyro.y@10", "gyro y stuck", 10.096),
    ("imu-dropout@10+1", "IMU lost", 10.2),
    ("imu-nan:accel.x@10+1", "IMU lost", 10.2),
])
def test_wing_fails_safe_to_its_trim_when_the_imu_is_lost(wing_design, fault, reason, at_s):
    """Stuck 0.1 s or lost 0.2 s: failsafe, the trim flown open loop to the end (the wing is stable):
    it stays in its envelope, the log is complete."""
    airframe, stack, design = wing_design
    log, report = _fly(wing_design, "level", fault)
    assert log.failsafe == reason
    critical = [e for e in log.events if e["severity"] == "CRITICAL"]
    assert len(critical) == 1 and critical[0]["t_s"] == pytest.approx(at_s, abs=0.005)
    trim = design.nominal.model.trim
    after = log["t_s"] > at_s + 0.01
    assert np.allclose(log["voltage_v"][after], trim.voltage_v)
    envelope = [c for c in report["claims"] if c["name"].startswith(stack.envelope_claims)]
    assert len(envelope) == 4 and all(c["ok"] for c in envelope)
    assert len(log["t_s"]) == 20 * 250


def test_wing_degrades_on_a_gyro_bias_step_and_says_so(wing_design):
    log, _ = _fly(wing_design, "level", "imu-bias:gyro.y=0.05@5")
    assert log.failsafe is None and len(log.events) == 1
    assert log.events[0]["text"].startswith("gyro bias estimate") and log.events[0]["t_s"] > 5.0


@pytest.mark.parametrize("fault", ["imu-bias:accel.x=0.3@2", "elevon-slow:left=0.05@2", "elevon-stuck:left@2",
                                   "motor-loss:1=0.3@2", "battery-sag=2.0@2"])
def test_wing_flies_on_through_what_it_cannot_see_in_level_flight(wing_design, fault):
    """Level flight asks little of the elevons and the motor: none of these faults shows in what
    the node measures or commands, so it says nothing and flies on, in its envelope; an
    accelerometer bias moves u-hat by -3.15 s x the bias (the sensitivity scenario's slope), a
    weaker motor or battery moves it up (the propeller reads as a slower airspeed)."""
    airframe, stack, design = wing_design
    log, report = _fly(wing_design, "level", fault)
    assert log.events == [] and log.failsafe is None
    envelope = [c for c in report["claims"] if c["name"].startswith(stack.envelope_claims)]
    assert len(envelope) == 4 and all(c["ok"] for c in envelope)
    u_bias = report["estimation"]["improved"]["u_bias_steady_mps"]
    expected = {"imu-bias": (-1.05, -0.85), "motor-loss": (0.3, 1.5), "battery-sag": (0.3, 2.0)}
    lo, hi = expected.get(fault.split(":")[0].split("=")[0], (-0.4, 0.4))
    assert lo < u_bias < hi


def test_wing_degrades_on_an_elevon_stuck_in_a_bank(wing_design):
    """The left elevon stuck at t = 30 s, in the steps' bank to -0.5 rad: the node says what it
    sees (the motor at full power, then the roll it cannot explain taken as a gyro bias) and
    flies on, degraded; seed 0 stays in its envelope (half the seeds do not: docs/faults.md)."""
    airframe, stack, design = wing_design
    log, report = _fly(wing_design, "steps", "elevon-stuck:left@30")
    assert _texts(log)[0] == "motor at full power 3s: thrust low" and _texts(log)[1].startswith("gyro bias estimate")
    assert all(e["severity"] == "WARNING" and e["t_s"] > 30.0 for e in log.events) and log.failsafe is None
    assert not report["passed"] and report["claims"][0]["ok"]   # complete and finite
    envelope = [c for c in report["claims"] if c["name"].startswith(stack.envelope_claims)]
    assert all(c["ok"] for c in envelope)


def test_quad_reactions_weak_motor_low_battery_and_a_stuck_gyro():
    quad = find_airframe("quad")
    stack = quad.load_stack()
    design = obtain_design(quad, stack, stack.design_options(position="mocap"), compute_here=True)
    scenario = quad.load_scenarios()["quad-yz"]

    def fly(*faults):
        log = fly_inprocess(quad, design, scenario, RunOptions(faults=tuple(parse_fault(f) for f in faults)))
        return log, stack.evaluate(log, design)

    log, report = fly()
    assert log.events == [] and report["passed"]
    log, _ = fly("motor-loss:1=0.3@3")   # degrade: said, flown on
    assert _texts(log) == ["motor 1 weak: duty +0.032"] and log.failsafe is None
    log, report = fly("battery-sag=0.8@3")   # fail safe to a landing: down, motors off
    assert _texts(log)[0].startswith("battery 3.") and _texts(log)[0].endswith("V: landing")
    assert log.events[0]["severity"] == "CRITICAL"
    end = log["t_s"] > 7.0
    assert np.all(log["mode"][end] == 3.0) and np.all(log["duty_1"][end] == 0.0)
    assert log["feet_on_ground"][-1] == 4
    log, report = fly("imu-stuck:gyro.x@3")   # flight termination: motors off
    assert log.failsafe == "gyro x stuck" and np.all(log["duty_1"][log["t_s"] > 3.2] == 0.0)
    assert log["feet_on_ground"][-1] >= 3 and report["claims"][0]["ok"]   # complete and finite


@pytest.mark.parametrize("fault, said", [
    ("imu-dropout@3+0.1", ["IMU no data: holding"]),
    ("imu-spike:accel.z=100@3+5", ["IMU accel z spike: rejected"]),
    ("imu-nan:accel.z@3+0.1", ["IMU sample not finite: held"]),
    ("imu-bias:gyro.x=0.02@3", []),
])
def test_quad_holds_through_short_imu_faults_and_flies_a_gyro_bias_unsaid(fault, said):
    """The quad's node checks its IMU as the wing's does: each bad sample held, said, the flight
    flown on in its envelope (a hold in the middle of the y step costs the 5 cm hover claim);
    a gyro bias step its attitude filter takes, unsaid."""
    quad = find_airframe("quad")
    stack = quad.load_stack()
    design = obtain_design(quad, stack, stack.design_options(position="mocap"), compute_here=True)
    log = fly_inprocess(quad, design, quad.load_scenarios()["quad-yz"], RunOptions(faults=(parse_fault(fault),)))
    report = stack.evaluate(log, design)
    assert _texts(log) == said and log.failsafe is None
    assert all(c["ok"] for c in report["claims"] if c["name"].startswith(("completed", "never below")))
    assert report["safety"]["tilt_max_rad"] < 0.6


def _fly_cli(*args: str, timeout: float = 300) -> dict:
    out = subprocess.run([sys.executable, "-m", "flightnode.cli", "fly", "--json", *args], cwd=ROOT,
                         env=ENV, capture_output=True, text=True, timeout=timeout)
    assert out.stdout.strip(), out.stderr
    return json.loads(out.stdout)


def test_over_mavlink_the_node_reacts_as_in_process(wing_design):
    """The same faults in the plant process (a HIL_SENSOR without its IMU bits, a stuck axis):
    the flight node's events and failsafe are the in-process harness's, at the same times."""
    faults = ("--fault", "imu-dropout@5+0.1", "--fault", "imu-stuck:gyro.z@8")
    mav = _fly_cli("--scenario", "level", *faults)
    inproc = _fly_cli("--scenario", "level", "--in-process", *faults)
    assert mav["events"] == inproc["events"] and mav["failsafe"] == inproc["failsafe"] == "gyro z stuck"
    assert [e["text"] for e in mav["events"]] == ["IMU no data: holding", "IMU gyro z stuck: failsafe"]


def test_free_running_link_faults_are_seen_and_flown_through():
    """Free-running at 5x, a link that loses and duplicates HIL messages: the node ignores the
    repeated samples, counts the lost ones, says both, and flies the flight to its end."""
    r = _fly_cli("--scenario", "level", "--speed", "5", "--fault", "link-duplicate=0.2@4+4",
                 "--fault", "link-loss=0.05@10+4")
    texts = [e["text"] for e in r["events"]]
    assert "IMU sample repeated or late: ignored" in texts
    assert any(t.startswith("IMU") and t.endswith("sample(s) lost") for t in texts)
    assert r["failsafe"] is None and r["safety"]["completed"] and r["safety"]["finite"]
    assert r["passed"], [c for c in r["claims"] if not c["ok"]]
    # a link fault needs a link that can lose a message: not lockstep, not in process
    out = subprocess.run([sys.executable, "-m", "flightnode.cli", "fly", "--scenario", "level", "--in-process",
                          "--fault", "link-loss=0.1@1+1"], cwd=ROOT, env=ENV, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and "free-running" in out.stderr and len(out.stderr.strip().splitlines()) == 1
