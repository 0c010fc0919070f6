"""Error / sigma ratios and the outage-end NEES (jaxnav.pipeline._sigma_checks): their
distribution for honest Gaussian sigmas against closed forms (chi-square, normal) and SciPy,
and the self-check limits in both directions."""

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from jaxnav import io as nio
from jaxnav.nav import outage_mask
from jaxnav.pipeline import Check, outage_windows
from jaxnav.pipeline import _sigma_checks as sc

N = 200_000  # the sample median's standard error is about 1 / (2 f(m) sqrt(N)): below 0.003


def _draw(rng, sigma):
    return rng.normal(size=sigma.shape) * sigma


def test_ratios_of_honest_sigmas_follow_their_closed_forms():
    rng = np.random.default_rng(0)
    # equal N and E sigmas (varying from fix to fix), any vertical sigma
    s_h = np.exp(rng.normal(size=N))
    sigma = np.column_stack([s_h, s_h, np.exp(rng.normal(size=N))])
    r = sc.sigma_ratios(_draw(rng, sigma), sigma)
    # horizontal: r^2 = chi2(2) / 2; vertical: |N(0, 1)|; NEES: chi2(3)
    assert np.median(r["horizontal"]) == pytest.approx(math.sqrt(stats.chi2.ppf(0.5, 2) / 2), abs=0.005)
    assert np.median(r["horizontal"]) == pytest.approx(sc.HONEST["horizontal_median"], abs=0.005)
    assert np.median(r["vertical"]) == pytest.approx(stats.halfnorm.ppf(0.5), abs=0.005)
    assert sc.HONEST["axis_median"] == pytest.approx(stats.halfnorm.ppf(0.5), rel=1e-12)
    assert sc.HONEST["axis_inside_3sigma"] == pytest.approx(stats.halfnorm.cdf(3.0), rel=1e-12)
    assert sc.HONEST["horizontal_inside_3sigma"] == pytest.approx(stats.chi2.cdf(18.0, 2), rel=1e-12)
    assert np.mean(r["nees"]) == pytest.approx(3.0, abs=0.03)
    assert stats.kstest(r["nees"], stats.chi2(3).cdf).pvalue > 1e-3
    assert stats.kstest(r["horizontal"] ** 2 * 2, stats.chi2(2).cdf).pvalue > 1e-3
    # one horizontal axis dominating: the horizontal ratio tends to the one-axis |N(0, 1)|
    sigma1 = np.column_stack([np.ones(N), np.full(N, 1e-4), np.ones(N)])
    r1 = sc.sigma_ratios(_draw(rng, sigma1), sigma1)
    assert np.median(r1["horizontal"]) == pytest.approx(sc.HONEST["axis_median"], abs=0.005)


def test_ratio_stats_against_numpy_and_scaled_sigmas():
    rng = np.random.default_rng(1)
    sigma = np.exp(rng.normal(size=(N, 3)))
    err = _draw(rng, sigma)
    for scale in (0.1, 1.0, 8.0):  # sigmas claimed `scale` times the real ones
        r = sc.sigma_ratios(err, scale * sigma)
        st = sc.ratio_stats(r["vertical"])
        ref = np.abs(err[:, 2]) / (scale * sigma[:, 2])
        assert st["n"] == N
        assert st["median"] == pytest.approx(np.median(ref), rel=1e-12)
        assert st["inside_3sigma"] == pytest.approx(np.mean(ref <= 3.0), rel=1e-12)
        assert st["p95"] == pytest.approx(np.percentile(ref, 95), rel=1e-12)
        # |N(0, 1)| / scale: its median and the fraction inside 3 sigma
        assert st["median"] == pytest.approx(stats.halfnorm.ppf(0.5) / scale, rel=0.01)
        assert st["inside_3sigma"] == pytest.approx(stats.halfnorm.cdf(3.0 * scale), abs=0.003)
    assert sc.ratio_stats(np.zeros(0)) == dict(n=0, median=None, p95=None, inside_3sigma=None)
    with pytest.raises(ValueError, match="positive"):
        sc.sigma_ratios(np.ones((2, 3)), np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0]]))
    with pytest.raises(ValueError, match="shape"):
        sc.sigma_ratios(np.ones((2, 3)), np.ones((3, 3)))


def _summary(rng, scale, n_fix=400, n_end=5):
    """A sigma summary of honest errors against sigmas claimed ``scale`` times the truth."""
    sigma = np.exp(rng.normal(size=(n_fix, 3)))
    err = _draw(rng, sigma)
    groups = dict(
        aided=np.arange(n_fix) < n_fix // 2,
        aided_settled=np.arange(n_fix) < n_fix // 2,
        outage=np.arange(n_fix) >= n_fix // 2,
    )
    ends = np.arange(n_fix - n_end, n_fix)
    return sc.sigma_summary(err, scale * sigma, groups, ends)


@pytest.mark.parametrize("scale, fails", [(1.0, set()), (0.05, {"optimistic"}), (20.0, {"pessimistic"})])
def test_checks_catch_sigmas_wrong_in_either_direction(scale, fails):
    rng = np.random.default_rng(2)
    checks = sc.sigma_checks(_summary(rng, scale))
    assert {c.name for c in checks} == {"sigma_ratio_outage", "sigma_ratio_aided_settled", "outage_end_nees"}
    assert all(isinstance(c, Check) for c in checks)
    bad = [c for c in checks if not c.ok]
    if not fails:
        assert not bad
    else:
        assert {c.name for c in bad} == {c.name for c in checks}  # every check says so
        (word,) = fails
        assert all(word in c.message for c in bad)


def test_check_limits_are_the_stated_ones():
    lo_r, hi_r = sc.RATIO_LIMITS

    def summary(median, nees_mean, n_end=4):
        st = dict(n=sc.MIN_RATIO_FIXES, median=median, p95=median, inside_3sigma=1.0)
        lo = stats.chi2.ppf(0.025, 3 * n_end) / n_end
        hi = stats.chi2.ppf(0.975, 3 * n_end) / n_end
        return (
            dict(
                outage=dict(horizontal=st),
                outage_end=dict(nees=[nees_mean] * n_end, nees_mean=nees_mean, nees_95=[lo, hi]),
            ),
            lo,
            hi,
        )

    s, lo, hi = summary(1.0, 3.0)
    got = sc.sigma_summary(np.ones((4, 3)), np.ones((4, 3)), {}, np.arange(4))["outage_end"]["nees_95"]
    assert got == pytest.approx([lo, hi], rel=1e-9)  # the band is the chi-square one (SciPy)
    for median, ok in ((lo_r, True), (lo_r * 0.99, False), (hi_r, True), (hi_r * 1.01, False)):
        s, _, _ = summary(median, 3.0)
        (c, _) = sc.sigma_checks(s)
        assert c.name == "sigma_ratio_outage" and c.ok is ok and c.value == median
    for nees, ok in (
        (lo / sc.NEES_FACTOR * 1.01, True),
        (lo / sc.NEES_FACTOR * 0.99, False),
        (hi * sc.NEES_FACTOR * 0.99, True),
        (hi * sc.NEES_FACTOR * 1.01, False),
    ):
        s, _, _ = summary(1.0, nees)
        (_, c) = sc.sigma_checks(s)
        assert c.name == "outage_end_nees" and c.ok is ok
    # too few fixes in a group: no ratio check; no std file: no checks
    s, _, _ = summary(100.0, 3.0)
    s["outage"]["horizontal"]["n"] = sc.MIN_RATIO_FIXES - 1
    assert [c.name for c in sc.sigma_checks(s)] == ["outage_end_nees"]
    assert sc.sigma_checks(None) == ()


def test_one_outage_window_when_the_period_is_zero():
    """outageperiod 0 is one outage (OB_GINS): the evaluation's window agrees with the mask that
    takes the fixes away (jaxnav.nav.outage_mask)."""
    base = nio.load_config(
        Path(__file__).resolve().parents[1] / "examples" / "rtklibexplorer_walk" / "config.yaml"
    )  # only its outage keys matter here
    t = np.arange(0.0, 100.0, 0.25)
    for period, start in ((0.0, 30.0), (25.0, 10.0)):
        si = base.replace(isuseoutage=True, outagetime=start, outagelen=10.0, outageperiod=period).si()
        wins = outage_windows(si, 0.0, 100.0)
        inside = np.zeros(t.size, bool)
        for a, b in wins:
            inside |= (t >= a) & (t < b)
        np.testing.assert_array_equal(inside, outage_mask(t, start, 10.0, period))
    assert outage_windows(
        base.replace(isuseoutage=True, outagetime=30.0, outagelen=10.0, outageperiod=0.0).si(), 0.0, 100.0
    ) == [(30.0, 40.0)]
