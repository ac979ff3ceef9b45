"""Run ``fw-offboard sim landing`` into a folder, then read its ULog back with the API.

python examples/read_a_run.py [OUT_DIR]
"""

import subprocess
import sys
import tempfile
from pathlib import Path

import fw_offboard


def main(out_dir: Path) -> None:
    run = out_dir / "landing-run"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "fw_offboard.cli",
            "sim",
            "landing",
            "--out",
            str(run),
            "--no-plots",
        ],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    flight = fw_offboard.load_flight(run / "flight.ulg")
    print(f"{flight.name}: {flight.verdict}, {len(flight.time_s)} samples")
    names = flight.phase_names
    print("phases:", " -> ".join(dict.fromkeys(n for n in names if n)))
    for path in flight.plot(run, fmt="svg"):
        print(path)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="fw-")))
