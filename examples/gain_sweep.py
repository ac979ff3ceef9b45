"""Sweep the speed gain law.k_T over the landing and plot the touchdown sink and u - u_d.

python examples/gain_sweep.py [OUT_DIR]
"""

import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import fw_offboard  # noqa: E402

GAINS = (2.0, 5.0, 10.0, 20.0)


def main(out_dir: Path) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    fig, (ax_u, ax_s) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k_t in GAINS:
        f = fw_offboard.simulate({"scenario.name": "landing", "law.k_T": k_t})
        err = f["u_mps"] - f["u_d_mps"]
        ax_u.plot(f.time_s, err, label=f"k_T = {k_t:g}")
        th = f["pitch_rad"]
        sink = -(f["u_mps"] * np.sin(th) - f["w_mps"] * np.cos(th))
        ax_s.plot(f.time_s, sink, label=f"k_T = {k_t:g}")
        print(
            f"k_T={k_t:5.1f}  verdict {f.verdict:<10} touchdown sink "
            f"{f.summary.touchdown_sink_mps:.3f} m/s  rms e1 {f.summary.rms_e1:.3g}"
        )
    ax_u.set_ylabel("u - u_d [m/s]")
    ax_s.set_ylabel("sink rate [m/s]")
    ax_s.set_xlabel("time [s]")
    for ax in (ax_u, ax_s):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Landing: speed gain sweep (law.k_T)")
    path = out_dir / "gain_sweep.png"
    fig.savefig(path, dpi=100)
    print(path)
    return path


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="fw-")))
