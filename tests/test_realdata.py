"""Real data (rtklibexplorer drive): TIMETAG and raw IMU CSV readers, mounting, resampling,
alignment, GNSS selection, evaluation, and a short real-data run against held-back RTK fixes.

Reader fixtures: ``tests/data/realdata/`` (slices of the real files, see its README); the
whole drive: ``examples/rtklibexplorer_drive/``.
"""

import dataclasses
import datetime
import json
import math
import re
import struct
from pathlib import Path

import numpy as np
import pymap3d
import pytest

import jaxnav.io as nio
from jaxnav.cli import main
from jaxnav.nav import align_static_heading
from jaxnav.pipeline import build_problem, evaluate, read_gnss, read_imu, run_config

DATA = Path(__file__).parent / "data" / "realdata"
CSV, TAG = DATA / "imu_1934_head.csv", DATA / "imu_1934_head.csv.tag"
EXAMPLE = Path(__file__).parents[1] / "examples" / "rtklibexplorer_drive"
G0 = 9.80665
MOUNT = (180.0, -6.79, 185.35)  # [180, 0, 180] + [0, -6.79, 5.35] (README of the data)


def _level(f):
    """Roll, pitch [deg] of a body whose accelerometers read ``f`` at rest (Groves 5.101)."""
    return math.degrees(math.atan2(-f[1], -f[2])), math.degrees(math.atan2(f[0], math.hypot(f[1], f[2])))


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _euler_dcm(rpy_deg):
    r, p, y = np.radians(rpy_deg)
    return _rz(y) @ _ry(p) @ _rx(r)


# ---- TIMETAG and the raw CSV ---------------------------------------------------------------


def test_timetag_header_by_hand():
    raw = TAG.read_bytes()
    tick_f, time_time = struct.unpack("<II", raw[60:68])
    (frac,) = struct.unpack("<d", raw[68:76])
    tt = nio.read_timetag(TAG)
    assert tt.header.startswith("TIMETAG RTKLIB") and tt.tick_f == tick_f
    # GPST counted like Unix time: the calendar time read as UTC, then GPS week / SOW by days.
    cal = datetime.datetime.fromtimestamp(time_time, datetime.UTC)
    assert (cal.year, cal.month, cal.day, cal.hour, cal.minute) == (2025, 7, 8, 19, 34)
    week, sow = nio.gpst_to_week_sow(cal.year, cal.month, cal.day, cal.hour, cal.minute, cal.second + frac)
    assert tt.week == week == 2374 and tt.sow == pytest.approx(sow, abs=1e-9)
    blocks = np.frombuffer(raw[76:], dtype="<u4").reshape(-1, 2)
    np.testing.assert_array_equal(tt.ticks, blocks[:, 0])
    np.testing.assert_array_equal(tt.fpos, blocks[:, 1])


def test_imu_time_mapping_and_units_by_hand():
    raw = nio.read_rtklib_imu_csv(CSV, TAG, time_offset=-0.125)
    data = np.loadtxt(CSV, delimiter=",")
    tt = nio.read_timetag(TAG)
    tick = data[:, 6]
    expected = tt.sow + (tick - tick[0]) * (tt.ticks[-1] / (tick[-1] - tick[0])) * 1e-3 - 0.125
    np.testing.assert_allclose(raw.t, expected, rtol=0, atol=1e-9)
    assert raw.t[0] == pytest.approx(tt.sow - 0.125, abs=1e-9)
    assert raw.t[-1] == pytest.approx(tt.sow + tt.ticks[-1] * 1e-3 - 0.125, abs=1e-9)
    assert np.median(np.diff(raw.t)) == pytest.approx(0.010, abs=0.0005)  # about 100 Hz
    np.testing.assert_allclose(raw.accel, data[:, 0:3] * G0, rtol=1e-15)
    np.testing.assert_allclose(raw.gyro, np.radians(data[:, 3:6]), rtol=1e-15)
    # at rest the specific force is gravity, 9.80 m/s^2 at 1600 m, 40 deg N; this MEMS reads
    # 1.3 % high (scale factor / bias), so the check is only that the unit is right (g, not m/s^2)
    assert np.linalg.norm(raw.accel.mean(axis=0)) == pytest.approx(9.80, rel=0.02)


def test_mounting_levels_the_static_start():
    """The summed angles, ``v_b = dcm_from_euler(rpy)^T v_imu``, make the body level at rest
    (pitch 0.0 deg, the car rolled by about 1 deg); composing the two rotations the other
    way leaves a 13 deg pitch, and no mounting leaves the IMU upside down."""
    raw = nio.read_rtklib_imu_csv(CSV, TAG)
    f = raw.accel.mean(axis=0)
    C = nio.mount_dcm(MOUNT)
    np.testing.assert_allclose(C, _euler_dcm(MOUNT).T, atol=1e-15)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-14)
    roll, pitch = _level(C @ f)
    assert abs(pitch) < 0.3 and abs(roll) < 2.0
    alt = _euler_dcm((0.0, -6.79, 5.35)).T @ _euler_dcm((180.0, 0.0, 180.0)).T
    assert abs(_level(alt @ f)[1]) > 10.0
    assert abs(_level(f)[0]) > 170.0  # IMU z up: upside down without the mounting
    # nominal [180, 0, 180]: x backward, y right, z up
    np.testing.assert_allclose(nio.mount_dcm((180, 0, 180)), np.diag([-1.0, 1.0, -1.0]), atol=1e-15)


def test_reader_errors_name_file_line_field(tmp_path):
    bad = tmp_path / "bad.csv"
    lines = CSV.read_text().splitlines()
    lines[10] = lines[10].replace(lines[10].split(",")[4], "x.y", 1)
    bad.write_text("\n".join(lines) + "\n")
    (tmp_path / "bad.csv.tag").write_bytes(TAG.read_bytes())
    with pytest.raises(ValueError, match=re.escape(f"{bad} line 11, column 5")):
        nio.read_rtklib_imu_csv(bad)
    notag = tmp_path / "x.tag"
    notag.write_bytes(b"NOT A TAG" + bytes(80))
    with pytest.raises(ValueError, match=re.escape(f"{notag}: not an RTKLIB TIMETAG file")):
        nio.read_timetag(notag)
    part = tmp_path / "part.tag"
    part.write_bytes(TAG.read_bytes()[:-3])
    with pytest.raises(ValueError, match="partial block"):
        nio.read_timetag(part)
    other = tmp_path / "other.tag"  # a tag that spans half the log's ticks
    raw = TAG.read_bytes()
    other.write_bytes(raw[:76] + raw[76 : 76 + 8 * 500])
    with pytest.raises(ValueError, match="not the tag of this log"):
        nio.read_rtklib_imu_csv(CSV, other)
    with pytest.raises(FileNotFoundError):
        nio.read_rtklib_imu_csv(tmp_path / "missing.csv")


# ---- increments and resampling --------------------------------------------------------------


def test_resampling_preserves_the_integral():
    rng = np.random.default_rng(0)
    t = 100.003 + np.cumsum(rng.uniform(0.008, 0.011, 600))  # irregular ~100 Hz ticks
    w = rng.normal(size=(600, 3))
    a = rng.normal(size=(600, 3))
    imu = nio.increments_from_rates(t, w, a, 50.0)
    grid = np.concatenate([[imu.t[0] - 0.02], imu.t])
    np.testing.assert_allclose(np.diff(grid), 0.02, atol=1e-9)  # uniform, on k / 50
    np.testing.assert_allclose(grid * 50, np.round(grid * 50), atol=1e-6)
    # independent: dense trapezoid of the piecewise-linear rate between the grid ends
    for k in (0, 137, len(imu) - 1):
        tt = np.linspace(grid[k], grid[k + 1], 4001)
        ref = [np.trapezoid(np.interp(tt, t, w[:, i]), tt) for i in range(3)]
        np.testing.assert_allclose(imu.dtheta[k], ref, rtol=1e-6, atol=1e-9)
    # a rate linear in time: increments exact
    lin = nio.increments_from_rates(t, np.outer(t, [1.0, 2.0, 3.0]), np.zeros((600, 3)), 50.0)
    t1, t0 = lin.t, lin.t - 0.02
    np.testing.assert_allclose(lin.dtheta, np.outer((t1**2 - t0**2) / 2, [1.0, 2.0, 3.0]), rtol=1e-9)
    # no resampling: the trapezoid between samples
    raw = nio.increments_from_rates(t, w, a)
    np.testing.assert_allclose(raw.dvel, 0.5 * (a[1:] + a[:-1]) * np.diff(t)[:, None])


def test_resampling_real_data_sum_and_mounting():
    raw = nio.read_rtklib_imu_csv(CSV, TAG)
    C = nio.mount_dcm(MOUNT)
    imu = nio.increments_from_rates(raw.t, raw.gyro, raw.accel, 50.0, mount=C)
    span = (raw.t >= imu.t[0] - 0.02) & (raw.t <= imu.t[-1])
    # whole-sample span: the grid sum equals the trapezoid of the raw rates (up to the two
    # partial end intervals, at most 2 samples' worth)
    total = (np.diff(raw.t)[:, None] * 0.5 * (raw.accel[1:] + raw.accel[:-1]))[span[1:] & span[:-1]].sum(0)
    np.testing.assert_allclose(imu.dvel.sum(0), C @ total, atol=2 * 0.011 * 10.5)
    assert len(imu) == pytest.approx(50 * (raw.t[-1] - raw.t[0]), abs=2)


def test_gap_is_an_error():
    t = np.concatenate([np.arange(0, 1, 0.01), np.arange(1.5, 2, 0.01)])
    with pytest.raises(ValueError, match=re.escape("IMU sample 100: a gap of 0.5100 s")):
        nio.increments_from_rates(t, np.zeros((len(t), 3)), np.zeros((len(t), 3)), 50.0)
    with pytest.raises(ValueError, match="is not after"):
        nio.increments_from_rates(np.array([0.0, 0.01, 0.01]), np.zeros((3, 3)), np.zeros((3, 3)))


# ---- alignment ------------------------------------------------------------------------------


def test_alignment_recovers_a_known_attitude():
    roll, pitch, yaw = math.radians(3.0), math.radians(-2.0), math.radians(40.0)
    C_bn = _rz(yaw) @ _ry(pitch) @ _rx(roll)
    g = 9.80
    f_b = C_bn.T @ np.array([0.0, 0.0, -g])
    lat = math.radians(40.0)
    w_b = C_bn.T @ (7.292115e-5 * np.array([math.cos(lat), 0.0, -math.sin(lat)])) + [1e-3, -2e-3, 3e-3]
    t = np.arange(1, 2001) * 0.01  # 20 s at rest
    dt = np.full(2000, 0.01)
    rng = np.random.default_rng(1)
    dv = np.outer(dt, f_b) + rng.normal(0, 1e-4, (2000, 3))
    dth = np.outer(dt, w_b)
    tg = np.arange(0, 30, 0.25)
    speed = np.clip(tg - 20.5, 0, None) * 2.0  # moves from t = 20.5 s
    vel = np.column_stack([speed * math.cos(yaw), speed * math.sin(yaw), np.zeros_like(tg)])
    al = align_static_heading(t, dth, dv, dt, tg, vel, lat)
    assert math.degrees(al.roll) == pytest.approx(3.0, abs=0.01)
    assert math.degrees(al.pitch) == pytest.approx(-2.0, abs=0.01)
    assert math.degrees(al.yaw) == pytest.approx(40.0, abs=1e-9)
    np.testing.assert_allclose(al.gyro_bias, [1e-3, -2e-3, 3e-3], atol=1e-9)
    # moving (> 0.2 m/s) from the epoch at 20.75 s: static until 1 s before; heading from the
    # first epoch at >= 1 m/s (21.0 s, or 21.25 s when rounding puts 21.0 s a hair below)
    assert al.static_end == pytest.approx(19.75)
    assert 21.0 <= al.heading_time <= 21.25
    with pytest.raises(ValueError, match="levelling needs at least 5.0 s"):
        align_static_heading(t, dth, dv, dt, tg, np.where(tg[:, None] > 3, vel + 5, vel), lat)


# ---- the example: selection, config, a short run --------------------------------------------


def _example(**changes):
    cfg = nio.load_config(EXAMPLE / "config.yaml")
    return cfg.replace(**changes)


def test_example_config_round_trip(tmp_path):
    cfg = _example()
    assert (cfg.imuformat, cfg.gnssformat, cfg.gnssdecimate, cfg.imuresample) == (
        "rtklib-csv",
        "rtklib-pos",
        4,
        50.0,
    )
    assert cfg.imutag == EXAMPLE / "imu_1934.csv.tag"  # relative to the config's folder
    nio.write_config(tmp_path / "c.yaml", cfg)
    assert nio.load_config(tmp_path / "c.yaml") == cfg
    text = (EXAMPLE / "config.yaml").read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace('imuformat: "rtklib-csv"', 'imuformat: "csv"'))
    with pytest.raises(ValueError, match=re.escape("key 'imuformat' must be one of kfgins, rtklib-csv")):
        nio.load_config(bad)
    bad.write_text(text.replace("initalign: true", "initalign: false"))
    with pytest.raises(ValueError, match=re.escape("missing required key 'initpos'")):
        nio.load_config(bad)


def test_gnss_selection():
    si = _example(isuseoutage=True, outagetime=243400.0, outagelen=20.0, outageperiod=1000.0).si()
    ep = read_gnss(si)
    t = ep.gnss.t
    frac = np.mod(t[ep.used] - t[0], 1.0)
    np.testing.assert_allclose(np.minimum(frac, 1 - frac), 0, atol=1e-6)  # the 1 Hz grid
    assert np.all(ep.q[ep.used] == 1) and not np.any(ep.used & ep.in_outage)
    assert np.all(ep.held == ((ep.q == 1) & ~ep.used))
    assert ep.in_outage.sum() == 80  # 20 s at 4 Hz
    assert ep.used.sum() + ep.held.sum() == (ep.q == 1).sum()
    assert ep.used.sum() == pytest.approx((ep.q == 1).sum() / 4 - 20, abs=3)  # 20 in the outage


def test_initial_alignment_on_the_drive():
    cfg = build_problem(_example()).config
    assert abs(cfg.initatt[1]) < 0.5 and abs(cfg.initatt[0]) < 2.0  # levelled (deg)
    pos = nio.read_rtklib_pos(EXAMPLE / "gnss_1934_sf.pos")
    k = np.searchsorted(pos.t, cfg.starttime)
    course = math.degrees(math.atan2(pos.vel_ned[k, 1], pos.vel_ned[k, 0]))
    assert abs((cfg.initatt[2] - course + 180) % 360 - 180) < 5.0
    assert np.linalg.norm(np.subtract(cfg.initvel, pos.vel_ned[k])) < 0.5
    e, n, u = pymap3d.geodetic2enu(
        cfg.initpos[0],
        cfg.initpos[1],
        cfg.initpos[2],
        math.degrees(pos.lat_rad[k]),
        math.degrees(pos.lon_rad[k]),
        pos.h[k],
    )
    assert math.hypot(e, n) < 2.0 and abs(u) < 0.2  # within 0.5 s of driving at ~3 m/s
    # an outage over the start does not take the initial state's fixes away
    cut = build_problem(
        _example(isuseoutage=True, outagetime=243290.0, outagelen=20.0, outageperiod=1000.0)
    ).config
    assert (cut.initpos, cut.initvel, cut.initatt) == (cfg.initpos, cfg.initvel, cfg.initatt)


def test_short_real_run_against_held_back_fixes(tmp_path):
    """100 s of the drive (EKF): within 0.15 m horizontal / 0.10 m vertical RMS of the
    held-back RTK fixes when aided at 1 Hz, and within 5 m 10 s into an outage; the errors
    recomputed here with pymap3d from the files (independent of jaxnav's evaluation)."""
    cfg = _example(
        filter="ekf",
        endtime=243400.0,
        outputpath=tmp_path,
        isuseoutage=True,
        outagetime=243370.0,
        outagelen=10.0,
        outageperiod=1000.0,
    )
    start = run_config(cfg, plots=False).problem.si.starttime  # no starttime: when aligned
    res = evaluate(cfg)
    nav = nio.read_nav(tmp_path / "navresult.nav")
    pos = nio.read_rtklib_pos(EXAMPLE / "gnss_1934_sf.pos")
    t = res.t
    k = np.searchsorted(pos.t, t)
    np.testing.assert_allclose(pos.t[k], t)
    j = np.searchsorted(nav.t, t)  # the next solution epoch; interpolate to the fix time
    w = (t - nav.t[j - 1]) / (nav.t[j] - nav.t[j - 1])
    lerp = lambda x: x[j - 1] + w * (x[j] - x[j - 1])  # noqa: E731
    lat, lon, h = np.degrees(lerp(nav.lat_rad)), np.degrees(lerp(nav.lon_rad)), lerp(nav.h)
    # antenna: IMU + C_b^n l (yaw from the nearer epoch is good enough for a 5 cm arm)
    near = np.where(w < 0.5, j - 1, j)
    l_n = np.stack([_euler_dcm(np.degrees(e)) @ np.array(cfg.antlever) for e in nav.euler_rad[near]])
    lat, lon, h = pymap3d.ned2geodetic(l_n[:, 0], l_n[:, 1], l_n[:, 2], lat, lon, h)
    n, e, d = pymap3d.geodetic2ned(
        lat, lon, h, np.degrees(pos.lat_rad[k]), np.degrees(pos.lon_rad[k]), pos.h[k]
    )
    hor, ver = np.hypot(n, e), np.abs(d)
    np.testing.assert_allclose(res.horizontal, hor, atol=2e-3)
    np.testing.assert_allclose(res.vertical, ver, atol=2e-3)
    aided = ~res.in_outage
    # aided and converged: 10 s after the start and after the outage's end
    settled = aided & (t > start + 10) & ~((t >= 243380.0) & (t < 243390.0))
    assert np.sqrt(np.mean(hor[settled] ** 2)) < 0.15
    assert np.sqrt(np.mean(ver[settled] ** 2)) < 0.10
    (win,) = res.outage_windows
    assert 0.1 < win["horizontal_at_10s"] < 5.0  # the outage is real: the error grows
    last = np.flatnonzero(res.in_outage)[-1]
    assert win["horizontal_end"] == pytest.approx(hor[last], abs=2e-3)
    n_fixed = int(((pos.q == 1) & (pos.t >= nav.t[0]) & (pos.t <= nav.t[-1])).sum())
    frac = np.mod(pos.t - pos.t[0] + 0.5, 1.0) - 0.5  # the 1 Hz grid of the first epoch
    used = (
        (pos.q == 1)
        & (np.abs(frac) < 1e-6)
        & (pos.t >= nav.t[0])
        & (pos.t <= nav.t[-1])
        & ~((pos.t >= 243370.0) & (pos.t < 243380.0))
    )
    assert res.held_back_fixes == n_fixed - int(used.sum())
    # the CLI on the same config, written out and read back (paths absolute)
    nio.write_config(tmp_path / "c.yaml", cfg)
    assert main(["evaluate", str(tmp_path / "c.yaml"), "--out", str(tmp_path / "e.json")]) == 0
    cli = json.loads((tmp_path / "e.json").read_text())
    assert cli["outage_windows"] == res.outage_windows
    assert cli["aided"] == res.aided


def test_read_imu_resampled_example_grid():
    si = _example().si()
    imu = read_imu(si)
    assert np.all(np.abs(np.diff(imu.t) - 0.02) < 1e-9)
    tt = nio.read_timetag(EXAMPLE / "imu_1934.csv.tag")
    assert dataclasses.is_dataclass(imu)
    assert tt.sow + si.imutimeoffset <= imu.t[0] - 0.02 < tt.sow + si.imutimeoffset + 0.02
