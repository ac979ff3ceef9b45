"""A newcomer's first hour (issue 11): bad input is one line before anything opens, Ctrl-C in the
air hands the vehicle to PX4's Hold, one exit-code table, ``config show`` round-trips, help
that says what each thing is."""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fw_offboard import px4
from fw_offboard.cli import main
from fw_offboard.cli import runs as runs_mod
from fw_offboard.cli.app import build_parser
from fw_offboard.cli.options import EXIT_INTERRUPTED, UsageError, check_url
from fw_offboard.config import load_config
from fw_offboard.links.session import DEFAULT_URL
from hil.cli import main as hil_main
from sim_plant.cli import main as sim_main
from sim_plant.server import ServerOptions
from tests.harness import LINK_ADDR, Harness
from tests.harness import fly as fly_on_harness
from tests.ports import free_tcp_port, free_udp_port

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
LOITER = px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)


def _one_line(capsys, *needles: str) -> str:
    cap = capsys.readouterr()
    err = cap.err.strip().splitlines()
    assert len(err) == 1, cap.err
    assert "sleeping" not in cap.out + cap.err and "Traceback" not in cap.err
    for n in needles:
        assert n in err[0], err[0]
    return err[0]


def _refused_tcp_url() -> str:
    return f"tcp:127.0.0.1:{free_tcp_port()}"  # free now: nothing listens


@pytest.mark.parametrize(
    ("url", "needle"),
    [
        ("udpin:127.0.0.1:99999", "out of range 1-65535"),
        ("http://127.0.0.1:14540", "unknown scheme 'http'"),
        ("udpin:127.0.0.1:abc", "not a number"),
        ("udpin:no-such-host.invalid:14540", "unknown host"),
        ("serial:/dev/ttyNOPE:57600", "no such serial device"),
        (None, "connection refused"),  # a refused tcp: connection
    ],
)
@pytest.mark.parametrize("command", ["fly", "log list"])
def test_bad_connect_url_is_one_line_exit_2_nothing_written(tmp_path, capsys, url, needle, command):
    url = url or _refused_tcp_url()
    out = tmp_path / "never"
    argv = ["fly", "landing", "--out", str(out)] if command == "fly" else ["log", "list"]
    assert main([*argv, "--connect", url]) == 2
    _one_line(capsys, needle)
    assert not out.exists()


def test_url_forms_accepted():
    assert check_url("udpin://127.0.0.1:14540") == "udpin:127.0.0.1:14540"
    assert check_url("udpout:localhost:14580") == "udpout:localhost:14580"
    with pytest.raises(UsageError, match="out of range"):
        check_url("udpin:127.0.0.1:0")


@pytest.mark.parametrize("command", [["fly", "landing"], ["sim", "landing", "--no-plots"]])
def test_unwritable_out_is_refused_before_flying(tmp_path, capsys, command):
    blocker = tmp_path / "afile"
    blocker.write_text("not a folder")
    assert main([*command, "--out", str(blocker / "x")]) == 2
    _one_line(capsys, "afile is a file")
    assert blocker.read_text() == "not a folder" and sorted(tmp_path.iterdir()) == [blocker]


def test_fw_hil_missing_serial_device_is_one_line_not_a_retry(capsys):
    assert hil_main(["--serial", "/dev/ttyNOPE"]) == 2
    _one_line(capsys, "/dev/ttyNOPE", "no such serial device")


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["sim", "takeoff", "--set", "scenario.name=landing"], "contradicts sim takeoff"),
        (["fly", "takeoff", "--set", "scenario.name=landing"], "contradicts fly takeoff"),
        (["fly", "landing", "--set", "sensors.noise_scale=1"], "sensors.noise_scale"),
        (["fly", "landing", "--set", "sim.physics_dt_s=0.01"], "sim.physics_dt_s"),
        (["sim", "landing", "--set", "law.kT=8"], "did you mean law.k_T?"),
    ],
)
def test_set_keys_ignored_or_contradicting_are_refused(tmp_path, capsys, argv, needle):
    out = tmp_path / "never"
    assert main([*argv, "--out", str(out)]) == 2
    _one_line(capsys, needle)
    assert not out.exists()


@pytest.mark.parametrize("prog", [sim_main, hil_main])
def test_plants_refuse_a_contradicting_scenario_name(capsys, prog):
    assert prog(["--scenario", "takeoff", "--set", "scenario.name=landing"]) == 2
    _one_line(capsys, "contradicts --scenario takeoff")


def _fly_args(out: Path) -> argparse.Namespace:
    return argparse.Namespace(
        connect="udpin:127.0.0.1:14540", setpoint=None, rate=None, heartbeat_timeout=10.0,
        signing_key=None, out=out,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("plant", "scenario", "needle"),
    [
        ("takeoff", "landing", "on the ground"),  # fw-sim on the runway, a landing asked
        ("landing", "takeoff", "airborne"),  # fw-sim in the air, a take-off asked
        ("landing", "mission", "airborne"),
    ],
)
def test_scenario_and_vehicle_must_agree_before_arming(tmp_path, capsys, plant, scenario, needle):
    cfg = load_config(sets=[f"scenario.name={scenario}"])
    h = Harness(cfg, ServerOptions(scenario=plant, target=LINK_ADDR))
    was_armed = h.server.shell.armed if hasattr(h.server.shell, "armed") else None
    out = tmp_path / "never"
    assert fly_on_harness(_fly_args(out), cfg, h) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln or needle in ln]
    assert len(err) == 1 and needle in err[0] and f"fly {scenario}" in err[0], err
    assert not out.exists()  # nothing written
    shell = h.server.shell
    assert not shell.offboard and shell.counters.setpoints_rejected == 0
    if was_armed is not None:
        assert shell.armed == was_armed  # never armed (nor disarmed) by the refused run


def test_ctrl_c_in_the_air_hands_fw_sim_to_hold(tmp_path, capsys):
    """Ctrl-C mid-climb: fw-sim is in AUTO_LOITER (custom 1/4/3) within one heartbeat, and
    never flies its offboard-loss failsafe; fw-offboard says so once and exits 130."""
    cfg = load_config(sets=["scenario.name=takeoff", "scenario.hold_time_s=60"])
    h = Harness(cfg, ServerOptions(target=LINK_ADDR, params={"COM_OF_LOSS_T": 1.0}))
    receive, fired = h.transport.receive, []

    def interrupt_when_climbing(timeout_s: float) -> list[bytes]:
        if not fired and h.server.state.alt_m > 5.0 and h.server.shell.offboard:
            fired.append(h.clock.t_s)
            raise KeyboardInterrupt
        return receive(timeout_s)

    h.transport.receive = interrupt_when_climbing  # type: ignore[method-assign]
    assert fly_on_harness(_fly_args(tmp_path / "run"), cfg, h) == EXIT_INTERRUPTED
    shell = h.server.shell
    assert fired and h.clock.t_s - fired[0] <= 1.0  # one heartbeat period of PX4 (1 Hz)
    assert shell.modes.custom_mode == LOITER and shell.failsafe is None and shell.armed
    err = capsys.readouterr().err
    assert err.count("handed to PX4's Hold (AUTO_LOITER") == 1 and "link lost" not in err
    h.run_sim(5.0)  # the link is gone: PX4 holds, no offboard-loss failsafe
    assert shell.modes.custom_mode == LOITER and shell.failsafe is None
    assert shell.counters.offboard_losses == 0 and h.server.state.alt_m > 5.0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["end_reason"] == "interrupted" and "AUTO_LOITER" in summary["clean_end"]


# --- one exit-code table ---------------------------------------------------------------------


def _readme_exit_table() -> dict[str, dict[int, str]]:
    text = (ROOT / "README.md").read_text()
    block = text.split("## The verdict and the exit status", 1)[1].split("\n## ", 1)[0]
    rows = [ln for ln in block.splitlines() if re.match(r"\| *\d+ *\|", ln)]
    table: dict[str, dict[int, str]] = {"fw-offboard": {}, "fw-sim": {}, "fw-hil": {}}
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        code = int(cells[0])
        for prog, cell in zip(("fw-offboard", "fw-sim", "fw-hil"), cells[1:4], strict=True):
            if cell not in ("", "-"):
                table[prog][code] = cell
    return table


def test_readme_exit_table_matches_the_code():
    table = _readme_exit_table()
    for name in dir(runs_mod):
        if name.startswith("EXIT_"):
            assert getattr(runs_mod, name) in table["fw-offboard"], name
    assert set(table["fw-offboard"]) == {0, 1, 2, 3, 4, 5, 6, 7, 130}
    assert set(table["fw-sim"]) == {0, 2, 3, 130}
    assert set(table["fw-hil"]) == {0, 2, 130}
    for prog in table:
        assert "SIGINT" in table[prog][130]


def _wait_for_line(proc: subprocess.Popen, needle: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    stream = proc.stdout if needle.startswith("fw-sim") else proc.stderr
    assert stream is not None
    while time.monotonic() < deadline:
        line = stream.readline()
        if needle in line:
            return
        if proc.poll() is not None:
            break
    pytest.fail(f"no {needle!r} from {proc.args}")


@pytest.mark.parametrize("prog", ["sim_plant.cli", "hil.cli"])
def test_fw_sim_and_fw_hil_exit_130_on_sigint(tmp_path, prog):
    if prog == "sim_plant.cli":
        extra = [
            "--listen",
            f"127.0.0.1:{free_udp_port()}",
            "--target",
            f"127.0.0.1:{free_udp_port()}",
        ]
        needle = "fw-sim:"
    else:
        extra = ["--px4", f"tcpin:127.0.0.1:{free_tcp_port()}"]
        needle = "fw-hil: serving"
    proc = subprocess.Popen(
        [sys.executable, "-m", prog, *extra, "--out", str(tmp_path / "run")],
        cwd=ROOT, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        _wait_for_line(proc, needle, 30.0)
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == EXIT_INTERRUPTED
    assert (tmp_path / "run" / "flight.ulg").exists()  # logs closed properly


# --- config show -----------------------------------------------------------------------------

SETS = ["law.k_T=7.5", "environment.headwind_mps=2.0", "scenario.landing_alt_m=30"]


def _summary(out: Path) -> dict:
    s = json.loads((out / "summary.json").read_text())
    for k in ("wall_time_s", "realtime_factor"):
        s.pop(k, None)
    return s


def test_config_show_read_back_reproduces_the_run(tmp_path, capsys):
    sets = [a for kv in SETS for a in ("--set", kv)]
    assert main(["config", "show", *sets]) == 0
    shown = capsys.readouterr().out
    assert "headwind_mps = 2.0  # m/s" in shown and "k_T = 7.5" in shown
    assert "# Mean wind along the runway" in shown  # the `#:` documentation
    toml = tmp_path / "shown.toml"
    toml.write_text(shown)
    assert main(["sim", "landing", "--no-plots", *sets, "--out", str(tmp_path / "a")]) == 0
    assert (
        main(["sim", "landing", "--no-plots", "--config", str(toml), "--out", str(tmp_path / "b")])
        == 0
    )
    assert _summary(tmp_path / "a") == _summary(tmp_path / "b")


def test_config_show_unknown_key_suggests_the_closest(capsys):
    assert main(["config", "show", "--set", "environment.headwind=3"]) == 2
    _one_line(capsys, "did you mean environment.headwind_mps?")


@pytest.mark.parametrize("name", ["paper", "heavy", "windy"])
def test_example_configs_load(name):
    cfg = load_config(ROOT / "examples" / "configs" / f"{name}.toml")
    if name == "paper":
        assert cfg.reference.pitch_profile == "gaussian"
    if name == "heavy":
        assert cfg.truth.mass_kg == pytest.approx(1.2 * cfg.airframe.mass_kg)
    if name == "windy":
        assert cfg.environment.turbulence == "dryden" and cfg.environment.headwind_mps > 0


# --- discovery -------------------------------------------------------------------------------


def _help(*argv: str) -> str:
    r = subprocess.run(
        [sys.executable, "-m", "fw_offboard.cli", *argv, "--help"],
        cwd=ROOT, env=ENV, capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_scenario_help_is_its_own():
    assert _help("sim", "takeoff") != _help("sim")
    assert "glide path" in _help("sim", "landing") and "glide path" not in _help("sim", "takeoff")
    assert _help("fly", "landing") != _help("fly")


def _all_parsers(p: argparse.ArgumentParser):
    yield p
    for a in p._actions:
        if isinstance(a, argparse._SubParsersAction):
            for sub in a.choices.values():
                yield from _all_parsers(sub)


def test_positionals_have_help_and_defaults_are_shown():
    from hil.cli import build_parser as hil_parser
    from sim_plant.cli import build_parser as sim_parser

    for top in (build_parser(), sim_parser(), hil_parser()):
        for p in _all_parsers(top):
            if p.prog.endswith("log plot"):  # the figures' owner is changing its arguments
                continue
            text = p.format_help()
            for a in p._actions:
                if isinstance(a, argparse._SubParsersAction | argparse._HelpAction):
                    continue
                if not a.option_strings:
                    assert a.help, (p.prog, a.dest)
                elif a.default not in (None, False, [], argparse.SUPPRESS):
                    assert "default" in (a.help or "") or f"(default {a.default}" in text, (
                        p.prog,
                        a.dest,
                    )


def test_log_list_has_the_default_connect_of_fly():
    args = build_parser().parse_args(["log", "list"])
    assert args.connect == DEFAULT_URL == build_parser().parse_args(["fly", "landing"]).connect


def test_readme_commands_table_is_one_table():
    text = (ROOT / "README.md").read_text()
    block = text.split("## Commands", 1)[1].split("\n\n", 2)[1]
    assert "fw-offboard log list" in block and "fw-offboard config show" in block


def test_paper_is_cited_not_a_local_path():
    text = (ROOT / "docs" / "paper.md").read_text()
    assert "shared/seed" not in text and "arXiv:2006.12635" in text


def test_readme_says_what_was_verified_here():
    text = (ROOT / "README.md").read_text()
    block = text.split("## Verified here", 1)[1].split("\n## ", 1)[0]
    for tool in ("PX4 SITL", "HITL", "Flight Review", "PlotJuggler", "MAVSDK", "pyulog"):
        assert tool in block, tool
    for test in ("tests/test_sim_mavsdk.py", "tests/log_checks.py"):
        assert test in block and (ROOT / test).exists()


def test_connect_refused_leaves_no_socket_noise(capsys):
    port = free_tcp_port()
    with socket.socket() as s:  # sanity: nothing listens there
        assert s.connect_ex(("127.0.0.1", port)) != 0
    assert main(["log", "list", "--connect", f"tcp:127.0.0.1:{port}"]) == 2
    _one_line(capsys, "connection refused")
