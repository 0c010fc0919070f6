"""jaxnav.io: KF-GINS text files and YAML config, RTKLIB .pos, IMU CSV, atomic writes."""

import dataclasses
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from jaxnav import io

DATA = Path(__file__).parent / "data" / "io"
REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "rtklibexplorer_drive"
D2R = math.pi / 180
T0 = 456300.0


def _times(rng, n, dt=0.005):
    return T0 + np.cumsum(rng.uniform(0.5 * dt, 1.5 * dt, n))


def _write(path, text):
    path.write_text(text)
    return path


def _raises(exc_type, message):
    return pytest.raises(exc_type, match=re.escape(message))


def _same(a, b, fields, rtol=1e-14):
    for f in fields:
        np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=rtol, atol=0, err_msg=f)


# ---------------------------------------------------------------- KF-GINS text files


def test_imu_text_round_trip_and_hand_written(tmp_path):
    rng = np.random.default_rng(0)
    imu = io.ImuData(
        t=_times(rng, 200), dtheta=rng.normal(0, 1e-4, (200, 3)), dvel=rng.normal(0, 5e-2, (200, 3))
    )
    back = io.read_imu_text(io.write_imu_text(tmp_path / "imu.txt", imu))
    np.testing.assert_allclose(back.t, imu.t, rtol=0, atol=1e-9)
    _same(back, imu, ("dtheta", "dvel"))
    # Extra (odometer) column, commas and tabs (KF-GINS splits on ", \t"), comment, blank line.
    p = _write(
        tmp_path / "imu.txt",
        "# comment\n100.005, 1e-5, -2e-5, 3e-5, 0.01, -0.02, -0.049,"
        " 12.5\n\n100.010\t1e-5 -2e-5 3e-5 0.01 -0.02 -0.049 12.5\n",
    )
    imu = io.read_imu_text(p)
    np.testing.assert_array_equal(imu.t, [100.005, 100.010])
    np.testing.assert_array_equal(imu.dtheta[1], [1e-5, -2e-5, 3e-5])
    np.testing.assert_array_equal(imu.dvel[0], [0.01, -0.02, -0.049])


@pytest.mark.parametrize("velocity", [False, True])
def test_gnss_text_round_trip(tmp_path, velocity):
    rng = np.random.default_rng(1)
    n = 50
    vel = dict(vel_ned=rng.normal(0, 10, (n, 3)), vel_std=rng.uniform(0, 0.1, (n, 3)))
    gnss = io.GnssData(
        t=_times(rng, n, 1.0),
        lat_rad=rng.uniform(-1.5, 1.5, n),
        lon_rad=rng.uniform(-3.1, 3.1, n),
        h=rng.uniform(-100, 5000, n),
        std_ned=rng.uniform(0, 5, (n, 3)),
        **(vel if velocity else {}),
    )
    p = io.write_gnss_text(tmp_path / "gnss.txt", gnss)
    assert len(p.read_text().splitlines()[0].split()) == (13 if velocity else 7)
    back = io.read_gnss_text(p)
    for name in ("lat_rad", "lon_rad"):  # < 1e-9 deg, as promised; in fact ~1e-12
        assert np.max(np.abs(np.degrees(getattr(back, name) - getattr(gnss, name)))) < 1e-11
    np.testing.assert_allclose(back.t, gnss.t, rtol=0, atol=1e-9)
    _same(back, gnss, ("h", "std_ned") + (("vel_ned", "vel_std") if velocity else ()))
    assert velocity or (back.vel_ned is None and back.vel_std is None)


def test_gnss_text_13_columns_layout_of_kfgins_loader(tmp_path):
    # GnssFileLoader: time(1) + blh(3) + vel NED(3) + pos std(3) + vel std(3)
    g = io.read_gnss_text(_write(tmp_path / "g.txt", "10 30 114 20 1 2 3 .1 .2 .3 .01 .02 .03\n"))
    assert g.lat_rad[0] == 30 * D2R and g.lon_rad[0] == 114 * D2R and g.h[0] == 20
    np.testing.assert_array_equal(
        np.c_[g.vel_ned, g.std_ned, g.vel_std][0], [1, 2, 3, 0.1, 0.2, 0.3, 0.01, 0.02, 0.03]
    )


def test_nav_round_trip_yaw_written_in_0_360(tmp_path):
    rng = np.random.default_rng(2)
    n = 40
    euler = rng.uniform(-np.pi, np.pi, (n, 3)) * [1, 0.5, 1]
    nav = io.NavData(
        week=np.full(n, 2374),
        t=_times(rng, n, 0.01),
        lat_rad=rng.uniform(-1.5, 1.5, n),
        lon_rad=rng.uniform(-3.1, 3.1, n),
        h=rng.uniform(0, 100, n),
        vel_ned=rng.normal(0, 5, (n, 3)),
        euler_rad=euler,
    )
    p = io.write_nav(tmp_path / "r.nav", nav)
    yaw_file = np.loadtxt(p)[:, 10]
    assert yaw_file.min() >= 0 and yaw_file.max() < 360 and yaw_file.min() < 180
    back = io.read_nav(p)
    np.testing.assert_array_equal(back.week, nav.week)
    np.testing.assert_allclose(back.t, nav.t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.degrees(back.lat_rad), np.degrees(nav.lat_rad), atol=1e-11)
    _same(back, nav, ("h", "vel_ned"))
    np.testing.assert_allclose(back.euler_rad[:, :2], euler[:, :2], rtol=1e-13)
    assert np.max(np.abs(np.angle(np.exp(1j * (back.euler_rad[:, 2] - euler[:, 2]))))) < 1e-13
    assert io._kfgins_out.wrap_yaw_deg(np.array([-1e-17]))[0] == 0.0  # not 360.0
    p = _write(tmp_path / "n.nav", "0 10 30 114 20 1 2 3 1 -2 -90\n0 11 30 114 20 1 2 3 1 -2 270\n")
    np.testing.assert_allclose(io.read_nav(p).euler_rad[:, 2], [-np.pi / 2, 1.5 * np.pi])


def test_imu_error_and_state_std_units_and_round_trip(tmp_path):
    # 3600 deg/h = 1 deg/s; 1e5 mGal = 1 m/s^2; 1e6 ppm = 1; 1 deg = pi/180 rad.
    err = io.read_imu_error(_write(tmp_path / "e.txt", "10 3600 0 0 1e5 0 0 1e6 0 0 0 0 500\n"))
    np.testing.assert_allclose(
        np.c_[err.gyr_bias, err.acc_bias, err.gyr_scale, err.acc_scale],
        [[D2R, 0, 0, 1, 0, 0, 1, 0, 0, 0, 0, 5e-4]],
        rtol=1e-15,
    )
    row = [10] + [0.5] * 6 + [1] * 3 + [36] * 3 + [100] * 3 + [1] * 6
    std = io.read_state_std(_write(tmp_path / "s.txt", " ".join(map(str, row)) + "\n"))
    np.testing.assert_allclose(
        np.c_[std.att, std.gyr_bias, std.acc_bias, std.acc_scale][0],
        [D2R] * 3 + [36 * D2R / 3600] * 3 + [1e-3] * 3 + [1e-6] * 3,
    )
    rng = np.random.default_rng(3)
    t = _times(rng, 30)
    a = lambda scale: rng.normal(0, scale, (30, 3))  # noqa: E731
    err = io.ImuErrorData(t=t, gyr_bias=a(1e-5), acc_bias=a(1e-3), gyr_scale=a(1e-3), acc_scale=a(1e-3))
    _same(
        io.read_imu_error(io.write_imu_error(tmp_path / "e.txt", err)),
        err,
        ("gyr_bias", "acc_bias", "gyr_scale", "acc_scale"),
        rtol=1e-13,
    )
    std = io.StateStdData(
        t=t,
        pos=a(1),
        vel=a(0.1),
        att=a(0.01),
        gyr_bias=a(1e-5),
        acc_bias=a(1e-3),
        gyr_scale=a(1e-3),
        acc_scale=a(1e-3),
    )
    back = io.read_state_std(io.write_state_std(tmp_path / "s.txt", std))
    assert np.loadtxt(tmp_path / "s.txt").shape == (30, 22)
    _same(back, std, ("pos", "vel", "att", "gyr_bias", "acc_bias", "gyr_scale", "acc_scale"), rtol=1e-13)


_IMU_LINE = "{t} 1e-5 2e-5 3e-5 0.01 0.02 0.03\n"


@pytest.mark.parametrize(
    "reader, text, message",
    [
        (
            io.read_imu_text,
            "".join(_IMU_LINE.format(t=k) for k in range(16)) + _IMU_LINE.format(t=16).replace("3e-5", "abc"),
            "line 17, column 4 (dtheta_z): expected a number, got 'abc'",
        ),
        (io.read_imu_text, "1 2 3 4 5 6\n", "line 1: expected at least 7 columns, got 6"),
        (
            io.read_imu_text,
            _IMU_LINE.format(t=2) + _IMU_LINE.format(t=1),
            "line 2, column 1 (SOW): "
            "time 1.0 s is not after 2.0 s on line 1; time stamps must increase strictly",
        ),
        (
            io.read_imu_text,
            "1 2 3 nan 5 6 7\n",
            "line 1, column 4 (dtheta_z): expected a finite number, got 'nan'",
        ),
        (io.read_imu_text, "# only a comment\n\n", ": no data lines"),
        (io.read_gnss_text, "1 30 114 20 1 1\n", "line 1: expected 7 or 13 columns, got 6"),
        (
            io.read_gnss_text,
            "1 30 114 20 1 1 1\n2 30 114 20 1 1 1\n3 30 114 20 1\n",
            "line 3: expected 7 columns like line 1, got 5",
        ),
        (
            io.read_gnss_text,
            "1 30 114 20 1 1 1\n2 30 1_14 20 1 1 1\n",
            "line 2, column 3 (lon): expected a number, got '1_14'",
        ),
        (
            io.read_nav,
            "0.5 10 30 114 20 1 2 3 1 -2 -90\n",
            "line 1, column 1 (week): expected a whole GPS week number, got '0.5'",
        ),
        (io.read_imu_error, "1 2 3\n", "line 1: expected 13 columns, got 3"),
        (io.read_state_std, " ".join(["1"] * 21) + "\n", "line 1: expected 22 columns, got 21"),
    ],
)
def test_text_errors_name_file_line_column(tmp_path, reader, text, message):
    p = _write(tmp_path / "f.txt", text)
    with _raises(ValueError, f"{p}{'' if message.startswith(':') else ' '}{message}"):
        reader(p)


def test_missing_file_names_path(tmp_path):
    with _raises(FileNotFoundError, str(tmp_path / "nope.txt")):
        io.read_imu_text(tmp_path / "nope.txt")


# ---------------------------------------------------------------- atomic writes


def test_atomic_write_failure_keeps_old_file_and_leaves_nothing(tmp_path):
    p = _write(tmp_path / "out.txt", "old\n")

    def half_then_fail(stream):
        stream.write("new partial line 1\n")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        io.atomic_write(p, half_then_fail)
    assert p.read_text() == "old\n" and os.listdir(tmp_path) == ["out.txt"]
    with pytest.raises(RuntimeError):
        io.atomic_write(tmp_path / "new.txt", half_then_fail)
    assert os.listdir(tmp_path) == ["out.txt"]
    io.atomic_write(p, "new\n")
    assert p.read_text() == "new\n" and os.listdir(tmp_path) == ["out.txt"]


def test_writer_failing_mid_file_leaves_old_file(tmp_path, monkeypatch):
    p = _write(tmp_path / "imu.txt", "old\n")
    imu = io.ImuData(t=np.arange(1000.0), dtheta=np.zeros((1000, 3)), dvel=np.zeros((1000, 3)))
    import jaxnav.io._table as table

    real_atomic_write = table.atomic_write

    def half_then_disk_full(path, write):
        # the real atomic_write, whose stream fails half-way through the writer's text
        class FullDisk:
            def __init__(self, stream):
                self.stream, self.written = stream, 0

            def write(self, s):
                if self.written + len(s) > 5000:  # the file is about 14 kB
                    self.stream.write(s[: max(0, 5000 - self.written)])
                    raise OSError(28, "No space left on device")
                self.written += len(s)
                return self.stream.write(s)

        return real_atomic_write(path, lambda stream: write(FullDisk(stream)))

    monkeypatch.setattr(table, "atomic_write", half_then_disk_full)
    with pytest.raises(OSError, match="No space left"):
        io.write_imu_text(p, imu)
    assert p.read_text() == "old\n" and os.listdir(tmp_path) == ["imu.txt"]
    bad = io.ImuData(t=np.ones(2), dtheta=np.zeros((2, 3)), dvel=np.zeros((2, 3)))
    with _raises(ValueError, f"cannot write {p}: t[1] = 1.0 s is not after t[0] = 1.0 s"):
        io.write_imu_text(p, bad)
    assert p.read_text() == "old\n"


# ---------------------------------------------------------------- YAML configuration

KF_GINS_YAML = """\
imupath: "data/Leador-A15.txt"
gnsspath: "data/GNSS-RTK.txt"
outputpath: "out"
imudatalen: 7
imudatarate: 200
starttime: 456300
endtime: -1
initpos: [ 30.4447873701, 114.4718632047, 20.899 ]
initvel: [ 0.0, 0.0, 0.0 ]
initatt: [ 0.85421502, -2.03480295, 185.70235133 ]
initposstd: [ 0.005, 0.004, 0.008 ]
initvelstd: [ 0.003, 0.004, 0.004 ]
initattstd: [ 0.003, 0.003, 0.023 ]
#initbgstd: [ 1, 1, 1 ]
initbastd: [ 50, 50, 50 ]
imunoise:
  arw: [1, 0.003, 0.003]
  vrw: [1, 0.03, 0.03]
  gbstd: [1, 0.027, 0.027]
  abstd: [1, 15.0, 15.0]
  gsstd: [1, 300.0, 300.0]
  asstd: [300.0, 300.0, 1e3]
  corrtime: 1.0
antlever: [ 0.136, -0.301, -0.184 ]
"""


@pytest.fixture
def cfg_path(tmp_path):
    (tmp_path / "cfg").mkdir()
    return _write(tmp_path / "cfg" / "kf-gins.yaml", KF_GINS_YAML)


def test_config_defaults_paths_and_si(cfg_path):
    cfg = io.load_config(cfg_path)
    assert cfg.imupath == cfg_path.parent / "data" / "Leador-A15.txt"
    assert cfg.outputpath == cfg_path.parent / "out" and cfg.outputpath.is_absolute()
    assert cfg.initbgstd == cfg.imunoise.gbstd == (1.0, 0.027, 0.027)  # default from imunoise
    assert cfg.initbastd == (50.0, 50.0, 50.0)
    assert cfg.initsastd == (300.0, 300.0, 1000.0)  # "1e3" is a number, as in yaml-cpp
    assert cfg.initgyrbias == cfg.initaccscale == (0.0, 0.0, 0.0) and cfg.imudatalen == 7
    assert cfg.filter == "ackf" and cfg.gnssstd is None and cfg.isuseoutage is False
    si = cfg.si()
    # 1 deg/sqrt(h) = pi/180/60 rad/sqrt(s); 1 m/s/sqrt(h) = 1/60 m/s/sqrt(s); 1 deg/h =
    # pi/180/3600 rad/s; 1 mGal = 1e-5 m/s^2; 1 ppm = 1e-6; 1000 ppm = 1e-3; 1 h = 3600 s.
    np.testing.assert_allclose(
        [
            si.arw[0],
            si.vrw[0],
            si.gbstd[0],
            si.initbgstd[0],
            si.abstd[0],
            si.gsstd[0],
            si.asstd[2],
            si.corrtime,
        ],
        [math.pi / 180 / 60, 1 / 60, math.pi / 180 / 3600, math.pi / 180 / 3600, 1e-5, 1e-6, 1e-3, 3600.0],
        rtol=1e-15,
    )
    assert si.endtime == math.inf and si.starttime == T0
    np.testing.assert_allclose(si.initpos, [30.4447873701 * D2R, 114.4718632047 * D2R, 20.899])
    np.testing.assert_allclose(si.initatt[2], 185.70235133 * D2R)
    np.testing.assert_allclose(si.initbastd, [50e-5] * 3)


def test_config_round_trip(cfg_path, tmp_path):
    cfg = io.load_config(cfg_path).replace(
        filter="ukf",
        gnssstd=(0.02, 0.02, 0.05),
        isuseoutage=True,
        outagetime=456400.0,
        outagelen=60.0,
        outageperiod=180.0,
        imudatarate=100.5,
        endtime=457000.25,
    )
    cfg = cfg.replace(imunoise=cfg.imunoise.replace(corrtime=1e-7))
    same = tmp_path / "cfg" / "copy.yaml"
    assert io.load_config(io.write_config(same, cfg)) == cfg
    assert '"data/Leador-A15.txt"' in same.read_text()  # relative inside the folder
    other = tmp_path / "elsewhere.yaml"
    assert io.load_config(io.write_config(other, cfg)) == cfg
    plain = yaml.safe_load(other.read_text())  # readable by plain PyYAML (YAML 1.1) too
    assert plain["imunoise"]["corrtime"] == 1e-7 and plain["imudatarate"] == 100.5


@pytest.mark.parametrize(
    "replace, append, message",
    [
        (
            {"initpos: [ 30.4447873701, 114.4718632047, 20.899 ]": "initpos: [1, 2]"},
            "",
            "key 'initpos' must be a list of 3 numbers [lat deg, lon deg, h m]; got [1, 2]",
        ),
        (
            {"antlever: [ 0.136, -0.301, -0.184 ]\n": ""},
            "",
            "missing required key 'antlever' (a list of 3 numbers [forward, right, down m]",
        ),
        ({}, "foo: 1\nbar: 2\n", "unknown key(s) 'foo', 'bar'; valid keys: imupath, gnsspath,"),
        (
            {"  corrtime: 1.0": "  corrtime: 1.0\n  gyrnoise: 2"},
            "",
            "unknown key(s) 'imunoise.gyrnoise'; valid keys under 'imunoise': arw, vrw,",
        ),
        (
            {"  corrtime: 1.0": "  corrtime: -1.0"},
            "",
            "key 'imunoise.corrtime' must be a positive number [h]; got -1.0",
        ),
        (
            {"  arw: [1, 0.003, 0.003]": "  arw: 0.003"},
            "",
            "key 'imunoise.arw' must be a list of 3 non-negative numbers [deg/sqrt(h)]; got 0.003",
        ),
        ({}, "filter: kf\n", "key 'filter' must be one of ekf, ckf, ackf, ukf, aukf"),
        ({"imudatalen: 7": "imudatalen: 6"}, "", "key 'imudatalen' must be a whole number >= 7"),
        (
            {"endtime: -1": "endtime: 456000"},
            "",
            "key 'endtime' must be -1 (to the end) or not before starttime (456300); got 456000",
        ),
        (
            {},
            "isuseoutage: true\noutagelen: 60\noutageperiod: 30\n",
            "key 'outageperiod' must be longer than outagelen (60 s) when isuseoutage is true; got 30",
        ),
        ({}, "isuseoutage: yes please\n", "key 'isuseoutage' must be true or false"),
        ({'imupath: "data/Leador-A15.txt"': "imupath: 5"}, "", "key 'imupath' must be a path"),
        ({}, "starttime: 1\n", "invalid YAML: duplicate key 'starttime'"),
        ({"initvel: [ 0.0, 0.0, 0.0 ]": "initvel: [ 0.0, 0.0"}, "", "invalid YAML: "),
    ],
)
def test_config_errors(cfg_path, replace, append, message):
    text = KF_GINS_YAML
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    with _raises(ValueError, f"{_write(cfg_path, text + append)}: {message}"):
        io.load_config(cfg_path)


# ---------------------------------------------------------------- RTKLIB .pos


@pytest.mark.parametrize(
    "date, week, sow",
    [
        ((1980, 1, 6), 0, 0.0),  # the GPS epoch
        ((2019, 4, 7), 2048, 0.0),  # second week-number rollover (1024 * 2)
        ((2025, 7, 6), 2374, 0.0),  # Sunday: 2019-04-07 + 2282 days = + 326 weeks
        ((2025, 7, 8, 19, 34, 18.499), 2374, 2 * 86400 + 19 * 3600 + 34 * 60 + 18.499),
        ((2025, 7, 12, 23, 59, 59.5), 2374, 604799.5),
        ((2025, 7, 13), 2375, 0.0),
    ],
)
def test_gpst_to_week_sow(date, week, sow):
    assert io.gpst_to_week_sow(*date) == (week, pytest.approx(sow, abs=1e-9))


def test_read_rtklib_pos_real_slice():
    pos = io.read_rtklib_pos(DATA / "gnss_1934_sf_head.pos")
    assert len(pos) == 19 and set(pos.week) == {2374} and set(pos.q) == {1}
    assert pos.t[0] == pytest.approx(2 * 86400 + 19 * 3600 + 34 * 60 + 18.499, abs=1e-9)
    np.testing.assert_allclose(np.diff(pos.t), 0.25, atol=1e-9)
    np.testing.assert_allclose(
        np.degrees([pos.lat_rad[0], pos.lon_rad[0]]), [40.0966268, -105.1474483], rtol=0, atol=1e-12
    )
    assert pos.h[0] == 1601.474 and pos.ns[0] == 21
    np.testing.assert_allclose(pos.std_ned[0], [0.0098995, 0.0098995, 0.01])
    np.testing.assert_allclose(pos.vel_ned[0], [0.01, -0.002, -0.009])  # vu = +0.009 up
    np.testing.assert_allclose(pos.vel_std[0], [0.0586899] * 3)


def test_rtklib_week_sow_form_matches_calendar(tmp_path):
    lines = (DATA / "gnss_1934_sf_head.pos").read_text().splitlines()
    week_form = [lines[0]] + [
        f"2374 {243258.499 + 0.25 * k:.3f} " + ln.split(None, 2)[2] for k, ln in enumerate(lines[1:])
    ]
    a = io.read_rtklib_pos(DATA / "gnss_1934_sf_head.pos")
    b = io.read_rtklib_pos(_write(tmp_path / "w.pos", "\n".join(week_form) + "\n"))
    np.testing.assert_allclose(b.t, a.t, atol=1e-9)
    np.testing.assert_array_equal(b.lat_rad, a.lat_rad)


def test_select_fixed_and_write_gnss_text(tmp_path):
    pos = io.read_rtklib_pos(DATA / "gnss_1934_sf_float.pos")
    assert list(pos.q) == [1] * 4 + [2] * 8 + [1] * 4
    fixed = io.select_fixed(pos)
    assert len(fixed) == 8 and set(fixed.q) == {1}
    for velocity in (False, True):
        p = io.write_gnss_text_from_pos(tmp_path / "g.txt", pos, velocity=velocity)
        g = io.read_gnss_text(p)
        np.testing.assert_allclose(g.t, fixed.t, atol=1e-9)
        np.testing.assert_allclose(g.lat_rad, fixed.lat_rad, rtol=0, atol=1e-15)
        np.testing.assert_allclose(g.std_ned, fixed.std_ned)
        assert (g.vel_ned is not None) == velocity
    assert len(io.pos_to_gnss(pos).t) == 16


@pytest.mark.parametrize(
    "edit, message",
    [
        (
            lambda ls: ls[:3] + ["2025/07/32 19:34:19.000" + ls[3][23:]] + ls[4:],
            "line 4, column 1 (GPST date): expected a date YYYY/MM/DD, got '2025/07/32'",
        ),
        (
            lambda ls: ls[:3] + [ls[3].replace("19:34:18.999", "19:34:6x")],
            "line 4, column 2 (GPST time): expected a time HH:MM:SS.sss, got '19:34:6x'",
        ),
        (
            lambda ls: ls[:3] + [ls[3].replace(" 21.0000000 ", " abc ")],
            "line 4, column 7 (ns): expected a number, got 'abc'",
        ),
        (
            lambda ls: ls[:3] + [ls[3].replace(" 1.0000000 21", " 1.5 21")],
            "line 4, column 6 (Q): expected a whole number, got '1.5'",
        ),
        (
            lambda ls: [ls[0].replace("GPST", "UTC ")] + ls[1:],
            "line 1: time system 'UTC' is not supported; expected GPST",
        ),
        (
            lambda ls: ls[:2] + [ls[1]],
            "line 3, column 1 (GPST): time 243258.499 s is not after 243258.499 s on line 2",
        ),
    ],
)
def test_rtklib_errors(tmp_path, edit, message):
    lines = (DATA / "gnss_1934_sf_head.pos").read_text().splitlines()
    p = _write(tmp_path / "bad.pos", "\n".join(edit(lines)) + "\n")
    with _raises(ValueError, f"{p} {message}"):
        io.read_rtklib_pos(p)


@pytest.mark.skipif(not REAL.is_dir(), reason="real rtklibexplorer drive data not present")
def test_real_drive_files():
    pos = io.read_rtklib_pos(REAL / "gnss_1934_sf.pos")
    assert len(pos) == 2197 and len(io.select_fixed(pos)) == 2189
    imu = io.read_imu_csv(
        REAL / "imu_1934.csv",
        dict(ax=0, ay=1, az=2, gx=3, gy=4, gz=5, t=6),
        dict(gyro="deg/s", accel="g", time="ms"),
        skip_bad_edges=True,
    )
    assert len(imu) > 54000 and 0.008 <= np.median(np.diff(imu.t)) <= 0.011
    az = imu.dvel[1:101, 2] / np.diff(imu.t[:101])  # dvel[k] is over (t[k-1], t[k]]
    assert np.median(az) == pytest.approx(9.8, rel=0.05)  # +1 g on z at rest


# ---------------------------------------------------------------- IMU CSV

_CSV_COLS = dict(ax=0, ay=1, az=2, gx=3, gy=4, gz=5, t=6)
_CSV_UNITS = dict(gyro="deg/s", accel="g", time="ms")


def test_csv_constant_rates_to_increments(tmp_path):
    rows = "".join(f"0,0,1,1,-2,0.5,{1000 + 10 * k}\n" for k in range(5))
    imu = io.read_imu_csv(_write(tmp_path / "a.csv", rows), _CSV_COLS, _CSV_UNITS)
    assert len(imu) == 4  # the first sample only opens the first interval
    np.testing.assert_allclose(imu.t, [1.01, 1.02, 1.03, 1.04])
    np.testing.assert_allclose(imu.dtheta, [[0.01 * D2R, -0.02 * D2R, 0.005 * D2R]] * 4)
    np.testing.assert_allclose(imu.dvel, [[0, 0, 9.80665 * 0.01]] * 4)


def test_csv_trapezoid_exact_for_linear_rates_and_header_names(tmp_path):
    t = np.array([0.0, 0.01, 0.025, 0.03, 0.05])  # uneven steps
    w, a = 0.3 * t + 0.1, -2.0 * t
    body = "".join(
        f"{tk!r};{wk!r};0;0;{ak!r};0;0;x\n" for tk, wk, ak in zip(t.tolist(), w.tolist(), a.tolist())
    )
    p = _write(tmp_path / "h.csv", "time;wx;wy;wz;fx;fy;fz;note\n" + body)
    cols = dict(t="time", gx="wx", gy="wy", gz="wz", ax="fx", ay="fy", az="fz")
    imu = io.read_imu_csv(p, cols, delimiter=";")
    exact = lambda c0, c1: c0 * np.diff(t) + 0.5 * c1 * np.diff(t**2)  # noqa: E731
    np.testing.assert_allclose(imu.dtheta[:, 0], exact(0.1, 0.3), rtol=1e-13)
    np.testing.assert_allclose(imu.dvel[:, 0], exact(0.0, -2.0), rtol=1e-13)
    inc = io.read_imu_csv(p, cols, dict(gyro="rad", accel="m/s"), delimiter=";")
    np.testing.assert_array_equal(inc.t, t)  # increments: all samples kept
    np.testing.assert_array_equal(inc.dtheta[:, 0], w)


def test_csv_bad_edges(tmp_path):
    good = [f"0.119,0.027,1.013,-0.671,3.082,0.198,{261906 + 10 * k}" for k in range(6)]
    text = "\n".join(["3,-0.671,3.082,0.198,261896"] + good + ["0.100,0.022,1.015,0.2"]) + "\n"
    p = _write(tmp_path / "imu.csv", text)
    imu = io.read_imu_csv(p, _CSV_COLS, _CSV_UNITS, skip_bad_edges=True)
    np.testing.assert_allclose(imu.t, [261.916, 261.926, 261.936, 261.946, 261.956])
    with _raises(ValueError, f"{p} line 1: expected at least 7 columns, got 5"):
        io.read_imu_csv(p, _CSV_COLS, _CSV_UNITS)
    truncated_tick = "\n".join(good + [good[-1][:-3]]) + "\n"  # last tick cut to "261"
    imu = io.read_imu_csv(_write(p, truncated_tick), _CSV_COLS, _CSV_UNITS, skip_bad_edges=True)
    assert len(imu) == 5
    interior = "\n".join(good[:3] + ["0.1,0.0,1.0,oops,3.0,0.1,261940"] + good[4:]) + "\n"
    with _raises(ValueError, f"{p} line 4, column 4 (gx): expected a number, got 'oops'"):
        io.read_imu_csv(_write(p, interior), _CSV_COLS, _CSV_UNITS, skip_bad_edges=True)


def test_csv_argument_errors(tmp_path):
    p = _write(tmp_path / "a.csv", "t,gx\n1,2\n")
    with _raises(ValueError, "missing ['gy', 'gz', 'ax', 'ay', 'az']"):
        io.read_imu_csv(p, dict(t=0, gx=1))
    with _raises(ValueError, "units['gyro'] must be one of rad/s, deg/s, rad, deg; got 'dps'"):
        io.read_imu_csv(p, _CSV_COLS, dict(gyro="dps"))
    cols = dict(t="t", gx="gx", gy="gy", gz="gz", ax="ax", ay="ay", az="az")
    with _raises(ValueError, f"{p} line 1: no column named 'gy' (for 'gy') in the header"):
        io.read_imu_csv(p, cols)


def test_config_reference_is_generated_from_the_field_table():
    """docs/config.md is the generated reference: every key, and regenerated text equal."""
    from jaxnav.io._fields import FIELDS, NOISE_FIELDS, config_reference

    doc = Path(__file__).resolve().parents[1] / "docs" / "config.md"
    text = doc.read_text()
    assert text == config_reference() + "\n", "regenerate: python -m jaxnav.io.reference > docs/config.md"
    for f in FIELDS:
        assert f"| `{f.key}` |" in text
    for f in NOISE_FIELDS:
        assert f"| `imunoise.{f.key}` |" in text
    # The dataclass, the schema and the SI conversion come from the same table.
    from jaxnav.io._config_io import SCHEMA

    assert list(SCHEMA) == [f.key for f in FIELDS]
    assert [f.name for f in dataclasses.fields(io.NavConfig)] == [f.key for f in FIELDS]
