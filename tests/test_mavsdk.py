"""Another real third-party client, MAVSDK (its Python package, which ships the C++ library),
on the offboard API's port as PX4 SITL serves it (the session sends to udp 14540-style P,
MAVSDK listens there): it finds a PX4 fixed wing, reads and sets parameters (floats and
byte-wise integers), reads the telemetry, flies OFFBOARD by attitude setpoints, and its
``Offboard.stop()`` brings the vehicle to Hold. Every wait is bounded."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from gcs_client import Session



def _name(value) -> str:
    """An enum's name (MAVSDK's are IntEnums, whose str() is the number on Python 3.11)."""
    return getattr(value, "name", str(value))


async def _first(generator, timeout_s: float = 10.0):
    async def take():
        async for value in generator:
            return value
    return await asyncio.wait_for(take(), timeout_s)


async def _fly(port: int) -> dict:
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.offboard import OffboardAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
    from mavsdk.plugins.offboard import Attitude

    out: dict = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as m:
        await m.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await m.first_autopilot(timeout_s=60.0)
        assert system is not None, "MAVSDK found no autopilot within 60 s"
        out["system_id"] = await system.get_system_id()
        out["autopilot"] = _name(await system.autopilot_type())
        out["vehicle"] = _name(await system.vehicle_type())
        param = ParamAsync(system)
        out["dl_loss"] = await asyncio.wait_for(param.get_param_int("COM_DL_LOSS_T"), 10)
        await asyncio.wait_for(param.set_param_float("REF_RATE_PHI", 0.15), 10)
        out["rate_phi"] = await asyncio.wait_for(param.get_param_float("REF_RATE_PHI"), 10)
        everything = await asyncio.wait_for(param.get_all_params(), 30)
        out["params"] = len(everything.float_params) + len(everything.int_params)
        tel = TelemetryAsync(system)
        out["mode_start"] = _name(await _first(tel.subscribe_flight_mode()))
        out["armed"] = await _first(tel.subscribe_armed())
        position = await _first(tel.subscribe_position())
        out["lat"], out["rel_alt"] = position.latitude_deg, position.relative_altitude_m
        off = OffboardAsync(system)
        await off.set_attitude(Attitude(10.0, 0.0, 0.0, 0.5))
        await asyncio.wait_for(off.start(), 10)
        await asyncio.sleep(3.0)   # MAVSDK streams the setpoint at 20 Hz
        out["mode_offboard"] = _name(await _first(tel.subscribe_flight_mode()))
        out["roll_deg"] = (await _first(tel.subscribe_attitude_euler())).roll_deg
        await asyncio.wait_for(off.stop(), 10)
        await asyncio.sleep(1.5)
        out["mode_stop"] = _name(await _first(tel.subscribe_flight_mode()))
        action = ActionAsync(system)
        try:
            await asyncio.wait_for(action.disarm(), 10)
            out["disarm"] = "accepted"
        except Exception as exc:   # MAVSDK raises ActionError on a refused command
            out["disarm"] = str(exc)
    return out


def test_mavsdk_finds_tunes_and_flies_the_vehicle(tmp_path: Path):
    session = Session("--speed", "1", "--duration", "300", state=tmp_path / "state", send_to=True)
    try:
        out = asyncio.run(asyncio.wait_for(_fly(session.port), 180))
    finally:
        session.close(30)
    print(out)
    assert out["system_id"] == 1 and out["autopilot"].endswith("PX4") and "FIXED_WING" in out["vehicle"]
    assert out["dl_loss"] == 10 and out["rate_phi"] == pytest.approx(0.15) and out["params"] > 40
    assert out["mode_start"].endswith("STABILIZED") and out["armed"] is True
    assert abs(out["lat"] - 43.445) < 0.05 and out["rel_alt"] > 20.0
    assert out["mode_offboard"].endswith("OFFBOARD") and out["roll_deg"] > 3.0   # banking towards 10 deg
    assert out["mode_stop"].endswith("HOLD")
    assert "DENIED" in out["disarm"]   # in the air, without the force code
