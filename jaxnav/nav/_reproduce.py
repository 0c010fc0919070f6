"""The paper's tables on simulated data (Wang, Lv & Wu 2016): the embedded default study, Sec. 4 /
Table 1 on the Monte-Carlo engine, and the SHU/LHU segments of Sec. 5 / Tables 4-7 on a
SIMULATED UAV flight (the paper's flight data are not available)."""

from __future__ import annotations

import dataclasses

from ..filters._mc import _mean_ci
from ._mc import McResult, run_mc, summarise_mc
from ._study import StudyRun, StudySetup, run_study

__all__ = [
    "PAPER_TABLE1",
    "PAPER_TABLES_FLIGHT",
    "FLIGHT_CASES",
    "Table1Result",
    "reproduce_table1",
    "FlightResult",
    "reproduce_flight",
    "DefaultStudy",
    "default_study",
    "DEFAULT_PRESETS",
    "PAPER_FILTERS",
    "FlightMcResult",
    "reproduce_flight_mc",
    "flight_setup",
    "FLIGHT_COLUMNS",
]

# Wang, Lv & Wu (2016) Table 1 (inclined circle, simulation): RMSE position m, velocity m/s,
# attitude deg.
PAPER_TABLE1 = {
    "ekf": (0.0852, 0.0514, 3.6017),
    "ckf": (0.1035, 0.0537, 2.2424),
    "ukf": (0.1036, 0.0537, 2.2441),
    "ackf": (0.0753, 0.0274, 1.8218),
    "aukf": (0.0757, 0.0277, 1.8065),
}
#: The filters of the paper's tables, in its order.
PAPER_FILTERS = tuple(PAPER_TABLE1)
# Tables 6 and 7 (real flight; Table 4/5 repeat the CKF columns): roll, pitch, yaw deg,
# position m, velocity m/s, RMSE after 30 s.
PAPER_TABLES_FLIGHT = {
    "shu": {
        "ekf": (0.6340, 1.0564, 1.5488, 0.6520, 0.4296),
        "ckf": (1.0490, 2.0328, 3.8618, 0.2996, 0.3519),
        "ukf": (1.0490, 2.0325, 3.8623, 0.2988, 0.3520),
        "aukf": (0.6014, 0.9596, 1.3037, 0.2074, 0.2556),
        "ackf": (0.6021, 0.9959, 1.3415, 0.2102, 0.2579),
    },
    "lhu": {
        "ekf": (0.7941, 1.1255, 1.4961, 0.6816, 0.4720),
        "ckf": (1.1563, 1.9625, 3.6820, 0.3072, 0.3629),
        "ukf": (1.1565, 1.9622, 3.6829, 0.3073, 0.3630),
        "aukf": (0.7304, 1.0109, 1.3564, 0.2192, 0.2758),
        "ackf": (0.7236, 1.0505, 1.3889, 0.2217, 0.2780),
    },
}
# Table 3: start time in the flight [s] and initial attitude errors (yaw, pitch, roll) [deg].
FLIGHT_CASES = {"shu": (374.0, (2.3185, 1.0559, 1.2606)), "lhu": (304.0, (33.2472, 2.9161, -2.4738))}


@dataclasses.dataclass(frozen=True, eq=False)
class Table1Result:
    """:func:`reproduce_table1`: the setup, the number of runs, per filter the Monte-Carlo
    summary (:func:`jaxnav.nav.summarise_mc`) with the paper's row under ``"paper"``, and the
    per-run :class:`jaxnav.nav.McResult`."""

    setup: StudySetup
    runs: int
    table: dict
    result: McResult


def reproduce_table1(
    runs: int = 10,
    filters=None,
    setup: StudySetup | None = None,
    seed: int = 0,
    progress=None,
    chunk: int | None = None,
) -> Table1Result:
    """Sec. 4 / Table 1 on the Monte-Carlo engine: inclined circle, ``runs`` seeds, mean and
    95% interval of the RMSE after the burn-in for each filter, beside the paper's numbers."""
    setup = setup or StudySetup()
    filters = PAPER_FILTERS if filters is None else tuple(filters)
    res = run_mc(setup, filters, runs=runs, seed=seed, progress=progress, chunk=chunk)
    summary = summarise_mc(res)
    for name in filters:
        summary[name]["paper"] = PAPER_TABLE1.get(name)
    return Table1Result(setup=setup, runs=runs, table=summary, result=res)


@dataclasses.dataclass(frozen=True, eq=False)
class FlightResult:
    """:func:`reproduce_flight`: the case, its setup, a :class:`StudyRun` per filter and the
    paper's rows (roll, pitch, yaw deg, position m, velocity m/s)."""

    case: str
    setup: StudySetup
    results: dict[str, StudyRun]
    paper: dict


def reproduce_flight(
    case: str = "lhu", filters=None, seed: int = 0, progress=False, duration: float | None = None
) -> FlightResult:
    """Sec. 5 / Tables 4-7 on the SIMULATED UAV flight: the filter starts at the case's time
    (SHU 374 s, LHU 304 s) with Table 3's initial attitude errors and runs to the end (700 s),
    or for ``duration`` seconds."""
    filters = PAPER_FILTERS if filters is None else tuple(filters)
    setup = flight_setup(case, duration)
    res = run_study(setup, filters, seed=seed, progress=progress)
    return FlightResult(case=case, setup=setup, results=res, paper=PAPER_TABLES_FLIGHT[case])


def flight_setup(case: str, duration: float | None = None) -> StudySetup:
    """The :class:`StudySetup` of a flight case: the simulated UAV flight from the case's start
    with Table 3's initial attitude errors (the attitude sigma covers the yaw error)."""
    if case not in FLIGHT_CASES:
        raise ValueError(f"unknown flight case {case!r}; expected 'shu' or 'lhu'.")
    start, (yaw, pitch, roll) = FLIGHT_CASES[case]
    return StudySetup(
        scenario="uav",
        preset="adis16405-calibrated",
        start=start,
        duration=None if duration is None else start + duration,
        att_error_deg=(roll, pitch, yaw),
        att_std_deg=max(15.0, abs(yaw)),
    )


#: The columns of the paper's flight tables (Tables 4-7) and the Monte-Carlo reproduction.
FLIGHT_COLUMNS = ("roll_deg", "pitch_deg", "yaw_deg", "position_m", "velocity_mps")


@dataclasses.dataclass(frozen=True, eq=False)
class FlightMcResult:
    """:func:`reproduce_flight_mc`: per filter the mean and 95% interval over the runs of each
    column of :data:`FLIGHT_COLUMNS` (``table[name][column] = {"mean", "ci95"}``, plus
    ``"diverged"``), the paper's row, and the per-run :class:`McResult`."""

    case: str
    setup: StudySetup
    runs: int
    table: dict
    paper: dict
    result: McResult


def reproduce_flight_mc(
    case: str = "lhu",
    runs: int = 100,
    filters=None,
    seed: int = 0,
    duration: float | None = None,
    chunk: int | None = None,
    progress=None,
) -> FlightMcResult:
    """Sec. 5 / Tables 4-7 as a Monte-Carlo study on the SIMULATED UAV flight: ``runs`` seeds
    of the case (:func:`flight_setup`), RMSE after the burn-in of roll, pitch and yaw (the
    navigation-frame misalignment components, as :func:`reproduce_flight`), position and
    velocity, each as the mean over the healthy runs with its 95% interval."""
    filters = PAPER_FILTERS if filters is None else tuple(filters)
    setup = flight_setup(case, duration)
    res = run_mc(setup, filters, runs=runs, seed=seed, chunk=chunk, progress=progress)
    table = {}
    for name in filters:
        comp = res.rmse_components(name)
        rm = res.rmse(name)
        cols = dict(
            roll_deg=comp[:, 6],
            pitch_deg=comp[:, 7],
            yaw_deg=comp[:, 8],
            position_m=rm["position_m"],
            velocity_mps=rm["velocity_mps"],
        )
        table[name] = {k: dict(zip(("mean", "ci95"), _mean_ci(v))) for k, v in cols.items()}
        table[name]["diverged"] = int((~res.per_filter[name].healthy).sum())
    return FlightMcResult(
        case=case, setup=setup, runs=runs, table=table, paper=PAPER_TABLES_FLIGHT[case], result=res
    )


#: The default study's IMU presets and their labels.
DEFAULT_PRESETS = {"adis16405": "paper's IMU", "adis16405-gyro-calibrated": "gyro calibrated"}


@dataclasses.dataclass(frozen=True, eq=False)
class DefaultStudy:
    """:func:`default_study`: per preset of :data:`DEFAULT_PRESETS`, the ACKF's time-averaged
    error norms (``mean_abs``, Table 1's metric), its RMSE and NEES after the burn-in."""

    seed: int
    setup: StudySetup
    mean_abs: dict
    rmse: dict
    nees9: dict


def default_study(seed: int = 0) -> DefaultStudy:
    """The embedded default (``jaxnav run`` without a config): the paper's Sec. 4 inclined circle
    (simulated, 400 s, 1 Hz RTK) with the ACKF, for the paper's ADIS16405 numbers and for the
    same unit with its gyro turn-on bias calibrated."""
    mean_abs, rmse, nees9 = {}, {}, {}
    for preset in DEFAULT_PRESETS:
        setup = StudySetup(preset=preset)
        run = run_study(setup, ("ackf",), seed=seed)["ackf"]
        if not run.healthy:
            raise FloatingPointError(f"the ACKF failed on the default scenario ({preset})")
        mean_abs[preset], rmse[preset], nees9[preset] = run.mean_abs(setup.burn_in), run.rmse, run.nees9
    return DefaultStudy(seed=seed, setup=StudySetup(), mean_abs=mean_abs, rmse=rmse, nees9=nees9)
