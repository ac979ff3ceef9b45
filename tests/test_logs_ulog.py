"""ULogWriter: byte layout, pyulog round trip, pyulog command-line tools, errors, durability."""

from __future__ import annotations

import csv
import os
import shutil
import signal
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pyulog import ULog

from fw_offboard.logs.atomic import LogWriteError
from fw_offboard.logs.ulog import ULogFormatError, ULogWriter, package_version

REPO = Path(__file__).resolve().parents[1]

ALL_TYPES = [
    ("int8_t", "i8"),
    ("uint8_t", "u8"),
    ("int16_t", "i16"),
    ("uint16_t", "u16"),
    ("int32_t", "i32"),
    ("uint32_t", "u32"),
    ("int64_t", "i64"),
    ("uint64_t", "u64"),
    ("float", "f32"),
    ("double", "f64"),
    ("bool", "flag"),
    ("float[4]", "q"),
    ("uint8_t[3]", "bytes3"),
    ("char[6]", "tag"),
]


def _row(i: int) -> tuple:
    return (
        -100 + i,
        200 + i,
        -30000 + i,
        60000 + i,
        -(2**31) + i,
        2**32 - 1 - i,
        -(2**63) + i,
        2**64 - 1 - i,
        0.1 * i,
        0.1 * i,
        i % 2 == 1,
        (1.0, 0.5 * i, -0.25, 1e-3),
        (i, 255, 0),
        "ab",
    )


def _write_sample_log(path: Path, n: int = 5) -> None:
    with ULogWriter(
        path,
        start_timestamp_us=1234,
        info={"sys_name": "unit-test", "ver_hw": "BENCH"},
        parameters={"FW_GAIN_K": 3, "FW_MASS_KG": 1.5, "NEG_INT": -7},
    ) as w:
        all_id = w.add_topic("all_types", ALL_TYPES)
        inst0 = w.add_topic("sensor", [("float", "value")], multi_id=0)
        inst1 = w.add_topic("sensor", [("float", "value")], multi_id=1)
        for i in range(n):
            w.write(all_id, 10_000 + 1000 * i, _row(i))
            w.write(inst0, 10_000 + 1000 * i, (float(i),))
            w.write(inst1, 10_000 + 1000 * i, (-float(i),))
        w.log_string(11_000, "lift-off", "NOTICE")
        w.log_string(12_000, "low airspeed", "WARNING")
        w.log_string(13_000, "debug line", "debug")


def _messages(data: bytes) -> list[tuple[str, bytes]]:
    """Split a ULog file into (type, payload) by its 3-byte message headers."""
    out, pos = [], 16
    while pos < len(data):
        size, mtype = struct.unpack_from("<HB", data, pos)
        out.append((chr(mtype), data[pos + 3 : pos + 3 + size]))
        pos += 3 + size
    assert pos == len(data), "last message runs past the end of the file"
    return out


def test_header_and_section_order(tmp_path: Path) -> None:
    path = tmp_path / "a.ulg"
    _write_sample_log(path)
    data = path.read_bytes()
    assert data[:8] == b"ULog\x01\x12\x35\x01"
    assert struct.unpack_from("<Q", data, 8)[0] == 1234
    msgs = _messages(data)
    types = "".join(t for t, _ in msgs)
    assert types[0] == "B" and msgs[0][1] == bytes(40)
    # definitions (F I P) strictly before the data section (A D L)
    last_def = max(types.rfind(c) for c in "FIP")
    first_data = min(types.find(c) for c in "ADL")
    assert last_def < first_data
    assert types.count("F") == 2  # one format for both 'sensor' instances
    assert types.count("A") == 3 and types.count("D") == 15 and types.count("L") == 3
    formats = [p.decode() for t, p in msgs if t == "F"]
    assert formats[1] == "sensor:uint64_t timestamp;float value;"
    assert formats[0].startswith("all_types:uint64_t timestamp;int8_t i8;uint8_t u8;")
    assert formats[0].endswith("float[4] q;uint8_t[3] bytes3;char[6] tag;")
    levels = [p[0] for t, p in msgs if t == "L"]
    assert levels == [ord("5"), ord("4"), ord("7")]


def test_pyulog_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "a.ulg"
    _write_sample_log(path)
    assert not (tmp_path / "a.ulg.part").exists()
    log = ULog(str(path))
    assert not log.file_corruption
    assert log.start_timestamp == 1234
    assert log.msg_info_dict["sys_name"] == "unit-test"
    assert log.msg_info_dict["ver_hw"] == "BENCH"
    assert log.msg_info_dict["ver_sw"] == package_version()
    assert log.msg_info_dict["time_ref_utc"] == 0
    assert log.initial_parameters == {"FW_GAIN_K": 3, "FW_MASS_KG": 1.5, "NEG_INT": -7}
    assert [(m.log_level_str(), m.timestamp, m.message) for m in log.logged_messages] == [
        ("NOTICE", 11_000, "lift-off"),
        ("WARNING", 12_000, "low airspeed"),
        ("DEBUG", 13_000, "debug line"),
    ]

    d = log.get_dataset("all_types").data
    assert d["timestamp"].tolist() == [10_000, 11_000, 12_000, 13_000, 14_000]
    rows = [_row(i) for i in range(5)]
    for k, (_, name) in enumerate(ALL_TYPES[:8]):  # integers: exact
        assert d[name].tolist() == [r[k] for r in rows], name
    assert d["f32"].dtype == np.float32
    np.testing.assert_array_equal(d["f32"], np.array([r[8] for r in rows], dtype=np.float32))
    assert float(d["f32"][1]) != 0.1  # stored as float32, not float64
    np.testing.assert_array_equal(d["f64"], [r[9] for r in rows])
    assert float(d["f64"][1]) == 0.1
    assert d["flag"].tolist() == [0, 1, 0, 1, 0]
    for j in range(4):
        np.testing.assert_array_equal(d[f"q[{j}]"], np.float32([r[11][j] for r in rows]))
    assert d["bytes3[0]"].tolist() == [0, 1, 2, 3, 4]
    assert d["bytes3[1]"].tolist() == [255] * 5
    assert [chr(c) for c in (d["tag[0]"][0], d["tag[1]"][0])] == ["a", "b"]
    assert d["tag[2]"].tolist() == [0] * 5  # char arrays are zero-padded

    s0 = log.get_dataset("sensor", 0).data["value"].tolist()
    s1 = log.get_dataset("sensor", 1).data["value"].tolist()
    assert s0 == [0.0, 1.0, 2.0, 3.0, 4.0] and s1 == [-0.0, -1.0, -2.0, -3.0, -4.0]


def _pyulog_cli(script: str, module: str, *args: str) -> subprocess.CompletedProcess[str]:
    """Run a pyulog console script (or its entry point if the script is not installed)."""
    exe = shutil.which(script) or str(Path(sys.executable).with_name(script))
    if Path(exe).exists():
        cmd = [exe, *args]
    else:
        cmd = [sys.executable, "-c", f"import sys; from {module} import main; sys.exit(main())"]
        cmd += list(args)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


def test_ulog_info_cli(tmp_path: Path) -> None:
    path = tmp_path / "a.ulg"
    _write_sample_log(path)
    res = _pyulog_cli("ulog_info", "pyulog.info", "-v", str(path))
    assert res.returncode == 0, res.stderr
    assert "sys_name: unit-test" in res.stdout
    # name (multi id, message size), data points, total bytes: 8 + 68 bytes of fields
    assert " ".join(res.stdout.split()).count("all_types (0, 76) 5 380") == 1
    assert "sensor (1, 12)" in res.stdout


def test_ulog_messages_cli(tmp_path: Path) -> None:
    path = tmp_path / "a.ulg"
    _write_sample_log(path)
    res = _pyulog_cli("ulog_messages", "pyulog.messages", str(path))
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines() == [
        "0:00:00.011 NOTICE: lift-off",
        "0:00:00.012 WARNING: low airspeed",
        "0:00:00.013 DEBUG: debug line",
    ]


def test_ulog2csv_cli(tmp_path: Path) -> None:
    path = tmp_path / "a.ulg"
    _write_sample_log(path)
    out = tmp_path / "csv"
    res = _pyulog_cli("ulog2csv", "pyulog.ulog2csv", "-o", str(out), str(path))
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == [
        "a_all_types_0.csv",
        "a_sensor_0.csv",
        "a_sensor_1.csv",
    ]
    with open(out / "a_all_types_0.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5
    assert rows[3]["timestamp"] == "13000"
    assert rows[3]["u64"] == str(2**64 - 4)
    assert rows[3]["i64"] == str(-(2**63) + 3)
    assert np.float32(rows[3]["f32"]) == np.float32(0.1 * 3)
    assert rows[3]["q[1]"] == "1.5"
    with open(out / "a_sensor_1.csv", newline="") as f:
        assert [r["value"] for r in csv.DictReader(f)][2] == "-2.0"


@pytest.mark.parametrize(
    ("fields", "needle"),
    [
        ([("float32", "x")], "'x'"),
        ([("int", "x")], "'x'"),
        ([("float[0]", "x")], "'x'"),
        ([("float[]", "x")], "'x'"),
        ([("float[-1]", "x")], "'x'"),
        ([("Float", "x")], "'x'"),
        ([("float", "1x")], "'1x'"),
        ([("float", "a-b")], "'a-b'"),
        ([("float", "")], "''"),
        ([("float", "timestamp")], "'timestamp'"),
        ([("float", "a"), ("double", "a")], "'a'"),
    ],
)
def test_invalid_fields_raise(tmp_path: Path, fields: list, needle: str) -> None:
    with ULogWriter(tmp_path / "a.ulg") as w, pytest.raises(ULogFormatError) as err:
        w.add_topic("my_topic", fields)
    msg = str(err.value)
    assert "'my_topic'" in msg and needle in msg and "\n" not in msg


def test_invalid_topics_and_order(tmp_path: Path) -> None:
    w = ULogWriter(tmp_path / "a.ulg")
    for bad in ("9topic", "my topic", "a.b", ""):
        with pytest.raises(ULogFormatError, match="invalid topic name"):
            w.add_topic(bad, [("float", "x")])
    with pytest.raises(ULogFormatError, match="pairs"):
        w.add_topic("pairs", [("float",)])  # type: ignore[list-item]
    with pytest.raises(ULogFormatError, match="multi_id"):
        w.add_topic("inst", [("float", "x")], multi_id=256)
    t = w.add_topic("t", [("float", "x"), ("float[2]", "v")])
    with pytest.raises(ULogFormatError, match="duplicate topic"):
        w.add_topic("t", [("float", "x"), ("float[2]", "v")])
    with pytest.raises(ULogFormatError, match="same fields"):
        w.add_topic("t", [("double", "x")], multi_id=1)
    with pytest.raises(ULogFormatError, match="'t'"):
        w.write(t, 0, (1.0,))  # too few values
    with pytest.raises(ULogFormatError, match="array of 2"):
        w.write(t, 0, (1.0, (1.0, 2.0, 3.0)))
    with pytest.raises(ULogFormatError):
        w.write(t, -1, (1.0, (1.0, 2.0)))
    w.write(t, 0, (1.0, (1.0, 2.0)))
    with pytest.raises(ULogFormatError, match="before the first write"):
        w.add_topic("late", [("float", "x")])
    with pytest.raises(ULogFormatError, match="log level"):
        w.log_string(0, "x", "LOUD")
    w.close()
    assert len(ULog(str(tmp_path / "a.ulg")).get_dataset("t").data["x"]) == 1


def test_invalid_info_and_parameters(tmp_path: Path) -> None:
    with pytest.raises(ULogFormatError, match="parameter 'P'"):
        ULogWriter(tmp_path / "a.ulg", parameters={"P": "3"})  # type: ignore[dict-item]
    with pytest.raises(ULogFormatError, match="int32"):
        ULogWriter(tmp_path / "b.ulg", parameters={"BIG": 2**31})
    with pytest.raises(ULogFormatError, match="info 'bad key'"):
        ULogWriter(tmp_path / "c.ulg", info={"bad key": "x"})


def test_abort_keeps_only_part(tmp_path: Path) -> None:
    w = ULogWriter(tmp_path / "a.ulg")
    t = w.add_topic("t", [("float", "x")])
    w.write(t, 5, (2.5,))
    w.abort()
    assert not (tmp_path / "a.ulg").exists()
    log = ULog(str(tmp_path / "a.ulg.part"))
    assert log.get_dataset("t").data["x"].tolist() == [2.5]


def test_unwritable_folder_raises_log_write_error(tmp_path: Path) -> None:
    missing = tmp_path / "no" / "such" / "dir" / "a.ulg"
    with pytest.raises(LogWriteError) as err:
        ULogWriter(missing)
    assert str(missing) in str(err.value) and "\n" not in str(err.value)
    assert isinstance(err.value, OSError)


SIGKILL_CHILD = """
import os, signal, sys
from pathlib import Path
from fw_offboard.logs.ulog import ULogWriter
n = int(sys.argv[2])
w = ULogWriter(Path(sys.argv[1]))
t = w.add_topic("rec", [("uint32_t", "i"), ("float", "x")])
for i in range(n):
    w.write(t, 1000 * i, (i, 0.5 * i))
w.log_string(1000 * n, "flushed", "INFO")
w.flush()
for i in range(n, n + 100):
    w.write(t, 1000 * i, (i, 0.5 * i))
os.kill(os.getpid(), signal.SIGKILL)
"""


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_flushed_records_survive_sigkill(tmp_path: Path) -> None:
    path = tmp_path / "killed.ulg"
    n = 2000
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    res = subprocess.run(
        [sys.executable, "-c", SIGKILL_CHILD, str(path), str(n)],
        cwd=REPO,
        env=env,
        capture_output=True,
        timeout=60,
    )
    assert res.returncode == -signal.SIGKILL, res.stderr
    assert not path.exists()  # never looks complete
    log = ULog(str(tmp_path / "killed.ulg.part"))
    i = log.get_dataset("rec").data["i"]
    assert n <= len(i) <= n + 100
    assert i.tolist() == list(range(len(i)))  # an intact prefix, no garbage
    assert log.logged_messages[0].message == "flushed"


@settings(max_examples=30, deadline=None)
@given(
    values=st.lists(
        st.tuples(
            st.floats(width=32, allow_nan=False),
            st.integers(-(2**15), 2**15 - 1),
            st.integers(0, 2**64 - 1),
        ),
        min_size=1,
        max_size=20,
    )
)
def test_values_round_trip_exactly(tmp_path_factory: pytest.TempPathFactory, values) -> None:
    path = tmp_path_factory.mktemp("prop") / "p.ulg"
    with ULogWriter(path) as w:
        t = w.add_topic("p", [("float", "f"), ("int16_t", "s"), ("uint64_t", "u")])
        for k, v in enumerate(values):
            w.write(t, k, v)
    d = ULog(str(path)).get_dataset("p").data
    assert d["f"].tolist() == [v[0] for v in values]
    assert d["s"].tolist() == [v[1] for v in values]
    assert d["u"].tolist() == [v[2] for v in values]
