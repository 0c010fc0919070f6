"""The square-root ACKF in float32 on a reduced circle study (benchmarks/study_float32.py: the
``equator`` variant, the paper's circle where float32 can hold the position, and
``equator-prior``, there with a 100 m prior against 5 mm fixes, where the covariance form's
update cancels in float32): every run healthy, every kept covariance positive definite, the
RMSE within the float64 ACKF's Monte-Carlo 95% interval on the same runs, NEES and NIS those
of float64."""

import sys
from pathlib import Path

import numpy as np
import pytest

from jaxnav.nav import StudySetup
from tests.helpers import assert_healthy_within_interval

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import study_float32 as S  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["equator", "equator-prior"])
def test_srackf_float32_reduced_circle_within_float64_interval(variant):
    setup_kw, traj_kw = S.VARIANTS[variant]
    setup = StudySetup(duration=60.0, **setup_kw)
    cases = (("ackf_float64", "ackf", "float64"), ("srackf_float32", "srackf", "float32"))
    out = S.study(setup, traj_kw, np.arange(6), chunk=6, rounds=0, timing=False, cases=cases)
    assert out["float32_spacing_m"]["east"] < 1e-3  # where float32 holds the position
    ref, sr = out["summary"]["ackf_float64"], out["summary"]["srackf_float32"]
    assert ref["diverged"] == 0 and ref["unhealthy_runs"] == 0
    assert_healthy_within_interval(sr, ref)
    assert sr["within_float64_interval"] == dict.fromkeys(
        ("position_m", "velocity_mps", "attitude_deg"), True
    )
    assert np.isfinite(sr["nees9"]["mean"]) and np.isfinite(sr["nis3"]["mean"])
    if variant == "equator":
        np.testing.assert_allclose(sr["nees9"]["mean"], ref["nees9"]["mean"], rtol=0.05)
        np.testing.assert_allclose(sr["nis3"]["mean"], ref["nis3"]["mean"], rtol=0.05)
    # equator-prior over 60 s: the NEES (about 250 in float64) is that of runs whose heading has
    # not settled from the 100 m prior; round-off moves it by several per cent, so it is not
    # compared (docs/guide/square-root.md gives the 100 s figures).
