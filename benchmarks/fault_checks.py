"""The self-checks of docs/guide/faults-checks.md on the fault cases of issue 39: the simulated
UAV flight (150 s, seed 3, EKF, with the truth) clean and corrupted, and the accelerometer in g
in pure INS (60 s). Writes benchmarks/results/fault_checks.json: per case the exit status
``jaxnav run`` would give (3 when a check fails), the failed checks, every check's value, and
the errors against the truth.

    python benchmarks/fault_checks.py [--duration 150]
"""

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import stamp, write_results  # noqa: E402

from jaxnav import io as nio  # noqa: E402
from jaxnav import pipeline  # noqa: E402

ROLL90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=150.0)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="fault_checks_"))
    pipeline.simulate_to_files("uav", root, seed=3, duration=args.duration)
    base = nio.load_config(root / "config.yaml").replace(filter="ekf")
    imu = nio.read_imu_text(root / "imu.txt")

    def imu_file(name, dth=None, dv=None):
        nio.write_imu_text(
            root / f"{name}.txt",
            nio.ImuData(
                t=imu.t, dtheta=imu.dtheta if dth is None else dth, dvel=imu.dvel if dv is None else dv
            ),
        )
        return dict(imupath=root / f"{name}.txt")

    dead, stuck = imu.dtheta.copy(), imu.dtheta.copy()
    dead[:, 2] = 0.0
    stuck[:, 2] = stuck[0, 2]
    cases = {
        "clean": (dict(), True),
        "z_gyro_dead": (imu_file("dead", dth=dead), True),
        "z_gyro_stuck": (imu_file("stuck", dth=stuck), True),
        "gyro_in_deg": (imu_file("deg", dth=np.degrees(imu.dtheta)), True),
        "accel_in_g": (imu_file("g", dv=imu.dvel / 9.80665), True),
        "accel_in_g_pure_ins": (imu_file("g", dv=imu.dvel / 9.80665), False),
        "lever_arm_flipped": (dict(antlever=tuple(-np.asarray(base.antlever))), True),
        "imu_rolled_90": (imu_file("roll90", dth=imu.dtheta @ ROLL90.T, dv=imu.dvel @ ROLL90.T), True),
    }
    out = dict(stamp=stamp(), duration_s=args.duration, cases={})
    for name, (changes, gnss) in cases.items():
        cfg = base.replace(outputpath=root / name, **changes)
        try:
            rep = pipeline.run_config(
                cfg, gnss=gnss, truth_path=root / "truth.nav", plots=False, progress=False
            )
        except FloatingPointError as exc:
            out["cases"][name] = dict(exit=4, error=str(exc))
            print(name, 4, flush=True)
            continue
        row = dict(
            exit=3 if rep.failed else 0,
            failed=[c.name for c in rep.failed],
            checks={c.name: c.value for c in rep.checks},
        )
        if rep.truth is not None:
            row["rmse_after_30s"] = rep.truth.rmse_after_30s
        out["cases"][name] = row
        print(name, row["exit"], row["failed"], flush=True)
    write_results(Path(__file__).parent / "results" / "fault_checks.json", out)


if __name__ == "__main__":
    main()
