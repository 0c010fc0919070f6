"""The ``jaxnav`` command line."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from .io._config import FILTERS as FILTER_CHOICES

IMU_CHOICES = ("adis16405", "adis16405-calibrated", "adis16405-gyro-calibrated", "perfect")


def _cmd_run(args: argparse.Namespace) -> int:
    if args.config is None:
        from . import _app_study

        _app_study.run_default(seed=args.seed)
        return 0
    from . import _app_files
    from . import io as nio

    cfg = nio.load_config(args.config)
    if args.filter is not None:
        cfg = cfg.replace(filter=args.filter)
    if args.no_gnss or cfg.gnsspath is None:
        summary = _app_files.run_pure_ins(cfg)
    else:
        from . import _app_nav

        summary = _app_nav.run_integrated(cfg, truth_path=args.truth)
    print(json.dumps(summary, indent=2))
    return 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from . import _app_eval

    res = _app_eval.cmd_evaluate(args.config, args.nav, args.out)
    print(json.dumps(res, indent=2))
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from . import _demo

    _demo.main(runs=args.runs, steps=args.steps, seed=args.seed)
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from . import _app_mc, _app_study

    out = Path(args.out) if args.out else None
    filters = _app_mc.parse_filters(args.filters)
    if args.what == "table1":
        _app_study.cmd_table1(args.runs, out, bias_model=args.bias_model, seed=args.seed,
                              filters=filters, duration=args.duration, preset=args.imu)
    else:
        _app_study.cmd_flight(args.case, out, filters=filters, duration=args.duration)
    return 0


def _cmd_mc(args: argparse.Namespace) -> int:
    from . import _app_mc

    _app_mc.cmd_mc(args.scenario, args.filters, args.runs, Path(args.out), seed=args.seed,
                   duration=args.duration, preset=args.imu, bias_model=args.bias_model,
                   chunk=args.chunk)
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    from . import _app_files

    summary = _app_files.simulate_to_files(
        args.scenario, Path(args.out), seed=args.seed, imu_rate=args.imu_rate,
        gnss_rate=args.gnss_rate, preset=args.imu, duration=args.duration)
    print(json.dumps(summary, indent=2))
    print(f"wrote imu.txt, gnss.txt, truth.nav, truth_imuerror.txt, config.yaml in {args.out}")
    return 0


def _cmd_tune(args: argparse.Namespace) -> int:
    from . import _app_tune

    report = _app_tune.cmd_tune(args.config, args.params, args.out, steps=args.steps,
                                learning_rate=args.lr, window=args.window, filter_name=args.filter,
                                json_path=args.json)
    summary = {k: report[k] for k in ("tuned_config", "json", "params", "filter", "initial",
                                      "learned", "loss_initial", "loss_final", "seconds")}
    print(json.dumps(summary, indent=2))
    return 0


def _positive(kind):
    def parse(text):
        value = kind(text)
        if value <= 0:
            raise argparse.ArgumentTypeError(f"must be > 0; got {text}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = argparse.ArgumentParser(
        prog="jaxnav",
        description="Differentiable nonlinear Kalman filtering (EKF, CKF, UKF and augmented "
        "forms) and RTK/MIMU integrated navigation in JAX.",
    )
    parser.add_argument("--version", action="version", version=f"jaxnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    run = sub.add_parser(
        "run", help="process a KF-GINS config, or run the embedded default study",
        description="With CONFIG.yaml (KF-GINS schema): process its IMU (and GNSS) files and "
        "write navresult.nav in its outputpath. Without: run the embedded default study.")
    run.add_argument("config", nargs="?", help="KF-GINS YAML configuration")
    run.add_argument("--filter", choices=FILTER_CHOICES, help="filter (default: the config's)")
    run.add_argument("--no-gnss", action="store_true", help="pure inertial navigation")
    run.add_argument("--truth", type=Path, help="reference .nav file: adds errors, RMSE and NEES")
    run.add_argument("--seed", type=int, default=0, help="default study: PRNG seed (default 0)")
    run.set_defaults(func=_cmd_run)

    ev = sub.add_parser(
        "evaluate", help="score a navresult.nav against the config's held-back RTK fixes",
        description="Interpolate the solution to the GNSS fixes the filter did not use (thinned "
        "out by gnssdecimate or inside outages), place the antenna by the lever arm, and report "
        "horizontal/vertical error statistics and the horizontal error 10/20/30 s into each "
        "outage window of the config's outage keys.")
    ev.add_argument("config", help="the YAML configuration that produced the solution")
    ev.add_argument("--nav", type=Path, help="solution (default: OUTPUTPATH/navresult.nav)")
    ev.add_argument("--out", type=Path, help="also write the JSON report here")
    ev.set_defaults(func=_cmd_evaluate)

    demo = sub.add_parser(
        "demo", help="generic-filter Monte-Carlo demo",
        description="A Monte-Carlo comparison of EKF, CKF, ACKF, UKF, AUKF and CKF5 on a nonlinear "
        "model with non-additive noise (the generic layer, no INS).")
    demo.add_argument("--runs", type=_positive(int), default=64, help="Monte-Carlo runs (default 64)")
    demo.add_argument("--steps", type=_positive(int), default=600, help="steps per run (default 600)")
    demo.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    demo.set_defaults(func=_cmd_demo)

    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's tables on simulated data",
        description="table1: the inclined-circle study of Sec. 4 over seeds; flight: the SHU/LHU "
        "segments of Sec. 5 on a simulated UAV flight. Results are printed beside the paper's.")
    rep.add_argument("what", choices=("table1", "flight"))
    rep.add_argument("--runs", type=_positive(int), default=10, help="table1: seeds (default 10)")
    rep.add_argument("--case", choices=("shu", "lhu"), default="lhu", help="flight: case (default lhu)")
    rep.add_argument("--imu", choices=IMU_CHOICES, default="adis16405",
                     help="table1: IMU error preset (default adis16405, the paper's numbers)")
    rep.add_argument("--bias-model", choices=("inrun", "total"), default="total",
                     help="table1: filter's bias Gauss-Markov sigma: in-run only, or including "
                     "the turn-on spread (default: the consistent choice, see README)")
    rep.add_argument("--seed", type=int, default=0, help="table1: first seed (default 0)")
    rep.add_argument("--filters", default="ekf,ckf,ukf,ackf,aukf",
                     help="comma-separated subset (default: all five)")
    rep.add_argument("--duration", type=_positive(float),
                     help="seconds (table1: default 400; flight: from the case's start to 700 s)")
    rep.add_argument("--out", help="folder for JSON and PNG plots")
    rep.set_defaults(func=_cmd_reproduce)

    mc = sub.add_parser(
        "mc", help="batched Monte-Carlo study of a simulated scenario",
        description="Simulate RUNS seeds of a scenario and run each filter on all of them, "
        "vmapped in chunks and sharded over every JAX device; write mc.npz (per-run metrics, "
        "record series), mc.json (setup, seeds, summary) and PNG plots into --out.")
    mc.add_argument("scenario", choices=("circle", "uav", "static"))
    mc.add_argument("--filters", default="ackf", help="comma-separated, e.g. ackf,ekf (default ackf)")
    mc.add_argument("--runs", type=_positive(int), default=100, help="Monte-Carlo runs (default 100)")
    mc.add_argument("--out", required=True, help="output folder")
    mc.add_argument("--seed", type=int, default=0, help="first seed; runs use seed..seed+runs-1")
    mc.add_argument("--duration", type=_positive(float),
                    help="seconds (default: circle 400, uav 700, static 300)")
    mc.add_argument("--imu", choices=IMU_CHOICES,
                    help="IMU error preset (default: circle adis16405, else adis16405-calibrated)")
    mc.add_argument("--bias-model", choices=("inrun", "total"), default="total",
                    help="filter's bias Gauss-Markov sigma: in-run only, or incl. the turn-on "
                    "spread (default)")
    mc.add_argument("--chunk", type=_positive(int), help="runs per batch (default: from memory)")
    mc.set_defaults(func=_cmd_mc)

    sim = sub.add_parser(
        "simulate", help="simulate a scenario into KF-GINS files",
        description="Simulate a trajectory, IMU errors and RTK fixes; write imu.txt, gnss.txt, "
        "truth.nav, truth_imuerror.txt and config.yaml (KF-GINS formats) into --out.")
    sim.add_argument("scenario", choices=("circle", "uav", "static"))
    sim.add_argument("--out", required=True, help="output folder")
    sim.add_argument("--seed", type=int, default=0, help="PRNG seed (default 0)")
    sim.add_argument("--imu-rate", type=_positive(float), default=50.0, help="Hz (default 50)")
    sim.add_argument("--gnss-rate", type=_positive(float), default=1.0, help="Hz (default 1)")
    sim.add_argument("--imu", default="adis16405-calibrated",
                     choices=IMU_CHOICES,
                     help="IMU error preset (default adis16405-calibrated)")
    sim.add_argument("--duration", type=_positive(float), help="seconds (default: scenario's)")
    sim.set_defaults(func=_cmd_simulate)

    tune = sub.add_parser(
        "tune", help="learn noise parameters of a config from its own data",
        description="Maximise the innovation likelihood of the config's IMU and GNSS data over the "
        "named noise parameters (Adam in log space) and write a config of the same schema with "
        "the learned values (gnssstd [N, E, D] m replaces the file's per-epoch std; imunoise in "
        "KF-GINS units) and a JSON report with the loss history.")
    tune.add_argument("config", help="KF-GINS YAML configuration")
    tune.add_argument("--params", required=True,
                      help="comma-separated: gnssstd, arw, vrw, gbstd, abstd, gsstd, asstd, corrtime")
    tune.add_argument("--out", required=True, help="tuned YAML configuration to write")
    tune.add_argument("--steps", type=_positive(int), default=30, help="Adam steps (default 30)")
    tune.add_argument("--lr", type=_positive(float), default=0.2,
                      help="Adam step size in log space, cosine-decayed to a tenth (default 0.2)")
    tune.add_argument("--window", type=float, default=200.0,
                      help="learn from the first WINDOW s after starttime; 0: all data (default 200)")
    tune.add_argument("--filter", choices=FILTER_CHOICES, help="filter (default: the config's)")
    tune.add_argument("--json", help="JSON report (default: OUT with .json)")
    tune.set_defaults(func=_cmd_tune)
    return parser


def _cpu_devices_for_mc() -> None:
    """Split the host CPU into two JAX devices per core for the Monte-Carlo commands, so that
    ``run_mc`` shards its runs over all cores. Measured on the 2-core CI machine, the
    1000-run x 400 s ACKF study took 580 s on 4 devices and 642 s on 2 (chunks of 32 runs,
    ``benchmarks/bench_mc.py --study``); one default device is about 2x slower still. Left
    alone when the user chose (``JAX_NUM_CPU_DEVICES`` or
    ``XLA_FLAGS=--xla_force_host_platform_device_count``) or when JAX is already running (the
    setting only acts before the first computation)."""
    import jax

    if "JAX_NUM_CPU_DEVICES" in os.environ or "device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    try:
        jax.config.update("jax_num_cpu_devices", 2 * max(1, cores or 1))
    except RuntimeError:
        pass  # backends already initialised (e.g. main() called after other JAX work)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    if args.command in ("mc", "reproduce"):
        _cpu_devices_for_mc()
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, FloatingPointError) as exc:
        print(f"jaxnav {args.command}: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
