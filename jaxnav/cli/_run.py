"""``jaxnav run [CONFIG.yaml]``: process a config (:func:`jaxnav.pipeline.run_config`), or with no
config run the embedded default study (:func:`jaxnav.nav.default_study`)."""

from __future__ import annotations

import argparse
import json
import sys

from .. import io as nio
from ..nav import DEFAULT_PRESETS, PAPER_TABLE1, default_study
from ..pipeline import alignment_summary, check_inputs_outside, run_config


def print_default(seed: int = 0) -> None:
    """Run the default study and print its table beside the paper's Table 1."""
    res = default_study(seed)
    setup = res.setup
    print(
        f"jaxnav: ACKF on the SIMULATED inclined circle (paper Sec. 4), seed {seed}: "
        f"{setup.duration or 400:.0f} s, 50 Hz IMU, 1 Hz RTK. Time-averaged error norms after "
        f"{setup.burn_in:.0f} s (Table 1's metric); RMSE in brackets"
    )
    cases = DEFAULT_PRESETS
    print(f"{'':<15}" + "".join(f"{v:>22}" for v in cases.values()) + f"{'paper T1':>10}")
    paper = PAPER_TABLE1["ackf"]
    for i, (key, label) in enumerate(
        (
            ("position_m", "position [m]"),
            ("velocity_mps", "velocity [m/s]"),
            ("attitude_deg", "attitude [deg]"),
        )
    ):
        cells = "".join(f"{res.mean_abs[p][key]:>12.3f} [{res.rmse[p][key]:>7.3f}]" for p in cases)
        print(f"{label:<15}{cells}{paper[i]:>10.4f}")
    print(f"{'NEES9':<15}" + "".join(f"{res.nees9[p]:>22.1f}" for p in cases) + f"{'':>10}")
    print(
        "paper's IMU: ADIS16405 with its 3 deg/s and 50 mg turn-on biases; gyro calibrated: the "
        "gyro turn-on reduced to 0.05 deg/s. NEES9: time-average over the 9 navigation states "
        "(9 when consistent). One seed; Monte Carlo: `jaxnav reproduce table1`."
    )


#: Exit status of ``jaxnav run`` when the outputs were written but a self-check failed.
EXIT_CHECK_FAILED = 3


def _warn(text: str) -> None:
    print(f"jaxnav run: {text}", file=sys.stderr)


def command(args: argparse.Namespace) -> int:
    if args.config is None:
        print_default(seed=args.seed)
        return 0
    cfg = nio.load_config(args.config)
    check_inputs_outside(cfg.outputpath, [("the config", args.config)])
    report = run_config(
        cfg, filter_name=args.filter, gnss=not args.no_gnss, truth_path=args.truth, smooth_run=args.smooth
    )
    p = report.problem
    al = alignment_summary(p)
    if al is not None:
        r, pt, y = al["roll_pitch_yaw_deg"]
        b = al["gyro_bias_deg_h"]
        _warn(
            f"alignment: levelled over {al['static_window_s'][0]:.2f}-"
            f"{al['static_window_s'][1]:.2f} s (roll {r:.2f}, pitch {pt:.2f} deg; gyro bias "
            f"{b[0]:.0f}, {b[1]:.0f}, {b[2]:.0f} deg/h), "
            + (
                f"heading {y:.2f} deg from the GNSS course at {al['heading_epoch_s']:.2f} s "
                f"({al['heading_speed_mps']:.1f} m/s)"
                if al["search"] is None
                else f"heading {y:.2f} deg (+- {al['search']['yaw_std_deg']:.0f}) by the search over "
                f"{len(al['search']['yaws_deg'])} hypotheses"
            )
            + f"; the filter starts at {al['start_s']:.2f} s"
        )
    for note in [] if al is None else al["rest_notes"]:
        _warn(f"alignment: {note}")
    if al is not None and al["static_noise_note"]:
        _warn(f"alignment: no static noise measured: {al['static_noise_note']}")
    lev = None if al is None else (al["levelled_roll_pitch_deg"] or al["roll_pitch_yaw_deg"][:2])
    if lev is not None and max(abs(lev[0]), abs(lev[1])) > 20:
        _warn(
            f"warning: levelling found roll {lev[0]:.1f}, pitch {lev[1]:.1f} deg at rest: if "
            "the platform rests nearly level, the IMU mounting (imumount) is probably wrong"
        )
    if al is not None and al["static_arw_deg_sqrt_h"] is not None and not al["rest_tested"]:
        _warn(
            "note: the static window was not tested for rest (alignresttest: false); its "
            "measured noise includes any handling and is no guide for imunoise"
        )
    elif al is not None and al["static_arw_deg_sqrt_h"] is not None:
        cfg_n = p.config.imunoise
        for key, field, unit in (
            ("arw", "static_arw_deg_sqrt_h", "deg/sqrt(h)"),
            ("vrw", "static_vrw_mps_sqrt_h", "m/s/sqrt(h)"),
        ):
            meas = al[field]
            low = [i for i in range(3) if getattr(cfg_n, key)[i] < 0.5 * meas[i]]
            if low:
                _warn(
                    f"warning: imunoise.{key} {list(getattr(cfg_n, key))} is below half the "
                    f"white noise measured at rest ({', '.join(f'{v:.3g}' for v in meas)} "
                    f"{unit}, axes x, y, z, over {al['static_window_s'][0]:.2f}-"
                    f"{al['static_window_s'][1]:.2f} s): the filter is probably "
                    "overconfident; use at least the measured values"
                )
    if p.aids is not None and p.aids.intervals:
        _warn(
            f"standstill detected {len(p.aids.intervals)} time(s) ("
            + ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in p.aids.intervals[:5])
            + (", ..." if len(p.aids.intervals) > 5 else "")
            + "): zero-velocity updates there"
        )
    if p.att_scale < 1.0:
        _warn(
            f"initattstd scaled by {p.att_scale:.3f} for the {p.filter_name} filter so its "
            "sigma points stay within 162 deg of the initial attitude (the rotation-vector "
            "chart wraps at 180 deg)"
        )
    for gap in p.window.gaps:
        _warn(
            f"warning: bridged a gap in {p.si.imupath}, {gap.describe()} (rates interpolated "
            f"across it, IMU noise x {p.si.imugapnoise:g}; imugapmax = {p.si.imugapmax:g} s)"
        )
    n_rej = int(report.solution.fix_rejected.sum())
    if n_rej:
        _warn(
            f"{n_rej} of {len(report.solution.fix_t)} fixes rejected by the gate "
            f"(gnssgate = {p.si.gnssgate:g}); their times are in summary.json"
        )
    summary = report.summary()
    if summary.get("nis_advice") and not report.failed:
        _warn("note: " + summary["nis_advice"])
    if p.aided:
        summary["output"] = str(report.output)
    print(json.dumps(summary, indent=2))
    if report.failed:
        lines = [
            "",
            "=" * 78,
            "WARNING: the run finished, but its own checks say the answer is probably wrong:",
        ]
        lines += [f"  - {c.name}: {c.message}" for c in report.failed]
        lines += [
            f"The outputs were written to {report.output} (summary.json lists the failed "
            f"checks); exit status {EXIT_CHECK_FAILED}.",
            "=" * 78,
        ]
        print("\n".join(lines), file=sys.stderr)
        return EXIT_CHECK_FAILED
    return 0
