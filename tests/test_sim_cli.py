"""The fw-sim command line: argument errors, the loopback warning, exit conditions and logs."""

from __future__ import annotations

import json

import pytest
from test_sim_support import UdpClient, free_udp_port, fw_sim_process

from sim_plant.cli import main


@pytest.mark.parametrize(
    "args, message",
    [
        (["--listen", "localhost"], "expected HOST:PORT"),
        (["--target", "127.0.0.1:99999"], "expected HOST:PORT"),
        (["--gcs", "no.such.host.invalid:14550"], "unknown host"),
        (["--speed", "0"], "--speed"),
        (["--param", "NOPE=1"], "--param"),
        (["--set", "sim.physics_dt_s=-1"], "sim.physics_dt_s"),
    ],
)
def test_bad_arguments_one_line_error(args, message, capsys) -> None:
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fw-sim: error:") and message in err and "\n" not in err


def test_bad_key_file(tmp_path, capsys) -> None:
    bad = tmp_path / "key"
    bad.write_text("abcd")
    assert main(["--signing-key", str(bad)]) == 2
    assert "64 hex characters" in capsys.readouterr().err
    assert main(["--signing-key", str(tmp_path / "missing")]) == 2
    assert "cannot read signing key" in capsys.readouterr().err


def test_non_loopback_warning_and_duration(capsys) -> None:
    port = free_udp_port()
    rc = main(["--listen", f"0.0.0.0:{port}", "--duration", "0.5", "--speed", "50"])
    out = capsys.readouterr()
    assert rc == 0
    assert "not a loopback address" in out.err
    assert "stopped (duration)" in out.out


def test_max_sim_time_exits_non_zero(capsys) -> None:
    port = free_udp_port()
    assert main(["--listen", f"127.0.0.1:{port}", "--max-sim-time", "0.3", "--speed", "50"]) == 3


def test_landing_auto_land_exit_after_stop_with_logs(tmp_path) -> None:
    """Held at Table IV until AUTO_LAND; lands, stops, disarms, exits; summary from truth."""
    out = tmp_path / "run"
    with fw_sim_process(
        "--scenario",
        "landing",
        "--exit-after-stop",
        "--max-sim-time",
        "600",
        "--param",
        "SIM_LND_GAMMA=-0.15",
        "--out",
        str(out),
        speed=40.0,
    ) as (proc, sim_port, client_port):
        c = UdpClient(sim_port, client_port)
        try:
            hb = c.wait_for(lambda m: m.name == "HEARTBEAT", 10.0)
            assert hb is not None and hb["base_mode"] & 128  # airborne start: armed
            c.send(c.mav.set_mode(4, 6))
            ack = c.wait_for(lambda m: m.name == "COMMAND_ACK", 3.0)
            assert ack is not None and ack["result"] == 0
        finally:
            c.close()
        stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "stopped (stopped)" in stdout and "logs in" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped"] is True and summary["end_reason"] == "stopped"
    assert 0.0 < summary["touchdown_sink_mps"] < 0.5
    assert summary["touchdown_pitch_rad"] is not None
    assert summary["side"] == "plant"
    for name in ("flight.ulg", "flight.csv", "flight.tlog"):
        assert (out / name).stat().st_size > 0


def test_destinations_target_gcs_and_peers() -> None:
    from test_sim_support import Client

    from fw_offboard.config import Config
    from sim_plant.server import ServerOptions, SimServer

    sent: dict[tuple[str, int], int] = {}

    def send(frame: bytes, addr: tuple[str, int]) -> None:
        sent[addr] = sent.get(addr, 0) + 1

    opts = ServerOptions(target=("127.0.0.1", 14540), gcs=("127.0.0.1", 14550))
    server = SimServer(Config(), opts, send=send)
    server.run_sim(1.0)
    assert set(sent) == {("127.0.0.1", 14540), ("127.0.0.1", 14550)}
    # A client elsewhere that sends to the sim is answered too (and kept as a peer).
    server.handle_datagram(Client().heartbeat(), ("127.0.0.1", 47000))
    server.run_sim(1.0)
    assert ("127.0.0.1", 47000) in sent
    for port in range(50000, 50020):  # the peer table is bounded
        server.handle_datagram(Client().heartbeat(), ("127.0.0.1", port))
    assert len(server.peers) == 8
