"""MAVLink 2 signing: a keyed fw-sim ignores unsigned and wrongly signed input, obeys signed."""

from __future__ import annotations

import signal

from test_sim_support import Client, InProcessSim, UdpClient, acks, fw_sim_process

from fw_offboard.mavlink.adapter import MavCodec
from sim_plant.server import ServerOptions

KEY = bytes(range(1, 33))
WRONG = bytes(32)


def test_signed_sim_ignores_unsigned_and_wrong_key_in_process() -> None:
    sim = InProcessSim(options=ServerOptions(signing_key=KEY), client=Client(KEY))
    sim.server.step()
    unsigned, wrong, good = Client(), Client(WRONG), Client(KEY)
    # Unsigned and wrongly signed commands and setpoints: no reply, no effect, counted.
    for c in (unsigned, wrong):
        assert sim.push(c.arm()) == []
        assert sim.push(c.attitude_target(pitch_rad=0.0, throttle=1.0)) == []
        assert sim.push(c.set_mode(6)) == []
    assert not sim.shell.armed and sim.shell.last_setpoint_us is None
    assert sim.server.codec.stats.bad_signature == 6
    # Signed ones are obeyed (the forged frames did not lock the stream out).
    sim.push(good.attitude_target(pitch_rad=0.0, throttle=1.0))
    assert acks(sim.push(good.set_mode(6)), 176) == [0]
    assert acks(sim.push(good.arm()), 400) == [0]
    assert sim.shell.armed and sim.shell.offboard
    # Everything the sim sends is signed.
    sim.server.run_sim(0.1)
    sim.push(good.heartbeat())
    sim.server.run_sim(1.0)
    frames = list(sim.sent)
    assert frames and all(len(f) > 13 and f[2] & 0x01 for f in frames)  # incompat SIGNED flag
    assert all(m.signed for f in frames for m in MavCodec(255, 190, KEY).decode(f))
    # The count is announced in STATUSTEXT and kept for summary.json.
    assert sim.server.summary_dict(1.0)["signing_rejected"] == 6


def test_signed_fw_sim_process(tmp_path) -> None:
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.hex() + "\n")
    with fw_sim_process("--signing-key", str(key_file), speed=10.0) as (proc, sim_port, cport):
        c = UdpClient(sim_port, cport, key=KEY)
        bad = UdpClient(sim_port, 0)
        try:
            assert c.wait_for(lambda m: m.name == "HEARTBEAT" and m.signed, 10.0)
            for _ in range(3):
                bad.send(bad.mav.arm())  # unsigned
                bad.send(Client(WRONG).arm())  # wrongly signed
            got = bad.wait_for(lambda m: m.name == "COMMAND_ACK", 0.5)
            assert got is None, "an unsigned command was answered"
            text = c.wait_for(lambda m: m.name == "STATUSTEXT" and "Signing: 6" in m["text"], 5.0)
            assert text is not None, "no STATUSTEXT with the count"

            c.send(c.mav.arm())
            ack = c.wait_for(lambda m: m.name == "COMMAND_ACK" and m["command"] == 400, 3.0)
            assert ack is not None and ack["result"] == 0 and ack.signed
            hb = c.wait_for(lambda m: m.name == "HEARTBEAT", 3.0)
            assert hb["base_mode"] & 128
        finally:
            c.close()
            bad.close()
        proc.send_signal(signal.SIGTERM)
        stdout, _ = proc.communicate(timeout=20)
    assert "6 unsigned/badly signed ignored" in stdout, stdout
