"""Fly the landing in-process, print its verdict and touchdown, draw its figures.

python examples/fly_landing.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import fw_offboard


def main(out_dir: Path) -> None:
    flight = fw_offboard.simulate(["scenario.name=landing"], name="example-landing")
    s = flight.summary
    print(f"verdict: {flight.verdict} ({s.verdict_reason})")
    print(
        f"touchdown: sink {s.touchdown_sink_mps:.3f} m/s at x={s.touchdown_x_m:.1f} m "
        f"(planned {s.planned_touchdown_x_m:.1f} m)"
    )
    t, alt = flight.time_s, flight["alt_m"]
    print(f"{len(t)} samples over {t[-1]:.1f} s, highest altitude {alt.max():.1f} m")
    for path in flight.plot(out_dir, degrees=True):
        print(path)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="fw-")))
