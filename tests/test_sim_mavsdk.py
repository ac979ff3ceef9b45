"""MAVSDK (the ``mavsdk`` package, with its C++ core) flies a real fw-sim process unchanged.

mavsdk 4.x is the native binding: ``Mavsdk(Configuration)``, ``add_any_connection`` with
MAVSDK v3 URLs (``udpin://127.0.0.1:PORT`` listens there), plugins built per system. fw-sim
sends to its ``--target``, which is the port MAVSDK listens on.
"""

from __future__ import annotations

import asyncio
import signal

import pytest
from test_sim_support import fw_sim_process

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.action import ActionError  # noqa: E402
from mavsdk.plugins.offboard import Attitude, AttitudeRate  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, LandedState  # noqa: E402


async def _next(gen, timeout_s: float = 10.0):
    async def first():
        async for value in gen:
            return value

    return await asyncio.wait_for(first(), timeout_s)


async def _until(gen, pred, timeout_s: float = 15.0):
    async def wait():
        async for value in gen:
            if pred(value):
                return value

    return await asyncio.wait_for(wait(), timeout_s)


async def _fly(port: int) -> dict[str, object]:
    seen: dict[str, object] = {}
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None, "MAVSDK did not discover fw-sim"
        seen["autopilot"] = await system.autopilot_type()
        seen["vehicle"] = await system.vehicle_type()
        tel, action, offboard = TelemetryAsync(system), ActionAsync(system), OffboardAsync(system)

        seen["mode0"] = await _next(tel.subscribe_flight_mode())
        seen["armed0"] = await _next(tel.subscribe_armed())
        seen["attitude0"] = await _next(tel.subscribe_attitude_euler())
        seen["position0"] = await _next(tel.subscribe_position())
        seen["landed0"] = await _next(tel.subscribe_landed_state())

        await action.arm()
        seen["armed1"] = await _until(tel.subscribe_armed(), bool)
        await action.disarm()  # on the runway: allowed
        seen["armed2"] = await _until(tel.subscribe_armed(), lambda a: not a)
        await action.arm()

        await offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 1.0))
        await offboard.start()
        seen["mode1"] = await _until(
            tel.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD
        )
        await _until(tel.subscribe_position(), lambda p: p.relative_altitude_m > 0.5, 30.0)
        await offboard.set_attitude(Attitude(0.0, 8.0, 0.0, 0.9))
        seen["attitude1"] = await _until(
            tel.subscribe_attitude_euler(), lambda a: abs(a.pitch_deg - 8.0) < 1.0
        )
        await offboard.set_attitude_rate(AttitudeRate(0.0, -2.0, 0.0, 0.8))
        seen["attitude2"] = await _until(
            tel.subscribe_attitude_euler(), lambda a: a.pitch_deg < 4.0
        )
        await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, 0.8))
        seen["landed1"] = await _until(
            tel.subscribe_landed_state(), lambda s: s == LandedState.IN_AIR
        )
        seen["position1"] = await _next(tel.subscribe_position())
        await offboard.stop()
        seen["mode2"] = await _until(
            tel.subscribe_flight_mode(), lambda m: m != FlightMode.OFFBOARD
        )
        try:
            await action.disarm()  # in the air: PX4 denies it
            seen["disarm_in_air"] = "accepted"
        except ActionError as exc:
            seen["disarm_in_air"] = exc._result.result if hasattr(exc, "_result") else str(exc)
        await action.kill()  # forced disarm (21196)
        seen["armed3"] = await _until(tel.subscribe_armed(), lambda a: not a)
    return seen


def test_mavsdk_against_fw_sim() -> None:
    with fw_sim_process(speed=4.0) as (proc, _sim_port, client_port):
        seen = asyncio.run(asyncio.wait_for(_fly(client_port), 60.0))
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=20)
    assert int(seen["autopilot"]) == 1  # PX4
    assert int(seen["vehicle"]) == 2  # fixed wing
    assert seen["mode0"] == FlightMode.HOLD
    assert seen["armed0"] is False and seen["armed1"] is True and seen["armed2"] is False
    assert abs(seen["attitude0"].pitch_deg) < 1e-6
    assert seen["position0"].latitude_deg == pytest.approx(47.397742, abs=1e-6)
    assert seen["position0"].relative_altitude_m == pytest.approx(0.0, abs=0.01)
    assert seen["landed0"] == LandedState.ON_GROUND
    assert seen["mode1"] == FlightMode.OFFBOARD
    assert seen["landed1"] == LandedState.IN_AIR
    assert seen["position1"].relative_altitude_m > 1.0
    assert seen["position1"].latitude_deg > 47.397742
    assert seen["mode2"] == FlightMode.HOLD
    assert seen["disarm_in_air"] != "accepted"
    assert seen["armed3"] is False
    assert "stopped (signal)" in stdout
