"""Peak memory and wall time of ``jaxnav run`` on a long log (1 h at 200 Hz by default).

Simulates the inclined circle for DURATION s at RATE Hz into KF-GINS files (once, cached in the
temp folder), then runs ``jaxnav run CONFIG.yaml --filter F`` in a fresh process per filter and
records its wall time and peak resident memory (``ru_maxrss`` of the child). The memory a run
needs beyond the data is what ``jaxnav.nav.navigate`` keeps per IMU step (the state and its
standard deviations); the covariances are not stored.

    python benchmarks/bench_memory.py                   # 3600 s at 200 Hz, EKF and ACKF
    python benchmarks/bench_memory.py --duration 1800 --filters ekf
    python benchmarks/bench_memory.py --filters ekf --smooth   # with the RTS smoother
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3600.0)
    ap.add_argument("--rate", type=float, default=200.0)
    ap.add_argument("--filters", default="ekf,ackf")
    ap.add_argument(
        "--smooth",
        action="store_true",
        help="jaxnav run --smooth (also the RTS smoother; default out results/bench_memory_smooth.json)",
    )
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if args.out is None:
        name = "bench_memory_smooth.json" if args.smooth else "bench_memory.json"
        args.out = str(HERE / "results" / name)
    extra = ", '--smooth'" if args.smooth else ""
    data = Path(tempfile.gettempdir()) / f"jaxnav_bench_memory_{args.duration:g}s_{args.rate:g}hz"
    if not (data / "config.yaml").exists():
        t0 = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "jaxnav",
                "simulate",
                "circle",
                "--out",
                str(data),
                "--duration",
                str(args.duration),
                "--imu-rate",
                str(args.rate),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        print(f"simulated {args.duration:g} s at {args.rate:g} Hz in {time.perf_counter() - t0:.0f} s")
    rows = []
    for name in args.filters.split(","):
        t0 = time.perf_counter()
        code = (
            "import resource, sys; from jaxnav.cli import main; "
            f"rc = main(['run', {str(data / 'config.yaml')!r}, '--filter', {name!r}{extra}]); "
            "print('PEAK_KIB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, "
            "file=sys.stderr); sys.exit(rc)"
        )
        proc = subprocess.run(
            [sys.executable, "-c", code],
            capture_output=True,
            text=True,
            env=dict(os.environ, JAXNAV_CACHE_DIR="off"),
        )
        wall = time.perf_counter() - t0
        peak = int(proc.stderr.rsplit("PEAK_KIB", 1)[1].split()[0]) if "PEAK_KIB" in proc.stderr else 0
        summary = json.loads(proc.stdout[proc.stdout.index("{") :]) if proc.returncode in (0, 3) else {}
        row = dict(
            filter=name,
            smooth=args.smooth,
            status=proc.returncode,
            wall_s=round(wall, 1),
            peak_rss_mb=round(peak / 1024, 1),
            imu_samples=summary.get("imu_samples"),
            fixes_used=summary.get("fixes_used"),
        )
        rows.append(row)
        print(row, proc.stderr[-500:] if proc.returncode not in (0, 3) else "")
    result = dict(
        machine=dict(cpu=cpu_model(), cores=os.cpu_count(), python=platform.python_version()),
        duration_s=args.duration,
        rate_hz=args.rate,
        date=time.strftime("%Y-%m-%dT%H:%M"),
        note="one fresh process per filter, wall time and peak RSS (ru_maxrss) of that "
        "process, compilation and reading the files included",
        rows=rows,
    )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
