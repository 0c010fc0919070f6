"""``jaxnav simulate FILE`` against a NumPy loop of the same rules, in one run (issue #40).

What is measured (a 1400 s motion file at 100 Hz, written here: a static start, then rate
and target commands of gnss-ins-sim's format; ``--seconds`` changes its length)
    * ``numpy``: gnss-ins-sim's way, one Python loop over the simulation steps
      (gnss_ins_sim/pathgen/pathgen.py, ``path_gen``: the command filter, PD attitude loop,
      limits, convergence, the ideal IMU of ``calc_true_sensor_output`` and the one-step Euler
      integration of position, attitude and velocity), then the noisy IMU (white noise and a
      first-order Gauss-Markov bias, its own loop as in ``bias_drift``) and GPS at 1 Hz. The
      rules of docs/guide/motion-files.md, written independently of jaxnav.
    * ``jaxnav`` in this process: :func:`jaxnav.pipeline.simulate_to_files` (truth, ideal and
      noisy IMU, GNSS, the five KF-GINS files written) with ``motion_semantics`` ``jaxnav`` and
      ``gnss-ins-sim``: the first call (compile included; the persistent compile cache is off)
      and the median of ``--repeats`` later calls with new seeds (after compilation). Broken
      down for the ``jaxnav`` semantics: ``simulate_truth`` alone and ``--runs`` Monte-Carlo
      sensor draws vmapped over seeds (:func:`jaxnav.ins.simulate_sensor_draws`).
    * ``cli``: ``python -m jaxnav simulate FILE --imu-rate 100`` in a fresh process with the
      compile cache off: start to exit.
Figures are milliseconds per trajectory second (wall / simulated seconds). On a shared host
compare the ratios, not the absolute figures; the load average is recorded.

    python benchmarks/bench_simulate.py                 # -> benchmarks/results/bench_simulate.json
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import cpu_model, stamp, write_results  # noqa: E402

HEADER0 = (
    "ini lat (deg),ini lon (deg),ini alt (m),ini vx_body (m/s),ini vy_body (m/s),"
    "ini vz_body (m/s),ini yaw (deg),ini pitch (deg),ini roll (deg)"
)
HEADER1 = (
    "command type,yaw (deg),pitch (deg),roll (deg),vx_body (m/s),vy_body (m/s),"
    "vz_body (m/s),command duration (s),GPS visibility"
)


def motion_file(path: Path, seconds: float) -> Path:
    """A drive: 60 s static, then blocks of (speed change, turn, straight, small climb) to fill
    ``seconds``; every duration long enough for the command to complete under either rule."""
    rows = [(1, 0, 0, 0, 0, 0, 0, 60.0, 1)]
    t, k = 60.0, 0
    while t < seconds - 60.0:
        speed = 8.0 + 4.0 * (k % 3)
        block = [
            (5, 0, 0, 0, speed, 0, 0, 25.0, 1),
            (3, 90.0 if k % 2 else -70.0, 0, 0, 0, 0, 0, 25.0, 1),
            (1, 0, 0, 0, 0, 0, 0, 20.0, int(k % 4 != 3)),
            (1, 0.5, 0, 0, 0, 0, 0, 10.0, 1),
            (5, 0, 3, 0, speed, 0, 0, 10.0, 1),
            (5, 0, -3, 0, speed, 0, 0, 10.0, 1),
        ]
        rows += block
        t += sum(b[7] for b in block)
        k += 1
    rows.append((5, 0, 0, 0, 0, 0, 0, 40.0, 1))
    rows.append((1, 0, 0, 0, 0, 0, 0, max(seconds - t - 40.0, 1.0), 1))
    lines = [HEADER0, "31.5,120.4,10,0,0,0,183,0,0", HEADER1]
    lines += [",".join(f"{v:g}" for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


# ---- the NumPy loop (gnss-ins-sim's rules, independent of jaxnav) -------------------------------
A, E2, W_IE = 6378137.0, 6.69437999014e-3, 7.2921151467e-5


def _dcm(att):  # C_b^n of [yaw, pitch, roll]
    cy, sy, cp, sp, cr, sr = (
        math.cos(att[0]),
        math.sin(att[0]),
        math.cos(att[1]),
        math.sin(att[1]),
        math.cos(att[2]),
        math.sin(att[2]),
    )
    return np.array(
        [
            [cp * cy, -cr * sy + sr * sp * cy, sr * sy + cr * sp * cy],
            [cp * sy, cr * cy + sr * sp * sy, -sr * cy + cr * sp * sy],
            [-sp, sr * cp, cr * cp],
        ]
    )


def _gravity(lat, h):  # WGS-84 normal gravity (Somigliana) with the free-air term
    s2 = math.sin(lat) ** 2
    g0 = 9.7803253359 * (1 + 0.00193185265241 * s2) / math.sqrt(1 - E2 * s2)
    return g0 - 3.086e-6 * h


def numpy_loop(path: Path, rate: float, mobility=(1.0, 0.5, 2.0), seed=0) -> dict:
    rows = [ln.split(",") for ln in path.read_text().splitlines()]
    ini = np.array(rows[1], float)
    cmds = np.array(rows[3:], float)
    max_acc, max_dw, max_w = mobility
    dt = 1.0 / rate
    pos = np.array([math.radians(ini[0]), math.radians(ini[1]), ini[2]])
    vel = ini[3:6].copy()
    att = np.radians(ini[6:9])
    att_dot, vel_dot = np.zeros(3), np.zeros(3)
    n_max = int(sum(round(c[7] * rate) for c in cmds))
    imu = np.zeros((n_max, 6))
    nav = np.zeros((n_max, 9))
    vis = np.zeros(n_max, bool)
    k = 0
    for c in cmds:
        kind, ca, cv = int(c[0]), np.radians(c[1:4]), c[4:7]
        att_com = ca if kind in (2, 4) else att + ca
        vel_com = cv if kind in (2, 5) else vel + cv
        filt = vel.copy()
        complete = False
        for _ in range(round(c[7] * rate)):
            if kind == 1:
                att_dot = 0.9 * att_dot + 0.1 * ca
                vel_dot = 0.9 * vel_dot + 0.1 * cv
            else:
                filt = 0.9 * filt + 0.1 * vel_com
                vel_dot = np.clip((filt - vel) / dt, -max_acc, max_acc)
                acc = np.clip(5.0 * (att_com - att) - 10.0 * att_dot, -max_dw, max_dw)
                att_dot = np.clip(att_dot + acc * dt, -max_w, max_w)
                complete = np.linalg.norm(att - att_com) < 1e-4 and np.linalg.norm(vel - vel_com) < 1e-4
            # ideal IMU (calc_true_sensor_output)
            C = _dcm(att)
            v_n = C @ vel
            sl, cl = math.sin(pos[0]), math.cos(pos[0])
            rm = A * (1 - E2) / (1 - E2 * sl * sl) ** 1.5 + pos[2]
            rn = A / math.sqrt(1 - E2 * sl * sl) + pos[2]
            w_en = np.array([v_n[1] / rn, -v_n[0] / rm, -v_n[1] * sl / cl / rn])
            w_ie = np.array([W_IE * cl, 0.0, -W_IE * sl])
            sh, ch = math.sin(att[0]), math.cos(att[0])
            w_nb = np.array(
                [
                    -sh * att_dot[1] + C[0, 0] * att_dot[2],
                    ch * att_dot[1] + C[1, 0] * att_dot[2],
                    att_dot[0] + C[2, 0] * att_dot[2],
                ]
            )
            gyro = C.T @ (w_nb + w_en + w_ie)
            f = vel_dot + np.cross(C.T @ w_ie + gyro, vel) - C.T @ np.array([0, 0, _gravity(pos[0], pos[2])])
            imu[k, :3], imu[k, 3:] = gyro, f
            nav[k] = np.r_[pos, v_n, att]
            vis[k] = bool(c[8])
            pos = pos + np.array([v_n[0] / rm, v_n[1] / rn / cl, -v_n[2]]) * dt  # one-step Euler
            vel = vel + vel_dot * dt
            att = att + att_dot * dt
            k += 1
            if complete:
                break
        if complete:
            att_dot, vel_dot = np.zeros(3), np.zeros(3)
    imu, nav, vis = imu[:k], nav[:k], vis[:k]
    # noisy IMU: white noise and a first-order Gauss-Markov bias (bias_drift's loop), GPS at 1 Hz
    rng = np.random.default_rng(seed)
    white = rng.standard_normal((k, 6)) * np.r_[[1e-4] * 3, [1e-3] * 3] / math.sqrt(dt)
    a, b = 1 - dt / 100.0, dt * 1e-5
    drift = np.zeros((k, 6))
    noise = rng.standard_normal((k, 6))
    for j in range(1, k):
        drift[j] = a * drift[j - 1] + b * noise[j - 1]
    meas = imu + white + drift
    step = int(round(rate))
    gps_idx = np.arange(0, k, step)
    gps_idx = gps_idx[vis[gps_idx]]
    gps = nav[gps_idx, :3] + rng.standard_normal((len(gps_idx), 3)) * np.array([1e-7, 1e-7, 0.1])
    return dict(steps=k, seconds=k * dt, imu=meas, gps=gps, end=nav[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=1400.0)
    ap.add_argument("--rate", type=float, default=100.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=16, help="Monte-Carlo sensor draws (vmapped)")
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "bench_simulate.json")
    args = ap.parse_args()
    os.environ["JAXNAV_CACHE_DIR"] = "off"
    os.environ.pop("JAX_COMPILATION_CACHE_DIR", None)
    import jax
    import jax.random as jr

    from jaxnav import ins
    from jaxnav.pipeline import simulate_to_files

    work = Path(tempfile.mkdtemp(prefix="bench_simulate_"))
    path = motion_file(work / "drive.csv", args.seconds)
    res = dict(
        machine=dict(cpu=cpu_model(), cores=os.cpu_count(), **stamp()),
        file=dict(seconds=args.seconds, rate_hz=args.rate, commands=len(path.read_text().splitlines()) - 3),
    )

    t0 = time.perf_counter()
    ref = numpy_loop(path, args.rate)
    t_np = time.perf_counter() - t0
    res["numpy"] = dict(wall_s=t_np, seconds=ref["seconds"], ms_per_s=1e3 * t_np / ref["seconds"])

    for sem in ("jaxnav", "gnss-ins-sim"):
        t0 = time.perf_counter()
        s = simulate_to_files(
            str(path), work / f"out_{sem}_0", imu_rate=args.rate, motion_semantics=sem, seed=0
        )
        first = time.perf_counter() - t0
        later = []
        for r in range(args.repeats):
            t0 = time.perf_counter()
            s = simulate_to_files(
                str(path), work / f"out_{sem}_{r + 1}", imu_rate=args.rate, motion_semantics=sem, seed=r + 1
            )
            later.append(time.perf_counter() - t0)
        sec = s["duration"]
        res[sem] = dict(
            seconds=sec,
            first_call_s=first,
            later_s=later,
            ms_per_s=1e3 * statistics.median(later) / sec,
            compile_s=first - statistics.median(later),
        )
        if sem == "gnss-ins-sim":  # the same rules: the same number of steps as the NumPy loop
            res[sem]["steps_minus_numpy_steps"] = int(round(sec * args.rate)) - ref["steps"]

    traj = ins.load_trajectory(path)
    truth = ins.simulate_truth(traj, args.rate)
    jax.block_until_ready(truth.pos)
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        truth = ins.simulate_truth(traj, args.rate)
        jax.block_until_ready(truth.pos)
        times.append(time.perf_counter() - t0)
    spec = ins.imu_preset("adis16405-calibrated")
    keys = jr.split(jr.key(0), args.runs)
    d = ins.simulate_sensor_draws(keys, truth, spec, imu_rate=args.rate)
    jax.block_until_ready(d[0].dtheta)
    mc = []
    for r in range(args.repeats):
        t0 = time.perf_counter()
        d = ins.simulate_sensor_draws(jr.split(jr.key(r + 1), args.runs), truth, spec, imu_rate=args.rate)
        jax.block_until_ready(d[0].dtheta)
        mc.append(time.perf_counter() - t0)
    res["jaxnav_parts"] = dict(
        truth_ms_per_s=1e3 * statistics.median(times) / traj.duration,
        mc_draws=args.runs,
        mc_ms_per_s_per_draw=1e3 * statistics.median(mc) / traj.duration / args.runs,
    )

    if not args.skip_cli:
        env = dict(os.environ, JAXNAV_CACHE_DIR="off")
        t0 = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "jaxnav",
                "simulate",
                str(path),
                "--out",
                str(work / "cli"),
                "--imu-rate",
                f"{args.rate:g}",
            ],
            check=True,
            env=env,
            stdout=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - t0
        res["cli"] = dict(wall_s=wall, ms_per_s=1e3 * wall / res["jaxnav"]["seconds"])
    res["ratio_numpy_over_jaxnav"] = res["numpy"]["ms_per_s"] / res["jaxnav"]["ms_per_s"]
    res["ratio_numpy_over_gnss_ins_sim_mode"] = res["numpy"]["ms_per_s"] / res["gnss-ins-sim"]["ms_per_s"]
    res["machine"]["load_average_end"] = stamp()["load_average"]
    write_results(args.out, res, show=res)


if __name__ == "__main__":
    main()
