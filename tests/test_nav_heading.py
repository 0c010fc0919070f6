"""The heading search (``alignheading: search``): a bank of yaw hypotheses compared by their
innovation likelihood finds the true heading of a simulated flight from any start."""

import numpy as np
import pytest

from jaxnav import io as nio
from jaxnav import nav
from jaxnav.pipeline import build_problem, simulate_to_files


@pytest.fixture(scope="module")
def circle(tmp_path_factory):
    out = tmp_path_factory.mktemp("circle")
    simulate_to_files("circle", out, seed=3, duration=40.0)
    return nio.load_config(out / "config.yaml")


@pytest.mark.parametrize("filter_name", ["ekf", "ackf"])
def test_heading_search_finds_the_true_heading(circle, filter_name):
    """Whatever the initial yaw (here 150 deg off), the chosen hypothesis lies within its own
    sigma (half the 30 deg spacing) of the simulated truth, and it wins clearly. The circle turns
    all the time, so the heading is observable within the window (on a straight, unaccelerated
    flight it is not, and the likelihoods then barely differ: `HeadingSearch.margin`)."""
    cfg = circle
    truth_yaw = np.radians(cfg.initatt[2])
    wrong = cfg.replace(initatt=(cfg.initatt[0], cfg.initatt[1], cfg.initatt[2] + 150.0))
    p = build_problem(wrong, filter_name=filter_name)
    x0, P0, s = nav.heading_search(p.filt, p.model, p.x0, p.P0, p.steps, hypotheses=12, window_s=20.0)
    err = np.degrees(np.angle(np.exp(1j * (s.yaw - truth_yaw))))
    assert abs(err) <= np.degrees(s.yaw_std) + 1e-9, (err, np.degrees(s.yaws), s.log_likelihood)
    ll = np.sort(s.log_likelihood[np.isfinite(s.log_likelihood)])
    assert ll[-1] - ll[0] > 100.0  # the wrong headings are far less likely
    assert s.margin == pytest.approx(ll[-1] - ll[-2])
    assert P0.shape == p.P0.shape and np.sqrt(P0[8, 8]) == pytest.approx(s.yaw_std)
    with pytest.raises(ValueError, match="at least 2 hypotheses"):
        nav.heading_search(p.filt, p.model, p.x0, p.P0, p.steps, hypotheses=1)


def test_heading_search_needs_initalign(tmp_path):
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "rtklibexplorer_drive"
    text = (
        (example / "config.yaml")
        .read_text()
        .replace(
            "initalign: true",
            "initalign: false\n"
            "initpos: [40, -105, 1600]\ninitvel: [0, 0, 0]\n"
            "initatt: [0, 0, 0]\nalignheading: search",
        )
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        text.replace('imupath: "', f'imupath: "{example}/')
        .replace('imutag: "', f'imutag: "{example}/')
        .replace('gnsspath: "', f'gnsspath: "{example}/')
    )
    with pytest.raises(ValueError, match="'alignheading: search' needs initalign: true"):
        nio.load_config(bad)
