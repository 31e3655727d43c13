"""Airframes as folders plus a registration: discovery, the channel map, and a third airframe
built in a temporary folder that flies in process and over MAVLink without a change to the
generic code."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from aircraft.registry import PATH_VARIABLE, AirframeError, Channel, find_airframe, known_airframes

ROOT = Path(__file__).resolve().parents[1]
WING = ROOT / "aircraft" / "wing"
TOY_MASS_KG = 1.7
REGISTRATION = '''"""A heavier wing: the flying wing's model with another mass (a test airframe)."""
from pathlib import Path

from aircraft.wing.airframe import flying_wing

AIRFRAME = flying_wing(Path(__file__).resolve().parent)
'''


def make_toy(parent: Path, name: str = "toy", mass_kg: float = TOY_MASS_KG) -> Path:
    """A folder ``parent/name`` holding the wing's JSBSim model with another mass, its rotor and
    propeller table, and a registration: nothing else."""
    folder = parent / name
    folder.mkdir(parents=True)
    xml = (WING / "wing.xml").read_text()
    assert '<emptywt unit="KG"> 1.56 </emptywt>' in xml
    (folder / f"{name}.xml").write_text(
        xml.replace('<emptywt unit="KG"> 1.56 </emptywt>', f'<emptywt unit="KG"> {mass_kg} </emptywt>'))
    for data in ("rotor.xml", "apc_8x6e_per3.csv"):
        shutil.copy(WING / data, folder / data)
    (folder / "airframe.py").write_text(REGISTRATION)
    return folder


def run(*args: str, path: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    if path is not None:
        env[PATH_VARIABLE] = str(path)
    return subprocess.run([sys.executable, "-m", "flightnode.cli", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


def test_the_wing_is_registered_with_its_channel_map(wing_airframe, wing):
    """The registration's channels are the MAVLink contract's wing map, scaled by the XML's
    travel and battery; MAV_TYPE is pymavlink's fixed wing."""
    assert "wing" in known_airframes()
    assert wing_airframe.mav_type == mavlink2.MAV_TYPE_FIXED_WING
    left, right, motor = wing_airframe.channels
    assert [(c.index, c.wire_range) for c in wing_airframe.channels] == [
        (0, (-1.0, 1.0)), (1, (-1.0, 1.0)), (2, (0.0, 1.0))]
    assert left.scale == right.scale == wing.elevon_max_rad == pytest.approx(math.radians(30), abs=1e-4)
    assert motor.scale == wing.battery_voltage_v == 11.1 and motor.throttle
    assert wing_airframe.failsafe == (0.0, 0.0, 0.0)
    assert [f"cmd_{c.name}" for c in wing_airframe.channels] == ["cmd_left_rad", "cmd_right_rad",
                                                                  "cmd_voltage_v"]


def test_discovery_through_the_path_variable(tmp_path, monkeypatch):
    make_toy(tmp_path / "fleet")
    monkeypatch.setenv(PATH_VARIABLE, str(tmp_path / "fleet"))   # a folder of airframes
    assert known_airframes() == ["quad", "toy", "wing"]
    toy = find_airframe("toy")
    assert toy.folder == (tmp_path / "fleet" / "toy").resolve() and toy.params.mass_kg == TOY_MASS_KG
    monkeypatch.setenv(PATH_VARIABLE, str(tmp_path / "fleet" / "toy"))   # an airframe folder itself
    assert known_airframes() == ["quad", "toy", "wing"]
    with pytest.raises(AirframeError, match=r"unknown airframe 'glider' \(known: quad, toy, wing\)"):
        find_airframe("glider")


def test_a_name_registered_twice_or_a_broken_registration_is_refused(tmp_path, monkeypatch):
    make_toy(tmp_path / "a", "wing")
    monkeypatch.setenv(PATH_VARIABLE, str(tmp_path / "a"))
    with pytest.raises(AirframeError, match="'wing' is registered twice"):
        known_airframes()
    (tmp_path / "b" / "empty").mkdir(parents=True)
    (tmp_path / "b" / "empty" / "airframe.py").write_text("X = 1\n")
    monkeypatch.setenv(PATH_VARIABLE, str(tmp_path / "b"))
    with pytest.raises(AirframeError, match="defines no AIRFRAME"):
        find_airframe("empty")


@pytest.mark.parametrize("bad, cause", [
    (dict(index=16), "outside 0..15"), (dict(scale=0.0), "positive"),
    (dict(min=1.0, max=1.0), "empty"), (dict(failsafe=20.0), "failsafe"),
])
def test_a_malformed_channel_is_refused(bad, cause):
    fields = dict(name="voltage_v", unit="V", index=2, min=0.0, max=11.1, failsafe=0.0, scale=11.1)
    with pytest.raises(AirframeError, match=cause):
        Channel(**{**fields, **bad})


def test_a_third_airframe_from_a_folder_and_a_registration_flies(tmp_path):
    """The done-when test: an airframe the package does not ship (the wing's model, 1.7 kg
    instead of 1.56) registered in a temporary folder, trimmed from its own file, designed, and
    flown in process and over MAVLink (a plant and a node process that find it through
    $FLIGHTNODE_AIRFRAME_PATH), its claims checked on the true state."""
    fleet = tmp_path / "fleet"
    make_toy(fleet)
    toy = json.loads(run("trim", "--airframe", "toy", "--json", path=fleet).stdout)
    wing = json.loads(run("trim", "--airframe", "wing", "--json").stdout)
    assert toy["airframe"] == "toy"
    # heavier: more lift, so more alpha and more thrust for the same airspeed
    assert toy["trim"]["alpha_rad"] > wing["trim"]["alpha_rad"] + 0.005
    assert toy["trim"]["thrust_n"] > wing["trim"]["thrust_n"]
    reports = {}
    for transport in ("in-process", "mavlink"):
        extra = ("--in-process",) if transport == "in-process" else ()
        out = run("fly", "--airframe", "toy", "--scenario", "level", "--json", *extra, path=fleet)
        assert out.returncode == 0, out.stderr
        reports[transport] = report = json.loads(out.stdout)
        assert report["transport"] == transport and report["passed"], report["claims"]
        assert report["sim_time_s"] == pytest.approx(20.0)
        # it flew the toy's trim, not the wing's: the airspeed held is 15 m/s at the toy's alpha
        assert report["safety"]["alpha_max_rad"] > wing["trim"]["alpha_rad"]
    assert reports["mavlink"]["estimation"]["improved"]["u_rms_mps"] == pytest.approx(
        reports["in-process"]["estimation"]["improved"]["u_rms_mps"], rel=0.5)
