"""The comparison figures: one panel per filter with shared y within a row, the legend clear of
every axes, the baseline drawn where asked, and the sweep plot's intervals set apart."""

import numpy as np
import pytest

from jaxnav.pipeline import _plots

FILTERS = ("ekf", "ackf", "ukf")  # three columns show the layout; five would only draw slower
GROUPS = ("position_m", "velocity_mps", "attitude_deg")


def _pct(rng, n_t, scale):
    """Synthetic :func:`jaxnav.nav.error_percentiles` output: positive, 95th above the median."""
    out = {}
    for j, key in enumerate(GROUPS):
        med = scale * 10.0**-j * np.exp(0.3 * rng.normal(size=n_t))
        out[key] = np.vstack([med, med * np.exp(np.abs(0.3 * rng.normal(size=n_t)))])
        out["sigma_" + key] = scale * 10.0**-j * np.exp(0.3 * rng.normal(size=n_t))
    return out


@pytest.fixture(scope="module")
def mc_inputs():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 60.0, 31)
    return t, {name: _pct(rng, t.size, scale=1.0 + k) for k, name in enumerate(FILTERS)}


def _legend_clear_of_axes(fig):
    """True when every figure legend's drawn box overlaps no axes' box, and no axes has its own
    legend."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    boxes = [leg.get_window_extent(r) for leg in fig.legends]
    return (
        bool(boxes)
        and all(ax.get_legend() is None for ax in fig.axes)
        and not any(b.overlaps(ax.get_window_extent(r)) for b in boxes for ax in fig.axes)
    )


def _close(fig):
    _plots._plt().close(fig)


def test_mc_errors_grid_one_column_per_filter_shared_rows(mc_inputs):
    t, pct = mc_inputs
    baseline = "ekf"
    fig = _plots._mc_errors_figure(t, pct, baseline=baseline)
    try:
        axes = np.array(fig.axes).reshape(len(GROUPS), len(FILTERS))
        for col, name in enumerate(FILTERS):
            assert axes[0, col].get_title().startswith(_plots.REGISTRY[name].display)
        for row, key in enumerate(GROUPS):
            lims = {ax.get_ylim() for ax in axes[row]}
            assert len(lims) == 1  # one y range per row: the columns compare
            lo, hi = lims.pop()
            ys = np.concatenate(
                [np.ravel(pct[n][key]) for n in FILTERS] + [3 * pct[n]["sigma_" + key] for n in FILTERS]
            )
            assert lo <= ys.min() and ys.max() <= hi  # every filter's curves fit the shared range
            assert all(ax.get_yscale() == "log" for ax in axes[row])
            for col, name in enumerate(FILTERS):
                curves = [ln.get_ydata() for ln in axes[row, col].get_lines()]
                for y in (pct[name][key][0], pct[name][key][1], 3 * pct[name]["sigma_" + key]):
                    assert any(np.array_equal(c, y) for c in curves)
                grey = [ln.get_ydata() for ln in axes[row, col].get_lines() if ln.get_color() == "0.55"]
                assert len(grey) == (name != baseline)  # the baseline, thin grey, in the others
                assert all(np.array_equal(g, pct[baseline][key][0]) for g in grey)
        assert _legend_clear_of_axes(fig)
    finally:
        _close(fig)


def test_mc_errors_unknown_baseline_and_no_healthy_runs(mc_inputs):
    t, pct = mc_inputs
    with pytest.raises(ValueError, match="baseline 'pf'"):
        _plots._mc_errors_figure(t, pct, baseline="pf")
    empty = {k: np.full_like(v, np.nan) for k, v in pct["ekf"].items()}
    fig = _plots._mc_errors_figure(t, {"ekf": pct["ekf"], "ukf": empty})
    try:
        axes = np.array(fig.axes).reshape(len(GROUPS), 2)
        assert all("no healthy runs" in [x.get_text() for x in ax.texts] for ax in axes[:, 1])
        assert not any(ax.texts for ax in axes[:, 0])
        assert not any(ln.get_color() == "0.55" for ax in fig.axes for ln in ax.get_lines())  # no baseline
    finally:
        _close(fig)


def test_mc_nees_one_panel_per_filter_with_its_band(mc_inputs):
    t, _ = mc_inputs
    rng = np.random.default_rng(4)
    nees = {name: 9.0 * np.exp(0.2 * rng.normal(size=t.size)) for name in FILTERS}
    bands = {name: (6.0 + 0.1 * k, 12.0 + 0.2 * k) for k, name in enumerate(FILTERS)}
    fig = _plots._mc_nees_figure(t, nees, bands)
    try:
        assert len(fig.axes) == len(FILTERS)
        assert len({ax.get_ylim() for ax in fig.axes}) == 1
        fig.canvas.draw()
        for ax, name in zip(fig.axes, FILTERS):
            (span,) = ax.patches  # the chi-square band, spanning exactly (lo, hi) in y
            box = span.get_window_extent()
            ys = ax.transData.inverted().transform([[0.0, box.y0], [0.0, box.y1]])[:, 1]
            assert tuple(ys) == pytest.approx(bands[name], rel=1e-6)
            assert any(np.array_equal(ln.get_ydata(), nees[name]) for ln in ax.get_lines())
        assert _legend_clear_of_axes(fig)
    finally:
        _close(fig)


def test_comparison_legend_is_outside(mc_inputs):
    t, pct = mc_inputs
    fig = _plots._comparison_figure(t, {n: pct[n]["position_m"][0] for n in FILTERS}, "m", "pos")
    try:
        assert [txt.get_text() for txt in fig.legends[0].get_texts()] == [
            _plots.REGISTRY[n].display for n in FILTERS
        ]
        assert _legend_clear_of_axes(fig)
    finally:
        _close(fig)


@pytest.mark.parametrize("log_x", [False, True])
def test_sweep_lines_intervals_and_offsets(log_x):
    rng = np.random.default_rng(5)
    x = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    series = {}
    for name in FILTERS:
        mean = np.exp(rng.normal(size=x.size))
        series[name] = (mean, mean - rng.uniform(0.1, 0.3, x.size), mean + rng.uniform(0.1, 0.3, x.size))
    fig = _plots._sweep_figure(x, series, "scale", "RMSE [m]", log_x=log_x, log_y=True)
    try:
        (ax,) = fig.axes
        bars = ax.containers
        assert len(bars) == len(FILTERS)
        u = np.log(x) if log_x else x
        xs = []
        for bar, (mean, lo, hi) in zip(bars, series.values()):
            line, _, (cols,) = bar.lines
            np.testing.assert_allclose(line.get_ydata(), mean)
            seg = np.array(cols.get_segments())  # (points, 2 ends, xy)
            np.testing.assert_allclose(seg[:, :, 1].min(axis=1), lo)
            np.testing.assert_allclose(seg[:, :, 1].max(axis=1), hi)
            xs.append(np.log(line.get_xdata()) if log_x else line.get_xdata())
        xs = np.array(xs)  # (filters, points)
        assert np.all(np.diff(xs, axis=0) > 0)  # every filter set apart, in the same order
        assert np.all(np.abs(xs - u).max(axis=0) < 0.5 * np.diff(u).min())  # still at its point
        assert _legend_clear_of_axes(fig)
    finally:
        _close(fig)


def test_plot_functions_write_pngs(tmp_path, mc_inputs):
    t, pct = mc_inputs
    x = np.array([1.0, 2.0])
    paths = [
        _plots.plot_mc_errors(
            tmp_path / "e.png", t, {n: pct[n] for n in FILTERS[:2]}, title="mc", baseline="ackf"
        ),
        _plots.plot_mc_nees(tmp_path / "n.png", t, {"ekf": np.full(t.size, 9.0)}, {"ekf": (7.0, 11.0)}),
        _plots.plot_sweep(tmp_path / "s.png", x, {"ekf": (x, x - 0.1, x + 0.1)}, "x", "y"),
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
