"""Bad input never takes fw-sim down, and it still flies afterwards.

A seeded generator pushes 24,000 datagrams into ``SimServer.handle_datagram`` in-process:
random bytes, truncated and bit-flipped valid frames, valid frames with random field values
(NaN, inf, huge, negative), unknown message ids, other targets, from many source addresses,
and a flood of parameter-list requests; hypothesis adds arbitrary binaries. Then a client
restores the parameters over MAVLink, and the sim must accept OFFBOARD and fly.
"""

from __future__ import annotations

import math
import random
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_sim_support import OFFBOARD_MODE, Client, InProcessSim, acks

from sim_plant.px4_shell import PARAMS

N_INPUTS = 24_000
_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1.0, -1.0, 1e38, -1e38, 1e-45, 0.5, 6.0]
_COMMANDS = [176, 400, 510, 511, 512, 519, 520, 246, 0, 65535, 31000, 21]


def _f(rng: random.Random) -> float:
    return rng.choice(_FLOATS) if rng.random() < 0.5 else rng.uniform(-1e6, 1e6)


def _valid_random_frame(rng: random.Random, c: Client) -> bytes:
    kind = rng.randrange(9)
    tgt = rng.choice([0, 1, 1, 1, 2, 255])
    comp = rng.choice([0, 1, 1, 190])
    if kind == 0:
        return c.frame(
            "COMMAND_LONG",
            target_system=tgt,
            target_component=comp,
            command=rng.choice(_COMMANDS),
            confirmation=rng.randrange(256),
            **{f"param{i}": _f(rng) for i in range(1, 8)},
        )
    if kind == 1:
        return c.frame(
            "COMMAND_INT",
            target_system=tgt,
            target_component=comp,
            frame=rng.randrange(256),
            command=rng.choice(_COMMANDS),
            current=0,
            autocontinue=0,
            param1=_f(rng),
            param2=_f(rng),
            param3=_f(rng),
            param4=_f(rng),
            x=rng.randrange(-(2**31), 2**31),
            y=rng.randrange(-(2**31), 2**31),
            z=_f(rng),
        )
    if kind == 2:
        q = [_f(rng) for _ in range(4)] if rng.random() < 0.5 else [1.0, 0.0, 0.0, 0.0]
        return c.frame(
            "SET_ATTITUDE_TARGET",
            time_boot_ms=rng.randrange(2**32),
            target_system=tgt,
            target_component=comp,
            type_mask=rng.randrange(256),
            q=q,
            body_roll_rate=_f(rng),
            body_pitch_rate=_f(rng),
            body_yaw_rate=_f(rng),
            thrust=_f(rng) if rng.random() < 0.5 else rng.random(),
        )
    if kind == 3:
        name = rng.choice([*PARAMS, "X" * 16, "", "COM_OF_LOSS"])
        return c.frame(
            "PARAM_SET",
            target_system=tgt,
            target_component=comp,
            param_id=name.encode(),
            param_value=_f(rng),
            param_type=rng.randrange(256),
        )
    if kind == 4:
        return c.frame(
            "PARAM_REQUEST_READ",
            target_system=tgt,
            target_component=comp,
            param_id=rng.choice([*PARAMS, "nope"]).encode(),
            param_index=rng.randrange(-32768, 32768),
        )
    if kind == 5:
        return c.frame(
            "SET_MODE",
            target_system=tgt,
            base_mode=rng.randrange(256),
            custom_mode=rng.randrange(2**32),
        )
    if kind == 6:
        return c.frame("TIMESYNC", tc1=rng.randrange(-(2**63), 2**63), ts1=rng.randrange(2**63))
    if kind == 7:
        return c.frame(
            "MISSION_REQUEST_LIST",
            target_system=tgt,
            target_component=comp,
            mission_type=rng.randrange(256),
        )
    return c.heartbeat()


def _unknown_id_frame(rng: random.Random) -> bytes:
    """A MAVLink 2 frame with a message id no dialect knows (and a random checksum)."""
    payload = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
    msgid = rng.randrange(20000, 2**24)
    header = struct.pack(
        "<BBBBBBBHB",
        0xFD,
        len(payload),
        0,
        0,
        rng.randrange(256),
        255,
        190,
        msgid & 0xFFFF,
        msgid >> 16,
    )
    return header + payload + struct.pack("<H", rng.randrange(65536))


def _fuzz_inputs(rng: random.Random, c: Client, n: int):
    for i in range(n):
        kind = rng.randrange(6)
        if kind == 0:
            yield bytes(rng.randrange(256) for _ in range(rng.randrange(0, 300)))
        elif kind == 1:
            f = _valid_random_frame(rng, c)
            yield f[: rng.randrange(len(f))]
        elif kind == 2:
            f = bytearray(_valid_random_frame(rng, c))
            for _ in range(rng.randrange(1, 4)):
                f[rng.randrange(len(f))] ^= 1 << rng.randrange(8)
            yield bytes(f)
        elif kind == 3:
            yield _unknown_id_frame(rng)
        elif kind == 4:
            # several frames in one datagram, one of them cut
            frames = [_valid_random_frame(rng, c) for _ in range(rng.randrange(2, 5))]
            cut = rng.randrange(len(frames))
            frames[cut] = frames[cut][: rng.randrange(1, len(frames[cut]))]
            yield b"".join(frames)
        else:
            yield _valid_random_frame(rng, c)
        if i % 2000 == 0:  # a burst: a flood of parameter-list requests
            for _ in range(50):
                yield c.frame("PARAM_REQUEST_LIST", target_system=1, target_component=1)


def _restore_and_fly(sim: InProcessSim) -> None:
    """Put the parameters back over MAVLink, land/stop, then fly a few seconds of offboard."""
    c = Client()
    for name, spec in PARAMS.items():
        if spec.read_only:
            continue
        ptype = 6 if spec.kind == "i" else 9
        wire = (
            struct.unpack("<f", struct.pack("<i", int(spec.default)))[0]
            if ptype == 6
            else float(spec.default)
        )
        sim.push(
            c.frame(
                "PARAM_SET",
                target_system=1,
                target_component=1,
                param_id=name.encode(),
                param_value=wire,
                param_type=ptype,
            )
        )
    for name, spec in PARAMS.items():
        if not spec.read_only:
            assert sim.shell.params[name] == pytest.approx(spec.default, rel=1e-6), name
    sim.push(c.arm(False, force=True))
    for _ in range(120):  # let it come to rest on the runway
        sim.server.run_sim(1.0)
        if sim.server.state.on_ground and abs(sim.server.forces.ground_speed_mps) < 0.01:
            break
    assert sim.server.state.on_ground
    sp = c.attitude_target(pitch_rad=0.0, throttle=1.0)
    sim.push(sp)
    assert acks(sim.push(c.set_mode(6)), 176) == [0]
    assert sim.shell.custom_mode == OFFBOARD_MODE
    assert acks(sim.push(c.arm()), 400) == [0]
    x0 = sim.server.state.x_m
    sim.run(4.0, sp)
    assert sim.shell.offboard and sim.shell.armed
    assert sim.shell.control.throttle == 1.0
    assert sim.server.state.x_m - x0 > 5.0
    assert all(math.isfinite(v) for v in (sim.server.state.x_m, sim.server.state.u_mps))


def test_fuzz_handle_datagram_then_flies() -> None:
    rng = random.Random(20240611)
    sim = InProcessSim()
    sim.server.step()
    fuzzer = Client(system=rng.randrange(2, 250), component=rng.randrange(2, 250))
    n = 0
    for data in _fuzz_inputs(rng, fuzzer, N_INPUTS):
        addr = ("127.0.0.1", 20000 + rng.randrange(64))
        sim.server.handle_datagram(data, addr)
        n += 1
        if n % 100 == 0:
            sim.server.step()
            sim.sent.clear()
    assert n >= 20_000
    st_ = sim.server.stats
    assert st_.datagrams == n
    assert st_.handler_errors == 0, "a message reached the shell and raised"
    assert sim.server.codec.stats.bad_frames > 1000
    assert len(sim.server.peers) <= 8
    print(f"fuzz: {n} datagrams, {st_.messages} decoded, {sim.server.codec.stats.bad_frames} bad")
    _restore_and_fly(sim)


@settings(
    max_examples=400,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.binary(max_size=400), prefix_valid=st.booleans())
def test_hypothesis_binary_never_raises(data: bytes, prefix_valid: bool) -> None:
    sim = _SHARED
    if prefix_valid:
        data = sim.client.heartbeat() + data
    sim.server.handle_datagram(data, ("127.0.0.1", 30000))
    sim.server.step()
    sim.sent.clear()
    assert sim.server.stats.handler_errors == 0


_SHARED = InProcessSim()


def test_after_hypothesis_still_flies() -> None:
    _restore_and_fly(_SHARED)


def test_truncated_datagram_does_not_swallow_the_next() -> None:
    sim = InProcessSim()
    sim.server.step()
    c = sim.client
    frame = c.arm()
    for cut in range(1, len(frame)):
        sim.push(frame[:cut])
        assert acks(sim.push(c.command(512, 148.0)), 512) == [0], cut


def test_codec_resync_loses_no_frame_behind_garbage() -> None:
    """A false header (a long claimed length, an unknown id) must not swallow the real
    frames behind it: 2000 bursts of random bytes, each followed by one real frame."""
    import random as _random

    from fw_offboard.mavlink.adapter import MavCodec

    frame = MavCodec(1, 1).encode(
        "HEARTBEAT",
        type=1,
        autopilot=12,
        base_mode=145,
        custom_mode=393216,
        system_status=4,
        mavlink_version=3,
    )
    rng = _random.Random(1)
    got = {True: 0, False: 0}
    for resync in (True, False):
        codec = MavCodec(255, 190, resync=resync)
        for _ in range(2000):
            junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
            got[resync] += sum(m.name == "HEARTBEAT" for m in codec.decode(junk + frame))
        got[resync] += sum(m.name == "HEARTBEAT" for m in codec.decode(frame * 30)) - 30
    assert got[True] >= 0.97 * 2000  # rescanning recovers nearly all
    assert got[True] > got[False] + 300  # dropping, as pymavlink alone does, loses many
