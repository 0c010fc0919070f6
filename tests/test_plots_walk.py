"""The run's trajectory and error plots (jaxnav.pipeline._plots): what they draw (read back from
the matplotlib artists), the stretches without a fix not drawn as aided, the standstill drawn
as a correction, the y-range set by the aided and outage parts, and the PNG's file mode."""

import os

import numpy as np
import pytest

from jaxnav.pipeline import _plots


def _close(fig):
    _plots._plt().close(fig)


def _by_label(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_unaided_mask_against_a_loop():
    rng = np.random.default_rng(0)
    fix_t = np.sort(np.r_[np.arange(10.0, 40.0, 1.0), np.arange(60.0, 70.0, 1.0)])
    t = np.sort(rng.uniform(0.0, 100.0, 2000))
    got = _plots.unaided_mask(t, fix_t)  # default gap: 2 x the median spacing (1 s)
    for ti, g in zip(t, got):
        before = fix_t[fix_t <= ti + 1e-9]
        assert g == (before.size == 0 or ti - before[-1] > 2.0)
    assert _plots.unaided_mask(t, np.zeros(0)).all()
    assert not _plots.unaided_mask(np.array([10.5]), fix_t, max_gap=0.6).any()
    assert _plots.unaided_mask(np.array([10.5]), fix_t, max_gap=0.4).all()


@pytest.fixture
def track():
    """A 100 s track at 10 Hz: fixes 0-60 s except an outage at 20-40 s, none after 60 s, a
    standstill at 80-90 s where the position jumps by 9 m (the zero-velocity correction)."""
    t = np.arange(0.0, 100.0, 0.1)
    still = (t >= 80.0) & (t <= 90.0)
    north = np.where(t < 80.0, t, np.where(t < 80.5, 80.0, np.where(still, 71.0, t - 19.0)))
    east = np.where(still, np.sin(8.0), np.sin(t / 10.0))
    fix_t = np.r_[np.arange(-5.0, 20.0, 1.0), np.arange(40.0, 61.0, 1.0)]  # 5 before the start
    return t, north, east, fix_t


def test_trajectory_draws_what_it_says(track):
    t, north, east, fix_t = track
    used = fix_t >= t[0]
    held = (np.arange(20.0, 40.0, 0.25), np.sin(np.arange(20.0, 40.0, 0.25) / 10.0))
    fig = _plots._trajectory_figure(
        north,
        east,
        fix_t[used],
        np.zeros(used.sum()),
        "t",
        None,
        t,
        [(20.0, 40.0)],
        [(80.0, 90.0)],
        None,
        held,
        fix_t[used],
    )
    ax = fig.axes[0]
    lines = _by_label(ax)
    coast, aided = lines["solution, coasting (1 outages)"], lines["solution, aided"]
    blind = lines["solution, no fix (not aided)"]
    # the held-back fixes inside the outage, as given
    (hb,) = [ln for k, ln in lines.items() if k.startswith("held-back fixes in outages")]
    np.testing.assert_array_equal(hb.get_xdata(), held[1])
    np.testing.assert_array_equal(hb.get_ydata(), held[0])
    assert "(80)" in hb.get_label()
    # only the fixes at or after the start are counted
    assert f"GNSS fixes used ({int(used.sum())})" in lines
    # no fix after 60 s (+ 2 s): grey, not aided; the outage: red
    y_aided, y_blind, y_coast = (np.asarray(ln.get_ydata(), float) for ln in (aided, blind, coast))
    late = t > 62.2
    assert np.all(np.isnan(y_aided[late])) and np.all(np.isfinite(y_blind[late]))
    inside = (t > 20.1) & (t < 39.9)
    assert np.all(np.isfinite(y_coast[inside])) and np.all(np.isnan(y_aided[inside]))
    assert np.all(np.isnan(y_blind[inside]))  # the outage is coasting, not "no fix"
    early = (t > 1.0) & (t < 19.0)
    assert np.all(np.isfinite(y_aided[early])) and np.all(np.isnan(y_blind[early]))
    # the standstill: one marker at its end, and an arrow from its start (the correction)
    (st,) = [ln for k, ln in lines.items() if k.startswith("standstill (1)")]
    k0, k1 = np.searchsorted(t, 80.0), np.flatnonzero(t <= 90.0)[-1]
    np.testing.assert_allclose(st.get_ydata(), [north[k1]])
    assert "position correction (up to 9.0 m)" in st.get_label()
    (arrow,) = [c for c in ax.texts if hasattr(c, "arrow_patch") and c.arrow_patch is not None]
    np.testing.assert_allclose(arrow.xy, (east[k1], north[k1]))
    np.testing.assert_allclose(arrow.xyann, (east[k0], north[k0]))
    _close(fig)


def test_errors_plot_uses_the_held_back_fixes_and_a_range_without_the_tail(track):
    t, _, _, fix_t = track
    n = t.size
    sigma = np.full((n, 9), 0.02)
    coast = (t >= 20.0) & (t < 40.0)
    sigma[coast, :3] = 0.02 + 0.5 * (t[coast, None] - 20.0)  # grows in the outage to 10 m
    tail = t > 62.0
    sigma[tail, :] = 0.02 + 30.0 * (t[tail, None] - 62.0)  # ... and to 1000 m without fixes
    ft = np.arange(0.25, 60.0, 0.25)
    fe = np.random.default_rng(1).normal(size=(ft.size, 3)) * 0.01
    fe[(ft >= 20) & (ft < 40), 0] = 0.4 * (ft[(ft >= 20) & (ft < 40)] - 20.0)  # up to 8 m
    unaided = _plots.unaided_mask(t, fix_t) & ~coast
    fig = _plots._errors_figure(t, None, sigma, "e", [(20.0, 40.0)], (ft, fe), unaided, 408600.5)
    axes = np.asarray(fig.axes).reshape(3, 3)
    for col in range(3):
        ax = axes[0, col]
        (dots,) = [ln for ln in ax.get_lines() if ln.get_label() == "error at held-back fixes"]
        np.testing.assert_array_equal(dots.get_xdata(), ft)
        np.testing.assert_array_equal(dots.get_ydata(), fe[:, col])
        lo, hi = ax.get_ylim()
        kept = 3 * sigma[~unaided, col]
        assert hi == pytest.approx(-lo) and hi < 100.0  # not set by the 1000 m tail
        assert hi >= max(kept.max(), np.abs(fe[:, col]).max())  # the aided and outage parts fit
        assert ax.get_yscale() == "symlog"  # cm and metres both readable
    assert axes[1, 0].get_yscale() == "linear"
    assert "408600.50 s of GPS week" in axes[-1, 0].get_xlabel()
    _close(fig)


def test_pngs_get_the_mode_of_a_plain_file(tmp_path, track):
    t, north, east, fix_t = (x[::20] for x in track)  # a few points: only the file matters
    old = os.umask(0o022)
    try:
        p = _plots.plot_trajectory(tmp_path / "trajectory.png", north, east, t=t, fix_t=fix_t)
        with open(tmp_path / "plain.txt", "w") as fh:
            fh.write("x")
    finally:
        os.umask(old)
    plain = os.stat(tmp_path / "plain.txt").st_mode & 0o777
    for path in (p,):  # every plot goes through the same _save
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert os.stat(path).st_mode & 0o777 == plain == 0o644
    assert not [f for f in os.listdir(tmp_path) if f.startswith(".")]  # no temporary left
