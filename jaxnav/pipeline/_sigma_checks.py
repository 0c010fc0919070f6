"""Do the solution's own sigmas cover its error at the held-back fixes? (``jaxnav evaluate``).

At each held-back fix the error ``e`` (NED, antenna; :func:`jaxnav.pipeline.antenna_errors`)
is compared with the standard deviations the solution wrote beside itself (``std.txt``,
position N, E, D, interpolated to the fix time) combined with the fix's own (the .pos
``sdn, sde, sdu``): ``s_i = sqrt(sigma_solution_i^2 + sigma_fix_i^2)``, since the solution and a
fix it did not use err independently. The std file has no correlations, so the covariance is
taken as diagonal.

* **Ratio** ``|e_h| / sqrt(s_N^2 + s_E^2)`` (horizontal) and ``|e_D| / s_D`` (vertical): error
  over 1-sigma. For honest Gaussian sigmas the horizontal ratio's median is
  ``sqrt(ln 2) = 0.83`` with equal N and E sigmas and tends to 0.67 when one axis dominates; the
  vertical's is 0.67; at least 99.7 % lie inside 3 sigma. A median far below that: the sigmas
  are pessimistic; far above: optimistic.
* **NEES** at the end of each outage (the last held-back fix in the window):
  ``sum_i (e_i / s_i)^2`` (3 degrees of freedom; Bar-Shalom et al. 2001, Sec. 5.4.2); its mean
  over the windows is held against the chi-square 95 % interval of a mean of that many values.

:func:`sigma_checks` turns both into self-checks with limits in both directions (a failed
check makes ``jaxnav evaluate`` exit with status 3). One outage is one realisation of the
drift, so the limits are wide: they catch sigmas wrong by a large factor, not by 20 %.
"""

from __future__ import annotations

import math

import numpy as np

from ..filters import chi2_interval

__all__ = [
    "sigma_ratios",
    "ratio_stats",
    "sigma_summary",
    "sigma_checks",
    "HONEST",
    "RATIO_LIMITS",
    "NEES_FACTOR",
    "MIN_RATIO_FIXES",
]

#: Medians and inside-3-sigma fractions of the ratios for honest Gaussian sigmas: the
#: horizontal ratio with equal N and E sigmas (``r^2 = chi2(2) / 2``) and a one-axis ratio.
HONEST = dict(
    horizontal_median=math.sqrt(math.log(2.0)),
    horizontal_inside_3sigma=1.0 - math.exp(-9.0),
    axis_median=0.6744897501960817,
    axis_inside_3sigma=0.9973002039367398,
)
#: A median ratio outside these limits fails (the target for a healthy solution is [0.3, 3]).
RATIO_LIMITS = (0.15, 5.0)
#: The mean outage-end NEES fails when it is this many times below or above its 95 % band.
NEES_FACTOR = 5.0
#: A ratio check needs at least this many fixes in its group.
MIN_RATIO_FIXES = 10


def sigma_ratios(err_ned: np.ndarray, sigma_ned: np.ndarray) -> dict:
    """Per fix: ``horizontal`` and ``vertical`` error / 1-sigma ratios and the 3-D ``nees``
    (module docstring) of errors ``err_ned (K, 3)`` against combined sigmas ``sigma_ned (K, 3)``
    [m]."""
    e = np.asarray(err_ned, dtype=float).reshape(-1, 3)
    s = np.asarray(sigma_ned, dtype=float).reshape(-1, 3)
    if e.shape != s.shape:
        raise ValueError(f"sigma_ratios: errors {e.shape} and sigmas {s.shape} differ in shape")
    if np.any(~(s > 0)):
        raise ValueError("sigma_ratios: every sigma must be positive and finite")
    return dict(
        horizontal=np.hypot(e[:, 0], e[:, 1]) / np.hypot(s[:, 0], s[:, 1]),
        vertical=np.abs(e[:, 2]) / s[:, 2],
        nees=np.sum((e / s) ** 2, axis=1),
    )


def ratio_stats(r: np.ndarray) -> dict:
    """``n``, ``median``, ``p95`` and ``inside_3sigma`` (fraction ``<= 3``) of ratios ``r``."""
    r = np.asarray(r, dtype=float)
    if r.size == 0:
        return dict(n=0, median=None, p95=None, inside_3sigma=None)
    return dict(
        n=int(r.size),
        median=float(np.median(r)),
        p95=float(np.percentile(r, 95)),
        inside_3sigma=float(np.mean(r <= 3.0)),
    )


def sigma_summary(err_ned, sigma_ned, groups: dict, end_index) -> dict:
    """The ``sigma`` block of the evaluation report: ratio statistics per group (``groups``:
    name -> boolean mask over the fixes) and the NEES at the outage-end fixes ``end_index``
    (their indices, one per window)."""
    r = sigma_ratios(err_ned, sigma_ned)
    out = {
        name: dict(horizontal=ratio_stats(r["horizontal"][m]), vertical=ratio_stats(r["vertical"][m]))
        for name, m in groups.items()
    }
    end = np.asarray(end_index, dtype=int)
    if end.size:
        lo, hi = chi2_interval(3, int(end.size))
        out["outage_end"] = dict(
            horizontal=ratio_stats(r["horizontal"][end]),
            vertical=ratio_stats(r["vertical"][end]),
            nees=[float(v) for v in r["nees"][end]],
            nees_mean=float(np.mean(r["nees"][end])),
            nees_95=[lo, hi],
        )
    out["honest"] = dict(HONEST)
    return out


def sigma_checks(summary: dict | None) -> tuple:
    """Self-checks on :func:`sigma_summary`: the median horizontal ratio inside the outages
    and at the settled aided fixes within :data:`RATIO_LIMITS` (groups with at least
    :data:`MIN_RATIO_FIXES` fixes), and the mean outage-end NEES within :data:`NEES_FACTOR` of its
    95 % band. ``None`` (no std file): no checks."""
    from ._run import Check

    if summary is None:
        return ()
    checks = []
    lo_r, hi_r = RATIO_LIMITS
    for group, what in (("outage", "inside the outages"), ("aided_settled", "at the aided fixes")):
        st = summary.get(group, {}).get("horizontal")
        if st is None or st["n"] < MIN_RATIO_FIXES:
            continue
        med = st["median"]
        ok = lo_r <= med <= hi_r
        msg = (
            ""
            if ok
            else (
                f"the horizontal error {what} is {med:.3g} times the solution's own 1-sigma (median "
                f"of {st['n']} held-back fixes; about 0.7-0.8 when the sigmas are honest): "
                + (
                    "the sigmas are far too pessimistic (imunoise, or a tuned noise, too large)"
                    if med < lo_r
                    else "the sigmas are far too optimistic (imunoise too small, a wrong lever arm, IMU "
                    "time offset or mounting)"
                )
            )
        )
        checks.append(_check(Check, f"sigma_ratio_{group}", ok, med, f"[{lo_r:g}, {hi_r:g}]", msg))
    end = summary.get("outage_end")
    if end is not None:
        lo, hi = end["nees_95"]
        mean = end["nees_mean"]
        ok = lo / NEES_FACTOR <= mean <= hi * NEES_FACTOR
        msg = (
            ""
            if ok
            else (
                f"mean NEES {mean:.3g} at the ends of {len(end['nees'])} outage(s) is far "
                f"{'above' if mean > hi else 'below'} its 95% band [{lo:.2f}, {hi:.2f}] (3 when "
                "consistent): the solution's sigmas after dead reckoning are "
                + ("too optimistic" if mean > hi else "too pessimistic")
            )
        )
        checks.append(
            _check(
                Check, "outage_end_nees", ok, mean, f"[{lo / NEES_FACTOR:.3g}, {hi * NEES_FACTOR:.3g}]", msg
            )
        )
    return tuple(checks)


def _check(cls, name, ok, value, limit, message):
    return cls(name, bool(ok), float(value), limit, message)
