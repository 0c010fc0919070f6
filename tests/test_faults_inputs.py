"""Rates, times and positions checked against the data (issue 39, part 2): each corrupted input
of a short simulated flight (KF-GINS files) or of the shipped real drive (RTKLIB .pos + raw CSV
+ TIMETAG) is refused before anything is computed, with exit status 1 and a message that names
the file, line or config key and what was expected."""

import dataclasses
import shutil
import struct

import numpy as np
import pytest

from jaxnav import cli, pipeline
from jaxnav import io as nio
from jaxnav.pipeline import _data

from .test_realdata import EXAMPLE

DURATION = 20.0


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A simulated UAV flight: 50 Hz IMU increments, 1 Hz fixes, truth and config."""
    root = tmp_path_factory.mktemp("inputs")
    pipeline.simulate_to_files("uav", root, seed=3, duration=DURATION)
    return root


def _config(root, name, **changes):
    cfg = nio.load_config(root / "config.yaml").replace(outputpath=root / name, filter="ekf")
    path = root / f"{name}.yaml"
    nio.write_config(path, cfg.replace(**changes))
    return path


def _refused(path, capsys, *extra):
    """Run ``jaxnav run`` and return stderr; it must exit 1, without a traceback or outputs."""
    status = cli.main(["run", str(path), *extra])
    err = capsys.readouterr().err
    assert status == 1, err
    assert "Traceback" not in err
    out = next(line for line in path.read_text().splitlines() if line.startswith("outputpath:"))
    assert not (path.parent / out.split('"')[1]).exists()
    return err


def test_wrong_imudatarate_names_both(flight, capsys):
    """imudatarate 100 on 50 Hz data: today every sample would be taken as a gap and bridged."""
    err = _refused(_config(flight, "rate", imudatarate=100.0), capsys)
    assert "imudatarate = 100 Hz" in err and "imu.txt" in err and "50 Hz" in err


def test_imudatarate_within_tolerance_passes(flight):
    """2% off (a clock) is accepted; 10% off is not."""
    imu = nio.ImuData(t=432000 + np.arange(1, 101) * 0.02, dtheta=np.zeros((100, 3)), dvel=np.zeros((100, 3)))
    base = nio.load_config(flight / "config.yaml")
    for rate, ok in ((51.0, True), (49.0, True), (55.5, False), (45.0, False)):
        si = base.replace(imudatarate=rate).si()
        if ok:
            _data.check_rate(imu, si)
        else:
            with pytest.raises(ValueError, match="imudatarate"):
                _data.check_rate(imu, si)


def test_week_jump_is_capped_whatever_imugapmax(flight, capsys):
    """A +1 week jump in the IMU times with imugapmax = 1e7 s: today bridging it allocates
    30 million samples (> 12 GB); now an error naming the file, the line, the time and the cap."""
    imu = nio.read_imu_text(flight / "imu.txt")
    t = imu.t.copy()
    k = len(t) // 2
    t[k:] += 604800.0
    nio.write_imu_text(flight / "imu_jump.txt", nio.ImuData(t=t, dtheta=imu.dtheta, dvel=imu.dvel))
    err = _refused(_config(flight, "jump", imupath=flight / "imu_jump.txt", imugapmax=1e7), capsys)
    assert "imu_jump.txt line" in err and f"{t[k - 1]:.3f}" in err
    assert f"{_data.MAX_BRIDGED_SAMPLES:,}" in err and "imugapmax" in err


def test_gnss_and_imu_times_must_overlap(flight, capsys):
    g = nio.read_gnss_text(flight / "gnss.txt")
    nio.write_gnss_text(
        flight / "gnss_later.txt",
        nio.GnssData(t=g.t + 3600.0, lat_rad=g.lat_rad, lon_rad=g.lon_rad, h=g.h, std_ned=g.std_ned),
    )
    err = _refused(_config(flight, "later", gnsspath=flight / "gnss_later.txt"), capsys)
    assert "do not overlap" in err and "gnss_later.txt" in err and "imu.txt" in err


@pytest.mark.parametrize(
    "initpos, key",
    [
        ((95.0, 112.9, 50.0), "latitude 95"),
        ((28.2, 400.0, 50.0), "longitude 400"),
        ((28.2, 112.9, -5e5), "height -500000"),
    ],
)
def test_initpos_out_of_range_names_the_key(flight, capsys, initpos, key):
    """Latitude 95 deg: today exit 4, "the ekf filter failed"."""
    cfg = nio.load_config(flight / "config.yaml").replace(outputpath=flight / "bad_init")
    text = (
        (flight / "config.yaml")
        .read_text()
        .replace(
            next(
                line
                for line in (flight / "config.yaml").read_text().splitlines()
                if line.startswith("initpos:")
            ),
            f"initpos: {list(initpos)}",
        )
    )
    path = flight / "bad_init.yaml"
    path.write_text(text.replace('outputpath: "output"', f'outputpath: "{cfg.outputpath}"'))
    err = _refused(path, capsys)
    assert "initpos" in err and key in err


def test_initpos_far_from_the_fixes_names_the_key(flight, capsys):
    """initpos 1700 km off (lat + 15.3 deg): today exit 4, "the ekf filter failed"."""
    lat, lon, h = nio.load_config(flight / "config.yaml").initpos
    err = _refused(_config(flight, "far", initpos=(lat + 15.3, lon, h)), capsys)
    assert "initpos" in err and "km from the GNSS antenna position" in err and "gnss.txt" in err


def test_swapped_lat_lon_in_gnss_text_names_the_line(flight, capsys):
    g = nio.read_gnss_text(flight / "gnss.txt")
    nio.write_gnss_text(
        flight / "gnss_swap.txt",
        nio.GnssData(t=g.t, lat_rad=g.lon_rad, lon_rad=g.lat_rad, h=g.h, std_ned=g.std_ned),
    )
    err = _refused(_config(flight, "swap", gnsspath=flight / "gnss_swap.txt"), capsys)
    assert "gnss_swap.txt line 1, column 2 (latitude)" in err and "112.9" in err


def test_nan_in_column_6_of_7_is_sdE(flight):
    lines = (flight / "gnss.txt").read_text().splitlines()
    cols = lines[3].split()
    cols[5] = "nan"
    lines[3] = " ".join(cols)
    (flight / "gnss_nan.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"line 4, column 6 \(sdE\)"):
        nio.read_gnss_text(flight / "gnss_nan.txt")


def test_truth_out_of_range_names_the_line(flight, capsys):
    lines = (flight / "truth.nav").read_text().splitlines()
    cols = lines[1].split()
    cols[2], cols[3] = cols[3], cols[2]  # latitude <-> longitude
    lines[1] = " ".join(cols)
    (flight / "truth_swap.nav").write_text("\n".join(lines) + "\n")
    err = _refused(_config(flight, "truthswap"), capsys, "--truth", str(flight / "truth_swap.nav"))
    assert "truth_swap.nav line 2, column 3 (lat" in err


# ---- the real drive: RTKLIB .pos weeks, TIMETAG start, swapped coordinates --------------------


@pytest.fixture(scope="module")
def drive(tmp_path_factory):
    """A copy of the shipped example (only its input files)."""
    root = tmp_path_factory.mktemp("drive")
    for name in ("config.yaml", "gnss_1934_sf.pos", "imu_1934.csv", "imu_1934.csv.tag"):
        shutil.copy(EXAMPLE / name, root / name)
    return root


def _drive_config(root, name, **changes):
    cfg = nio.load_config(root / "config.yaml").replace(outputpath=root / name, **changes)
    path = root / f"{name}.yaml"
    nio.write_config(path, cfg)
    return path


def _edit_pos(root, name, edit):
    """Rewrite the data lines of the .pos with ``edit(tokens) -> tokens``."""
    out = []
    for line in (root / "gnss_1934_sf.pos").read_text().splitlines():
        out.append(line if line.startswith("%") or not line.strip() else "  ".join(edit(line.split())))
    (root / name).write_text("\n".join(out) + "\n")
    return root / name


def test_pos_of_another_week_is_refused(drive, capsys):
    """The .pos shifted by +7 days (same seconds of week): today the same answer, exit 0."""

    def later(tok):
        y, m, d = (int(v) for v in tok[0].split("/"))
        import datetime

        day = datetime.date(y, m, d) + datetime.timedelta(days=7)
        return [day.strftime("%Y/%m/%d")] + tok[1:]

    pos = _edit_pos(drive, "week.pos", later)
    err = _refused(_drive_config(drive, "week", gnsspath=pos), capsys)
    assert "week.pos is in GPS week 2375" in err and "week 2374" in err and "imu_1934.csv.tag" in err


def test_timetag_start_an_hour_late_is_a_time_overlap_error(drive, capsys):
    """TIMETAG start +1 h: today a message about the GNSS speed during alignment."""
    raw = bytearray((drive / "imu_1934.csv.tag").read_bytes())
    (tt,) = struct.unpack("<I", raw[64:68])
    raw[64:68] = struct.pack("<I", tt + 3600)
    (drive / "late.csv.tag").write_bytes(bytes(raw))
    err = _refused(_drive_config(drive, "late", imutag=drive / "late.csv.tag"), capsys)
    assert "do not overlap" in err and "gnss_1934_sf.pos" in err and "imu_1934.csv" in err


def test_swapped_lat_lon_in_pos_names_the_line(drive, capsys):
    pos = _edit_pos(drive, "swap.pos", lambda tok: tok[:2] + [tok[3], tok[2]] + tok[4:])
    err = _refused(_drive_config(drive, "swap", gnsspath=pos), capsys)
    assert "swap.pos line" in err and "column 3 (latitude)" in err and "swapped" in err


def test_a_pos_that_crosses_into_the_next_week_is_moved_to_the_imus_week(drive):
    """IMU (TIMETAG) from 604700 s of week 2374, GNSS from 0 s of week 2375: the GNSS times go
    to 604800 s + their seconds of the next week, and the spans overlap."""
    si = nio.load_config(drive / "config.yaml").si()
    imu = nio.ImuData(
        t=604700.0 + 0.02 * np.arange(1, 10001), dtheta=np.zeros((10000, 3)), dvel=np.zeros((10000, 3))
    )
    t = np.arange(0.0, 50.0)
    g = nio.GnssData(
        t=t,
        lat_rad=np.full(50, 0.7),
        lon_rad=np.full(50, -1.8),
        h=np.zeros(50),
        std_ned=np.full((50, 3), 0.01),
    )
    ones = np.ones(50, bool)
    ep = _data.GnssEpochs(
        gnss=g, q=np.ones(50, np.int64), selected=ones, used=ones, in_outage=~ones, held=~ones, week=2375
    )
    moved = _data.check_overlap(si, imu, ep, imu_week=2374)
    np.testing.assert_array_equal(moved.gnss.t, t + 604800.0)
    assert moved.week == 2374
    with pytest.raises(ValueError, match="GPS week 2376.*week 2374"):
        _data.check_overlap(si, imu, dataclasses.replace(ep, week=2376), imu_week=2374)
